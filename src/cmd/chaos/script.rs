//! The pure part of `robowire chaos`: drawing a trial's fault script from a seed, the flags
//! that carry its exact faults, and the verdict on what the run did.

use rand::Rng;

/// A process of a run: the world, the broker or an agent.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Who {
    /// The world.
    World,
    /// The broker.
    Broker,
    /// Agent K.
    Agent(u16),
}

impl Who {
    /// Its name as the launcher and `--kill` spell it.
    pub fn name(&self) -> String {
        match self {
            Who::World => "world".into(),
            Who::Broker => "broker".into(),
            Who::Agent(k) => format!("agent-{k}"),
        }
    }
}

/// One fault of a trial.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Fault {
    /// `--kill NAME@T`: the process SIGKILLs itself on reaching tick T.
    Kill(Who, u64),
    /// `--pause agent-K@T:MS`: the agent stands still for MS ms at tick T.
    Pause(u16, u64, u64),
    /// SIGSTOP of a child `at_ms` after launch, SIGCONT `for_ms` later.
    Stop(Who, u64, u64),
    /// SIGKILL of a child `at_ms` after launch.
    Signal(Who, u64),
    /// The launcher itself gets `signal` `at_ms` after launch.
    Launcher(i32, u64),
}

impl Fault {
    /// How it reads in the table: `kill agent-1@300`, `stop broker@1200+800ms`, ...
    pub fn label(&self) -> String {
        match self {
            Fault::Kill(w, t) => format!("kill {}@{t}", w.name()),
            Fault::Pause(k, t, ms) => format!("pause agent-{k}@{t}:{ms}"),
            Fault::Stop(w, at, ms) => format!("stop {}@{at}ms+{ms}ms", w.name()),
            Fault::Signal(w, at) => format!("sigkill {}@{at}ms", w.name()),
            Fault::Launcher(sig, at) => {
                format!("launcher {}@{at}ms", crate::launcher::signal_name(*sig))
            }
        }
    }
}

/// A trial: its faults and whether the run restarts dead processes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Script {
    /// The faults, one to three.
    pub faults: Vec<Fault>,
    /// `--restart on-failure:3`.
    pub restart: bool,
}

impl Script {
    /// A random script for a run of `agents` robots over about `ticks` ticks.
    pub fn draw(rng: &mut impl Rng, agents: u16, ticks: u64) -> Script {
        let n = rng.gen_range(1..=3);
        let who = |rng: &mut dyn rand::RngCore| match rng.gen_range(0..10) {
            0 => Who::World,
            1 | 2 => Who::Broker,
            _ => Who::Agent(rng.gen_range(0..agents)),
        };
        let faults = (0..n)
            .map(|_| match rng.gen_range(0..10) {
                0..=2 => Fault::Kill(
                    match who(rng) {
                        Who::World => Who::Broker,
                        w => w,
                    },
                    rng.gen_range(1..ticks),
                ),
                3 | 4 => Fault::Pause(
                    rng.gen_range(0..agents),
                    rng.gen_range(1..ticks),
                    rng.gen_range(300..3000),
                ),
                5 | 6 => Fault::Stop(who(rng), rng.gen_range(100..2500), rng.gen_range(300..3000)),
                7 | 8 => Fault::Signal(who(rng), rng.gen_range(100..2500)),
                _ => Fault::Launcher(
                    [libc::SIGKILL, libc::SIGTERM, libc::SIGHUP][rng.gen_range(0..3)],
                    rng.gen_range(100..2500),
                ),
            })
            .collect();
        Script {
            faults,
            restart: rng.gen_bool(0.5),
        }
    }

    /// The `robowire run` flags of its exact faults (`--kill`, `--pause`) and restarts.
    pub fn run_flags(&self) -> Vec<String> {
        let mut v = Vec::new();
        for f in &self.faults {
            match f {
                Fault::Kill(w, t) => v.extend(["--kill".into(), format!("{}@{t}", w.name())]),
                Fault::Pause(k, t, ms) => {
                    v.extend(["--pause".into(), format!("agent-{k}@{t}:{ms}")])
                }
                _ => {}
            }
        }
        if self.restart {
            v.extend(["--restart".into(), "on-failure:3".into()]);
        }
        v
    }

