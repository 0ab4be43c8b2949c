//! Where the floor repeats itself, and whether a match survives it.
//!
//! A match places the peer's grid at offset `o` because that is the only place in *my* grid
//! where it fits. The truth may still lie where I have not looked: if the floor repeats with
//! shift `d` (shelving rows, identical rooms, twin wings), the peer's cells would fit at
//! `o + d` just as well had I seen the cells there. Uniqueness among the offsets I can score
//! says nothing about those. So an offset is accepted only when, for every shift `d` at which
//! the floor is **known to repeat**, the alternative `o + d` is **refuted** — by a conflict
//! (free on blocked) or by the evidence beyond occupancy (a cleaning time it cannot explain;
//! for a match by cleaning, evidence that does not pass that rule) — not merely unscored
//! because its overlap falls on cells I do not know.
//!
//! The floor is known to repeat with shift `d` when my grid or the peer's, shifted by `d`,
//! agrees with itself over as many cells and walls as a match by occupancy needs
//! ([`MatchParams::min_overlap`], [`MatchParams::min_walls`]) with at most one conflict per
//! [`REPEAT_AGREEMENT`] agreeing cells. A repeat that large is a piece of floor that a match
//! could rest on, seen twice; a smaller one (two desks alike) cannot carry a match by itself.
//! Conflicts are allowed because a repeat is rarely whole: shelving rows repeat every four
//! rows, but the shifted grid puts the outer wall on a row of shelves with gaps between them.
//! (Alternatives, in contrast, fall only to a real contradiction.) A grid that repeats at more
//! than [`MAX_REPEATS`] shifts repeats everywhere (an open hall of pillars): nothing there is
//! unique, and every match is refused.
//!
//! The cost is one self-search of each grid, paid only when a match has found one offset.

use super::matching::{
    bands, offsets_to_search, overlap_known, score, BitGrid, KnownTable, MatchParams,
};
use robowire_proto::geom::Pos;

mod memo;
pub use memo::RepeatMemo;

/// Most shifts at which a grid may fit itself before it counts as repeating everywhere.
pub const MAX_REPEATS: usize = 256;

/// A shift is a repeat with at most one conflict per this many agreeing cells.
pub const REPEAT_AGREEMENT: u32 = 10;

/// The shifts at which a grid fits itself.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Repeats {
    /// These shifts (each with its negation), fewer than [`MAX_REPEATS`].
    At(Vec<Pos>),
    /// More than [`MAX_REPEATS`]: the grid repeats everywhere.
    Everywhere,
}

/// The shifts `d ≠ 0` at which `g` repeats: `g`'s cell `p` on `g`'s cell `p + d`, at least
/// `min_overlap` agreeing cells and `min_walls` agreeing walls, and at most one conflict per
/// [`REPEAT_AGREEMENT`] agreeing cells.
pub fn repeats(g: &BitGrid, p: &MatchParams) -> Repeats {
    repeats_remembering(g, p, &mut RepeatMemo::new())
}

/// [`repeats`], skipping the shifts that `memo`'s bounds from earlier self-searches of the
/// same grid already rule out, and raising them from this one ([`RepeatMemo`]): the same answer.
pub fn repeats_remembering(g: &BitGrid, p: &MatchParams, memo: &mut RepeatMemo) -> Repeats {
    if let Some(answer) = memo.answer_for(g, p) {
        return answer;
    }
    let answer = self_search(g, p, memo);
    memo.remember(p, &answer);
    answer
}

/// The self-search of [`repeats_remembering`].
fn self_search(g: &BitGrid, p: &MatchParams, memo: &mut RepeatMemo) -> Repeats {
    let table = KnownTable::of(g);
    let (ox, oy) = offsets_to_search(g, g);
    memo.renew(g, (ox.clone(), oy.clone()));
    let mut found = Vec::new();
    let grids = ((g, &table), (g, &table));
    let (rows, cols) = (
        bands(grids, oy.clone(), true),
        bands(grids, ox.clone(), false),
    );
    let least = p.min_overlap;
    for (y, _) in oy.zip(rows).filter(|(_, k)| *k >= least) {
        for (x, _) in ox.clone().zip(&cols).filter(|(_, k)| **k >= least) {
            let d = Pos::new(x, y);
            let known = overlap_known((g, &table), (g, &table), d);
            // agree ≤ known: a shift with more than known / REPEAT_AGREEMENT conflicts (a
            // bound from the memory, or counted now) is no repeat.
            if d == Pos::new(0, 0) || known < p.min_overlap || memo.at(d) * REPEAT_AGREEMENT > known
            {
                continue;
            }
            // Counted up to twice what refutes it now, so the bound still refutes it while the
            // overlap's known cells less than double (a whole count would cost a self-search
            // twice the old one on first use); the shift −d overlaps the same cells with the
            // roles swapped, so it has as many.
            let s = score(g, g, d, 2 * known / REPEAT_AGREEMENT);
            memo.raise(d, s.conflicts);
            memo.raise(Pos::new(-d.x, -d.y), s.conflicts);
            if s.conflicts * REPEAT_AGREEMENT <= s.agree
                && s.agree >= p.min_overlap
                && s.walls >= p.min_walls
            {
                if found.len() == MAX_REPEATS {
                    return Repeats::Everywhere;
                }
                found.push(d);
            }
        }
    }
    Repeats::At(found)
}

