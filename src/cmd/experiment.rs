//! What the experiment commands (`sweep`, `radio`, `learn`) share: the grid of settings × seeds
//! they run, their output folder, and the command line their tables start with.

use anyhow::{bail, Context, Result};
use robowire_proto::scenario::Scenario;
use std::path::Path;

/// Every setting × seed 1..=`seeds` of `base` (each with its own start cells drawn from its
/// seed), tagged with the setting's index, in that order.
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
        for seed in 1..=seeds {
            let mut s = apply(setting, base);
            s.seed = seed;
            s.starts.clear();
            cells.push((k, s));
        }
    }
    Ok(cells)
}

/// Creates the output folder `out` (named as `--out` in the error).
pub fn out_dir(out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("--out {}", out.display()))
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
    }
}
