//! Occupancy grids and the MovingAI `.map` format (`type octile / height H / width W / map`,
//! then H rows of W characters: `.` `G` `S` free, `@` `O` `T` `W` blocked), so public grid
//! benchmarks load as they are.

use crate::geom::Pos;
use std::fmt;
use std::path::Path;
use thiserror::Error;

/// The embedded default floor: an office plan of 163 × 49 cells with 6760 free and 1227
/// obstacle cells (the counts of the book's Fig. 8.9), all free cells connected.
pub const DEFAULT_FLOOR: &str = include_str!("../../maps/default.map");

/// The largest width or height accepted.
pub const MAX_SIDE: usize = 8192;

/// A rectangular occupancy grid: each cell free or blocked.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Grid {
    width: usize,
    height: usize,
    blocked: Vec<bool>,
}

/// What is wrong with a map file, and where.
#[derive(Debug, Error, PartialEq, Eq)]
#[error("{file}:{line}:{column}: {message}")]
pub struct MapError {
    /// The file (or `<embedded default>`).
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What was found and what was expected.
    pub message: String,
}

/// Counts describing a grid, as `robowire map stats` prints them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MapStats {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Free cells.
    pub free: usize,
    /// Obstacle cells.
    pub obstacles: usize,
    /// Connected components of free cells (4-neighbourhood).
    pub components: usize,
    /// Cells of the largest component.
    pub largest_component: usize,
}

impl fmt::Display for MapStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "width {}\nheight {}\nfree {}\nobstacles {}\ncomponents {}\nlargest_component {}",
            self.width,
            self.height,
            self.free,
            self.obstacles,
            self.components,
            self.largest_component
        )
    }
}

fn cell_blocked(c: char) -> Option<bool> {
    match c {
        '.' | 'G' | 'S' => Some(false),
        '@' | 'O' | 'T' | 'W' => Some(true),
        _ => None,
    }
}

impl Grid {
    /// A grid from rows of MovingAI characters (no header); for tests and generators.
    pub fn from_rows(rows: &[&str]) -> Result<Grid, MapError> {
        let mut text = format!(
            "type octile\nheight {}\nwidth {}\nmap\n",
            rows.len(),
            rows.first().map_or(0, |r| r.chars().count())
        );
        for r in rows {
            text.push_str(r);
            text.push('\n');
        }
        Grid::parse(&text, "<rows>")
    }

    /// A grid of `width` × `height` cells from a row-major blocked flag per cell; for
    /// generators. Panics when `blocked` does not hold `width · height` flags.
    pub fn from_blocked(width: usize, height: usize, blocked: Vec<bool>) -> Grid {
        assert_eq!(blocked.len(), width * height, "one flag per cell");
        Grid {
            width,
            height,
            blocked,
        }
    }

    /// The embedded default floor.
    pub fn default_floor() -> Grid {
        Grid::parse(DEFAULT_FLOOR, "<embedded default>").expect("the embedded floor parses")
    }

    /// The floor a scenario's `map` names: `"default"` is the embedded floor, anything else a
    /// path to a MovingAI file.
    pub fn load_named(name: &str) -> Result<Grid, MapError> {
        if name == "default" {
            Ok(Grid::default_floor())
        } else {
            Grid::load(Path::new(name))
        }
    }

