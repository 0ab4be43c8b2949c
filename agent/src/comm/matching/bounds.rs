//! Upper bounds of an offset's scores, from summed-area tables of each grid's layers: an
//! offset whose bounds already fall short of every threshold is skipped without scoring it,
//! which changes no result (the thresholds are the same, only checked sooner).
//!
//! Every agreeing cell is known in both grids, every agreeing wall a wall in both, every
//! marked-on-marked cell marked in both, and all of them lie in the overlap: so
//! `agree ≤ min(known_mine, known_theirs)`, `walls ≤ min(walls_mine, walls_theirs)` and
//! `marked ≤ min(marks_mine, marks_theirs)`, each counted inside the overlap.

use super::{BitGrid, Overlap};
use robowire_proto::geom::Pos;

/// A grid's known cells, walls and marks as summed-area tables: the entry at corner `(x, y)`
/// counts the cells of rows `..y` and columns `..x`, so any rectangle costs four look-ups.
pub(in crate::comm) struct KnownTable {
    w1: usize,
    known: Vec<u32>,
    walls: Vec<u32>,
    marks: Vec<u32>,
}

/// The bounds of one offset (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(in crate::comm) struct Bounds {
    /// Bounds [`super::Score::agree`].
    pub known: u32,
    /// Bounds [`super::Score::walls`].
    pub walls: u32,
    /// Bounds [`super::Score::marked`].
    pub marked: u32,
}

impl KnownTable {
    /// The tables of `g`.
    pub(in crate::comm) fn of(g: &BitGrid) -> KnownTable {
        let w1 = g.width + 1;
        let size = w1 * (g.height + 1);
        let mut t = KnownTable {
            w1,
            known: vec![0; size],
            walls: vec![0; size],
            marks: vec![0; size],
        };
        for y in 0..g.height {
            let mut row = [0u32; 3];
            for x in 0..g.width {
                let i = y * g.words + x / 64;
                let bit = 1u64 << (x % 64);
                row[0] += u32::from((g.free[i] | g.wall[i]) & bit != 0);
                row[1] += u32::from(g.wall[i] & bit != 0);
                row[2] += u32::from(g.marks[i] & bit != 0);
                let (at, above) = ((y + 1) * w1 + x + 1, y * w1 + x + 1);
                t.known[at] = t.known[above] + row[0];
                t.walls[at] = t.walls[above] + row[1];
                t.marks[at] = t.marks[above] + row[2];
            }
        }
        t
    }

    /// Cells of `layer` in columns `x0..x1` and rows `y0..y1` (grid-local, within the grid).
    fn count(&self, layer: &[u32], x0: usize, y0: usize, x1: usize, y1: usize) -> u32 {
        let at = |x: usize, y: usize| layer[y * self.w1 + x];
        at(x1, y1) + at(x0, y0) - at(x0, y1) - at(x1, y0)
    }

    /// Known cells in columns `x0..x1` and rows `y0..y1` (grid-local, within the grid).
    #[cfg(test)]
    pub(in crate::comm) fn known_in(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> u32 {
        self.count(&self.known, x0, y0, x1, y1)
    }
}

/// The rectangles of the overlap in my grid and in theirs, `(x0, y0, x1, y1)` each.
type Rects = ([usize; 4], [usize; 4]);

fn rects(mine: &BitGrid, theirs: &BitGrid, offset: Pos) -> Option<Rects> {
    let o = Overlap::at(mine, theirs, offset)?;
    let m = [o.x0, o.y0, o.x1, o.y1].map(|v| v as usize);
    let t = [o.x0 - o.dx, o.y0 - o.dy, o.x1 - o.dx, o.y1 - o.dy].map(|v| v as usize);
    Some((m, t))
}

/// The fewer of the two tables' cells of `layer` in the overlap `r`.
fn fewer(tables: (&KnownTable, &KnownTable), layer: fn(&KnownTable) -> &[u32], r: &Rects) -> u32 {
    let (m, t) = r;
    let mine = tables.0.count(layer(tables.0), m[0], m[1], m[2], m[3]);
    let theirs = tables.1.count(layer(tables.1), t[0], t[1], t[2], t[3]);
    mine.min(theirs)
}

/// The bounds of `theirs` shifted by `offset` on `mine` (all 0 when the bounding boxes do
/// not overlap); the walls and marks are counted only when `more(known)` asks for them.
pub(in crate::comm) fn overlap_bounds(
    (mine, my_table): (&BitGrid, &KnownTable),
    (theirs, their_table): (&BitGrid, &KnownTable),
    offset: Pos,
    more: impl Fn(u32) -> bool,
) -> Bounds {
    let mut b = Bounds {
        known: 0,
        walls: 0,
        marked: 0,
    };
    let Some(r) = rects(mine, theirs, offset) else {
        return b;
    };
    let tables = (my_table, their_table);
    b.known = fewer(tables, |t| &t.known, &r);
    if more(b.known) {
        b.walls = fewer(tables, |t| &t.walls, &r);
        b.marked = fewer(tables, |t| &t.marks, &r);
    }
    b
}

/// The fewer of the two grids' known cells inside their overlap at `offset`: a bound on
/// [`super::Score::agree`].
pub(in crate::comm) fn overlap_known(
    (mine, my_table): (&BitGrid, &KnownTable),
    (theirs, their_table): (&BitGrid, &KnownTable),
    offset: Pos,
) -> u32 {
    rects(mine, theirs, offset).map_or(0, |r| fewer((my_table, their_table), |t| &t.known, &r))
}

/// The fewer of the two grids' known cells in the rows (`rows`) or columns that overlap when
/// `theirs` is shifted by `shift` along that axis: a bound on the known overlap of every
/// offset with that shift, whatever the other coordinate, so a search skips a whole row or
/// column of offsets whose band falls short of its least overlap (no result changes).
pub(in crate::comm) fn band_known(
    (mine, my_table): (&BitGrid, &KnownTable),
    (theirs, their_table): (&BitGrid, &KnownTable),
    shift: i32,
    rows: bool,
) -> u32 {
    let (my_min, their_min, my_len, their_len) = if rows {
        (mine.min.y, theirs.min.y, mine.height, theirs.height)
    } else {
        (mine.min.x, theirs.min.x, mine.width, theirs.width)
    };
    // As in `Overlap::at`: their line l is my line l + d.
    let d = (shift + their_min - my_min) as i64;
    let (a0, a1) = (d.max(0), (d + their_len as i64).min(my_len as i64));
    if a0 >= a1 {
        return 0;
    }
    let (b0, b1) = ((a0 - d) as usize, (a1 - d) as usize);
    let (a0, a1) = (a0 as usize, a1 as usize);
    let (m, t) = if rows {
        let m = my_table.count(&my_table.known, 0, a0, mine.width, a1);
        (
            m,
            their_table.count(&their_table.known, 0, b0, theirs.width, b1),
        )
    } else {
        let m = my_table.count(&my_table.known, a0, 0, a1, mine.height);
        (
            m,
            their_table.count(&their_table.known, b0, 0, b1, theirs.height),
        )
    };
    m.min(t)
}

/// [`band_known`] of every shift of `range`, in order.
pub(in crate::comm) fn bands(
    grids: ((&BitGrid, &KnownTable), (&BitGrid, &KnownTable)),
    range: std::ops::RangeInclusive<i32>,
    rows: bool,
) -> Vec<u32> {
    range
        .map(|shift| band_known(grids.0, grids.1, shift, rows))
        .collect()
}
