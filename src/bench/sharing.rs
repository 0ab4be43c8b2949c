//! The cost of sharing, per floor: the in-process tick rate of 8 `tidy` robots with
//! `--comm share --medium ideal` against the same run with `--comm none` (untyped dirt, seed
//! 1, at most [`MAX_TICKS`] ticks), side by side in one run. Grid matching is most of the
//! difference.

use crate::engine;
use anyhow::Result;
use robowire_proto::map::Grid;
use robowire_proto::scenario::{CommMode, FlMode, MediumKind, Scenario};
use serde::Serialize;
use std::path::PathBuf;

/// Ticks played at most per run (the large floors take 600–2,500 to be clean).
pub const MAX_TICKS: u64 = 1500;

/// One floor's figures.
#[derive(Clone, Debug, Serialize)]
pub struct SharingRow {
    /// The map's file stem.
    pub map: String,
    /// Free cells.
    pub free_cells: usize,
    /// Ticks per second with `--comm none`.
    pub none_ticks_per_s: f64,
    /// Ticks per second with `--comm share --medium ideal`.
    pub share_ticks_per_s: f64,
}

/// The tick rate of `s` on `grid` in this thread.
fn rate(s: &Scenario, grid: &Grid) -> Result<f64> {
    let r = engine::run(s, grid.clone(), |_| {})?;
    Ok(r.outcome.ticks as f64 / r.wall_seconds.max(1e-9))
}

/// Measures every floor of `maps` (`repeat` times each, the median kept).
pub fn measure(maps: &[PathBuf], repeat: usize) -> Result<Vec<SharingRow>> {
    let mut rows = Vec::new();
    for path in maps {
        let grid = Grid::load(path)?;
        let mut s = Scenario {
            agents: 8,
            map: path.display().to_string(),
            max_ticks: MAX_TICKS,
            ..Scenario::default()
        };
        s.fl.mode = FlMode::None;
        s.medium.kind = MediumKind::Ideal;
        let (mut none, mut share) = (Vec::new(), Vec::new());
        for _ in 0..repeat.max(1) {
            s.comm = CommMode::None;
            none.push(rate(&s, &grid)?);
            s.comm = CommMode::Share;
            share.push(rate(&s, &grid)?);
        }
        rows.push(SharingRow {
            map: crate::cmd::floors::stem(path),
            free_cells: grid.free_cells(),
            none_ticks_per_s: super::median(none),
            share_ticks_per_s: super::median(share),
        });
        eprintln!("  sharing on {}: done", path.display());
    }
    Ok(rows)
}

/// The table of [`measure`]'s rows.
pub fn render(rows: &[SharingRow]) -> String {
    let mut out = format!(
        "\nSharing, in-process, 8 tidy robots, seed 1, at most {MAX_TICKS} ticks:\n\n\
         | map | free cells | --comm none (ticks/s) | --comm share, ideal (ticks/s) | share / none |\n\
         |---|---:|---:|---:|---:|\n"
    );
    for r in rows {
        out += &format!(
            "| {} | {} | {:.0} | {:.0} | {:.0} % |\n",
            r.map,
            r.free_cells,
            r.none_ticks_per_s,
            r.share_ticks_per_s,
            100.0 * r.share_ticks_per_s / r.none_ticks_per_s.max(1e-9)
        );
    }
    out
}
