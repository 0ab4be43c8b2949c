//! The run folder: its default name, the files a run writes into it, and clearing an
//! earlier run's files from a reused one.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// The default run folder: `runs/<UTC time>-<seed>`, made unique with a suffix if needed.
pub fn default_run_dir(seed: u64) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (y, m, d) = civil_from_days((secs / 86_400) as i64);
    let s = secs % 86_400;
    let base = format!(
        "runs/{y:04}{m:02}{d:02}-{:02}{:02}{:02}-{seed}",
        s / 3600,
        (s / 60) % 60,
        s % 60
    );
    let mut dir = PathBuf::from(&base);
    let mut k = 1;
    while dir.exists() {
        dir = PathBuf::from(format!("{base}.{k}"));
        k += 1;
    }
    dir
}

/// Days since 1970-01-01 to (year, month, day), proleptic Gregorian (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

/// A file a run writes into its run folder: the processes' logs and stderr, the world's result,
/// the summary, the process table, the robots' samples and their checkpoints (`scenario.toml`
/// and `fl.key` are rewritten by every run and are not listed). A checkpoint left by an earlier
/// run would be taken up by the next run's robots as if they were restarting.
pub fn is_run_file(name: &str) -> bool {
    let numbered = |prefix: &str, suffix: &str| {
        name.strip_prefix(prefix)
            .and_then(|rest| rest.strip_suffix(suffix))
            .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
    };
    matches!(
        name,
        "world.jsonl"
            | "broker.jsonl"
            | "launcher.jsonl"
            | "world.stderr"
            | "broker.stderr"
            | "world.result.json"
            | "timeseries.csv"
            | "paths.csv"
            | "links.csv"
            | "offsets.csv"
            | "run.mcap"
            | "summary.json"
            | "processes.json"
            | "world.mcap.part"
            | "broker.mcap.part"
            | "checkpoint-broker.bin"
    ) || numbered("agent-", ".jsonl")
        || numbered("agent-", ".mcap.part")
        || numbered("agent-", ".stderr")
        || numbered("samples-agent-", ".json")
        || numbered("checkpoint-agent-", ".bin")
}

/// Removes an earlier run's files ([`is_run_file`]) from `run_dir`, so a reused `--out`
/// folder holds one run: the logs are appended to (a restarted agent adds to its own), and
/// two runs' `offset_found` events in one log counted every offset twice. A symbolic link
/// under a run file's name is removed (the link, never its target); a folder under one fails
/// the run before it starts. Returns how many files it removed.
pub fn clear_run_files(run_dir: &Path) -> Result<usize> {
    let listing = std::fs::read_dir(run_dir)
        .with_context(|| format!("--out {}: cannot list the run folder", run_dir.display()))?;
    let mut found = Vec::new();
    for entry in listing {
        let entry = entry?;
        let name = entry.file_name().to_string_lossy().to_string();
        if is_run_file(&name) {
            found.push((entry.path(), name, entry.file_type()?));
        }
    }
    // Every name checked before anything is removed: a refused folder loses nothing.
    if let Some((_, name, _)) = found.iter().find(|(_, _, kind)| kind.is_dir()) {
        bail!(
            "--out {}: {name} is a folder, where the run writes a file; move it away",
            run_dir.display()
        );
    }
    let mut removed = 0;
    for (path, _, _) in found {
        std::fs::remove_file(&path).with_context(|| format!("cannot remove {}", path.display()))?;
        removed += 1;
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_files_of_a_run_are_known_by_name_and_nothing_else_is() {
        for name in [
            "world.jsonl",
            "broker.stderr",
            "summary.json",
            "agent-0.jsonl",
            "agent-63.stderr",
            "samples-agent-7.json",
            "checkpoint-agent-3.bin",
            "checkpoint-broker.bin",
        ] {
            assert!(is_run_file(name), "{name}");
        }
        for name in [
            "scenario.toml",
            "fl.key",
            "agent-.jsonl",
            "agent-x.jsonl",
            "agent-1.json",
            "notes.md",
            "samples-agent-2.jsonl",
        ] {
            assert!(!is_run_file(name), "{name}");
        }
    }

    #[test]
    fn civil_dates_are_right_around_leap_years() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(19_782), (2024, 2, 29));
        assert_eq!(civil_from_days(20_800), (2026, 12, 13));
    }
}
