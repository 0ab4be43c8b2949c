//! The map corpus: seeded generators of floor families, so that tests and experiments run over
//! many floors instead of the one they were tuned on.
//!
//! Each [`Spec`] names a family, a size and a seed; [`generate`] turns it into a [`Grid`]
//! whose free cells are all connected (4-neighbourhood). The same spec always gives the same
//! grid: `robowire map corpus` writes [`CORPUS`] to `maps/corpus/`, and a test checks that the
//! committed files are what the generators make.
//!
//! The families and what each is there to test:
//! - `office`: strips of **identical** rooms (same size, door and desk) along corridors, the
//!   default floor's self-similarity made regular;
//! - `warehouse`: rows of identical shelving blocks with 2-wide aisles (the MovingAI
//!   `warehouse-W-H-...` style), self-similar at the period of one block;
//! - `maze-wK`: perfect mazes (recursive backtracker) with corridors K = 1…4 wide;
//! - `random`: random obstacles, the largest connected part kept;
//! - `hall`: an open hall with a regular grid of pillars (little to match on, all of it periodic);
//! - `mirror`, `rotation`: floors symmetric under a mirror (left ↔ right) and under a 180°
//!   rotation. The robots share a compass, so their frames differ by a translation only; these
//!   floors test that a mirrored or rotated look-alike is not taken for a translation;
//! - `twin`: two **identical** wings side by side, joined by one corridor: a translation
//!   symmetry, the case where occupancy alone can never tell which wing a robot is in;
//! - `corridors`: long parallel corridors joined by a few random cross passages.

use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robowire_proto::map::Grid;

/// A floor family and its parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// Strips of identical rooms along corridors: `strips` strips of `rooms` rooms a side.
    Office {
        /// Rooms along each side of a strip's corridor.
        rooms: usize,
        /// Strips stacked vertically, joined by a corridor on the left.
        strips: usize,
    },
    /// Shelving blocks `shelf` cells long and 2 thick, `cols` × `rows`, aisles 2 wide.
    Warehouse {
        /// Block length.
        shelf: usize,
        /// Blocks per row.
        cols: usize,
        /// Rows of blocks.
        rows: usize,
    },
    /// A perfect maze of `cells` × `cells` maze cells, corridors `corridor` wide.
    Maze {
        /// Corridor width, 1…4.
        corridor: usize,
        /// Maze cells per side.
        cells: usize,
    },
    /// Random obstacles with probability `percent` / 100 per cell.
    Random {
        /// Obstacle probability in percent.
        percent: u32,
    },
    /// An open hall with 2 × 2 pillars every `period` cells.
    Hall {
        /// Pillar spacing.
        period: usize,
    },
    /// Random walls on the left half, mirrored onto the right.
    Mirror,
    /// Random walls on the top half, rotated by 180° onto the bottom.
    Rotation,
    /// Two identical wings of random walls, joined by a corridor.
    Twin,
    /// Long corridors 2 wide, `gap` rows apart, with random cross passages.
    Corridors {
        /// Rows from one corridor to the next.
        gap: usize,
    },
}

impl Family {
    /// The family's name in file names and per-family tables.
    pub fn name(&self) -> String {
        match self {
            Family::Office { .. } => "office".into(),
            Family::Warehouse { .. } => "warehouse".into(),
            Family::Maze { corridor, .. } => format!("maze-w{corridor}"),
            Family::Random { .. } => "random".into(),
            Family::Hall { .. } => "hall".into(),
            Family::Mirror => "mirror".into(),
            Family::Rotation => "rotation".into(),
            Family::Twin => "twin".into(),
            Family::Corridors { .. } => "corridors".into(),
        }
    }
}

/// One generated floor of the corpus.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Spec {
    /// The family and its parameters.
    pub family: Family,
    /// `small` (for tests, under 2,000 free cells) or `large` (for experiments).
    pub size: &'static str,
    /// Columns (families whose size follows from their parameters ignore it).
    pub width: usize,
    /// Rows (likewise).
    pub height: usize,
    /// Seed of the random choices.
    pub seed: u64,
}

impl Spec {
    /// The file stem: family and size, e.g. `warehouse-large`.
    pub fn name(&self) -> String {
        format!("{}-{}", self.family.name(), self.size)
    }
}

const fn spec(family: Family, size: &'static str, width: usize, height: usize) -> Spec {
    Spec {
        family,
        size,
        width,
        height,
        seed: 1,
    }
}

