//! The report's pictures that are not line charts: the floor with every robot's path, the
//! visit heat map, the time-use bars, the link matrix and the alignment timeline. Each takes
//! values and returns an `<svg>` element.

use super::svg::{colour, esc, PALETTE};
use robowire_proto::map::Grid;
use std::collections::BTreeMap;
use std::fmt::Write;

/// Pixels per cell for a floor `width × height` cells wide, to fit about 880 × 600 pixels.
fn cell_px(width: usize, height: usize) -> f64 {
    let fit = (880.0 / width.max(1) as f64).min(600.0 / height.max(1) as f64);
    fit.clamp(1.5, 14.0)
}

fn svg_open(w: f64, h: f64) -> String {
    format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {w:.0} {h:.0}" width="{w:.0}" height="{h:.0}" role="img">"#
    )
}

/// The obstacles of `grid`, one rectangle per horizontal run of obstacle cells.
fn obstacles(s: &mut String, grid: &Grid, c: f64, fill: &str) {
    use robowire_proto::geom::Pos;
    for y in 0..grid.height() as i32 {
        let mut x = 0;
        while x < grid.width() as i32 {
            if grid.is_free(Pos::new(x, y)) {
                x += 1;
                continue;
            }
            let start = x;
            while x < grid.width() as i32 && !grid.is_free(Pos::new(x, y)) {
                x += 1;
            }
            let _ = write!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{c:.1}" fill="{fill}"/>"#,
                start as f64 * c,
                y as f64 * c,
                (x - start) as f64 * c
            );
        }
    }
}

