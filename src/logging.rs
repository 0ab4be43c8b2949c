//! Each process installs one tracing subscriber: JSON lines into its log file (spans and
//! structured fields, for analysis), or readable lines on stderr when started by hand without
//! `--log`. `RUST_LOG` overrides the level filter.

use anyhow::{Context, Result};
use std::path::Path;
use tracing_subscriber::EnvFilter;

/// The peak resident set size of this process so far (`VmHWM` in `/proc/self/status`), KiB.
/// Unlike `ru_maxrss` seen by a parent, it counts this program's memory only: a forked child's
/// `ru_maxrss` keeps the parent's resident pages from before `exec`.
pub fn own_peak_rss_kib() -> Option<u64> {
    parse_vm_hwm(&std::fs::read_to_string("/proc/self/status").ok()?)
}

/// The `VmHWM` figure (KiB) of a `/proc/<pid>/status` text.
pub fn parse_vm_hwm(status: &str) -> Option<u64> {
    let value = status.lines().find_map(|l| l.strip_prefix("VmHWM:"))?;
    value.trim().strip_suffix("kB")?.trim().parse().ok()
}

/// Logs this process's peak RSS as its last word (`process_done`), for `processes.json`.
pub fn log_done() {
    tracing::info!(peak_rss_kib = own_peak_rss_kib(), "process_done");
}

/// Installs the subscriber. `default_filter` applies when `RUST_LOG` is unset.
pub fn init(log: Option<&Path>, default_filter: &str) -> Result<()> {
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(default_filter));
    match log {
        Some(path) => {
            let file = robowire_proto::files::append_nofollow(path)
                .with_context(|| format!("--log {}: cannot open for writing", path.display()))?;
            tracing_subscriber::fmt()
                .json()
                .with_current_span(true)
                .with_span_list(true)
                .with_env_filter(filter)
                .with_writer(std::sync::Mutex::new(file))
                .init();
        }
        None => {
            tracing_subscriber::fmt()
                .with_env_filter(filter)
                .with_writer(std::io::stderr)
                .init();
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peak_rss_is_read_from_the_vm_hwm_line() {
        let status = "Name:\trobowire\nVmPeak:\t  99999 kB\nVmHWM:\t   12345 kB\nVmRSS:\t 1 kB\n";
        assert_eq!(parse_vm_hwm(status), Some(12345));
        assert_eq!(parse_vm_hwm("Name:\tx\n"), None);
        assert!(own_peak_rss_kib().is_some_and(|k| k > 0));
    }
}
