//! `robowire replay RUN`: plays a run folder's `scenario.toml` again in-process and checks
//! that the trace is the one the run recorded (its `trace_digest`), or prints the floor at a
//! tick. A folder written by another version of robowire is refused: its trace need not be
//! this build's.

use crate::engine::{self, Threads};
use crate::scenario_args::ScenarioArgs;
use crate::summary::Summary;
use anyhow::{bail, Context, Result};
use clap::Args;
use robowire_proto::map::Grid;
use robowire_proto::scenario::Scenario;
use std::path::PathBuf;
use std::process::ExitCode;

/// `robowire replay`
#[derive(Args, Debug)]
pub struct ReplayCmd {
    /// A run folder (it holds scenario.toml and summary.json)
    run: PathBuf,
    /// Print the floor after this tick instead: `#` obstacle, `.` dirty, space clean, robots
    /// 0-9 a-z A-Z
    #[arg(long, value_name = "T")]
    tick: Option<u64>,
    /// Threads that step the agents, 0 = one per core (the trace is the same with any number)
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

impl ReplayCmd {
    /// Replays the run.
    pub fn execute(self) -> Result<ExitCode> {
        let summary = self.summary()?;
        let (s, grid) = self.scenario()?;
        if let Some(t) = self.tick {
            let world = engine::world_after(&s, grid, t)?;
            let played = world.tick().0 - 1;
            let note = if played < t {
                format!(" (the run ended at tick {played})")
            } else {
                String::new()
            };
            println!(
                "{} after tick {played}{note}: {:.2} % clean",
                self.run.display(),
                100.0 * world.coverage()
            );
            print!("{}", robowire_world::render::floor(&world));
            return Ok(ExitCode::SUCCESS);
        }
        let threads = Threads::new(self.threads).context("--threads")?;
        let r = engine::run_on(&s, grid, &threads, |_| {})?;
        let (theirs, ours) = (&summary.trace_digest, &r.outcome.trace_digest);
        if theirs != ours {
            bail!(
                "{}: the replay's trace differs: digest {ours} after {} ticks, the run recorded \
                 {theirs} after {} ticks",
                self.run.display(),
                r.outcome.ticks,
                summary.ticks
            );
        }
        println!(
            "{}: replayed {} ticks in-process, trace digest {ours} as recorded",
            self.run.display(),
            r.outcome.ticks
        );
        Ok(ExitCode::SUCCESS)
    }

    /// The run's summary, refused unless this version of robowire wrote it.
    fn summary(&self) -> Result<Summary> {
        let path = self.run.join("summary.json");
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "{}: cannot read it (is {} a run folder?)",
                path.display(),
                self.run.display()
            )
        })?;
        let summary: Summary = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a robowire summary", path.display()))?;
        let ours = env!("CARGO_PKG_VERSION");
        match summary.version.as_deref() {
            Some(v) if v == ours => Ok(summary),
            Some(v) => bail!(
                "{}: written by robowire {v}, this is {ours}; its trace need not be this \
                 version's, so it is not replayed",
                path.display()
            ),
            None => bail!(
                "{}: names no robowire version (not written by `robowire run` of this version); \
                 it is not replayed",
                path.display()
            ),
        }
    }

    /// The run's resolved scenario and floor.
    fn scenario(&self) -> Result<(Scenario, Grid)> {
        ScenarioArgs {
            scenario: Some(self.run.join("scenario.toml")),
            ..ScenarioArgs::default()
        }
        .resolve()
    }
}
