//! [`Gate`]: the wake-up every agent of a host waits on, one futex word in shared memory, so
//! the world wakes all its agents with one system call per tick instead of one per agent.
//!
//! The world publishes the tick's observations, then opens the gate: it bumps the word's
//! generation and, when anyone waits, wakes every waiter at once (`FUTEX_WAKE` of all). An
//! agent reads the generation *before* it drains its subscribers and waits only while the
//! word still holds that generation, so an opening between its look and its wait is never
//! lost: the kernel compares the word before it sleeps. Every wait has a finite timeout (the
//! futex's own, so no timer thread), and a termination signal ends it at the next timeout at
//! the latest. A waiter that dies while counted leaves the count high, which costs the
//! opener a system call it could have skipped and nothing else; nothing is decided from the
//! gate, only when to look.

use super::shm::{Shared, SharedWords};
use super::{Domain, TransportError, Wake};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

/// The gate's two words: the generation the futex waits on, and how many wait.
#[repr(C)]
struct Words {
    generation: AtomicU32,
    waiters: AtomicU32,
}

// SAFETY: a `repr(C)` struct of two atomics; all zero is a valid value.
unsafe impl SharedWords for Words {}

/// A domain's agent gate (on this host).
pub struct Gate {
    shm: Shared<Words>,
}

impl std::fmt::Debug for Gate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let w = self.words();
        f.debug_struct("Gate")
            .field("generation", &w.generation.load(Ordering::Relaxed))
            .field("waiters", &w.waiters.load(Ordering::Relaxed))
            .finish()
    }
}

impl Gate {
    /// Creates the gate (the world does, and a gateway for the agents of its host); it goes
    /// with its creator.
    pub fn create(domain: &Domain) -> Result<Gate, TransportError> {
        Ok(Gate {
            shm: Shared::create(domain, "gate")?,
        })
    }

    /// Opens the gate another process created.
    pub fn open(domain: &Domain) -> Result<Gate, TransportError> {
        Ok(Gate {
            shm: Shared::open(domain, "gate")?,
        })
    }

    fn words(&self) -> &Words {
        self.shm.get()
    }

    /// The generation now: read it before looking at the subscribers, and wait on it.
    pub fn generation(&self) -> u32 {
        self.words().generation.load(Ordering::SeqCst)
    }

    /// Wakes every waiter, and makes every wait on an older generation return at once.
    pub fn open_all(&self) -> Result<(), TransportError> {
        let w = self.words();
        w.generation.fetch_add(1, Ordering::SeqCst);
        // Paired with the waiter's count-then-look: either it is counted here, or it sees the
        // new generation and does not sleep.
        if w.waiters.load(Ordering::SeqCst) == 0 {
            return Ok(());
        }
        // SAFETY: a futex wake on a word of a live shared mapping; no memory is written.
        let r = unsafe {
            libc::syscall(
                libc::SYS_futex,
                w.generation.as_ptr(),
                libc::FUTEX_WAKE,
                i32::MAX,
                std::ptr::null::<libc::timespec>(),
                std::ptr::null::<u32>(),
                0u32,
            )
        };
        if r < 0 {
            return Err(TransportError::Wait(format!(
                "gate wake: {}",
                std::io::Error::last_os_error()
            )));
        }
        Ok(())
    }

    /// Blocks while the generation is still `seen`, for at most `timeout`: [`Wake::Notified`]
    /// when the gate opened since `seen` was read, [`Wake::Terminate`] after SIGTERM or SIGINT
    /// (recorded by iceoryx2's handler, which a node of the process installed), else
    /// [`Wake::Timeout`] (a wait broken by another signal counts as one).
    pub fn wait(&self, seen: u32, timeout: Duration) -> Result<Wake, TransportError> {
        if super::termination_requested() {
            return Ok(Wake::Terminate);
        }
        let w = self.words();
        w.waiters.fetch_add(1, Ordering::SeqCst);
        let result = if w.generation.load(Ordering::SeqCst) == seen {
            futex_wait(&w.generation, seen, timeout)
        } else {
            Ok(())
        };
        w.waiters.fetch_sub(1, Ordering::SeqCst);
        result?;
        Ok(if super::termination_requested() {
            Wake::Terminate
        } else if w.generation.load(Ordering::SeqCst) != seen {
            Wake::Notified
        } else {
            Wake::Timeout
        })
    }
}

/// A process's view of its host's gate, for a loop that looks at its subscribers and then
/// waits: the gate is opened when there is one, and opened again after every wait that timed
/// out, so a gate created after the first look (by a world or gateway that started later)
/// replaces a stale one within one timeout. Without a gate it naps for the timeout.
#[derive(Debug)]
pub struct GateWait {
    domain: Domain,
    gate: Option<Gate>,
}

