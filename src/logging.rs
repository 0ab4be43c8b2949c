//! Each process installs one tracing subscriber: JSON lines into its log file (spans and
//! structured fields, for analysis), or readable lines on stderr when started by hand without
//! `--log`. `RUST_LOG` overrides the level filter.

use anyhow::{Context, Result};
use std::path::Path;
use tracing_subscriber::EnvFilter;

/// The `VmHWM` figure (KiB) of a `/proc/<pid>/status` text: the peak resident set size of the
/// process so far. Unlike `ru_maxrss` seen by a parent, it counts this program's memory only:
/// a forked child's `ru_maxrss` keeps the parent's resident pages from before `exec`.
pub fn parse_vm_hwm(status: &str) -> Option<u64> {
    status_kib(status, "VmHWM")
}

/// A `kB` figure of a `/proc/<pid>/status` text, by its name (`VmHWM`, `RssAnon`).
pub fn status_kib(status: &str, name: &str) -> Option<u64> {
    let value = status
        .lines()
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(':'))?;
    value.trim().strip_suffix("kB")?.trim().parse().ok()
}

/// Logs this process's memory as its last word (`process_done`), for `processes.json`: the
/// peak RSS, and what is resident now split into anonymous pages (its own heap and stacks)
/// and file-backed pages (mostly the executable's, which every robowire process maps from
/// the one file and the kernel holds once, though each process's RSS counts them).
pub fn log_done() {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    tracing::info!(
        peak_rss_kib = parse_vm_hwm(&status),
        rss_anon_kib = status_kib(&status, "RssAnon"),
        rss_file_kib = status_kib(&status, "RssFile"),
        "process_done"
    );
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
        let status = "VmHWM:\t 9 kB\nRssAnon:\t    3840 kB\nRssFile:\t 9488 kB\n";
        assert_eq!(status_kib(status, "RssAnon"), Some(3840));
        assert_eq!(status_kib(status, "RssFile"), Some(9488));
        assert_eq!(status_kib(status, "Rss"), None, "a whole name only");
        let own = std::fs::read_to_string("/proc/self/status").unwrap();
        assert!(parse_vm_hwm(&own).is_some_and(|k| k > 0));
        assert!(status_kib(&own, "RssAnon").is_some_and(|k| k > 0));
    }
}
