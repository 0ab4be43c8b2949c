//! `robowire bench`: measures the runtime on this machine (filled in below).

use anyhow::Result;
use clap::Args;
use std::process::ExitCode;

/// `robowire bench`
#[derive(Args, Debug)]
pub struct BenchCmd {}

impl BenchCmd {
    /// Runs the benchmarks.
    pub fn execute(self) -> Result<ExitCode> {
        anyhow::bail!("not built yet")
    }
}
