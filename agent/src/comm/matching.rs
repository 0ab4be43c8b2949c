//! Grid matching: finding a peer's offset by correlating its occupancy grid with one's own.
//!
//! Both grids hold cells known free and cells known blocked, each in its owner's frame; the
//! frames differ by an unknown translation (one compass). For every candidate offset `o` (the
//! peer's cell `p` is my cell `p + o`) the overlap is scored on the known cells of both grids:
//! *agreements* (free on free, blocked on blocked) and *conflicts* (free on blocked). Occupancy
//! readings are exact, so the true offset has no conflict at all.
//!
//! An offset is accepted only when it is **conflict-free**, its overlap holds at least
//! [`MatchParams::min_overlap`] agreeing cells of which at least [`MatchParams::min_walls`] are
//! blocked (open floor matches anywhere), and it is **unique**: no other offset comes within
//! [`MatchParams::slack`] conflicts of it with an overlap of at least the same minimum. A room
//! whose furniture repeats, or two rooms alike, give several such offsets, and the match is
//! refused rather than guessed ([`Match::Ambiguous`]). Occupancy can refute an offset but not
//! confirm it: the peer may stand where I have not looked, on cells that look the same (a
//! twin wing). So a fit by occupancy is [`Match::Found`] only when my cleaning evidence also
//! supports it (rule 2's support and half rules), and otherwise [`Match::Proposed`], for the
//! peer's own evidence to confirm; and any offset must survive the floor's repeats
//! ([`super::repeats`]).
//!
//! Occupancy alone cannot tell two rooms alike apart when each robot has seen only one of
//! them. Time can: a fit is also **refuted** when it puts a cell the peer had cleaned by tick
//! t (its frame said so at t) on a cell I read dirty at tick t or later — under the true
//! offset that never happens with exact readings. `find_offset` takes that check as a
//! closure and drops refuted fits before deciding; noisy readings can only refute the truth
//! (a refusal), never make a false fit pass.
//!
//! Matching by cleaning (rule 2) weighs the cells I found already clean (first reading clean,
//! never stood on: someone cleaned them before). An offset that puts them on cells the peer
//! had cleaned by then is *supported* by them; one that puts them on cells the peer knows but
//! had not cleaned leaves them *unexplained* (a third robot's work under the right offset).
//! A candidate must **explain at least half** of the found-clean cells the peer knows
//! ([`Evidence::explains_half`]): two rooms alike, both partly cleaned along their walls, give
//! a wrong fit some support by chance, but it leaves more of my found-clean cells to nobody.
//! (The agent adds two checks of its own, on the peer's group and on evidence shared between
//! proposals: [`super::evidence`].)
//!
//! The search is exhaustive over every offset at which the grids' bounding boxes overlap, with
//! bit rows (64 cells per word) and an early exit once an offset has more than `slack`
//! conflicts, so a typical offset costs a few word operations.

use robowire_proto::geom::Pos;
use std::ops::RangeInclusive;

mod bounds;
mod refuted;
use super::repeats::{unrefuted_rival_remembering, RepeatMemo};
pub(super) use bounds::{bands, overlap_bounds, overlap_known, KnownTable};
pub use refuted::Refuted;

pub use super::evidence::Evidence;

/// A grid of known cells as bit rows.
#[derive(Clone, Debug)]
pub struct BitGrid {
    min: Pos,
    width: usize,
    height: usize,
    words: usize,
    free: Vec<u64>,
    wall: Vec<u64>,
    /// A second layer of cells for matching by cleaning: in my grid the cells I found already
    /// clean, in the peer's grid the cells it cleaned.
    marks: Vec<u64>,
    known: usize,
    marked: usize,
}