    /// The signal the launcher gets, if any (the earliest).
    pub fn launcher_signal(&self) -> Option<i32> {
        self.faults
            .iter()
            .filter_map(|f| match f {
                Fault::Launcher(s, at) => Some((*at, *s)),
                _ => None,
            })
            .min()
            .map(|(_, s)| s)
    }

    /// The faults joined for the table.
    pub fn label(&self) -> String {
        let f: Vec<String> = self.faults.iter().map(Fault::label).collect();
        format!(
            "{}{}",
            f.join(", "),
            if self.restart { " [restart]" } else { "" }
        )
    }
}

/// What a trial's run did, as seen from outside.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observed {
    /// The launcher's exit code, if it exited.
    pub exit: Option<i32>,
    /// The signal that ended it, if one did.
    pub signal: Option<i32>,
    /// The watchdog stopped it.
    pub hung: bool,
    /// From `summary.json`, when written: end reason, coverage, target, offsets wrong.
    pub end: Option<String>,
    /// Coverage at the end.
    pub coverage: f64,
    /// The target coverage.
    pub target: f64,
    /// Wrong offsets accepted.
    pub offsets_wrong: u64,
}

/// The verdict on one trial.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Ended as it should: covered, or short for a reason it names, or stopped on purpose.
    Sane(&'static str),
    /// The watchdog had to stop it.
    Hang,
    /// An exit code or signal no fault explains.
    Insane(String),
    /// A result that is wrong: a wrong offset, success short of the target, or a run that
    /// used its whole tick budget with a robot alive (a stall that looks like slowness).
    Wrong(String),
}

impl Verdict {
    /// How it reads in the table and `chaos.csv`: `sane: covered`, `wrong: 6 wrong offsets`.
    pub fn label(&self) -> String {
        match self {
            Verdict::Sane(why) => format!("sane: {why}"),
            Verdict::Hang => "hang".into(),
            Verdict::Insane(why) => format!("insane: {why}"),
            Verdict::Wrong(why) => format!("wrong: {why}"),
        }
    }
}

