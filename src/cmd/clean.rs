//! `robowire clean [--domain D]`: removes what a domain's processes left behind (shared memory,
//! node and service records, iceoryx2's `global_mgmt` file, stale lock files), for runs started
//! by hand or a launcher killed by SIGKILL; the launcher cleans its own domain after every
//! `robowire run`. Without `--domain`, every abandoned domain of the machine.

use anyhow::{bail, Context, Result};
use clap::Args;
use robowire_proto::transport::Domain;
use std::process::ExitCode;

/// `robowire clean`
#[derive(Args, Debug)]
pub struct CleanCmd {
    /// The domain to clean [default: every domain no process holds and none of whose nodes
    /// is alive]
    #[arg(long)]
    domain: Option<String>,
}

impl CleanCmd {
    /// Removes the domain's leftovers, unless a process of it is still alive.
    pub fn execute(self) -> Result<ExitCode> {
        let Some(name) = self.domain else {
            let found = Domain::abandoned(std::time::Duration::ZERO);
            if found.is_empty() {
                println!("no abandoned domain found");
            }
            for d in found {
                let removed = d
                    .remove_leftovers()
                    .with_context(|| format!("cleaning domain {}", d.name()))?;
                println!("domain {}: {removed}", d.name());
            }
            return Ok(ExitCode::SUCCESS);
        };
        let d = Domain::new(&name).with_context(|| format!("--domain {name}"))?;
        let alive = d.live_nodes();
        if !alive.is_empty() {
            bail!(
                "--domain {name}: still in use by live processes ({})",
                alive.join(", ")
            );
        }
        if d.held() {
            bail!("--domain {name}: a process of it still holds its lock (a launcher starting?)");
        }
        let removed = d
            .remove_leftovers()
            .with_context(|| format!("cleaning domain {name}"))?;
        println!("domain {name}: {removed}");
        Ok(ExitCode::SUCCESS)
    }
}
