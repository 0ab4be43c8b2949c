//! Fault injection at an exact tick: a process told to fail at tick `T` ends itself when it
//! reaches that tick, before doing its part of it, so the same fault script gives the same
//! run every time (`robowire run --kill NAME@T`; `robowire agent --crash-at-tick T`).

/// How the process ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// `abort()`: SIGABRT, no cleanup, like a crash.
    Abort,
    /// SIGKILL to itself: no cleanup, as `kill -9` from outside.
    Kill,
}

/// A fault and the tick it strikes at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FaultAt {
    /// The first tick at which it strikes.
    pub tick: u64,
    /// What it does.
    pub fault: Fault,
}

impl Fault {
    /// Its name in logs.
    pub fn name(self) -> &'static str {
        match self {
            Fault::Abort => "abort",
            Fault::Kill => "sigkill",
        }
    }
}

impl FaultAt {
    /// Whether it strikes at tick `t`.
    pub fn due(self, t: u64) -> bool {
        t >= self.tick
    }

    /// Ends the process.
    pub fn strike(self) -> ! {
        if self.fault == Fault::Kill {
            // SAFETY: kill(2) on this very process; SIGKILL cannot be caught, so it does not
            // return (abort below is only the belt to those braces).
            unsafe {
                libc::kill(libc::getpid(), libc::SIGKILL);
            }
        }
        std::process::abort()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fault_is_due_from_its_tick_on() {
        let f = FaultAt {
            tick: 50,
            fault: Fault::Kill,
        };
        assert!(!f.due(49));
        assert!(f.due(50) && f.due(51));
    }
}
