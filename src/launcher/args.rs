//! The command lines of a launched run's processes.

use super::{part_file, Launch};

/// The arguments every process of a launched run gets: the scenario, the domain, its log
/// `log` in the run folder and, when recording, its part of `run.mcap`.
pub(super) fn common_args(l: &Launch<'_>, log: &str) -> Vec<String> {
    let mut v = vec![
        "--scenario".into(),
        l.run_dir.join("scenario.toml").display().to_string(),
        "--domain".into(),
        l.domain.name().to_string(),
        "--log".into(),
        l.run_dir.join(log).display().to_string(),
        "--spin-us".into(),
        l.spin_us.to_string(),
    ];
    let name = log.trim_end_matches(".jsonl");
    // A fault strikes inside its process at exactly its tick (the earliest, if several).
    if let Some(t) = l.kill.iter().filter(|(n, _)| n == name).map(|k| k.1).min() {
        v.extend(["--sigkill-at-tick".into(), t.to_string()]);
    }
    if let Some((_, (t, ms))) = l.pause.iter().find(|(n, _)| n == name) {
        v.extend(["--pause-at-tick".into(), format!("{t}:{ms}")]);
    }
    if let Some(every) = l.record_every {
        v.extend([
            "--record".into(),
            part_file(l.run_dir, name).display().to_string(),
            "--record-every".into(),
            every.to_string(),
        ]);
    }
    v
}

/// Agent `i`'s command line: its id, log, own key, the center's public key, and its sample
/// and checkpoint files in the run folder.
pub(super) fn agent_args(l: &Launch<'_>, i: u16, center: &str, wait: &str) -> Vec<String> {
    let name = format!("agent-{i}");
    let mut args = vec!["agent".to_string(), "--id".into(), i.to_string()];
    args.extend(common_args(l, &format!("{name}.jsonl")));
    args.extend([
        "--fl-key".to_string(),
        crate::fl::agent_key_file(l.run_dir, i)
            .display()
            .to_string(),
        "--fl-center-key".into(),
        center.to_string(),
        "--startup-timeout-s".into(),
        wait.to_string(),
    ]);
    let samples = l.run_dir.join(format!("samples-agent-{i}.json"));
    args.extend(["--samples-out".into(), samples.display().to_string()]);
    if l.restart.is_some() {
        let cp = l.run_dir.join(format!("checkpoint-{name}.bin"));
        args.extend(["--checkpoint".into(), cp.display().to_string()]);
    }
    args
}

/// The world's command line: its result, time series and paths in the run folder, progress
/// lines every 100 ms, and the run's start-up timeout.
pub(super) fn world_args(l: &Launch<'_>) -> Vec<String> {
    let mut args = vec!["world".to_string()];
    args.extend(common_args(l, "world.jsonl"));
    args.extend([
        "--result".into(),
        l.run_dir.join("world.result.json").display().to_string(),
        "--timeseries".into(),
        l.run_dir.join("timeseries.csv").display().to_string(),
        "--paths".into(),
        l.run_dir.join("paths.csv").display().to_string(),
        "--progress-ms".into(),
        "100".into(),
        "--startup-timeout-s".into(),
        l.startup_timeout_s.to_string(),
    ]);
    args
}