/// The floor (obstacles dark) with every robot's path in the true frame: a line per robot,
/// a circle where it started and a square where it ended. `paths` maps a robot to its cells
/// in tick order; a jump of more than one cell (a restart elsewhere) breaks the line.
pub fn floor_paths(grid: &Grid, paths: &BTreeMap<u16, Vec<(i32, i32)>>) -> String {
    let c = cell_px(grid.width(), grid.height());
    let (w, h) = (grid.width() as f64 * c, grid.height() as f64 * c);
    let mut s = svg_open(w, h);
    let _ = write!(s, r##"<rect width="{w:.1}" height="{h:.1}" fill="#fff"/>"##);
    obstacles(&mut s, grid, c, "#444");
    let at = |v: i32| (v as f64 + 0.5) * c;
    for (i, (robot, cells)) in paths.iter().enumerate() {
        let col = colour(i);
        // The palette's second round is dashed, so no two of 14 robots look alike.
        let dash = if (i / (PALETTE.len() - 1)) % 2 == 1 {
            format!(r#" stroke-dasharray="{:.1} {:.1}""#, 3.0 * c, 1.5 * c)
        } else {
            String::new()
        };
        let mut pieces: Vec<Vec<(i32, i32)>> = vec![Vec::new()];
        for p in cells {
            let last = pieces.last_mut().expect("one piece at least");
            if let Some(q) = last.last() {
                if (p.0 - q.0).abs() + (p.1 - q.1).abs() > 1 {
                    pieces.push(Vec::new());
                }
            }
            pieces.last_mut().expect("just pushed").push(*p);
        }
        for piece in pieces.iter().filter(|p| p.len() > 1) {
            let pts: Vec<String> = piece
                .iter()
                .map(|(x, y)| format!("{:.1},{:.1}", at(*x), at(*y)))
                .collect();
            let _ = write!(
                s,
                r#"<polyline points="{}" fill="none" stroke="{col}" stroke-width="{:.1}" stroke-opacity="0.8"{dash}><title>robot {robot}</title></polyline>"#,
                pts.join(" "),
                (c * 0.35).max(1.0)
            );
        }
        if let (Some(a), Some(b)) = (cells.first(), cells.last()) {
            let r = (c * 0.6).max(3.0);
            let _ = write!(
                s,
                r##"<circle cx="{:.1}" cy="{:.1}" r="{r:.1}" fill="{col}" stroke="#000"><title>robot {robot} starts</title></circle><rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{col}" stroke="#000"><title>robot {robot} ends</title></rect>"##,
                at(a.0),
                at(a.1),
                at(b.0) - r,
                at(b.1) - r,
                2.0 * r,
                2.0 * r
            );
        }
    }
    s.push_str("</svg>");
    s
}

/// A sequential colour-blind-safe scale (viridis, by five stops) at `t` in [0, 1].
pub fn viridis(t: f64) -> String {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |x: f64, y: f64| (x + (y - x) * f).round() as u8;
    format!(
        "#{:02x}{:02x}{:02x}",
        mix(a.0, b.0),
        mix(a.1, b.1),
        mix(a.2, b.2)
    )
}

/// How many robot-ticks were spent on each cell: darker is fewer, yellow the most; cells
/// never stood on are white. `visits` maps a cell to its count.
pub fn heat_map(grid: &Grid, visits: &BTreeMap<(i32, i32), u64>) -> String {
    let c = cell_px(grid.width(), grid.height());
    let (w, h) = (grid.width() as f64 * c, grid.height() as f64 * c);
    let max = visits.values().copied().max().unwrap_or(1).max(1);
    let mut s = svg_open(w, h + 34.0);
    let _ = write!(s, r##"<rect width="{w:.1}" height="{h:.1}" fill="#fff"/>"##);
    obstacles(&mut s, grid, c, "#888");
    for ((x, y), n) in visits {
        // Logarithmic: a few cells hold many visits (where robots wait).
        let t = (*n as f64).ln_1p() / (max as f64).ln_1p();
        let _ = write!(
            s,
            r#"<rect x="{:.1}" y="{:.1}" width="{c:.1}" height="{c:.1}" fill="{}"><title>({x}, {y}): {n}</title></rect>"#,
            *x as f64 * c,
            *y as f64 * c,
            viridis(t)
        );
    }
    for k in 0..=10 {
        let _ = write!(
            s,
            r#"<rect x="{:.1}" y="{:.1}" width="20" height="10" fill="{}"/>"#,
            k as f64 * 20.0,
            h + 8.0,
            viridis(k as f64 / 10.0)
        );
    }
    let _ = write!(
        s,
        r#"<text x="0" y="{:.1}" font-size="11">1</text><text x="220" y="{:.1}" font-size="11" text-anchor="end">{max} robot-ticks (log scale)</text>"#,
        h + 30.0,
        h + 30.0
    );
    s.push_str("</svg>");
    s
}

/// Horizontal bars, one per `(name, parts)`, each split into its parts (name, count) with a
/// shared legend: every bar's total is its own 100 %.
pub fn split_bars(bars: &[(String, Vec<(String, u64)>)]) -> String {
    let (w, bar_h) = (760.0, 26.0);
    let h = 20.0 + bars.len() as f64 * (bar_h + 12.0) + 40.0;
    let mut s = svg_open(w, h);
    let left = 110.0;
    for (row, (name, parts)) in bars.iter().enumerate() {
        let y = 10.0 + row as f64 * (bar_h + 12.0);
        let total: u64 = parts.iter().map(|p| p.1).sum::<u64>().max(1);
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="12" text-anchor="end">{}</text>"#,
            left - 6.0,
            y + bar_h * 0.65,
            esc(name)
        );
        let mut x = left;
        for (k, (part, n)) in parts.iter().enumerate() {
            let pw = *n as f64 / total as f64 * (w - left - 20.0);
            let _ = write!(
                s,
                r#"<rect x="{x:.1}" y="{y:.1}" width="{pw:.1}" height="{bar_h}" fill="{}"><title>{}: {n} robot-ticks ({:.1} %)</title></rect>"#,
                colour(k),
                esc(part),
                100.0 * *n as f64 / total as f64
            );
            x += pw;
        }
    }
    let names = bars.first().map(|b| b.1.clone()).unwrap_or_default();
    let y = h - 22.0;
    let mut x = left;
    for (k, (part, _)) in names.iter().enumerate() {
        let _ = write!(
            s,
            r#"<rect x="{x:.1}" y="{y:.1}" width="12" height="12" fill="{}"/><text x="{:.1}" y="{:.1}" font-size="12">{}</text>"#,
            colour(k),
            x + 16.0,
            y + 10.0,
            esc(part)
        );
        x += 28.0 + 7.0 * part.chars().count() as f64;
    }
    s.push_str("</svg>");
    s
}

/// One link's counts for the matrix: delivered, and dropped by reason `(reason, count)`.
#[derive(Clone, Debug, Default)]
pub struct LinkCell {
    /// Frames delivered.
    pub delivered: u64,
    /// Frames dropped, by reason.
    pub dropped: Vec<(&'static str, u64)>,
}

/// The link matrix: a row per sender, a column per receiver (`names`, the center first when
/// it is there), each cell coloured by the share of frames delivered (yellow all, dark none)
/// with its counts as a tooltip; grey where nothing was sent.
pub fn link_matrix(names: &[String], cells: &BTreeMap<(usize, usize), LinkCell>) -> String {
    let n = names.len().max(1);
    let c = (560.0 / n as f64).clamp(3.0, 36.0);
    let left = 70.0;
    let top = 60.0;
    let side = n as f64 * c;
    let mut s = svg_open(left + side + 200.0, top + side + 30.0);
    let step = ((n as f64 * 14.0 / side).ceil() as usize).max(1);
    for (i, name) in names.iter().enumerate().step_by(step) {
        let mid = i as f64 * c + c / 2.0;
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="end">{}</text><text transform="translate({:.1} {:.1}) rotate(-60)" font-size="11">{}</text>"#,
            left - 4.0,
            top + mid + 4.0,
            esc(name),
            left + mid + 3.0,
            top - 4.0,
            esc(name)
        );
    }
    for f in 0..n {
        for t in 0..n {
            let (x, y) = (left + t as f64 * c, top + f as f64 * c);
            let Some(cell) = cells.get(&(f, t)) else {
                let _ = write!(
                    s,
                    r##"<rect x="{x:.1}" y="{y:.1}" width="{c:.1}" height="{c:.1}" fill="#eee"/>"##
                );
                continue;
            };
            let dropped: u64 = cell.dropped.iter().map(|d| d.1).sum();
            let sent = cell.delivered + dropped;
            let share = cell.delivered as f64 / sent.max(1) as f64;
            let why: Vec<String> = cell
                .dropped
                .iter()
                .filter(|d| d.1 > 0)
                .map(|(r, k)| format!("{k} {r}"))
                .collect();
            let _ = write!(
                s,
                r#"<rect x="{x:.1}" y="{y:.1}" width="{c:.1}" height="{c:.1}" fill="{}"><title>{} → {}: {sent} frames, {} delivered ({:.1} %), dropped: {}</title></rect>"#,
                viridis(share),
                esc(&names[f]),
                esc(&names[t]),
                cell.delivered,
                100.0 * share,
                if why.is_empty() {
                    "none".into()
                } else {
                    why.join(", ")
                }
            );
        }
    }
    let lx = left + side + 20.0;
    for k in 0..=10 {
        let _ = write!(
            s,
            r#"<rect x="{lx:.1}" y="{:.1}" width="14" height="14" fill="{}"/>"#,
            top + (10 - k) as f64 * 14.0,
            viridis(k as f64 / 10.0)
        );
    }
    let _ = write!(
        s,
        r#"<text x="{:.1}" y="{:.1}" font-size="11">100 % delivered</text><text x="{:.1}" y="{:.1}" font-size="11">0 %</text><text x="{left:.1}" y="{:.1}" font-size="12">rows: sender, columns: receiver</text>"#,
        lx + 18.0,
        top + 11.0,
        lx + 18.0,
        top + 151.0,
        top + side + 20.0
    );
    s.push_str("</svg>");
    s
}

/// One offset found, for the timeline.
#[derive(Clone, Debug)]
pub struct Found {
    /// When.
    pub tick: u64,
    /// Who found it.
    pub robot: u16,
    /// Whose frame.
    pub peer: u16,
    /// How.
    pub method: String,
    /// Whether it agrees with the truth.
    pub right: bool,
}

/// The alignment timeline: a row per robot, a mark at each tick it found a peer's offset,
/// coloured by method; a wrong offset is a large black cross.
pub fn alignment_timeline(robots: u16, ticks: u64, found: &[Found]) -> String {
    let methods: Vec<&str> = {
        let mut m: Vec<&str> = found.iter().map(|f| f.method.as_str()).collect();
        m.sort_unstable();
        m.dedup();
        m
    };
    let row = (300.0 / robots.max(1) as f64).clamp(2.0, 22.0);
    let (left, top, w) = (70.0, 10.0, 670.0);
    let h = robots as f64 * row;
    let mut s = svg_open(760.0, top + h + 70.0);
    let px = |t: u64| left + t as f64 / ticks.max(1) as f64 * w;
    let _ = write!(
        s,
        r##"<rect x="{left}" y="{top}" width="{w}" height="{h:.1}" fill="none" stroke="#999"/>"##
    );
    let every = ((14.0 / row).ceil() as usize).max(1);
    for r in (0..robots).step_by(every) {
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="end">robot {r}</text>"#,
            left - 4.0,
            top + (r as f64 + 0.5) * row + 4.0
        );
    }
    for t in ticks_of(ticks) {
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="12" text-anchor="middle">{}</text>"#,
            px(t),
            top + h + 18.0,
            t
        );
    }
    for f in found {
        let (x, y) = (px(f.tick), top + (f.robot as f64 + 0.5) * row);
        let k = methods.iter().position(|m| *m == f.method).unwrap_or(0);
        let title = format!(
            "tick {}: robot {} found robot {}'s frame by {}",
            f.tick, f.robot, f.peer, f.method
        );
        if f.right {
            let _ = write!(
                s,
                r#"<circle cx="{x:.1}" cy="{y:.1}" r="{:.1}" fill="{}" fill-opacity="0.8"><title>{}</title></circle>"#,
                (row * 0.35).clamp(1.5, 5.0),
                colour(k),
                esc(&title)
            );
        } else {
            let _ = write!(
                s,
                r##"<path d="M{:.1},{:.1}L{:.1},{:.1}M{:.1},{:.1}L{:.1},{:.1}" stroke="#000" stroke-width="2.5"><title>WRONG: {}</title></path>"##,
                x - 6.0,
                y - 6.0,
                x + 6.0,
                y + 6.0,
                x - 6.0,
                y + 6.0,
                x + 6.0,
                y - 6.0,
                esc(&title)
            );
        }
    }
    method_legend(&mut s, &methods, left, top + h + 42.0);
    s.push_str("</svg>");
    s
}