/// Judges a trial.
pub fn judge(script: &Script, o: &Observed) -> Verdict {
    if o.hung {
        return Verdict::Hang;
    }
    if o.offsets_wrong > 0 {
        return Verdict::Wrong(format!("{} wrong offsets", o.offsets_wrong));
    }
    if o.exit == Some(0) && o.coverage < o.target {
        return Verdict::Wrong(format!("exit 0 at coverage {:.4}", o.coverage));
    }
    if o.end.as_deref() == Some("max-ticks") {
        return Verdict::Wrong("the tick budget ran out with robots alive".into());
    }
    let launcher = script.launcher_signal();
    // Only a child killed from outside can fail a run: in start-up, or the world itself.
    let killed_outside = script.faults.iter().any(|f| matches!(f, Fault::Signal(..)));
    match (o.exit, o.signal, launcher) {
        (Some(0), _, _) => Verdict::Sane("covered"),
        (Some(3), _, _) => Verdict::Sane("ended short, saying why"),
        (Some(1), _, _) if killed_outside => Verdict::Sane("failed, saying why"),
        (Some(130), _, Some(_)) => Verdict::Sane("launcher stopped"),
        (None, Some(s), Some(l)) if s == l => Verdict::Sane("launcher killed"),
        (code, sig, _) => Verdict::Insane(format!("exit {code:?}, signal {sig:?}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn scripts_are_seeded_and_carry_their_exact_faults_as_flags() {
        let draw = |s| Script::draw(&mut rand_chacha::ChaCha8Rng::seed_from_u64(s), 4, 2000);
        assert_eq!(draw(7), draw(7));
        let all: Vec<Script> = (0..300).map(draw).collect();
        assert!(all.iter().all(|s| (1..=3).contains(&s.faults.len())));
        for kind in 0..5 {
            let found = all.iter().flat_map(|s| &s.faults).any(|f| {
                matches!(
                    (kind, f),
                    (0, Fault::Kill(..))
                        | (1, Fault::Pause(..))
                        | (2, Fault::Stop(..))
                        | (3, Fault::Signal(..))
                        | (4, Fault::Launcher(..))
                )
            });
            assert!(found, "fault kind {kind} is drawn");
        }
        let s = Script {
            faults: vec![
                Fault::Kill(Who::Agent(1), 300),
                Fault::Pause(2, 40, 900),
                Fault::Signal(Who::Broker, 800),
            ],
            restart: true,
        };
        assert_eq!(
            s.run_flags(),
            [
                "--kill",
                "agent-1@300",
                "--pause",
                "agent-2@40:900",
                "--restart",
                "on-failure:3"
            ]
        );
        assert_eq!(
            s.label(),
            "kill agent-1@300, pause agent-2@40:900, sigkill broker@800ms [restart]"
        );
    }

    /// A script with one exact kill, which explains no failed run.
    fn plain() -> Script {
        Script {
            faults: vec![Fault::Kill(Who::Agent(0), 10)],
            restart: false,
        }
    }

    /// A run that covered the floor.
    fn covered() -> Observed {
        Observed {
            exit: Some(0),
            coverage: 1.0,
            target: 1.0,
            end: Some("covered".into()),
            ..Observed::default()
        }
    }

    #[test]
    fn a_trial_is_wrong_hung_insane_or_sane_by_what_it_did() {
        let (plain, ok) = (plain(), covered());
        assert_eq!(judge(&plain, &ok), Verdict::Sane("covered"));
        let wrong = Observed {
            offsets_wrong: 2,
            ..ok.clone()
        };
        assert!(matches!(judge(&plain, &wrong), Verdict::Wrong(_)));
        let short = Observed {
            coverage: 0.99,
            ..ok.clone()
        };
        assert!(matches!(judge(&plain, &short), Verdict::Wrong(_)));
        let stalled = Observed {
            exit: Some(3),
            end: Some("max-ticks".into()),
            coverage: 0.999,
            ..ok.clone()
        };
        assert!(matches!(judge(&plain, &stalled), Verdict::Wrong(_)));
    }

    #[test]
    fn a_trial_that_ends_short_hangs_or_dies_is_judged_by_what_explains_it() {
        let (plain, ok) = (plain(), covered());
        let no_agents = Observed {
            exit: Some(3),
            end: Some("no-agents".into()),
            coverage: 0.4,
            ..ok.clone()
        };
        assert_eq!(
            judge(&plain, &no_agents),
            Verdict::Sane("ended short, saying why")
        );
        let hung = Observed {
            hung: true,
            ..ok.clone()
        };
        assert_eq!(judge(&plain, &hung), Verdict::Hang);
        let killed = Observed {
            exit: None,
            signal: Some(libc::SIGKILL),
            end: None,
            ..Observed::default()
        };
        assert!(
            matches!(judge(&plain, &killed), Verdict::Insane(_)),
            "nobody killed the launcher"
        );
        let by_us = Script {
            faults: vec![Fault::Launcher(libc::SIGKILL, 500)],
            restart: false,
        };
        assert_eq!(judge(&by_us, &killed), Verdict::Sane("launcher killed"));
        let failed = Observed {
            exit: Some(1),
            ..Observed::default()
        };
        assert!(
            matches!(judge(&plain, &failed), Verdict::Insane(_)),
            "nothing explains it"
        );
        let outside = Script {
            faults: vec![Fault::Signal(Who::World, 900)],
            restart: false,
        };
        assert_eq!(
            judge(&outside, &failed),
            Verdict::Sane("failed, saying why")
        );
        let crashed = Observed {
            exit: Some(101),
            ..Observed::default()
        };
        assert!(
            matches!(judge(&plain, &crashed), Verdict::Insane(_)),
            "a panic is not sane"
        );
    }
}