    /// Reads a `.map` file.
    pub fn load(path: &Path) -> Result<Grid, MapError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| MapError {
            file: file.clone(),
            line: 0,
            column: 0,
            message: format!("cannot read: {e}"),
        })?;
        Grid::parse(&text, &file)
    }

    /// Parses MovingAI text; `file` names the source in errors.
    pub fn parse(text: &str, file: &str) -> Result<Grid, MapError> {
        let mut r = Reader {
            file,
            lines: text
                .lines()
                .enumerate()
                .map(|(i, l)| (i + 1, l.trim_end_matches('\r'))),
        };
        let (_, kind) = r.header("type")?;
        if kind.is_empty() {
            return Err(err(file, 1, 6, "expected a map type after `type`".into()));
        }
        let height = r.number("height")?;
        let width = r.number("width")?;
        let (n, rest) = r.header("map")?;
        if !rest.is_empty() {
            return Err(err(file, n, 5, format!("unexpected `{rest}` after `map`")));
        }
        let blocked = r.rows(width, height, n)?;
        Ok(Grid {
            width,
            height,
            blocked,
        })
    }

    /// The grid in MovingAI format (free `.`, blocked `@`).
    pub fn to_movingai(&self) -> String {
        let mut s = format!(
            "type octile\nheight {}\nwidth {}\nmap\n",
            self.height, self.width
        );
        for y in 0..self.height {
            for x in 0..self.width {
                s.push(if self.blocked[y * self.width + x] {
                    '@'
                } else {
                    '.'
                });
            }
            s.push('\n');
        }
        s
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Cells in all.
    pub fn len(&self) -> usize {
        self.blocked.len()
    }

    /// True for a grid without cells (never produced by the parser).
    pub fn is_empty(&self) -> bool {
        self.blocked.is_empty()
    }

    /// The index of `p`, if it is inside the grid.
    pub fn index(&self, p: Pos) -> Option<usize> {
        (p.x >= 0 && p.y >= 0 && (p.x as usize) < self.width && (p.y as usize) < self.height)
            .then(|| p.y as usize * self.width + p.x as usize)
    }

    /// The cell of index `i`.
    pub fn pos(&self, i: usize) -> Pos {
        Pos::new((i % self.width) as i32, (i / self.width) as i32)
    }

    /// Inside the grid and not blocked.
    pub fn is_free(&self, p: Pos) -> bool {
        self.index(p).is_some_and(|i| !self.blocked[i])
    }

    /// Free cells.
    pub fn free_cells(&self) -> usize {
        self.blocked.iter().filter(|b| !**b).count()
    }

    /// A component label per cell (`u32::MAX` for blocked cells) and the size of each component.
    pub fn components(&self) -> (Vec<u32>, Vec<usize>) {
        crate::flood::components(self.width, self.height, |i| !self.blocked[i])
    }

    /// Width, height, free, obstacle and component counts.
    pub fn stats(&self) -> MapStats {
        let (_, sizes) = self.components();
        let free = self.free_cells();
        MapStats {
            width: self.width,
            height: self.height,
            free,
            obstacles: self.len() - free,
            components: sizes.len(),
            largest_component: sizes.iter().copied().max().unwrap_or(0),
        }
    }
}

/// A map error at `line`, `column` of `file`.
fn err(file: &str, line: usize, column: usize, message: String) -> MapError {
    MapError {
        file: file.to_string(),
        line,
        column,
        message,
    }
}

/// The lines of a MovingAI file, numbered from 1, read header by header and then row by row.
struct Reader<'a, I: Iterator<Item = (usize, &'a str)>> {
    file: &'a str,
    lines: I,
}

