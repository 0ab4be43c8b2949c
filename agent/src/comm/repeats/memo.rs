//! What the last self-searches of a grid proved, kept so the next one skips most shifts.
//! Occupancy readings are exact and a known cell stays what it was, so a shift's conflicts
//! only grow as the grid grows: a shift with `c` conflicts before has at least `c` now, and
//! it cannot be a repeat when `c · REPEAT_AGREEMENT` exceeds the known cells its overlap now
//! holds (a bound on its agreeing cells). The memory holds only while the grid only grew
//! ([`BitGrid::grew_into`]); otherwise it is forgotten. Either way the answer is the one a full
//! self-search gives.

use super::Repeats;
use crate::comm::matching::{BitGrid, MatchParams};
use robowire_proto::geom::Pos;
use std::ops::RangeInclusive;

/// Per shift, a lower bound of its conflicts (saturating at `u16::MAX`); and the last answer,
/// which holds while the grid's occupancy stays the same.
#[derive(Clone, Debug, Default)]
pub struct RepeatMemo {
    grid: Option<BitGrid>,
    /// The answer for `grid` under these `(min_overlap, min_walls)`.
    answer: Option<((u32, u32), Repeats)>,
    x0: i32,
    y0: i32,
    width: usize,
    height: usize,
    conflicts: Vec<u16>,
}

impl RepeatMemo {
    /// Nothing known yet.
    pub fn new() -> RepeatMemo {
        RepeatMemo::default()
    }

    /// Makes the memory hold for `g` over the shifts `(ox, oy)`: the bounds are kept when `g`
    /// only grew from the grid they were proven on, else forgotten.
    pub(super) fn renew(
        &mut self,
        g: &BitGrid,
        (ox, oy): (RangeInclusive<i32>, RangeInclusive<i32>),
    ) {
        let keep = self.grid.as_ref().is_some_and(|was| was.grew_into(g));
        let old = std::mem::take(self);
        let width = (ox.end() - ox.start() + 1).max(0) as usize;
        let height = (oy.end() - oy.start() + 1).max(0) as usize;
        *self = RepeatMemo {
            grid: Some(g.clone()),
            answer: None,
            x0: *ox.start(),
            y0: *oy.start(),
            width,
            height,
            conflicts: vec![0; width * height],
        };
        if keep {
            for y in oy {
                for x in ox.clone() {
                    self.raise(Pos::new(x, y), old.at(Pos::new(x, y)));
                }
            }
        }
    }

    /// The answer of the last self-search, if it was of a grid with `g`'s occupancy under
    /// the same thresholds (the answer depends on nothing else).
    pub(super) fn answer_for(&self, g: &BitGrid, p: &MatchParams) -> Option<Repeats> {
        let (key, answer) = self.answer.as_ref()?;
        let same = self.grid.as_ref()?.same_occupancy(g) && *key == (p.min_overlap, p.min_walls);
        same.then(|| answer.clone())
    }

    /// Keeps `answer`, the self-search's of the grid last renewed for, under `p`.
    pub(super) fn remember(&mut self, p: &MatchParams, answer: &Repeats) {
        self.answer = Some(((p.min_overlap, p.min_walls), answer.clone()));
    }

    fn index(&self, d: Pos) -> Option<usize> {
        let (x, y) = (d.x - self.x0, d.y - self.y0);
        (x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height)
            .then(|| y as usize * self.width + x as usize)
    }

    /// The lower bound of shift `d`'s conflicts (0 when nothing is known).
    pub(super) fn at(&self, d: Pos) -> u32 {
        self.index(d).map_or(0, |i| u32::from(self.conflicts[i]))
    }

    /// Raises shift `d`'s bound to `c` (inside the range only).
    pub(super) fn raise(&mut self, d: Pos, c: u32) {
        if let Some(i) = self.index(d) {
            let c = c.min(u32::from(u16::MAX)) as u16;
            self.conflicts[i] = self.conflicts[i].max(c);
        }
    }
}
