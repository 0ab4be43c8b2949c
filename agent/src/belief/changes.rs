//! The facts a belief learned since they were last taken, for map sharing: new free cells, new
//! obstacles, cells this agent cleaned.

use super::Belief;
use robowire_proto::frame::CellFact;
use robowire_proto::geom::Pos;

impl Belief {
    /// Forgets the changes recorded after the first `len` (facts merged from peers are not
    /// this agent's news to send).
    pub fn truncate_changes(&mut self, len: usize) {
        self.changes.truncate(len);
    }

    /// How many changes are recorded.
    pub fn changes_len(&self) -> usize {
        self.changes.len()
    }

    /// The facts learned since the last call (new free cells, new obstacles, cells cleaned by
    /// this agent), oldest first.
    pub fn take_changes(&mut self) -> Vec<(Pos, CellFact)> {
        std::mem::take(&mut self.changes)
    }

    /// Hands back the list [`Belief::take_changes`] gave, once read, to record the next
    /// changes in (its room kept: a tick's few changes need no allocation).
    pub fn recycle_changes(&mut self, mut used: Vec<(Pos, CellFact)>) {
        if self.changes.is_empty() && used.capacity() > self.changes.capacity() {
            used.clear();
            self.changes = used;
        }
    }

    /// Forgets the changes recorded (nobody reads them without sharing), keeping their room.
    pub fn clear_changes(&mut self) {
        self.changes.clear();
    }
}
