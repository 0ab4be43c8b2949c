//! When each cell's dirt went, as far as this agent and its aligned group know: the facts that
//! let a peer's cleaning times refute an offset.
//!
//! Every free cell is dirty at tick 0 and loses its dirt once, at one tick `f*` (the first
//! tick it is clean), to the robot that stood on it the tick before; nothing dirties it again.
//! So every fact about a cell's dirt bounds that one number:
//!
//! - a dirty reading at tick `r`: `f* > r`;
//! - a clean reading at `r`, or a cleaning dated `f` (a robot stood there the tick before `f`
//!   and found it already clean, or scrubbed it: clean from `f`): `f* ≤ r`, `f* ≤ f`;
//! - a scrub dated `f` (the robot removed the dirt: dirty at `f − 1`, clean at `f`): `f* = f`.
//!
//! The facts of one cell hold together exactly when these bounds leave some `f*`; under the
//! right offsets every robot's facts do. Under a wrong one a peer's facts land on cells whose
//! dirt went at other ticks: two rooms alike, each scrubbed by a different robot, give two
//! scrub ticks for one cell, which no single floor can. A [`Span`] keeps a cell's bounds and
//! [`DirtHistory`] the spans of the cells the aligned group cleaned, in this agent's frame.

use crate::belief::Belief;
use robowire_proto::geom::Pos;
use rustc_hash::FxHashMap as HashMap;

/// What this agent's own facts bound `q`'s dirt to: its cleaning of `q` (exact: the world
/// says whether it removed dirt) and, with `readings`, its last dirty reading (wrong with
/// probability `pe`).
pub fn own_span(belief: &Belief, q: Pos, readings: bool) -> Span {
    let mut span = Span::default();
    if let Some(r) = belief.last_read_dirty(q).filter(|_| readings) {
        span = span.dirty_at(r);
    }
    if let Some((from, scrubbed)) = belief.own_clean_from(q) {
        span = span.cleaned(from, scrubbed);
    }
    span
}

/// The ticks `f*` at which one cell's dirt can have gone, `lo ≤ f* ≤ hi`, given its facts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span {
    /// The earliest tick the cell can be clean from: every cell is dirty at tick 0.
    pub lo: u64,
    /// The latest (`u64::MAX`: nothing known clean).
    pub hi: u64,
}

impl Default for Span {
    fn default() -> Span {
        Span {
            lo: 1,
            hi: u64::MAX,
        }
    }
}

impl Span {
    /// Both spans' facts together.
    pub fn and(self, other: Span) -> Span {
        Span {
            lo: self.lo.max(other.lo),
            hi: self.hi.min(other.hi),
        }
    }

    /// Read dirty at tick `r`: the dirt went after `r`.
    pub fn dirty_at(self, r: u64) -> Span {
        Span {
            lo: self.lo.max(r.saturating_add(1)),
            ..self
        }
    }

    /// Known clean at tick `f` (read clean, or clean from `f` after a robot stood there).
    pub fn clean_at(self, f: u64) -> Span {
        Span {
            hi: self.hi.min(f),
            ..self
        }
    }

    /// Clean from `from`; `scrubbed`: the dirt went exactly then.
    pub fn cleaned(self, from: u64, scrubbed: bool) -> Span {
        let s = self.clean_at(from);
        if scrubbed {
            s.dirty_at(from.saturating_sub(1))
        } else {
            s
        }
    }

    /// Some tick is left for the dirt to have gone: the facts hold together.
    pub fn holds(self) -> bool {
        self.lo <= self.hi
    }
}

/// The spans of the cells this agent's aligned peers cleaned, in its own frame (the agent's
/// own facts are in its belief).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DirtHistory {
    cells: HashMap<Pos, Span>,
}

impl DirtHistory {
    /// A peer said my cell `q` was clean from `from` (scrubbed then, with `scrubbed`).
    pub fn add(&mut self, q: Pos, from: u64, scrubbed: bool) {
        let s = self.cells.entry(q).or_default();
        *s = s.cleaned(from, scrubbed);
    }

    /// What the group's facts bound `q`'s dirt to.
    pub fn span(&self, q: Pos) -> Span {
        self.cells.get(&q).copied().unwrap_or_default()
    }

    /// Forgets everything (an offset it rested on was taken back).
    pub fn clear(&mut self) {
        self.cells.clear();
    }

    /// Cells with facts.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// No cell has facts.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cells_facts_hold_while_one_tick_is_left_for_its_dirt_to_go() {
        // Read dirty at 4 and 9: f* ≥ 10. Clean from 15 (a robot stood there at 14): f* ≤ 15.
        let s = Span::default().dirty_at(4).dirty_at(9).cleaned(15, false);
        assert_eq!((s.lo, s.hi), (10, 15));
        assert!(s.holds());
        // A scrub dated 12 pins f* = 12: dirty at 11, clean at 12, inside [10, 15].
        let pinned = s.cleaned(12, true);
        assert_eq!((pinned.lo, pinned.hi), (12, 12));
        assert!(pinned.holds());
        // A second scrub of the same cell at 13 leaves no tick: [13, 12].
        assert!(!pinned.cleaned(13, true).holds());
        // And one at 11: [12, 11].
        assert!(!pinned.cleaned(11, true).holds());
        // A scrub at 16 says it was dirty at 15, when it was already clean: [16, 15].
        assert!(!s.cleaned(16, true).holds());
        // Read clean at 9, yet read dirty at 9: [10, 9].
        assert!(!s.clean_at(9).holds());
        // A walk over the clean cell at 20 says nothing new.
        assert_eq!(s.cleaned(21, false), s);
    }

    #[test]
    fn every_cell_is_dirty_at_tick_zero() {
        assert!(!Span::default().clean_at(0).holds());
        assert!(Span::default().cleaned(1, true).holds());
        assert!(!Span::default().cleaned(0, true).holds());
    }

    #[test]
    fn the_history_keeps_one_span_per_cell() {
        let mut h = DirtHistory::default();
        let q = Pos::new(3, -2);
        assert_eq!(h.span(q), Span::default());
        h.add(q, 30, false);
        h.add(q, 25, true);
        assert_eq!(h.span(q), Span { lo: 25, hi: 25 });
        assert_eq!(h.len(), 1);
        h.clear();
        assert!(h.is_empty());
    }
}