/// The first alternative `o + k·d` (k = ±1, ±2, …) that is not refuted, for the shifts `d` at
/// which `mine` or `theirs` repeats (see the module doc): a floor that repeats with `d`
/// repeats with its multiples. An alternative where the grids' bounding boxes overlap must
/// be conflict-free there and `stands(o + k·d)` — the caller's evidence beyond occupancy does
/// not rule it out; one beyond them, where I know no cell, falls only to that evidence. `Some(o)`
/// itself when a grid repeats everywhere. `None`: every alternative is refuted, and `o` may be
/// taken.
pub fn unrefuted_rival(
    mine: &BitGrid,
    theirs: &BitGrid,
    p: &MatchParams,
    o: Pos,
    stands: impl Fn(Pos) -> bool,
) -> Option<Pos> {
    let memos = [&mut RepeatMemo::new(), &mut RepeatMemo::new()];
    unrefuted_rival_remembering((mine, theirs), p, o, stands, memos)
}

/// [`unrefuted_rival`] with each grid's self-search remembered in its memo
/// ([`repeats_remembering`]).
pub fn unrefuted_rival_remembering(
    (mine, theirs): (&BitGrid, &BitGrid),
    p: &MatchParams,
    o: Pos,
    stands: impl Fn(Pos) -> bool,
    memos: [&mut RepeatMemo; 2],
) -> Option<Pos> {
    let mut shifts = Vec::new();
    for (g, memo) in [mine, theirs].into_iter().zip(memos) {
        match repeats_remembering(g, p, memo) {
            Repeats::Everywhere => return Some(o),
            Repeats::At(d) => shifts.extend(d),
        }
    }
    shifts.sort_by_key(|d| (d.y, d.x));
    shifts.dedup();
    let (ox, oy) = offsets_to_search(mine, theirs);
    for d in shifts {
        for k in 1.. {
            let alt = Pos::new(o.x + k * d.x, o.y + k * d.y);
            let inside = ox.contains(&alt.x) && oy.contains(&alt.y);
            if inside && score(mine, theirs, alt, 0).conflicts > 0 {
                continue;
            }
            if stands(alt) {
                return Some(alt);
            }
            if !inside {
                break;
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows of a wing 20 × 12: a border and irregular walls, so no part of it fits another.
    const WING: [&str; 12] = [
        "####################",
        "#.....#......#.....#",
        "#.##..#..##..#..#..#",
        "#..#.....#.......#.#",
        "#..#..####...##....#",
        "#........#....#..###",
        "###..#...#.#..#....#",
        "#....#.....#.......#",
        "#.#..###...#..####.#",
        "#.#......#.....#...#",
        "#...##...#..#......#",
        "####################",
    ];

    /// The known cells of columns `cols` of the wing, placed with its column 0 at `x0`.
    fn wing_cells(cols: std::ops::Range<usize>, x0: i32) -> Vec<(Pos, bool)> {
        let mut v = Vec::new();
        for (y, row) in WING.iter().enumerate() {
            for (x, c) in row.chars().enumerate().filter(|(x, _)| cols.contains(x)) {
                v.push((Pos::new(x0 + x as i32, y as i32), c == '.'));
            }
        }
        v
    }

    fn params() -> MatchParams {
        MatchParams {
            min_overlap: 60,
            min_walls: 10,
            slack: 1,
            min_overlap_cleaning: 0,
            min_walls_cleaning: 0,
            min_support: 0,
        }
    }

    #[test]
    fn a_distinct_wing_does_not_repeat_and_two_wings_alike_do() {
        let one = BitGrid::from_cells(&wing_cells(0..20, 0));
        assert_eq!(repeats(&one, &params()), Repeats::At(vec![]));
        // Columns 0..12 of a second copy 23 columns to the right: the copy fits the first
        // wing at shift (−23, 0) and the wing the copy at (23, 0), over 12 × 12 = 144 cells.
        let mut two = wing_cells(0..20, 0);
        two.extend(wing_cells(0..12, 23));
        let two = BitGrid::from_cells(&two);
        assert_eq!(
            repeats(&two, &params()),
            Repeats::At(vec![Pos::new(-23, 0), Pos::new(23, 0)])
        );
    }

    #[test]
    fn a_match_in_one_of_two_wings_alike_is_refused_while_the_other_is_unrefuted() {
        // Floor: the wing at x = 0 and its twin at x = 23. I know the first wing and columns
        // 0..12 of the twin; the peer, standing in the twin, knows its columns 8..20 (with its
        // own origin at the twin's column 8). In my grid the peer fits only the first wing, at
        // offset (8, 0) — over 12 × 12 cells, unique — but the truth is (31, 0), where only 4
        // of its columns fall on cells I know: too few to score, and no conflict.
        let mut mine = wing_cells(0..20, 0);
        mine.extend(wing_cells(0..12, 23));
        let mine = BitGrid::from_cells(&mine);
        let theirs = BitGrid::from_cells(&wing_cells(8..20, -8));
        let none = |_: Pos| true;
        // The alternatives are (8, 0) ± k · 23: first (−15, 0), where a third wing would stand
        // (nothing I know rules it out), then (31, 0), the twin.
        assert_eq!(
            unrefuted_rival(&mine, &theirs, &params(), Pos::new(8, 0), none),
            Some(Pos::new(-15, 0))
        );
        let not_left = |o: Pos| o.x >= 8;
        assert_eq!(
            unrefuted_rival(&mine, &theirs, &params(), Pos::new(8, 0), not_left),
            Some(Pos::new(31, 0))
        );
        // Evidence beyond occupancy that refutes them all (as a lack of support refutes an
        // alternative I know no cell of) leaves the match standing.
        let only_it = |o: Pos| o == Pos::new(8, 0);
        assert_eq!(
            unrefuted_rival(&mine, &theirs, &params(), Pos::new(8, 0), only_it),
            None
        );
        // With only the first wing known, nothing repeats: the match stands.
        let alone = BitGrid::from_cells(&wing_cells(0..20, 0));
        assert_eq!(
            unrefuted_rival(&alone, &theirs, &params(), Pos::new(8, 0), none),
            None
        );
    }

    #[test]
    fn remembered_self_searches_give_the_full_answer_as_the_grid_grows() {
        // Two wings alike, the second seen a little more each time: the repeat at (±23, 0)
        // appears once the copy is wide enough, and the memory never hides it.
        let mut memo = RepeatMemo::new();
        let mut answers = Vec::new();
        for w in [4, 8, 12, 16, 20] {
            let mut cells = wing_cells(0..20, 0);
            cells.extend(wing_cells(0..w, 23));
            let g = BitGrid::from_cells(&cells);
            let full = repeats(&g, &params());
            assert_eq!(repeats_remembering(&g, &params(), &mut memo), full);
            answers.push(full);
        }
        assert_eq!(answers[0], Repeats::At(vec![]));
        assert_eq!(
            answers[4],
            Repeats::At(vec![Pos::new(-23, 0), Pos::new(23, 0)])
        );
        // Bounds were kept: some shift of the last grid is known to have conflicts.
        assert!(memo.at(Pos::new(5, 0)) > 0 || memo.at(Pos::new(1, 0)) > 0);
    }

    #[test]
    fn a_remembered_answer_is_given_only_for_the_same_occupancy_and_thresholds() {
        let mut memo = RepeatMemo::new();
        let mut cells = wing_cells(0..20, 0);
        cells.extend(wing_cells(0..12, 23));
        let mut two = BitGrid::from_cells(&cells);
        let twins = Repeats::At(vec![Pos::new(-23, 0), Pos::new(23, 0)]);
        assert_eq!(repeats_remembering(&two, &params(), &mut memo), twins);
        two.mark([Pos::new(1, 1)]);
        assert_eq!(repeats_remembering(&two, &params(), &mut memo), twins);
        // Stricter thresholds than the twins' 144 cells: no repeat, whatever was remembered.
        let strict = MatchParams {
            min_overlap: 200,
            ..params()
        };
        assert_eq!(
            repeats_remembering(&two, &strict, &mut memo),
            Repeats::At(vec![])
        );
        // A grid that lost the copy (a retraction): searched again.
        let one = BitGrid::from_cells(&wing_cells(0..20, 0));
        assert_eq!(
            repeats_remembering(&one, &params(), &mut memo),
            Repeats::At(vec![])
        );
        assert_eq!(repeats_remembering(&two, &params(), &mut memo), twins);
    }

    #[test]
    fn a_grid_that_fits_itself_everywhere_refuses_every_match() {
        // An open hall 40 × 40 with a pillar every 4 cells: it fits itself at every multiple
        // of 4 in both directions.
        let mut cells = Vec::new();
        for y in 0..40 {
            for x in 0..40 {
                cells.push((Pos::new(x, y), !(x % 4 == 0 && y % 4 == 0)));
            }
        }
        let hall = BitGrid::from_cells(&cells);
        assert_eq!(repeats(&hall, &params()), Repeats::Everywhere);
        let o = Pos::new(0, 0);
        assert_eq!(
            unrefuted_rival(&hall, &hall, &params(), o, |_| true),
            Some(o)
        );
    }
}