impl GateWait {
    /// The domain's gate on this host, if there is one yet.
    pub fn new(domain: &Domain) -> GateWait {
        GateWait {
            domain: domain.clone(),
            gate: Gate::open(domain).ok(),
        }
    }

    /// The generation to wait on: read it before looking at the subscribers.
    pub fn look(&self) -> Option<u32> {
        self.gate.as_ref().map(Gate::generation)
    }

    /// Waits on what [`GateWait::look`] returned for at most `timeout` ([`Gate::wait`]).
    pub fn wait(&mut self, seen: Option<u32>, timeout: Duration) -> Result<Wake, TransportError> {
        let wake = match (&self.gate, seen) {
            (Some(g), Some(seen)) => g.wait(seen, timeout)?,
            _ => {
                std::thread::sleep(timeout);
                if super::termination_requested() {
                    Wake::Terminate
                } else {
                    Wake::Timeout
                }
            }
        };
        if wake == Wake::Timeout {
            if let Ok(g) = Gate::open(&self.domain) {
                self.gate = Some(g);
            }
        }
        Ok(wake)
    }
}

/// `FUTEX_WAIT` on a shared word: returns when woken, when the word no longer holds `seen`,
/// on a signal, or after `timeout`.
fn futex_wait(word: &AtomicU32, seen: u32, timeout: Duration) -> Result<(), TransportError> {
    let ts = libc::timespec {
        tv_sec: timeout.as_secs().min(i32::MAX as u64) as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: a futex wait on a word of a live shared mapping with a valid relative timeout;
    // the kernel only reads the word.
    let r = unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAIT,
            seen,
            &ts as *const libc::timespec,
            std::ptr::null::<u32>(),
            0u32,
        )
    };
    if r == 0 {
        return Ok(());
    }
    match std::io::Error::last_os_error().raw_os_error() {
        Some(libc::EAGAIN | libc::EINTR | libc::ETIMEDOUT) => Ok(()),
        _ => Err(TransportError::Wait(format!(
            "gate wait: {}",
            std::io::Error::last_os_error()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    fn domain() -> Domain {
        Domain::new(&Domain::unique_name("gate")).unwrap()
    }

    #[test]
    fn a_wait_on_an_old_generation_returns_at_once() {
        let d = domain();
        let world = Gate::create(&d).unwrap();
        let agent = Gate::open(&d).unwrap();
        let seen = agent.generation();
        world.open_all().unwrap();
        let t = Instant::now();
        assert_eq!(
            agent.wait(seen, Duration::from_secs(5)).unwrap(),
            Wake::Notified
        );
        assert!(t.elapsed() < Duration::from_secs(4));
        assert_eq!(agent.generation(), seen.wrapping_add(1));
        drop((world, agent));
        let _ = d.remove_leftovers();
    }

    #[test]
    fn a_closed_gate_times_out() {
        let d = domain();
        let world = Gate::create(&d).unwrap();
        let seen = world.generation();
        let t = Instant::now();
        assert_eq!(
            world.wait(seen, Duration::from_millis(30)).unwrap(),
            Wake::Timeout
        );
        assert!(t.elapsed() >= Duration::from_millis(25));
        drop(world);
        let _ = d.remove_leftovers();
    }

    #[test]
    fn one_opening_wakes_every_waiter() {
        let d = domain();
        let world = Gate::create(&d).unwrap();
        let seen = world.generation();
        let woken = std::thread::scope(|s| {
            let hands: Vec<_> = (0..6)
                .map(|_| {
                    s.spawn(|| {
                        let me = Gate::open(&d).unwrap();
                        me.wait(seen, Duration::from_secs(10)).unwrap()
                    })
                })
                .collect();
            // Every thread is counted as a waiter (or has not looked yet and will see the
            // new generation): either way it returns Notified, long before its timeout.
            while world.words().waiters.load(Ordering::SeqCst) < 6 {
                std::thread::sleep(Duration::from_millis(1));
            }
            world.open_all().unwrap();
            hands
                .into_iter()
                .map(|h| h.join().unwrap())
                .collect::<Vec<_>>()
        });
        assert_eq!(woken, vec![Wake::Notified; 6]);
        assert_eq!(world.words().waiters.load(Ordering::SeqCst), 0);
        drop(world);
        let _ = d.remove_leftovers();
    }

    #[test]
    fn opening_a_gate_nobody_created_names_the_gate() {
        let d = domain();
        let e = Gate::open(&d).unwrap_err().to_string();
        assert!(e.contains("gate") && e.contains("open"), "{e}");
    }
}