/// The timeline's legend: a coloured dot per method, then the cross, on the row at `y`.
fn method_legend(s: &mut String, methods: &[&str], left: f64, y: f64) {
    for (k, m) in methods.iter().enumerate() {
        let x = left + k as f64 * 120.0;
        let _ = write!(
            s,
            r#"<circle cx="{x:.1}" cy="{y:.1}" r="5" fill="{}"/><text x="{:.1}" y="{:.1}" font-size="12">{}</text>"#,
            colour(k),
            x + 9.0,
            y + 4.0,
            esc(m)
        );
    }
    let _ = write!(
        s,
        r#"<text x="{:.1}" y="{:.1}" font-size="12">× wrong offset · x axis: tick</text>"#,
        left + methods.len() as f64 * 120.0,
        y + 4.0
    );
}

fn ticks_of(ticks: u64) -> Vec<u64> {
    super::svg::ticks(0.0, ticks.max(1) as f64, 8, true)
        .into_iter()
        .map(|t| t as u64)
        .collect()
}

/// One robot's believed map over the true floor, small: the floor's obstacles light grey,
/// the robot's cells believed dirty orange, believed clean sky blue, believed obstacles black,
/// and red where the belief contradicts the floor (an obstacle believed free, or a free cell
/// believed an obstacle). Returns the picture and the number of red cells.
pub fn belief_map(grid: &Grid, cells: &[((i32, i32), u8)]) -> (String, usize) {
    use robowire_proto::geom::Pos;
    let c = (420.0 / grid.width().max(1) as f64).clamp(1.0, 8.0);
    let (w, h) = (grid.width() as f64 * c, grid.height() as f64 * c);
    let mut s = svg_open(w, h);
    let _ = write!(s, r##"<rect width="{w:.1}" height="{h:.1}" fill="#fff"/>"##);
    obstacles(&mut s, grid, c, "#ccc");
    let mut wrong = 0;
    for ((x, y), state) in cells {
        let p = Pos::new(*x, *y);
        let inside =
            *x >= 0 && *y >= 0 && (*x as usize) < grid.width() && (*y as usize) < grid.height();
        let free = inside && grid.is_free(p);
        let contradicts = (*state == 3 && free) || (*state != 3 && !free);
        let fill = match (contradicts, state) {
            (true, _) => {
                wrong += 1;
                "#D55E00"
            }
            (false, 1) => "#E69F00",
            (false, 2) => "#56B4E9",
            _ => "#000",
        };
        if inside {
            let _ = write!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="{c:.1}" height="{c:.1}" fill="{fill}"/>"#,
                *x as f64 * c,
                *y as f64 * c
            );
        }
    }
    s.push_str("</svg>");
    (s, wrong)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_belief_that_contradicts_the_floor_is_counted() {
        let grid = Grid::from_rows(&["..@", "..."]).unwrap();
        // Right: (0, 0) free and dirty, (2, 0) an obstacle; wrong: (1, 1) believed an
        // obstacle, (2, 0) believed free by a second cell entry, and a cell off the floor.
        let cells = [
            ((0, 0), 1),
            ((2, 0), 3),
            ((1, 1), 3),
            ((2, 0), 2),
            ((5, 5), 2),
        ];
        let (svg, wrong) = belief_map(&grid, &cells);
        assert_eq!(wrong, 3);
        assert_eq!(
            svg.matches("#D55E00").count(),
            2,
            "the two wrong cells on the floor"
        );
    }

    #[test]
    fn the_scale_runs_from_dark_purple_to_yellow() {
        assert_eq!(viridis(0.0), "#440154");
        assert_eq!(viridis(1.0), "#fde725");
        assert_eq!(viridis(0.5), "#21918c");
    }

    #[test]
    fn a_path_is_one_line_per_stretch_with_its_start_and_end() {
        let grid = Grid::from_rows(&["....@", "....."]).unwrap();
        let mut paths = BTreeMap::new();
        // Robot 3 walks two cells, then restarts elsewhere: two lines.
        paths.insert(3, vec![(0, 0), (1, 0), (2, 0), (0, 1), (1, 1)]);
        paths.insert(5, vec![(4, 1)]);
        let svg = floor_paths(&grid, &paths);
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert_eq!(svg.matches("<circle").count(), 2, "a start per robot");
        assert!(svg.contains("robot 5 ends"));
        // The one obstacle cell.
        assert_eq!(svg.matches(r##"fill="#444""##).count(), 1);
    }

    #[test]
    fn the_matrix_colours_each_link_by_its_delivered_share() {
        let names = vec!["center".to_string(), "0".into(), "1".into()];
        let mut cells = BTreeMap::new();
        cells.insert(
            (1, 2),
            LinkCell {
                delivered: 3,
                dropped: vec![("loss", 1), ("range", 0)],
            },
        );
        let svg = link_matrix(&names, &cells);
        assert!(svg.contains("0 → 1: 4 frames, 3 delivered (75.0 %), dropped: 1 loss"));
        assert_eq!(
            svg.matches(r##"fill="#eee""##).count(),
            8,
            "the links without frames"
        );
    }

    #[test]
    fn a_wrong_offset_is_a_cross_on_the_timeline() {
        let f = |right| Found {
            tick: 10,
            robot: 1,
            peer: 0,
            method: "match".into(),
            right,
        };
        let svg = alignment_timeline(2, 100, &[f(true), f(false)]);
        assert_eq!(svg.matches("WRONG: tick 10").count(), 1);
        assert_eq!(svg.matches("<title>tick 10").count(), 1);
    }
}