impl BitGrid {
    /// A grid from `(cell, is_free)` pairs (free: `true`, blocked: `false`).
    pub fn from_cells(cells: &[(Pos, bool)]) -> BitGrid {
        let (mut lo, mut hi) = (Pos::new(i32::MAX, i32::MAX), Pos::new(i32::MIN, i32::MIN));
        for (p, _) in cells {
            lo = Pos::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Pos::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        if cells.is_empty() {
            lo = Pos::new(0, 0);
            hi = Pos::new(-1, -1);
        }
        let width = (hi.x - lo.x + 1) as usize;
        let height = (hi.y - lo.y + 1) as usize;
        let words = width.div_ceil(64);
        let mut g = BitGrid {
            min: lo,
            width,
            height,
            words,
            free: vec![0; words * height],
            wall: vec![0; words * height],
            marks: vec![0; words * height],
            known: cells.len(),
            marked: 0,
        };
        for (p, free) in cells {
            let x = (p.x - lo.x) as usize;
            let i = (p.y - lo.y) as usize * words + x / 64;
            let bit = 1u64 << (x % 64);
            if *free {
                g.free[i] |= bit;
            } else {
                g.wall[i] |= bit;
            }
        }
        g
    }

    /// Known cells.
    pub fn known(&self) -> usize {
        self.known
    }

    /// Sets the mark layer's bit of every cell of `cells` inside the grid (see [`Score::marked`]).
    pub fn mark(&mut self, cells: impl IntoIterator<Item = Pos>) {
        for p in cells {
            let (x, y) = (p.x - self.min.x, p.y - self.min.y);
            if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
                continue;
            }
            let (x, y) = (x as usize, y as usize);
            let i = y * self.words + x / 64;
            let bit = 1u64 << (x % 64);
            if self.marks[i] & bit == 0 {
                self.marks[i] |= bit;
                self.marked += 1;
            }
        }
    }

    /// Marked cells.
    pub fn marked(&self) -> usize {
        self.marked
    }

    /// 64 cells of row `y` from column `start` (negative or past the end: unknown, zero bits).
    fn bits(rows: &[u64], words: usize, y: usize, start: i64) -> u64 {
        let row = &rows[y * words..(y + 1) * words];
        let word = |k: i64| -> u64 {
            if k < 0 || k as usize >= words {
                0
            } else {
                row[k as usize]
            }
        };
        let k = start.div_euclid(64);
        let s = start.rem_euclid(64) as u32;
        if s == 0 {
            word(k)
        } else {
            (word(k) >> s) | (word(k + 1) << (64 - s))
        }
    }
}

/// Thresholds of grid matching.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MatchParams {
    /// Fewest agreeing cells in the overlap.
    pub min_overlap: u32,
    /// Fewest agreeing blocked cells in the overlap.
    pub min_walls: u32,
    /// An offset within this many conflicts of the best, with the minimum overlap, makes the
    /// match ambiguous.
    pub slack: u32,
    /// Matching by cleaning: fewest agreeing cells in the overlap (0: off).
    pub min_overlap_cleaning: u32,
    /// Matching by cleaning: fewest agreeing blocked cells in the overlap.
    pub min_walls_cleaning: u32,
    /// Matching by cleaning: fewest of my found-clean cells the peer had cleaned before
    /// ([`Evidence::support`]).
    pub min_support: u32,
}

impl Default for MatchParams {
    /// By occupancy: 450 agreeing cells (more than a small room) with 90 walls, one conflict of
    /// slack, so that a room or a desk that repeats is not overlap enough. By cleaning: 60
    /// agreeing cells with 10 walls and 12 cells of support, which only the unexplained-cell
    /// rule (module doc) makes safe. The runs behind each number are in `docs/tuning.md`.
    fn default() -> Self {
        MatchParams {
            min_overlap: 450,
            min_walls: 90,
            slack: 1,
            min_overlap_cleaning: 60,
            min_walls_cleaning: 10,
            min_support: 12,
        }
    }
}

/// The scores of one offset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Score {
    /// The offset: the peer's cell `p` is my cell `p + offset`.
    pub offset: Pos,
    /// Free-on-free and blocked-on-blocked cells.
    pub agree: u32,
    /// Blocked-on-blocked cells.
    pub walls: u32,
    /// Free-on-blocked cells.
    pub conflicts: u32,
    /// Marked on marked cells: my found-clean cells on cells the peer cleaned, times ignored
    /// (an upper bound of [`Evidence::support`]).
    pub marked: u32,
}

/// What matching concluded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Match {
    /// One offset, conflict-free, with enough overlap, and no rival.
    Found(Score),
    /// One offset by cleaning evidence alone (rule 2): to be proposed to the peer, and taken
    /// only when the peer's own evidence gives the mirror offset.
    Proposed(Score),
    /// More than one offset fits: refused. Holds the fitting offsets (at most a few).
    Ambiguous(Vec<Score>),
    /// No offset has the overlap needed (or the best one has conflicts).
    NoMatch,
}

/// Where two grids overlap at an offset, in my grid's local columns `x0..x1` and rows `y0..y1`;
/// their local column is mine − `dx`, their row mine − `dy`.
struct Overlap {
    dx: i64,
    dy: i64,
    x0: i64,
    x1: i64,
    y0: i64,
    y1: i64,
}