/// The generated part of the corpus (`maps/corpus/*.map`).
pub const CORPUS: &[Spec] = &[
    spec(
        Family::Office {
            rooms: 4,
            strips: 1,
        },
        "small",
        0,
        0,
    ),
    spec(
        Family::Office {
            rooms: 11,
            strips: 3,
        },
        "large",
        0,
        0,
    ),
    spec(
        Family::Warehouse {
            shelf: 8,
            cols: 3,
            rows: 5,
        },
        "small",
        0,
        0,
    ),
    spec(
        Family::Warehouse {
            shelf: 10,
            cols: 8,
            rows: 16,
        },
        "large",
        0,
        0,
    ),
    spec(
        Family::Maze {
            corridor: 1,
            cells: 15,
        },
        "small",
        0,
        0,
    ),
    spec(
        Family::Maze {
            corridor: 2,
            cells: 10,
        },
        "small",
        0,
        0,
    ),
    spec(
        Family::Maze {
            corridor: 3,
            cells: 8,
        },
        "small",
        0,
        0,
    ),
    spec(
        Family::Maze {
            corridor: 4,
            cells: 6,
        },
        "small",
        0,
        0,
    ),
    spec(
        Family::Maze {
            corridor: 1,
            cells: 50,
        },
        "large",
        0,
        0,
    ),
    spec(
        Family::Maze {
            corridor: 2,
            cells: 36,
        },
        "large",
        0,
        0,
    ),
    spec(
        Family::Maze {
            corridor: 3,
            cells: 28,
        },
        "large",
        0,
        0,
    ),
    spec(
        Family::Maze {
            corridor: 4,
            cells: 22,
        },
        "large",
        0,
        0,
    ),
    spec(Family::Random { percent: 20 }, "small", 32, 32),
    spec(Family::Random { percent: 15 }, "large", 96, 72),
    spec(Family::Hall { period: 8 }, "small", 34, 26),
    spec(Family::Hall { period: 8 }, "large", 98, 66),
    spec(Family::Mirror, "small", 36, 28),
    spec(Family::Mirror, "large", 100, 64),
    spec(Family::Rotation, "small", 36, 28),
    spec(Family::Rotation, "large", 100, 64),
    spec(Family::Twin, "small", 41, 24),
    spec(Family::Twin, "large", 105, 60),
    spec(Family::Corridors { gap: 6 }, "small", 40, 33),
    spec(Family::Corridors { gap: 6 }, "large", 120, 63),
];

/// Floors for runs of hundreds of robots (`maps/scale/*.map`), kept out of the corpus's
/// per-family experiments: a 256 x 256 floor of random obstacles.
pub const SCALE: &[Spec] = &[spec(Family::Random { percent: 15 }, "256", 256, 256)];

/// A grid under construction: `true` is blocked.
struct Canvas {
    width: usize,
    height: usize,
    blocked: Vec<bool>,
}

impl Canvas {
    fn filled(width: usize, height: usize, blocked: bool) -> Canvas {
        Canvas {
            width,
            height,
            blocked: vec![blocked; width * height],
        }
    }

    fn get(&self, x: usize, y: usize) -> bool {
        self.blocked[y * self.width + x]
    }

    /// Sets the cells of columns `x0..x1` and rows `y0..y1` (clipped to the canvas).
    fn rect(&mut self, (x0, y0): (usize, usize), (x1, y1): (usize, usize), blocked: bool) {
        for y in y0..y1.min(self.height) {
            for x in x0..x1.min(self.width) {
                self.blocked[y * self.width + x] = blocked;
            }
        }
    }

    /// Blocks the outermost ring of cells.
    fn border(&mut self) {
        let (w, h) = (self.width, self.height);
        self.rect((0, 0), (w, 1), true);
        self.rect((0, h - 1), (w, h), true);
        self.rect((0, 0), (1, h), true);
        self.rect((w - 1, 0), (w, h), true);
    }

    /// The grid with every free cell outside the largest connected part blocked.
    fn into_connected_grid(self) -> Grid {
        let grid = Grid::from_blocked(self.width, self.height, self.blocked);
        let (label, sizes) = grid.components();
        let Some(largest) = (0..sizes.len()).max_by_key(|&c| (sizes[c], usize::MAX - c)) else {
            return grid;
        };
        let blocked = label.iter().map(|l| *l != largest as u32).collect();
        Grid::from_blocked(grid.width(), grid.height(), blocked)
    }
}

