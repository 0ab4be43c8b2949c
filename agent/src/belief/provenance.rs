//! Where a cell's facts came from. A fact merged from an aligned peer stays tagged with that
//! peer until this agent senses the cell itself, so that an offset found wrong later can be
//! taken back with everything it brought ([`Belief::forget_from`]).
//!
//! Occupancy is sensed exactly (a neighbour is blocked or not; only dirt readings are noisy),
//! so under a right offset a peer's wall never lands on a cell this agent sensed free, nor its
//! free cell on a wall this agent sensed: one such contradiction proves the peer's facts
//! wrong in this frame — the offset, or the peer.
//!
//! A tag names the peer whose map said the fact to this agent. Keyframes carry merged facts
//! too, so that peer may have passed on a third robot's word: the blame then falls on the
//! peer that passed it, which costs its collaboration but leaves nothing wrong behind, since
//! everything that came through it goes.

use super::{Belief, Cell, Known, KnownRect};
use robowire_proto::geom::Pos;
use robowire_proto::ids::AgentId;

/// What merging one peer fact into the belief found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Merged {
    /// Taken in, or nothing new.
    Taken,
    /// The fact contradicts what this agent sensed itself: proof against the peer's facts.
    ContradictsOwn,
    /// The fact contradicts what another peer said: one of the two is wrong, and nothing
    /// tells which (the cell keeps the first word until this agent senses it).
    ContradictsPeer,
}

fn tag(a: AgentId) -> u16 {
    a.0.saturating_add(1)
}

fn untag(t: u16) -> Option<AgentId> {
    (t > 0).then(|| AgentId(t - 1))
}

impl Belief {
    /// A cell that was `c` sensed as `k`: if a peer's merged fact said otherwise, its peer
    /// joins [`Belief::take_contradicted`].
    pub(super) fn contradicts(&mut self, c: Cell, k: Known) {
        if c.known != Known::Unknown && c.known != k {
            if let Some(peer) = untag(c.from) {
                self.contradicted.push(peer);
            }
        }
    }

    /// This agent sensed `p` as `k` (free or blocked): a merged fact that says otherwise
    /// names its peer in [`Belief::take_contradicted`]; the cell is its own from now on.
    pub(super) fn sensed(&mut self, p: Pos, k: Known) {
        if k == Known::Free {
            return self.sense_free(p, |_| ());
        }
        self.contradicts(self.cell(p), k);
        self.edit(p, |c| {
            c.from = 0;
            c.unsure = false;
        });
    }

    /// A free cell from `peer`'s map: known free, but not believed dirty until this agent
    /// reads it itself (the peer may have cleaned it since).
    pub fn merge_free(&mut self, p: Pos, peer: AgentId) -> Merged {
        match self.known(p) {
            Known::Unknown => {
                self.mark_free(p);
                self.edit(p, |c| {
                    c.dirty_log_odds = f32::NEG_INFINITY;
                    c.unsure = true;
                    c.from = tag(peer);
                });
                Merged::Taken
            }
            Known::Free => Merged::Taken,
            Known::Obstacle => self.dispute(p),
        }
    }

    /// `peer` cleaned `p`: it is clean for sure (R− in the reward map), though this agent
    /// never stood on it.
    pub fn merge_cleaned(&mut self, p: Pos, peer: AgentId) -> Merged {
        match self.known(p) {
            Known::Obstacle => return self.dispute(p),
            Known::Unknown => {
                self.mark_free(p);
                self.edit(p, |c| c.from = tag(peer));
            }
            Known::Free => {}
        }
        self.edit(p, |c| {
            c.dirty_log_odds = f32::NEG_INFINITY;
            c.cleaned_by = tag(peer);
        });
        Merged::Taken
    }

    /// A wall from `peer`'s map: it enters the grid unless the cell is known free.
    pub fn merge_obstacle(&mut self, p: Pos, peer: AgentId) -> Merged {
        match self.known(p) {
            Known::Unknown => {
                self.set_obstacle(p);
                self.edit(p, |c| c.from = tag(peer));
                Merged::Taken
            }
            Known::Obstacle => Merged::Taken,
            Known::Free => self.dispute(p),
        }
    }

    /// A peer's fact against what `p` holds: against this agent's own sensing or another
    /// peer's word.
    fn dispute(&self, p: Pos) -> Merged {
        if self.cell(p).from == 0 {
            Merged::ContradictsOwn
        } else {
            Merged::ContradictsPeer
        }
    }

    /// An aligned peer said it cleaned `p` ([`Belief::merge_cleaned`]).
    pub fn peer_cleaned(&self, p: Pos) -> bool {
        self.cell(p).cleaned_by != 0
    }

    /// The peer whose merged fact `p` rests on, if this agent has not sensed it itself.
    pub fn source(&self, p: Pos) -> Option<AgentId> {
        untag(self.cell(p).from)
    }

    /// Peers whose merged facts this agent's own sensing contradicted since the last call.
    pub fn take_contradicted(&mut self) -> Vec<AgentId> {
        std::mem::take(&mut self.contradicted)
    }

