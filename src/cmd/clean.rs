//! `robowire clean --domain D`: removes what a domain's processes left behind (shared memory,
//! node and service records, iceoryx2's `global_mgmt` file), for runs started by hand; the
//! launcher does this itself after every `robowire run`.

use anyhow::{bail, Context, Result};
use clap::Args;
use robowire_proto::transport::Domain;
use std::process::ExitCode;

/// `robowire clean`
#[derive(Args, Debug)]
pub struct CleanCmd {
    /// The domain to clean
    #[arg(long)]
    domain: String,
}

impl CleanCmd {
    /// Removes the domain's leftovers, unless a process of it is still alive.
    pub fn execute(self) -> Result<ExitCode> {
        let d = Domain::new(&self.domain).with_context(|| format!("--domain {}", self.domain))?;
        let alive = d.live_nodes();
        if !alive.is_empty() {
            bail!(
                "--domain {}: still in use by live processes ({})",
                self.domain,
                alive.join(", ")
            );
        }
        let removed = d
            .remove_leftovers()
            .with_context(|| format!("cleaning domain {}", self.domain))?;
        println!("domain {}: removed {removed} entries", self.domain);
        Ok(ExitCode::SUCCESS)
    }
}
