//! The files of a run folder that `robowire run` writes itself: what the in-process engine
//! returns, the offsets the agent processes logged, and `run.mcap` from the processes' parts.

use crate::engine::Finished;
use crate::record::roles::InProcess;
use crate::summary::Summary;
use anyhow::{Context, Result};
use robowire_proto::geom::Pos;
use robowire_proto::map::Grid;
use robowire_proto::scenario::Scenario;
use robowire_world::alignment_check::{self, FoundOffset, OffsetStats};
use robowire_world::result::WorldResult;
use std::path::Path;
use std::process::ExitCode;

fn write(path: &Path, text: &str) -> Result<()> {
    robowire_proto::files::write_atomic(path, text)
        .with_context(|| format!("cannot write {}", path.display()))
}

fn origins_of(origins: &[[i32; 2]]) -> Vec<Pos> {
    origins.iter().map(|[x, y]| Pos::new(*x, *y)).collect()
}

/// A recording problem is a warning on the console and in the launcher's log: the run's
/// results stand without it.
fn warn_recording(what: &str) {
    eprintln!("warning: run.mcap: {what}");
    tracing::warn!(problem = what, "recording_incomplete");
}

/// An in-process run's `timeseries.csv`, `paths.csv`, `links.csv` and `offsets.csv` (the
/// files the world, broker and launcher write for a run of processes), and its recording
/// closed with the alignment events.
pub fn write_in_process(run_dir: &Path, f: &Finished, rec: Option<InProcess>) -> Result<()> {
    let r = &f.result;
    write(&run_dir.join("timeseries.csv"), &r.timeseries.to_csv())?;
    write(&run_dir.join("paths.csv"), &r.paths.to_csv())?;
    write(&run_dir.join("links.csv"), &f.links.to_csv())?;
    let origins = origins_of(&r.origins);
    write(
        &run_dir.join("offsets.csv"),
        &alignment_check::to_csv(&f.found, &origins),
    )?;
    if let Some(rec) = rec {
        if let Err(e) = rec.finish(&f.found, &origins) {
            warn_recording(&format!("{e:#}"));
        }
    }
    Ok(())
}

/// Checks the offsets `found` against the world's origins and writes them to `offsets.csv`.
pub fn write_offsets(
    run_dir: &Path,
    found: &[FoundOffset],
    origins: &[[i32; 2]],
    ticks: u64,
) -> Result<OffsetStats> {
    let origins = origins_of(origins);
    write(
        &run_dir.join("offsets.csv"),
        &alignment_check::to_csv(found, &origins),
    )?;
    Ok(alignment_check::check(found, &origins, ticks))
}

/// Merges the processes' parts into `run.mcap` with the alignment events, and removes the
/// parts; a part that is missing or broken (its process was killed) is said.
pub fn merge_recording(run_dir: &Path, agents: u16, found: &[FoundOffset], origins: &[[i32; 2]]) {
    let mut names = vec!["world".to_string(), "broker".to_string()];
    names.extend((0..agents).map(|i| format!("agent-{i}")));
    let parts: Vec<_> = names
        .iter()
        .map(|n| crate::launcher::part_file(run_dir, n))
        .collect();
    let done = (|| -> Result<Vec<String>> {
        let mut rec = crate::record::Recorder::create(&run_dir.join("run.mcap"))?;
        let (_, bad) = crate::record::merge(&parts, &mut rec)?;
        crate::record::roles::alignment(&mut rec, found, &origins_of(origins))?;
        rec.finish()?;
        Ok(bad)
    })();
    match done {
        Ok(bad) => {
            for b in bad {
                warn_recording(&format!("part {b}"));
            }
        }
        Err(e) => warn_recording(&format!("{e:#}")),
    }
    for p in parts {
        let _ = std::fs::remove_file(p);
    }
}

