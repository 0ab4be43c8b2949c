//! Facts that follow from the cells, kept beside them for the searches: each cell's [`Known`]
//! as one byte ([`FREE`], [`BLOCKED`], 0 for never sensed), and how many cells are believed
//! dirty.
//!
//! A wavefront tests every neighbour it reaches for being known free and every cell it
//! numbers for being a frontier cell; reading one byte a cell instead of the cell's sixteen
//! keeps a robot's whole floor within a few cache lines per row, which matters with many
//! robots in one process. The count lets a search for believed-dirty cells be skipped when
//! there are none: proving that costs a wavefront over the whole reachable area, and a robot
//! whose own area is all cleaned would otherwise pay it at every replan.
//!
//! Not stored in checkpoints: built on first use after a belief is made, laid out anew or
//! restored, and kept up to date by [`super::Belief`]'s one way of changing a cell (`edit`),
//! or dropped by whatever changes cells wholesale.

use super::{Cell, Known};

/// The byte of a cell known free.
pub const FREE: u8 = 1;
/// The byte of a cell known blocked.
pub const BLOCKED: u8 = 2;

/// The byte of `k`: 0 for a cell never sensed.
pub fn byte_of(k: Known) -> u8 {
    match k {
        Known::Unknown => 0,
        Known::Free => FREE,
        Known::Obstacle => BLOCKED,
    }
}

/// The bytes and the count, each built when first asked for (see the module's comment).
#[derive(Clone, Debug, Default)]
pub(crate) struct Derived {
    mask: std::cell::OnceCell<Vec<u8>>,
    dirty: std::cell::Cell<Option<usize>>,
}

impl PartialEq for Derived {
    /// Follows from the cells: beliefs with equal cells have equal derived facts.
    fn eq(&self, _: &Derived) -> bool {
        true
    }
}

impl Derived {
    /// The bytes of `cells`, in storage order.
    pub(super) fn bytes(&self, cells: &[Cell]) -> &[u8] {
        self.mask
            .get_or_init(|| cells.iter().map(|c| byte_of(c.known)).collect())
    }

    /// How many of `cells` are believed dirty.
    pub(super) fn dirty(&self, cells: &[Cell]) -> usize {
        match self.dirty.get() {
            Some(n) => n,
            None => {
                let n = cells.iter().filter(|c| c.believed_dirty()).count();
                self.dirty.set(Some(n));
                n
            }
        }
    }

    /// Cell `i` changed from `before` to `after` (nothing to do for what is still to be
    /// built).
    pub(super) fn changed(&mut self, i: usize, before: &Cell, after: &Cell) {
        if before.known != after.known {
            if let Some(b) = self.mask.get_mut() {
                b[i] = byte_of(after.known);
            }
        }
        if let Some(n) = self.dirty.get_mut() {
            *n = *n + usize::from(after.believed_dirty()) - usize::from(before.believed_dirty());
        }
    }

    /// The cells changed wholesale or were laid out anew: everything is built again when
    /// next asked for.
    pub(super) fn forget(&mut self) {
        *self = Derived::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::belief::Belief;
    use robowire_proto::geom::Pos;

    /// The index of `p` in `b`'s storage.
    fn at(b: &Belief, p: Pos) -> usize {
        let (min, w, _) = b.bounds();
        (p.y - min.y) as usize * w + (p.x - min.x) as usize
    }

    /// Every derived fact of `b`, worked out from scratch from its public answers.
    fn check(b: &Belief) {
        let (min, w, h) = b.bounds();
        let bytes = b.storage_known();
        assert_eq!(bytes.len(), w * h);
        let mut dirty = 0;
        for (i, byte) in bytes.iter().enumerate() {
            let p = Pos::new(min.x + (i % w) as i32, min.y + (i / w) as i32);
            assert_eq!(*byte, byte_of(b.known(p)), "{p:?}");
            dirty += usize::from(b.believed_dirty(p));
        }
        assert_eq!(b.believed_dirty_cells(), dirty);
    }

    /// The `k`-th change of [`the_derived_facts_follow_the_cells`].
    fn change(b: &mut Belief, k: usize, peer: robowire_proto::ids::AgentId) {
        match k {
            0 => b.mark_free(Pos::new(1, 0)),
            1 => b.mark_obstacle(Pos::new(2, 0)),
            2 => b.read(Pos::new(1, 0), false),
            3 => b.mark_cleaned(Pos::new(0, 0), true),
            4 => b.mark_free(Pos::new(40, -30)), // grows the storage
            5 => b.mark_obstacle(Pos::new(1, 0)), // free, then blocked
            6 => _ = b.merge_free(Pos::new(0, 5), peer),
            7 => _ = b.merge_cleaned(Pos::new(40, -30), peer),
            8 => _ = b.merge_obstacle(Pos::new(0, 6), peer),
            9 => _ = b.forget_from(peer),
            _ => b.read(Pos::new(0, 5), true),
        }
    }

    /// The bytes and the count agree with the cells after reading, cleaning, growing,
    /// blocking, merging and forgetting a peer, whether they were built before the changes
    /// (and kept up to date) or after.
    #[test]
    fn the_derived_facts_follow_the_cells() {
        let peer = robowire_proto::ids::AgentId(3);
        let mut early = Belief::new(0.0);
        check(&early); // built now, then kept up to date
        let mut late = Belief::new(0.0);
        for step in 0..11 {
            for b in [&mut early, &mut late] {
                change(b, step, peer);
            }
            check(&early);
        }
        check(&late);
        assert_eq!(early.storage_known()[at(&early, Pos::new(1, 0))], BLOCKED);
        assert_eq!(early.storage_known()[at(&early, Pos::new(0, 6))], 0);
        assert_eq!(early.storage_known()[at(&early, Pos::new(0, 5))], FREE);
        // Dirty: (0, 5), read dirty after its peer was forgotten, and (40, -30), which the
        // forgotten peer said it cleaned.
        assert_eq!(early.believed_dirty_cells(), 2);
    }

    /// A restored belief builds its derived facts from the restored cells.
    #[test]
    fn a_restored_belief_builds_its_derived_facts() {
        let mut b = Belief::new(0.0);
        b.mark_free(Pos::new(0, 1));
        check(&b);
        // As a checkpoint stores it.
        use robowire_proto::codec::{decode_tagged, encode_tagged};
        let mut bytes = Vec::new();
        encode_tagged(*b"TEST", &b, &mut bytes);
        let restored: Belief = decode_tagged(*b"TEST", &bytes).unwrap();
        assert_eq!(restored.storage_known(), b.storage_known());
        assert_eq!(restored.believed_dirty_cells(), 2);
        check(&restored);
    }
}
