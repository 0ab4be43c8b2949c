//! [`ProcessMark`]: whether a peer process still runs, from its pid, in one read of
//! `/proc/<pid>/stat`, instead of listing every node of the domain.
//!
//! Listing a domain's nodes opens and parses every node's records (its config as TOML among
//! them), so its cost grows with the number of processes; a world that checked 64 agents that
//! way whenever a tick dragged, and 64 agents that checked the world that way every second,
//! spent the machine on it (the measurements are in docs/tuning.md). A pid check costs one
//! small file read per peer. The process's start time, read at the first look, tells a process
//! from a later one that was given the same pid; a zombie (dead, not yet reaped by its parent)
//! counts as dead.

/// Makes the calling thread, and every thread it starts afterwards, a batch thread
/// (`SCHED_BATCH`): one that, woken, never preempts the thread running on its core but waits
/// for that one's turn to end. An agent process runs so: the world wakes every agent of a tick
/// one after the other, and a woken agent that preempted it would hold up the wake-ups of all
/// the agents after it for the length of its step. Any process may choose it (no privilege).
pub fn run_as_batch() -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: a system call on the calling thread (pid 0) with a valid parameter.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_BATCH, &param) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// A peer process as first seen: its pid and its start time (in clock ticks since boot).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProcessMark {
    pid: u32,
    start: Option<u64>,
}

/// The fields of `/proc/<pid>/stat` that liveness needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProcStat {
    /// The state letter: R, S, D, T, t, Z, X, ...
    pub state: char,
    /// Field 22: when the process started, in clock ticks since boot.
    pub start: u64,
}

impl ProcStat {
    /// Parses the text of `/proc/<pid>/stat`. The command name (field 2) sits in parentheses
    /// and may itself contain spaces and parentheses, so fields are counted from the last `)`.
    pub fn parse(text: &str) -> Option<ProcStat> {
        let rest = &text[text.rfind(')')? + 1..];
        let mut fields = rest.split_ascii_whitespace();
        let state = fields.next()?.chars().next()?;
        // After the state (field 3) come fields 4, 5, ...; the start time is field 22.
        let start = fields.nth(22 - 4)?.parse().ok()?;
        Some(ProcStat { state, start })
    }

    /// Reads the stat of process `pid`; `None` when there is no such process.
    pub fn read(pid: u32) -> Option<ProcStat> {
        let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        ProcStat::parse(&text)
    }

    /// Whether the process is dead: a zombie (Z) or being torn down (X).
    pub fn is_dead(&self) -> bool {
        matches!(self.state, 'Z' | 'X' | 'x')
    }
}

impl ProcessMark {
    /// Marks the process `pid` as it is now; `None` where `/proc` cannot tell (no such
    /// process, or a system without `/proc`): callers then fall back to listing nodes.
    pub fn of(pid: u32) -> Option<ProcessMark> {
        let stat = ProcStat::read(pid)?;
        Some(ProcessMark {
            pid,
            start: Some(stat.start),
        })
    }

    /// The process's id.
    pub fn pid(&self) -> u32 {
        self.pid
    }

    /// Whether the process seen first still runs: it is there, not a zombie, and started
    /// when it did then (not a later process given the same pid).
    pub fn alive(&self) -> bool {
        self.alive_given(ProcStat::read(self.pid))
    }

    /// [`ProcessMark::alive`] on a stat read elsewhere (`None`: no such process).
    pub fn alive_given(&self, now: Option<ProcStat>) -> bool {
        now.is_some_and(|s| !s.is_dead() && self.start.is_none_or(|t| t == s.start))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_thread_and_the_threads_it_starts_are_batch_threads() {
        // SAFETY: a query about the calling thread.
        let policy = || unsafe { libc::sched_getscheduler(0) };
        let (mine, child) = std::thread::spawn(move || {
            run_as_batch().unwrap();
            let child = std::thread::spawn(policy).join().unwrap();
            (policy(), child)
        })
        .join()
        .unwrap();
        assert_eq!(mine, libc::SCHED_BATCH);
        assert_eq!(child, libc::SCHED_BATCH);
        assert_eq!(policy(), libc::SCHED_OTHER, "only the thread that asked");
    }

    // A real line from /proc/<pid>/stat, with a command name holding a space and a ')'.
    const LINE: &str = "4242 (robo wire) x) S 1 4242 4242 0 -1 4194560 1052 0 0 0 3 1 0 0 20 0 \
                        3 0 987654 12345678 900 18446744073709551615 1 1 0 0 0 0 0 0 0 0 0 0 17 \
                        1 0 0 0 0 0";

    #[test]
    fn the_state_and_start_time_are_read_after_the_last_parenthesis() {
        assert_eq!(
            ProcStat::parse(LINE),
            Some(ProcStat {
                state: 'S',
                start: 987654
            })
        );
        assert_eq!(ProcStat::parse("4242 (x"), None);
        assert_eq!(ProcStat::parse("4242 (x) S 1 2"), None);
    }

    #[test]
    fn a_zombie_a_gone_process_and_a_reused_pid_are_dead() {
        let mark = ProcessMark {
            pid: 4242,
            start: Some(987654),
        };
        let running = ProcStat {
            state: 'S',
            start: 987654,
        };
        assert!(mark.alive_given(Some(running)));
        assert!(mark.alive_given(Some(ProcStat {
            state: 'T',
            ..running
        })));
        assert!(!mark.alive_given(Some(ProcStat {
            state: 'Z',
            ..running
        })));
        assert!(!mark.alive_given(None));
        assert!(!mark.alive_given(Some(ProcStat {
            start: 987655,
            ..running
        })));
    }

    #[test]
    fn this_process_is_alive_and_an_exited_child_is_dead_before_it_is_reaped() {
        let me = ProcessMark::of(std::process::id()).expect("/proc is there on Linux");
        assert!(me.alive());
        let mut child = std::process::Command::new("sleep")
            .arg("0.2")
            .spawn()
            .unwrap();
        let mark = ProcessMark::of(child.id()).expect("the child runs");
        assert!(mark.alive());
        // Not reaped: the exited child stays a zombie until wait(), and counts as dead.
        let until = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while mark.alive() && std::time::Instant::now() < until {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        assert!(!mark.alive(), "an exited child still counted alive");
        child.wait().unwrap();
        assert!(!mark.alive());
    }
}