impl Overlap {
    /// The overlap of `theirs` shifted by `offset` with `mine`, if their bounding boxes meet.
    fn at(mine: &BitGrid, theirs: &BitGrid, offset: Pos) -> Option<Overlap> {
        // Their row y_t is my row y_t + (offset.y + theirs.min.y − mine.min.y); columns likewise.
        let dy = (offset.y + theirs.min.y - mine.min.y) as i64;
        let dx = (offset.x + theirs.min.x - mine.min.x) as i64;
        let o = Overlap {
            dx,
            dy,
            x0: dx.max(0),
            x1: (dx + theirs.width as i64).min(mine.width as i64),
            y0: dy.max(0),
            y1: (dy + theirs.height as i64).min(mine.height as i64),
        };
        (o.y0 < o.y1 && o.x0 < o.x1).then_some(o)
    }
}

/// Scores `theirs` shifted by `offset` against `mine`, stopping once conflicts pass `max_conflicts`.
pub(super) fn score(mine: &BitGrid, theirs: &BitGrid, offset: Pos, max_conflicts: u32) -> Score {
    let mut s = Score {
        offset,
        agree: 0,
        walls: 0,
        conflicts: 0,
        marked: 0,
    };
    let Some(o) = Overlap::at(mine, theirs, offset) else {
        return s;
    };
    let (dx, dy, x0, x1, y0, y1) = (o.dx, o.dy, o.x0, o.x1, o.y0, o.y1);
    let marks = mine.marked > 0 && theirs.marked > 0;
    let (k0, k1) = ((x0 / 64) as usize, ((x1 - 1) / 64) as usize);
    for my in y0..y1 {
        let ty = (my - dy) as usize;
        let my = my as usize;
        for k in k0..=k1 {
            let mf = mine.free[my * mine.words + k];
            let mw = mine.wall[my * mine.words + k];
            if mf | mw == 0 {
                continue;
            }
            let start = k as i64 * 64 - dx;
            let tf = BitGrid::bits(&theirs.free, theirs.words, ty, start);
            let tw = BitGrid::bits(&theirs.wall, theirs.words, ty, start);
            s.conflicts += ((mf & tw) | (mw & tf)).count_ones();
            let w = (mw & tw).count_ones();
            s.walls += w;
            s.agree += (mf & tf).count_ones() + w;
            if marks {
                let mm = mine.marks[my * mine.words + k];
                if mm != 0 {
                    s.marked +=
                        (mm & BitGrid::bits(&theirs.marks, theirs.words, ty, start)).count_ones();
                }
            }
        }
        if s.conflicts > max_conflicts {
            return s;
        }
    }
    s
}

/// Scores one offset (all conflicts counted).
pub fn score_at(mine: &BitGrid, theirs: &BitGrid, offset: Pos) -> Score {
    score(mine, theirs, offset, u32::MAX)
}

/// The offsets at which the grids' bounding boxes overlap, columns and rows: my column x is
/// their column x + o.x.
pub(super) fn offsets_to_search(
    mine: &BitGrid,
    theirs: &BitGrid,
) -> (RangeInclusive<i32>, RangeInclusive<i32>) {
    let ox = (mine.min.x - theirs.min.x - theirs.width as i32 + 1)
        ..=(mine.min.x + mine.width as i32 - 1 - theirs.min.x);
    let oy = (mine.min.y - theirs.min.y - theirs.height as i32 + 1)
        ..=(mine.min.y + mine.height as i32 - 1 - theirs.min.y);
    (ox, oy)
}

/// Most fits by occupancy kept before the match is called ambiguous.
const MAX_FITS: usize = 8;
/// Most candidates by cleaning kept before the match is called ambiguous.
const MAX_CANDIDATES: usize = 64;

/// Finds the offset of `theirs` in `mine` (see the module doc for the rules). `evidence(o)`
/// weighs offset `o` beyond occupancy; it is asked only for offsets that fit by occupancy.
pub fn find_offset(
    mine: &BitGrid,
    theirs: &BitGrid,
    p: &MatchParams,
    evidence: impl Fn(Pos) -> Evidence,
) -> Match {
    let (mut refuted, mut mine_memo, mut their_memo) = Default::default();
    let memory = Memory {
        refuted: &mut refuted,
        repeats: [&mut mine_memo, &mut their_memo],
    };
    find_offset_remembering(mine, theirs, p, evidence, memory)
}

