//! The offsets a peer's last grid matches refuted, kept between matches so the next one
//! scores only the others. Occupancy readings are exact and a known cell stays what it was,
//! so conflicts only grow as the two maps grow: an offset with more than `slack` conflicts
//! keeps them. The memory is trusted only while that holds — when either grid lost a known
//! cell or changed one (a peer that restarted, merged facts retracted), it is forgotten and
//! the search is exhaustive again. Either way the match is the one a full search gives.

use super::BitGrid;
use robowire_proto::geom::Pos;
use std::ops::RangeInclusive;

/// Offsets proven to have more than `slack` conflicts between two grids.
#[derive(Clone, Debug, Default)]
pub struct Refuted {
    /// The grids they were proven on, and the slack.
    proven_on: Option<(BitGrid, BitGrid, u32)>,
    /// The offset range covered: columns `x0..x0 + width`, rows `y0..y0 + height`.
    x0: i32,
    y0: i32,
    width: usize,
    height: usize,
    bits: Vec<u64>,
}

impl Refuted {
    /// Nothing refuted yet.
    pub fn new() -> Refuted {
        Refuted::default()
    }

    /// Offsets remembered as refuted (for tests and counters).
    pub fn count(&self) -> usize {
        self.bits.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Makes the memory hold for `mine` and `theirs` over the offset range `(ox, oy)`: kept
    /// when both grids only grew since and `slack` is the same, forgotten otherwise; the range
    /// is re-laid to the new one (offsets outside the old range are not refuted).
    pub(super) fn renew(
        &mut self,
        (mine, theirs): (&BitGrid, &BitGrid),
        slack: u32,
        (ox, oy): (RangeInclusive<i32>, RangeInclusive<i32>),
    ) {
        let keep = self
            .proven_on
            .as_ref()
            .is_some_and(|(m, t, s)| *s == slack && m.grew_into(mine) && t.grew_into(theirs));
        let old = std::mem::take(self);
        let width = (ox.end() - ox.start() + 1).max(0) as usize;
        let height = (oy.end() - oy.start() + 1).max(0) as usize;
        *self = Refuted {
            proven_on: Some((mine.clone(), theirs.clone(), slack)),
            x0: *ox.start(),
            y0: *oy.start(),
            width,
            height,
            bits: vec![0; (width * height).div_ceil(64)],
        };
        if keep {
            for y in oy {
                for x in ox.clone() {
                    if old.is_refuted(Pos::new(x, y)) {
                        self.refute(Pos::new(x, y));
                    }
                }
            }
        }
    }

    fn index(&self, o: Pos) -> Option<usize> {
        let (x, y) = (o.x - self.x0, o.y - self.y0);
        (x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height)
            .then(|| y as usize * self.width + x as usize)
    }

    /// Whether `o` was refuted.
    pub(super) fn is_refuted(&self, o: Pos) -> bool {
        self.index(o)
            .is_some_and(|i| self.bits[i / 64] & (1 << (i % 64)) != 0)
    }

    /// Remembers `o` as refuted (inside the range only).
    pub(super) fn refute(&mut self, o: Pos) {
        if let Some(i) = self.index(o) {
            self.bits[i / 64] |= 1 << (i % 64);
        }
    }
}

impl BitGrid {
    /// The same cells known free and blocked, in the same frame (marks aside).
    pub(crate) fn same_occupancy(&self, other: &BitGrid) -> bool {
        (self.min, self.width, self.height) == (other.min, other.width, other.height)
            && self.free == other.free
            && self.wall == other.wall
    }

    /// Whether every cell known in `self` is known the same in `later` (free as free, blocked
    /// as blocked): `later` only grew from `self`.
    pub(crate) fn grew_into(&self, later: &BitGrid) -> bool {
        let dx = (self.min.x - later.min.x) as i64;
        for y in 0..self.height {
            let ly = y as i64 + (self.min.y - later.min.y) as i64;
            for k in 0..self.words {
                let (f, w) = (self.free[y * self.words + k], self.wall[y * self.words + k]);
                if f | w == 0 {
                    continue;
                }
                if ly < 0 || ly as usize >= later.height {
                    return false;
                }
                let start = k as i64 * 64 + dx;
                let lf = BitGrid::bits(&later.free, later.words, ly as usize, start);
                let lw = BitGrid::bits(&later.wall, later.words, ly as usize, start);
                if f & !lf != 0 || w & !lw != 0 {
                    return false;
                }
            }
        }
        true
    }
}
