//! `robowire collect RUN`: completes the run folder of processes started by hand with
//! `--run-dir RUN` (see docs/cli.md) — the same `summary.json`, `offsets.csv`, `run.mcap` and
//! report as `robowire run` writes for the processes it launches, from the same code.

use crate::scenario_args::ScenarioArgs;
use crate::summary::Summary;
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// `robowire collect`
#[derive(Args, Debug)]
pub struct CollectCmd {
    /// The run folder the processes were given with --run-dir
    run: PathBuf,
}

impl CollectCmd {
    /// Completes the folder and prints the run's summary.
    pub fn execute(self) -> Result<ExitCode> {
        let toml = self.run.join("scenario.toml");
        if !toml.is_file() {
            anyhow::bail!(
                "{}: missing; the world writes it when started with `--run-dir {}` (is this the \
                 run folder the processes were given?)",
                toml.display(),
                self.run.display()
            );
        }
        let (s, grid) = ScenarioArgs {
            scenario: Some(toml.clone()),
            ..ScenarioArgs::default()
        }
        .resolve()
        .with_context(|| format!("{}", toml.display()))?;
        let parts = crate::launcher::part_file(&self.run, "world").exists();
        let r = super::run_files::complete(&self.run, &s, &grid, parts)?;
        let summary = Summary::new(&s, &r, r.wall_seconds, "process")
            .with_provenance(super::experiment::command_line());
        super::run_files::write_summary(&self.run, &summary)?;
        super::run_files::present(&self.run, &summary, parts)
    }
}