/// What matches of two maps remember between them: the offsets refuted ([`Refuted`]) and each
/// grid's self-search ([`RepeatMemo`], mine first).
#[derive(Debug)]
pub struct Memory<'a> {
    /// The offsets refuted so far.
    pub refuted: &'a mut Refuted,
    /// Each grid's self-search, mine first.
    pub repeats: [&'a mut RepeatMemo; 2],
}

/// [`find_offset`], skipping what `memory` remembers from the last matches of the same two maps
/// (while they only grew) and remembering what this match proves: the same answer, sooner.
pub fn find_offset_remembering(
    mine: &BitGrid,
    theirs: &BitGrid,
    p: &MatchParams,
    evidence: impl Fn(Pos) -> Evidence,
    memory: Memory<'_>,
) -> Match {
    let Memory { refuted, repeats } = memory;
    let cleaning = p.min_overlap_cleaning > 0 && mine.marked > 0 && theirs.marked > 0;
    let least = if cleaning {
        p.min_overlap.min(p.min_overlap_cleaning)
    } else {
        p.min_overlap
    };
    if mine.known < least as usize || theirs.known < least as usize {
        return Match::NoMatch;
    }
    let mut found = search((mine, theirs), p, (cleaning, least), refuted);
    if found.too_many_fits && (!cleaning || found.too_many_candidates) {
        found.fits.extend(found.candidates);
        return Match::Ambiguous(found.fits);
    }
    let by_occupancy = by_occupancy(found.fits, found.too_many_fits, p, &evidence);
    if !cleaning || found.too_many_candidates {
        return survives_repeats((mine, theirs), p, by_occupancy, repeats, |o| {
            evidence(o).refutations == 0
        });
    }
    let by_cleaning = by_cleaning(found.candidates, p, &evidence);
    let (chosen, by_cleaning_rule) = match (by_occupancy, by_cleaning) {
        (Match::Found(a), Match::Found(b)) if a.offset != b.offset => {
            return Match::Ambiguous(vec![a, b])
        }
        (Match::Found(a), _) => (Match::Found(a), false),
        (Match::Proposed(a), Match::Found(b)) if a.offset == b.offset => (Match::Proposed(a), true),
        (Match::Proposed(a), Match::NoMatch) => (Match::Proposed(a), false),
        (Match::Proposed(a), Match::Found(b)) => return Match::Ambiguous(vec![a, b]),
        (_, Match::Found(b)) => (Match::Proposed(b), true),
        (Match::Ambiguous(f), _) | (_, Match::Ambiguous(f)) => return Match::Ambiguous(f),
        _ => return Match::NoMatch,
    };
    survives_repeats((mine, theirs), p, chosen, repeats, |o| {
        let e = evidence(o);
        e.refutations == 0
            && (!by_cleaning_rule || (e.support >= p.min_support && e.explains_half()))
    })
}

/// What the search over every offset turned up.
struct Searched {
    /// Rule 1 (occupancy) fits, at most [`MAX_FITS`].
    fits: Vec<Score>,
    /// Rule 2 (cleaning) candidates, at most [`MAX_CANDIDATES`].
    candidates: Vec<Score>,
    too_many_fits: bool,
    too_many_candidates: bool,
}