/// The floor of `spec`.
pub fn generate(spec: &Spec) -> Grid {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let (w, h) = (spec.width, spec.height);
    let canvas = match spec.family {
        Family::Office { rooms, strips } => office(rooms, strips),
        Family::Warehouse { shelf, cols, rows } => warehouse(shelf, cols, rows),
        Family::Maze { corridor, cells } => maze(corridor, cells, &mut rng),
        Family::Random { percent } => random(w, h, percent, &mut rng),
        Family::Hall { period } => hall(w, h, period),
        Family::Mirror => mirror(w, h, &mut rng),
        Family::Rotation => rotation(w, h, &mut rng),
        Family::Twin => twin(w, h, &mut rng),
        Family::Corridors { gap } => corridors(w, h, gap, &mut rng),
    };
    canvas.into_connected_grid()
}

/// Room interior 10 × 8, walls 1; a strip is rooms, corridor (3 rows), rooms.
fn office(rooms: usize, strips: usize) -> Canvas {
    const RW: usize = 10;
    const RH: usize = 8;
    const STRIP: usize = 2 * (RH + 1) + 4;
    let (w, h) = (5 + rooms * (RW + 1), 1 + strips * STRIP);
    let mut c = Canvas::filled(w, h, true);
    c.rect((1, 1), (4, h - 1), false); // the corridor joining the strips
    for s in 0..strips {
        let top = 1 + s * STRIP;
        let corridor = top + RH + 1;
        c.rect((1, corridor), (w - 1, corridor + 3), false);
        for r in 0..rooms {
            let x = 5 + r * (RW + 1);
            for (y, door_y) in [(top, top + RH), (corridor + 4, corridor + 3)] {
                c.rect((x, y), (x + RW, y + RH), false);
                c.rect((x + 4, door_y), (x + 6, door_y + 1), false);
                c.rect((x + 2, y + 3), (x + 5, y + 5), true); // the desk
            }
        }
    }
    c
}

/// Margins of 4 free cells left and right, 2 above and below; blocks `shelf` × 2, aisles 2.
fn warehouse(shelf: usize, cols: usize, rows: usize) -> Canvas {
    let w = 2 + 8 + cols * (shelf + 2) - 2;
    let h = 2 + 4 + rows * 4 - 2;
    let mut c = Canvas::filled(w, h, false);
    c.border();
    for r in 0..rows {
        for k in 0..cols {
            let (x, y) = (5 + k * (shelf + 2), 3 + r * 4);
            c.rect((x, y), (x + shelf, y + 2), true);
        }
    }
    c
}

/// A recursive-backtracker maze: maze cell (i, j) is the square of side `corridor` at
/// `(1 + i (corridor + 1), 1 + j (corridor + 1))`; walls are 1 cell thick.
fn maze(corridor: usize, cells: usize, rng: &mut ChaCha8Rng) -> Canvas {
    let side = cells * (corridor + 1) + 1;
    let mut c = Canvas::filled(side, side, true);
    let at = |i: usize| 1 + i * (corridor + 1);
    let mut seen = vec![false; cells * cells];
    let mut stack = vec![(0usize, 0usize)];
    seen[0] = true;
    c.rect((at(0), at(0)), (at(0) + corridor, at(0) + corridor), false);
    while let Some(&(i, j)) = stack.last() {
        let mut next = Vec::with_capacity(4);
        for (di, dj) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
            let (ni, nj) = (i as i64 + di, j as i64 + dj);
            if (0..cells as i64).contains(&ni)
                && (0..cells as i64).contains(&nj)
                && !seen[nj as usize * cells + ni as usize]
            {
                next.push((ni as usize, nj as usize));
            }
        }
        if next.is_empty() {
            stack.pop();
            continue;
        }
        let (ni, nj) = next[rng.gen_range(0..next.len())];
        seen[nj * cells + ni] = true;
        // Open the new cell and the wall between: the box spanning both squares.
        let (x0, y0) = (at(i.min(ni)), at(j.min(nj)));
        let (x1, y1) = (at(i.max(ni)) + corridor, at(j.max(nj)) + corridor);
        c.rect((x0, y0), (x1, y1), false);
        stack.push((ni, nj));
    }
    c
}

fn random(w: usize, h: usize, percent: u32, rng: &mut ChaCha8Rng) -> Canvas {
    let mut c = Canvas::filled(w, h, false);
    for b in c.blocked.iter_mut() {
        *b = rng.gen_range(0..100) < percent;
    }
    c.border();
    c
}

fn hall(w: usize, h: usize, period: usize) -> Canvas {
    let mut c = Canvas::filled(w, h, false);
    c.border();
    let mut y = period;
    while y + 2 < h - 1 {
        let mut x = period;
        while x + 2 < w - 1 {
            c.rect((x, y), (x + 2, y + 2), true);
            x += period;
        }
        y += period;
    }
    c
}