impl<'a, I: Iterator<Item = (usize, &'a str)>> Reader<'a, I> {
    /// The next line, which must start with `key`: its number and what follows the key.
    fn header(&mut self, key: &str) -> Result<(usize, String), MapError> {
        let (n, l) = self.lines.next().ok_or_else(|| {
            err(
                self.file,
                0,
                0,
                format!("file ends before the `{key}` line"),
            )
        })?;
        let mut parts = l.split_whitespace();
        match parts.next() {
            Some(k) if k == key => {}
            other => {
                let found = other.unwrap_or("");
                return Err(err(
                    self.file,
                    n,
                    1,
                    format!("expected `{key}`, found `{found}`"),
                ));
            }
        }
        Ok((n, parts.collect::<Vec<_>>().join(" ")))
    }

    /// A `key N` header line with N in 1..=[`MAX_SIDE`].
    fn number(&mut self, key: &str) -> Result<usize, MapError> {
        let (n, v) = self.header(key)?;
        let at = key.len() + 2;
        let value: usize = v.parse().map_err(|_| {
            err(
                self.file,
                n,
                at,
                format!("expected a whole number after `{key}`, found `{v}`"),
            )
        })?;
        if value == 0 || value > MAX_SIDE {
            let message = format!("{key} {value} is out of range 1..={MAX_SIDE}");
            return Err(err(self.file, n, at, message));
        }
        Ok(value)
    }

    /// The `height` rows of `width` cells after the `map` line (number `map_line`); blank
    /// lines after the last row are allowed.
    fn rows(self, width: usize, height: usize, map_line: usize) -> Result<Vec<bool>, MapError> {
        let file = self.file;
        let mut blocked = Vec::with_capacity(width * height);
        let mut row = 0;
        let mut last_line = map_line;
        for (n, l) in self.lines {
            last_line = n;
            if row == height {
                if l.trim().is_empty() {
                    continue;
                }
                let message = format!("more than the {height} rows the header declares");
                return Err(err(file, n, 1, message));
            }
            let len = l.chars().count();
            if len != width {
                let message = format!(
                    "row {} has {len} cells, the header declares width {width}",
                    row + 1
                );
                return Err(err(file, n, len.min(width) + 1, message));
            }
            for (c, ch) in l.chars().enumerate() {
                let b = cell_blocked(ch).ok_or_else(|| {
                    err(file, n, c + 1, format!("unknown cell `{ch}`; expected `.` `G` `S` (free) or `@` `O` `T` `W` (blocked)"))
                })?;
                blocked.push(b);
            }
            row += 1;
        }
        if row < height {
            let message = format!("only {row} rows, the header declares height {height}");
            return Err(err(file, last_line + 1, 1, message));
        }
        Ok(blocked)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_floor_has_the_counts_of_fig_8_9_and_is_connected() {
        let sut = Grid::default_floor().stats();
        assert_eq!((sut.free, sut.obstacles), (6760, 1227));
        assert_eq!(sut.components, 1);
        assert_eq!((sut.width, sut.height), (163, 49));
    }

    #[test]
    fn a_small_map_parses_with_every_cell_kind_and_writes_back() {
        let text = "type octile\nheight 2\nwidth 4\nmap\n.GS@\nOTW.\n";
        let sut = Grid::parse(text, "t.map").unwrap();
        assert!(
            sut.is_free(Pos::new(0, 0))
                && sut.is_free(Pos::new(1, 0))
                && sut.is_free(Pos::new(2, 0))
        );
        assert!(!sut.is_free(Pos::new(3, 0)) && !sut.is_free(Pos::new(0, 1)));
        assert!(!sut.is_free(Pos::new(-1, 0)) && !sut.is_free(Pos::new(4, 1)));
        assert_eq!(sut.stats().free, 4);
        let back = Grid::parse(&sut.to_movingai(), "back").unwrap();
        assert_eq!(back, sut);
    }

    #[test]
    fn windows_line_endings_and_trailing_blank_lines_are_accepted() {
        let text = "type octile\r\nheight 1\r\nwidth 2\r\nmap\r\n..\r\n\r\n";
        assert_eq!(Grid::parse(text, "t").unwrap().free_cells(), 2);
    }

    fn error_of(text: &str) -> MapError {
        Grid::parse(text, "bad.map").unwrap_err()
    }

    #[test]
    fn each_kind_of_bad_file_names_line_and_column() {
        let e = error_of("typ octile\nheight 1\nwidth 1\nmap\n.\n");
        assert_eq!((e.line, e.column), (1, 1));
        assert!(e.message.contains("expected `type`"), "{e}");
        let e = error_of("type octile\nheight x\nwidth 1\nmap\n.\n");
        assert_eq!(e.line, 2);
        assert!(e.message.contains("`x`"), "{e}");
        let e = error_of("type octile\nheight 0\nwidth 1\nmap\n");
        assert!(e.message.contains("out of range"), "{e}");
        let e = error_of("type octile\nheight 2\nwidth 3\nmap\n...\n..\n");
        assert_eq!((e.line, e.column), (6, 3));
        assert!(e.message.contains("width 3"), "{e}");
        let e = error_of("type octile\nheight 1\nwidth 3\nmap\n.x.\n");
        assert_eq!((e.line, e.column), (5, 2));
        assert!(e.message.contains("`x`"), "{e}");
        let e = error_of("type octile\nheight 3\nwidth 1\nmap\n.\n");
        assert!(e.message.contains("only 1 rows"), "{e}");
        let e = error_of("type octile\nheight 1\nwidth 1\nmap\n.\n@\n");
        assert_eq!(e.line, 6);
        let e = error_of("type octile\nheight 1\n");
        assert!(e.message.contains("`width`"), "{e}");
        assert!(e.to_string().starts_with("bad.map:"));
    }

    #[test]
    fn a_missing_file_is_an_error_naming_it() {
        let e = Grid::load(Path::new("/nonexistent/floor.map")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/floor.map"));
    }

    #[test]
    fn components_are_counted_with_four_neighbours() {
        let sut = Grid::from_rows(&["..@..", "..@..", "@@@.@", ".@..."]).unwrap();
        let s = sut.stats();
        // left block (4), right block joined to bottom right (2+2+1+3 = 8), lone cell (1)
        assert_eq!(s.components, 3);
        assert_eq!(s.largest_component, 8);
    }
}