/// Scores every offset at which the bounding boxes overlap with at least `least` known cells
/// on either side, keeping the occupancy fits and, with `cleaning`, the cleaning candidates.
fn search(
    (mine, theirs): (&BitGrid, &BitGrid),
    p: &MatchParams,
    (cleaning, least): (bool, u32),
    refuted: &mut Refuted,
) -> Searched {
    let mut out = Searched {
        fits: Vec::new(),
        candidates: Vec::new(),
        too_many_fits: false,
        too_many_candidates: false,
    };
    let (my_known, their_known) = (KnownTable::of(mine), KnownTable::of(theirs));
    let (ox, oy) = offsets_to_search(mine, theirs);
    refuted.renew((mine, theirs), p.slack, (ox.clone(), oy.clone()));
    let grids = ((mine, &my_known), (theirs, &their_known));
    let (rows, cols) = (
        bands(grids, oy.clone(), true),
        bands(grids, ox.clone(), false),
    );
    for (y, _) in oy.zip(rows).filter(|(_, k)| *k >= least) {
        for (x, _) in ox.clone().zip(&cols).filter(|(_, k)| **k >= least) {
            if refuted.is_refuted(Pos::new(x, y)) {
                continue;
            }
            // Agreeing cells are known in both grids (agreeing walls walls, marked cells
            // marked): an offset whose bounds fall short can be neither a fit nor a candidate.
            let o = Pos::new(x, y);
            let b = overlap_bounds((mine, &my_known), (theirs, &their_known), o, |k| k >= least);
            let may_fit = b.known >= p.min_overlap && b.walls >= p.min_walls;
            let may_be_candidate = cleaning && 2 * b.marked >= p.min_support;
            if b.known < least || !(may_fit || may_be_candidate) {
                continue;
            }
            let s = score(mine, theirs, Pos::new(x, y), p.slack);
            if s.conflicts > p.slack {
                refuted.refute(Pos::new(x, y));
                continue;
            }
            if s.agree >= p.min_overlap && s.walls >= p.min_walls {
                if out.fits.len() == MAX_FITS {
                    out.too_many_fits = true;
                } else {
                    out.fits.push(s);
                }
            }
            // Any offset with half the support needed is a rival; only the one taken must
            // also have the overlap and walls.
            if cleaning && 2 * s.marked >= p.min_support {
                if out.candidates.len() == MAX_CANDIDATES {
                    out.too_many_candidates = true;
                } else {
                    out.candidates.push(s);
                }
            }
        }
    }
    out
}

/// Rule 1: the one unrefuted occupancy fit. Occupancy can refute but never confirm: the peer
/// may stand on cells this agent has not seen that look the same (a twin wing). Found only
/// with its own cleaning evidence for it; otherwise proposed, for the peer's evidence to
/// confirm.
fn by_occupancy(
    mut fits: Vec<Score>,
    too_many: bool,
    p: &MatchParams,
    evidence: &impl Fn(Pos) -> Evidence,
) -> Match {
    if too_many {
        return Match::Ambiguous(fits);
    }
    fits.retain(|s| evidence(s.offset).refutations == 0);
    match fits.as_slice() {
        [] => Match::NoMatch,
        [one] if one.conflicts == 0 => {
            let e = evidence(one.offset);
            if e.support >= p.min_support.max(1) && e.explains_half() {
                Match::Found(*one)
            } else {
                Match::Proposed(*one)
            }
        }
        [_] => Match::NoMatch,
        _ => Match::Ambiguous(fits),
    }
}

/// Rule 2: the one unrefuted candidate with enough support that explains at least half of the
/// found-clean cells the peer knows, every rival under half of its support.
fn by_cleaning(
    candidates: Vec<Score>,
    p: &MatchParams,
    evidence: &impl Fn(Pos) -> Evidence,
) -> Match {
    let mut weighed: Vec<(Score, u32)> = candidates
        .into_iter()
        .filter_map(|s| {
            let e = evidence(s.offset);
            (e.refutations == 0 && 2 * e.support >= p.min_support && e.explains_half())
                .then_some((s, e.support))
        })
        .collect();
    weighed.sort_by_key(|(s, support)| std::cmp::Reverse((*support, s.agree)));
    match weighed.as_slice() {
        [] => Match::NoMatch,
        [(best, support), rest @ ..]
            if best.conflicts == 0 && *support >= p.min_support && rest.is_empty() =>
        {
            if best.agree >= p.min_overlap_cleaning && best.walls >= p.min_walls_cleaning {
                Match::Found(*best)
            } else {
                Match::NoMatch
            }
        }
        [(_, support), ..] if *support < p.min_support => Match::NoMatch,
        _ => Match::Ambiguous(weighed.iter().map(|(s, _)| *s).collect()),
    }
}

/// `chosen` (one offset, found or proposed) unless the floor repeats at a shift that leaves
/// an alternative unrefuted ([`super::repeats`]); `stands(o)`: the evidence beyond occupancy
/// does not rule `o` out under the rule that chose the offset.
fn survives_repeats(
    (mine, theirs): (&BitGrid, &BitGrid),
    p: &MatchParams,
    chosen: Match,
    memos: [&mut RepeatMemo; 2],
    stands: impl Fn(Pos) -> bool,
) -> Match {
    let (Match::Found(s) | Match::Proposed(s)) = &chosen else {
        return chosen;
    };
    match unrefuted_rival_remembering((mine, theirs), p, s.offset, stands, memos) {
        None => chosen,
        Some(rival) => Match::Ambiguous(vec![*s, score_at(mine, theirs, rival)]),
    }
}

#[cfg(test)]
mod tests;
