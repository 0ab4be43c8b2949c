//! What the experiment commands (`sweep`, `radio`, `learn`) share: the grid of settings × seeds
//! they run, their output folder, and the command line their tables start with.

use anyhow::{bail, Context, Result};
use robowire_proto::scenario::Scenario;
use robowire_world::timeseries::{self, Timeseries};
use std::path::Path;

/// Every setting × seed 1..=`seeds` of `base` (each with its own start cells drawn from its
/// seed), tagged with the setting's index, in that order; a setting that makes an invalid
/// scenario is an error naming it and the field.
pub fn grid<S>(
    settings: &[S],
    seeds: u64,
    base: &Scenario,
    apply: impl Fn(&S, &Scenario) -> Scenario,
) -> Result<Vec<(usize, Scenario)>> {
    if seeds == 0 {
        bail!("--seeds 0: need at least one seed");
    }
    let mut cells = Vec::new();
    for (k, setting) in settings.iter().enumerate() {
        let mut applied = apply(setting, base);
        applied.starts.clear();
        if let Err(e) = applied.validate() {
            bail!("--settings, setting {} of {}: {e}", k + 1, settings.len());
        }
        for seed in 1..=seeds {
            let mut s = applied.clone();
            s.seed = seed;
            cells.push((k, s));
        }
    }
    Ok(cells)
}

/// Creates the output folder `out` (named as `--out` in the error).
pub fn out_dir(out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("--out {}", out.display()))
}

/// `curves.csv`: every run's per-tick time series in long format, one line per run and tick:
/// `run` (the run's row in the command's one-row-per-run CSV, from 0), the run's own columns
/// (`keys`, e.g. `setting,seed`, with each run's values), then `timeseries.csv`'s columns.
pub fn curves_csv<'a>(
    keys: &str,
    runs: impl IntoIterator<Item = (String, &'a Timeseries)>,
) -> String {
    let mut out = format!("run,{keys},{}\n", timeseries::HEADER);
    for (i, (values, series)) in runs.into_iter().enumerate() {
        for line in series.to_csv().lines().skip(1) {
            out.push_str(&format!("{i},{values},{line}\n"));
        }
    }
    out
}

/// Writes [`curves_csv`] as `dir/curves.csv`.
pub fn write_curves<'a>(
    dir: &Path,
    keys: &str,
    runs: impl IntoIterator<Item = (String, &'a Timeseries)>,
) -> Result<()> {
    let path = dir.join("curves.csv");
    robowire_proto::files::write_atomic(&path, curves_csv(keys, runs))
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The full base scenario of an experiment's table, as TOML in a fenced block, after a line
/// that says what each run replaces (`replaced`, e.g. "agents, policy, pe and seed").
pub fn base_block(base: &Scenario, replaced: &str) -> String {
    format!(
        "Base scenario (each run replaces its {replaced}):\n\n```toml\n{}```\n\n",
        base.to_toml()
    )
}

/// The command line that produced a table, as its first line names it.
pub fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_is_every_setting_times_every_seed_with_drawn_starts() {
        let base = Scenario {
            starts: vec![[1, 1]; 8],
            ..Scenario::default()
        };
        let cells = grid(&[2u16, 4], 3, &base, |a, b| Scenario {
            agents: *a,
            ..b.clone()
        })
        .unwrap();
        let got: Vec<(usize, u16, u64)> =
            cells.iter().map(|(k, s)| (*k, s.agents, s.seed)).collect();
        assert_eq!(
            got,
            vec![
                (0, 2, 1),
                (0, 2, 2),
                (0, 2, 3),
                (1, 4, 1),
                (1, 4, 2),
                (1, 4, 3)
            ]
        );
        assert!(cells.iter().all(|(_, s)| s.starts.is_empty()));
        let err = grid(&[1u16], 0, &base, |_, b| b.clone()).unwrap_err();
        assert!(err.to_string().contains("--seeds 0"));
        let err = grid(&[2u16, 0], 1, &base, |a, b| Scenario {
            agents: *a,
            ..b.clone()
        })
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("setting 2 of 2") && err.contains("agents"),
            "{err}"
        );
    }

    #[test]
    fn curves_are_every_runs_rows_behind_its_own_columns() {
        use robowire_world::result::StepReport;
        use robowire_world::timeseries::Row;
        let mut a = Timeseries::default();
        for t in 1..=2 {
            let report = StepReport {
                tick: robowire_proto::ids::Tick(t),
                cleaned: 1,
                clean: t as usize,
                coverage: t as f64 / 2.0,
                late: 0,
                end: None,
            };
            a.push(Row::of(&report, 1, None, 0));
        }
        let b = Timeseries::default();
        let csv = curves_csv(
            "setting,seed",
            [("ideal,1".to_string(), &a), ("ideal,2".to_string(), &b)],
        );
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].starts_with("run,setting,seed,tick,cleaned,"));
        assert_eq!(lines[1], "0,ideal,1,1,1,1,0.5,1,0,0,0,0,0,,,,");
        assert_eq!(lines[2], "0,ideal,1,2,1,2,1,1,0,0,0,0,0,,,,");
        assert_eq!(lines.len(), 3, "a run without ticks adds no line");
    }
}

/// `--record`: the experiments' runs are not recorded unless asked; asked, run `i` (the row
/// of the command's CSV, counting from 0) writes `OUT/recordings/run-<i>.mcap`.
#[derive(clap::Args, Debug, Clone)]
pub struct RecordArgs {
    /// Record every run into OUT/recordings/run-<i>.mcap (i: its row in the CSV from 0)
    #[arg(long)]
    pub record: bool,
    /// With --record: ticks between two recorded grids
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub record_every: u64,
}

impl RecordArgs {
    /// The recording of run `i` into `out/recordings/`, when asked.
    pub fn recorder(
        &self,
        out: &Path,
        i: usize,
        grid: &robowire_proto::map::Grid,
        s: &robowire_proto::scenario::Scenario,
    ) -> Result<Option<crate::record::roles::InProcess>> {
        if !self.record {
            return Ok(None);
        }
        let dir = out.join("recordings");
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let path = dir.join(format!("run-{i}.mcap"));
        crate::record::roles::InProcess::create(&path, self.record_every, grid, s).map(Some)
    }

    /// Runs `s` on `grid` in this thread, recorded as run `i` when asked, with `progress` and
    /// `watch` as [`crate::engine::run_watching_agents`] takes them.
    pub fn run(
        &self,
        out: &Path,
        i: usize,
        s: &Scenario,
        grid: &robowire_proto::map::Grid,
        progress: impl FnMut(&robowire_world::sim::StepReport),
        watch: impl FnMut(robowire_proto::ids::Tick, &[robowire_agent::brain::Agent]),
    ) -> Result<crate::engine::Finished> {
        let mut rec = self.recorder(out, i, grid, s)?;
        let f =
            crate::engine::run_watching_recorded(s, grid.clone(), progress, watch, rec.as_mut())?;
        if let Some(rec) = rec {
            let origins: Vec<robowire_proto::geom::Pos> = f
                .result
                .origins
                .iter()
                .map(|[x, y]| robowire_proto::geom::Pos::new(*x, *y))
                .collect();
            rec.finish(&f.found, &origins)?;
        }
        Ok(f)
    }
}
