//! Names for what a belief knows, so that searches and caches can tell when it changed.

/// A name for the cells a belief knows free: a fresh one is drawn whenever a cell becomes known
/// free or stops being so, or the storage is laid out anew, and two beliefs share one only if
/// one is a copy of the other with those cells unchanged since. A wavefront spreads the same
/// way over beliefs of one name ([`crate::plan::grassfire::Grassfire::search_through`]). Not
/// stored in checkpoints: a restored belief takes a fresh name.
#[derive(Clone, Copy, Debug, Eq)]
pub struct Stamp(u64);

impl Stamp {
    /// A name no belief has had.
    pub(super) fn fresh() -> Stamp {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        Stamp(NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed))
    }

    /// The same name (unlike `==`, which holds for any two, as beliefs compare by cells).
    pub fn same(self, other: Stamp) -> bool {
        self.0 == other.0
    }
}

impl Default for Stamp {
    fn default() -> Stamp {
        Stamp::fresh()
    }
}

impl PartialEq for Stamp {
    /// A name, not a fact of the cells: beliefs with equal cells are equal beliefs.
    fn eq(&self, _: &Stamp) -> bool {
        true
    }
}
