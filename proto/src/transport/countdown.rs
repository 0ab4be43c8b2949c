//! [`Countdown`]: the steps of a tick still to come, in one word of shared memory, so the
//! process that collects them (the broker, or the world without one) is woken once per tick,
//! by the agent whose step completes it, instead of once per step.
//!
//! The world arms the word with the tick and the number of live agents before it publishes
//! the tick's observations; each agent, after publishing its step, counts itself off; the
//! one that brings the count to zero rings. The tick sits in the same word, so a late step of
//! an older tick never counts against a newer one. A lost ring, or a count that never reaches
//! zero (an agent that died mid-tick, before the world amended the count), costs no more than
//! the collector's own timeout; nothing is decided from the count, only when to look.

use super::shm::Shared;
use super::{Domain, TransportError};
use std::sync::atomic::{AtomicU64, Ordering};

/// The word's value: the tick's low 32 bits above the steps still to come.
fn pack(tick: u64, remaining: u32) -> u64 {
    ((tick as u32 as u64) << 32) | remaining as u64
}

fn tick_of(word: u64) -> u32 {
    (word >> 32) as u32
}

fn remaining_of(word: u64) -> u32 {
    word as u32
}

/// What counting one step off does to the word: `None` when the word belongs to another
/// tick or is already at zero (leave it), else the new word.
pub fn count_off(word: u64, tick: u64, steps: u32) -> Option<u64> {
    let left = remaining_of(word);
    (tick_of(word) == tick as u32 && left > 0).then(|| pack(tick, left.saturating_sub(steps)))
}

/// The shared word of a domain's tick countdown.
pub struct Countdown {
    shm: Shared<AtomicU64>,
}

impl std::fmt::Debug for Countdown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Countdown")
            .field(
                "word",
                &format_args!("{:#x}", self.word().load(Ordering::Relaxed)),
            )
            .finish()
    }
}

impl Countdown {
    /// Creates the word (the world does, before any agent joins); it goes with the creator.
    pub fn create(domain: &Domain) -> Result<Countdown, TransportError> {
        Ok(Countdown {
            shm: Shared::create(domain, "countdown")?,
        })
    }

    /// Opens the word the world created.
    pub fn open(domain: &Domain) -> Result<Countdown, TransportError> {
        Ok(Countdown {
            shm: Shared::open(domain, "countdown")?,
        })
    }

    fn word(&self) -> &AtomicU64 {
        self.shm.get()
    }

    /// Arms the count for `tick`: `steps` steps to come.
    pub fn arm(&self, tick: u64, steps: u32) {
        self.word().store(pack(tick, steps), Ordering::Release);
    }

    /// Counts `steps` steps of `tick` off (one agent's own, or the world's for agents that
    /// left the tick). True when this brought the count to zero: the caller rings.
    pub fn count_off(&self, tick: u64, steps: u32) -> bool {
        let word = self.word();
        let mut seen = word.load(Ordering::Acquire);
        loop {
            let Some(next) = count_off(seen, tick, steps) else {
                return false;
            };
            match word.compare_exchange_weak(seen, next, Ordering::AcqRel, Ordering::Acquire) {
                Ok(_) => return remaining_of(next) == 0,
                Err(now) => seen = now,
            }
        }
    }

    /// Whether the word is armed for `tick` with steps still to come: a collector that polls
    /// need not look at its subscribers yet (the last agent counts itself off only after its
    /// step is published). False for a word of another tick, which says nothing.
    pub fn pending(&self, tick: u64) -> bool {
        self.remaining(tick).is_some_and(|n| n > 0)
    }

    /// The steps of `tick` still to come; `None` when the word is armed for another tick.
    fn remaining(&self, tick: u64) -> Option<u32> {
        let w = self.word().load(Ordering::Acquire);
        (tick_of(w) == tick as u32).then_some(remaining_of(w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_counts_off_its_own_tick_only() {
        let w = pack(7, 3);
        assert_eq!(count_off(w, 7, 1), Some(pack(7, 2)));
        assert_eq!(count_off(w, 6, 1), None, "a late step of tick 6");
        assert_eq!(count_off(pack(7, 0), 7, 1), None, "already complete");
        assert_eq!(
            count_off(w, 7, 5),
            Some(pack(7, 0)),
            "the world removes 5 of 3"
        );
        // Ticks compare on their low 32 bits: a step 2^32 ticks late is never in flight.
        assert_eq!(tick_of(pack((1 << 32) + 7, 1)), 7);
    }

    #[test]
    fn the_last_of_several_processes_sharing_the_word_is_told() {
        let d = Domain::new(&Domain::unique_name("cnt")).unwrap();
        let world = Countdown::create(&d).unwrap();
        let agent = Countdown::open(&d).unwrap();
        world.arm(12, 3);
        assert!(!agent.count_off(12, 1));
        assert!(!agent.count_off(11, 1), "late");
        assert_eq!(world.remaining(12), Some(2));
        assert!(world.pending(12) && !world.pending(11), "armed for 12 only");
        assert!(!world.count_off(12, 1));
        assert!(agent.count_off(12, 1), "the last one rings");
        assert!(!world.pending(12), "all in");
        assert!(!agent.count_off(12, 1), "nothing left to count");
        assert_eq!(agent.remaining(13), None);
        drop((world, agent));
        let _ = d.remove_leftovers();
    }

    #[test]
    fn threads_counting_at_once_ring_exactly_once() {
        let d = Domain::new(&Domain::unique_name("cnt")).unwrap();
        let world = Countdown::create(&d).unwrap();
        for tick in 1..=50u64 {
            world.arm(tick, 64);
            let rings: usize = std::thread::scope(|s| {
                let hands: Vec<_> = (0..4)
                    .map(|_| {
                        s.spawn(|| {
                            let me = Countdown::open(&d).unwrap();
                            (0..16).filter(|_| me.count_off(tick, 1)).count()
                        })
                    })
                    .collect();
                hands.into_iter().map(|h| h.join().unwrap()).sum()
            });
            assert_eq!(rings, 1, "tick {tick}");
        }
        drop(world);
        let _ = d.remove_leftovers();
    }
}