/// Random wall segments and pillars in an open area of `w` × `h` with a border: rooms of
/// irregular shapes, each floor of the family different.
fn scatter_walls(w: usize, h: usize, rng: &mut ChaCha8Rng) -> Canvas {
    let mut c = Canvas::filled(w, h, false);
    c.border();
    let segments = w * h / 40;
    for _ in 0..segments {
        let (x, y) = (rng.gen_range(1..w - 1), rng.gen_range(1..h - 1));
        let len = rng.gen_range(3..10);
        if rng.gen_bool(0.5) {
            c.rect((x, y), (x + len, y + 1), true);
        } else {
            c.rect((x, y), (x + 1, y + len), true);
        }
    }
    for _ in 0..segments / 3 {
        let (x, y) = (rng.gen_range(1..w - 2), rng.gen_range(1..h - 2));
        c.rect((x, y), (x + 2, y + 2), true);
    }
    c
}

/// The left half scattered, the right half its mirror image; the middle two columns free.
fn mirror(w: usize, h: usize, rng: &mut ChaCha8Rng) -> Canvas {
    let half = scatter_walls(w.div_ceil(2), h, rng);
    let mut c = Canvas::filled(w, h, false);
    for y in 0..h {
        for x in 0..w.div_ceil(2) {
            let b = half.get(x, y) && x + 1 < w.div_ceil(2) || x == 0 || y == 0 || y == h - 1;
            c.rect((x, y), (x + 1, y + 1), b);
            c.rect((w - 1 - x, y), (w - x, y + 1), b);
        }
    }
    c
}

/// The top half scattered, the bottom half it turned by 180°; the middle two rows free.
fn rotation(w: usize, h: usize, rng: &mut ChaCha8Rng) -> Canvas {
    let half = scatter_walls(w, h.div_ceil(2), rng);
    let mut c = Canvas::filled(w, h, false);
    for y in 0..h.div_ceil(2) {
        for x in 0..w {
            let b = half.get(x, y) && y + 1 < h.div_ceil(2) || y == 0 || x == 0 || x == w - 1;
            c.rect((x, y), (x + 1, y + 1), b);
            c.rect((w - 1 - x, h - 1 - y), (w - x, h - y), b);
        }
    }
    c
}

/// Two copies of one scattered wing with a free middle row, a wall of 3 columns between them
/// with one door in that row: every cell of the left wing has an identical twin
/// `(w + 3) / 2` columns to the right (the door's cells aside).
fn twin(w: usize, h: usize, rng: &mut ChaCha8Rng) -> Canvas {
    let wing_w = (w - 3) / 2 + 1; // each wing with its own border column on the outside
    let mid = h / 2;
    let mut wing = scatter_walls(wing_w, h, rng);
    wing.rect((1, mid), (wing_w - 1, mid + 1), false);
    let mut c = Canvas::filled(w, h, true);
    for y in 0..h {
        for x in 0..wing_w - 1 {
            c.rect((x, y), (x + 1, y + 1), wing.get(x, y));
            let tx = x + wing_w + 2;
            c.rect((tx, y), (tx + 1, y + 1), wing.get(x, y));
        }
    }
    c.rect((wing_w - 1, mid), (wing_w + 3, mid + 1), false);
    c
}

/// Corridors 2 wide every `gap` rows across the floor, and one to three cross passages 2 wide
/// between each pair at random columns.
fn corridors(w: usize, h: usize, gap: usize, rng: &mut ChaCha8Rng) -> Canvas {
    let mut c = Canvas::filled(w, h, true);
    let mut rows = Vec::new();
    let mut y = 1;
    while y + 2 < h {
        c.rect((1, y), (w - 1, y + 2), false);
        rows.push(y);
        y += gap;
    }
    for pair in rows.windows(2) {
        for _ in 0..rng.gen_range(1..=3) {
            let x = rng.gen_range(1..w - 2);
            c.rect((x, pair[0]), (x + 2, pair[1] + 2), false);
        }
    }
    c
}

/// The family of a map file from its stem: the part before the first `-` followed by a digit
/// or by `small`/`large` (`warehouse-10-20-10-2-2` → `warehouse`, `maze-w2-small` → `maze-w2`,
/// `office-large` → `office`, `default` → `default`).
pub fn family_of(stem: &str) -> String {
    let parts: Vec<&str> = stem.split('-').collect();
    let mut keep = vec![parts[0]];
    for p in &parts[1..] {
        let numeric = p.chars().next().is_some_and(|c| c.is_ascii_digit());
        if numeric || *p == "small" || *p == "large" {
            break;
        }
        keep.push(p);
    }
    keep.join("-")
}

#[cfg(test)]
mod tests;
