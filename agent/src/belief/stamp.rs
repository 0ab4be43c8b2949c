//! Names for what a belief knows, so that searches and caches can tell when it changed.

/// A name for the cells a belief knows free: a fresh one is drawn whenever a cell becomes known
/// free or stops being so, or the storage is laid out anew, and two beliefs share one only if
/// one is a copy of the other with those cells unchanged since. A wavefront spreads the same
/// way over beliefs of one name ([`crate::plan::grassfire::Grassfire::search_through`]). Not
/// stored in checkpoints: a restored belief takes a fresh name.
#[derive(Clone, Copy, Debug, Eq)]
pub struct Stamp(u64);

/// Names a thread draws from the process's counter at a time ([`Stamp::fresh`]).
const BLOCK: u64 = 4096;

impl Stamp {
    /// A name no belief has had. Each thread takes names from a block of its own, drawn
    /// from the process's counter [`BLOCK`] at a time: robots stepped on several cores draw
    /// names at every cell that becomes known, and one shared counter changed hands between
    /// the cores at each of them.
    pub(super) fn fresh() -> Stamp {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        thread_local! {
            /// The next name of this thread's block, and the end of the block.
            static OWN: std::cell::Cell<(u64, u64)> = const { std::cell::Cell::new((0, 0)) };
        }
        OWN.with(|own| {
            let (mut next, mut end) = own.get();
            if next == end {
                next = NEXT.fetch_add(BLOCK, std::sync::atomic::Ordering::Relaxed);
                end = next + BLOCK;
            }
            own.set((next + 1, end));
            Stamp(next)
        })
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Names drawn on several threads, past the end of their blocks, are all different.
    #[test]
    fn names_drawn_on_several_threads_are_all_different() {
        let draw = || {
            (0..BLOCK + 10)
                .map(|_| Stamp::fresh().0)
                .collect::<Vec<u64>>()
        };
        let (a, b) = std::thread::scope(|s| {
            let a = s.spawn(draw);
            let b = s.spawn(draw);
            (a.join().unwrap(), b.join().unwrap())
        });
        let mut all: Vec<u64> = a.into_iter().chain(b).chain(draw()).collect();
        let n = all.len();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), n);
        assert!(!Stamp::fresh().same(Stamp::fresh()));
    }
}