/// The offsets the agents found, read from the `offset_found` events of their logs, each
/// marked with the tick of its `offset_retracted` event if the agent took it back.
pub fn offsets_from_logs(run_dir: &Path, agents: u16) -> Result<Vec<FoundOffset>> {
    let mut found = Vec::new();
    for i in 0..agents {
        let path = run_dir.join(format!("agent-{i}.jsonl"));
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue; // an agent that never started writes no log; the world reports it
        };
        for (n, line) in text.lines().enumerate() {
            if line.contains("\"offset_found\"") {
                found.push(offset_of_line(&path, n + 1, line)?);
            } else if line.contains("\"offset_retracted\"") {
                let r = offset_of_line(&path, n + 1, line)?;
                let held = found.iter_mut().rev().find(|f| {
                    (f.agent, f.peer, f.offset) == (r.agent, r.peer, r.offset)
                        && f.retracted.is_none()
                });
                if let Some(f) = held {
                    f.retracted = Some(r.tick);
                }
            }
        }
    }
    Ok(found)
}

/// One `offset_found` (or `offset_retracted`) event of `path`'s line `n`.
fn offset_of_line(path: &Path, n: usize, line: &str) -> Result<FoundOffset> {
    let v: serde_json::Value = serde_json::from_str(line)
        .with_context(|| format!("{}:{n}: not a JSON line", path.display()))?;
    let f = &v["fields"];
    let num = |k: &str| {
        f[k].as_i64()
            .with_context(|| format!("{}:{n}: an offset event without `{k}`", path.display()))
    };
    Ok(FoundOffset {
        agent: num("agent")? as u16,
        peer: num("peer")? as u16,
        offset: Pos::new(num("x")? as i32, num("y")? as i32),
        method: f["method"].as_str().unwrap_or("unknown").to_string(),
        tick: num("tick")? as u64,
        retracted: None,
    })
}

/// Completes what the processes of a run left in `run_dir`: the world's result with the
/// offsets from the agents' logs (also written to `offsets.csv`) and the learning evaluation
/// from their sample files, and (when `record`) `run.mcap` merged from the parts. The same
/// for a run `robowire run` launched and for processes started by hand (`robowire collect`).
pub fn complete(run_dir: &Path, s: &Scenario, grid: &Grid, record: bool) -> Result<WorldResult> {
    let path = run_dir.join("world.result.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let mut r: WorldResult =
        serde_json::from_str(&text).with_context(|| format!("{} is corrupt", path.display()))?;
    let found = offsets_from_logs(run_dir, s.agents)?;
    r.offsets = write_offsets(run_dir, &found, &r.origins, r.outcome.ticks)?;
    if record {
        merge_recording(run_dir, s.agents, &found, &r.origins);
    }
    if s.fl.mode.typed() {
        // The agents' final models and samples, written into the run folder at the end
        // (never sent over the medium); a dead agent's file may be missing.
        let models: Vec<crate::fl::AgentModel> = (0..s.agents)
            .filter_map(|i| {
                let p = run_dir.join(format!("samples-agent-{i}.json"));
                crate::fl::read_samples(&p)
                    .map_err(|e| eprintln!("warning: {e:#}"))
                    .ok()
            })
            .collect();
        r.fl = crate::fl::evaluate(s, grid, &models);
    }
    Ok(r)
}

/// Writes `summary.json`.
pub fn write_summary(run_dir: &Path, summary: &Summary) -> Result<()> {
    let path = run_dir.join("summary.json");
    write(&path, &(serde_json::to_string_pretty(summary)? + "\n"))
}

/// Writes the report and prints the run's summary, the report's path and the recording's;
/// the exit code: 0 when the floor was covered, 3 when not.
pub fn present(run_dir: &Path, summary: &Summary, record: bool) -> Result<ExitCode> {
    let report = crate::report::write(&[run_dir.to_path_buf()], &run_dir.join("report"))?;
    println!(
        "run folder  {}\n{}\nreport      {}",
        run_dir.display(),
        summary.render(),
        report.display()
    );
    let mcap = run_dir.join("run.mcap");
    if let Some(meta) = std::fs::metadata(&mcap).ok().filter(|_| record) {
        println!(
            "recording   {} ({:.1} MB; open it in Foxglove or Rerun)",
            mcap.display(),
            meta.len() as f64 / 1e6
        );
    }
    Ok(if summary.end.as_deref() == Some("covered") {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}