    /// Takes back everything `peer`'s facts brought: cells known only from it become unknown
    /// again, and cells it said it cleaned are believed dirty again (prior) unless this agent
    /// stood on them. Returns how many cells changed.
    pub fn forget_from(&mut self, peer: AgentId) -> usize {
        let t = tag(peer);
        let prior = self.prior;
        let mut changed = 0;
        for c in self.cells.iter_mut() {
            if c.from == t {
                match c.known {
                    Known::Free => {
                        self.known_free -= 1;
                        self.free_cells = super::Stamp::default();
                    }
                    Known::Obstacle => self.known_blocked -= 1,
                    Known::Unknown => {}
                }
                *c = Cell::default();
                self.known_name = super::Stamp::default();
                changed += 1;
            } else if c.cleaned_by == t {
                c.cleaned_by = 0;
                // Believed as before the peer's word: a cell known only from a peer's map
                // is not believed dirty until read; any other is dirty until read again.
                if c.unsure && !c.read {
                    c.dirty_log_odds = f32::NEG_INFINITY;
                } else if !c.visited {
                    c.dirty_log_odds = prior;
                }
                changed += 1;
            }
        }
        if changed > 0 {
            self.rect = KnownRect(std::cell::Cell::new(None));
            self.derived.forget();
        }
        changed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const X: AgentId = AgentId(3);
    const Y: AgentId = AgentId(5);

    #[test]
    fn a_peers_fact_against_own_sensing_is_a_contradiction_against_another_peers_a_dispute() {
        let mut b = Belief::new(0.0);
        b.read(Pos::new(1, 0), false);
        b.mark_obstacle(Pos::new(2, 0));
        assert_eq!(b.merge_obstacle(Pos::new(1, 0), X), Merged::ContradictsOwn);
        assert_eq!(b.merge_free(Pos::new(2, 0), X), Merged::ContradictsOwn);
        assert_eq!(b.merge_cleaned(Pos::new(2, 0), X), Merged::ContradictsOwn);
        assert_eq!(b.merge_free(Pos::new(5, 5), X), Merged::Taken);
        assert_eq!(b.merge_obstacle(Pos::new(5, 5), Y), Merged::ContradictsPeer);
        assert_eq!(
            b.known(Pos::new(5, 5)),
            Known::Free,
            "the first word stands"
        );
        assert_eq!(b.source(Pos::new(5, 5)), Some(X));
        assert_eq!(b.source(Pos::new(1, 0)), None);
    }

    #[test]
    fn sensing_a_cell_against_a_merged_fact_names_the_peer_and_makes_the_cell_own() {
        let mut b = Belief::new(0.0);
        b.merge_obstacle(Pos::new(0, 1), X);
        b.merge_free(Pos::new(1, 0), Y);
        b.merge_free(Pos::new(-1, 0), Y);
        b.read(Pos::new(0, 1), false); // X's wall is free
        b.mark_obstacle(Pos::new(1, 0)); // Y's free cell is a wall
        b.read(Pos::new(-1, 0), true); // Y was right here
        assert_eq!(b.take_contradicted(), vec![X, Y]);
        assert!(b.take_contradicted().is_empty());
        for p in [Pos::new(0, 1), Pos::new(1, 0), Pos::new(-1, 0)] {
            assert_eq!(b.source(p), None, "{p:?} is sensed now");
        }
        assert_eq!(b.known(Pos::new(1, 0)), Known::Obstacle);
    }

    #[test]
    fn forgetting_a_peer_takes_back_exactly_what_its_facts_brought() {
        let mut b = Belief::new(0.0);
        b.read(Pos::new(1, 0), true);
        b.merge_free(Pos::new(4, 0), X);
        b.merge_obstacle(Pos::new(4, 1), X);
        b.merge_cleaned(Pos::new(1, 0), X); // own cell, cleaned by X
        b.merge_free(Pos::new(6, 0), Y);
        b.merge_cleaned(Pos::new(6, 0), X); // Y's cell, cleaned by X
        let (free, known) = (b.known_free(), b.known_cells());
        assert!(!b.believed_dirty(Pos::new(1, 0)));
        assert_eq!(b.forget_from(X), 4);
        assert_eq!(b.known(Pos::new(4, 0)), Known::Unknown);
        assert_eq!(b.known(Pos::new(4, 1)), Known::Unknown);
        assert_eq!(b.known_free(), free - 1);
        assert_eq!(b.known_cells(), known - 2);
        assert!(
            b.believed_dirty(Pos::new(1, 0)),
            "dirty again: nobody else cleaned it"
        );
        assert!(!b.peer_cleaned(Pos::new(6, 0)));
        assert!(b.unsure(Pos::new(6, 0)), "still known from Y");
        assert_eq!(b.source(Pos::new(6, 0)), Some(Y));
        assert_eq!(b.known_rect(), Some((Pos::new(0, 0), Pos::new(6, 0))));
        assert_eq!(b.forget_from(X), 0, "nothing of X is left");
    }
}
