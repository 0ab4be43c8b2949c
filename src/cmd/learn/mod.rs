//! `robowire learn`: the federated-learning experiments. For each learning setting and seed it
//! runs the scenario in-process, spread over all cores, evaluates the robots' models on the
//! held-out test set at every round's deadline — the global model (`fedavg`), the mean of the
//! robots' own models (`local`, `off`), and M_SUM refitted each round to its optimum on every
//! sample collected so far (`central`) — and writes `learn.csv`
//! (one row per run), `learn.md` (medians per setting), `accuracy-per-round-<medium>.svg/png`
//! and `delivered-per-round-<medium>.svg/png` (updates aggregated in each round's ticks).

use super::experiment;
use crate::figure::{self, Chart};
use crate::scenario_args::ScenarioArgs;
use crate::summary::Summary;
use anyhow::{bail, Result};
use clap::Args;
use robowire_learn::pooled::Pooled;
use robowire_learn::softmax::TrainParams;
use robowire_learn::tree::model::{Classifier, TreeParams};
use robowire_proto::learning::{Sample, KINDS};
use robowire_proto::map::Grid;
use robowire_proto::scenario::{FlMode, ModelKind, Scenario};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

pub use setting::Setting;

mod setting;

/// `robowire learn`
#[derive(Args, Debug)]
pub struct LearnCmd {
    /// Settings, comma-separated:
    /// MODE[:per=P|:mw][:agg=mean|median|trimmed][:byz=K][:buf=K][:avg=latest|buffer][:q8][:sync|:async][:relay=H][:iid|:non-iid][:tree][:split][:scaffold]
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "off,local,fedavg,gossip,central,local:per=0.3,fedavg:per=0.3,central:per=0.3,fedavg:per=0.3:q8,fedavg:byz=2,fedavg:agg=median,fedavg:agg=median:byz=2,fedavg:agg=trimmed,fedavg:agg=trimmed:byz=2",
        value_parser = Setting::parse
    )]
    settings: Vec<Setting>,
    /// Seeds 1..=N
    #[arg(long, default_value_t = 5)]
    seeds: u64,
    /// Output folder
    #[arg(long, value_name = "DIR", default_value = "learn")]
    out: PathBuf,
    /// Worker threads [default: all cores]
    #[arg(long, value_parser = crate::cmd::pool::parse_jobs)]
    jobs: Option<usize>,
    /// The base scenario; its fl mode, aggregator, byzantine, quant, medium kind, PER and seed
    /// are replaced by the experiment's
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    record: super::experiment::RecordArgs,
}

struct Run {
    setting: usize,
    summary: Summary,
    /// Test accuracy per round (the setting's model, see the module doc).
    curve: Vec<(u32, f64)>,
    /// Updates aggregated per round.
    delivered: Vec<(u32, f64)>,
    /// Every tick's row.
    series: robowire_world::timeseries::Timeseries,
}

impl LearnCmd {
    /// Runs the experiment.
    pub fn execute(self) -> Result<ExitCode> {
        let (base, grid) = self.scenario.resolve()?;
        if let Some(setting) = self.settings.iter().find(|s| s.byzantine > base.agents) {
            bail!(
                "--settings {}: byz exceeds the {} agents",
                setting.name(),
                base.agents
            );
        }
        let cells = experiment::grid(&self.settings, self.seeds, &base, Setting::apply)?;
        experiment::out_dir(&self.out)?;
        let runs: Vec<Run> = super::pool::map(
            &cells,
            super::pool::jobs(self.jobs),
            "learn",
            |i, (k, s)| run_one(*k, s, &grid, (&self.record, &self.out, i)),
        )?;
        robowire_proto::files::write_atomic(self.out.join("learn.csv"), self.csv(&runs)?)?;
        let curves = runs.iter().map(|r| {
            let keys = format!("{},{}", self.settings[r.setting].name(), r.summary.seed);
            (keys, &r.series)
        });
        experiment::write_curves(&self.out, "setting,seed", curves)?;
        let md = self.markdown(&base, &runs)?;
        robowire_proto::files::write_atomic(self.out.join("learn.md"), &md)?;
        print!("{md}");
        self.figures(&base, &runs)?;
        eprintln!(
            "learn: wrote {}/learn.csv, learn.md, accuracy-per-round-*.svg/png, delivered-per-round-*.svg/png",
            self.out.display()
        );
        Ok(ExitCode::SUCCESS)
    }

    /// `learn.csv`: one row per run.
    fn csv(&self, runs: &[Run]) -> Result<String> {
        let mut csv = String::from(
            "setting,seed,ticks_to_100,wrong_mode_ticks,mode_accuracy,accuracy,loss,central_loss,delta,rounds,updates_sent,updates_made,updates_aggregated,honest_delivery,updates_superseded,updates_abandoned,rejected,learning_bytes,shared_ids\n",
        );
        for r in runs {
            let s = &r.summary;
            let f = s.fl.as_ref().expect("typed dirt");
            writeln!(
                csv,
                "{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{},{},{},{},{:.4},{},{},{},{},{}",
                self.settings[r.setting].name(),
                s.seed,
                s.ticks_to_100.map_or(String::new(), |t| t.to_string()),
                s.wrong_mode_ticks.unwrap_or(0),
                s.mode_accuracy.unwrap_or(0.0),
                f.accuracy,
                f.loss,
                f.central_loss,
                f.delta,
                f.rounds,
                f.updates_sent,
                f.updates_made,
                f.updates_aggregated,
                f.honest_delivery,
                f.updates_superseded,
                f.updates_abandoned,
                f.updates_rejected.values().sum::<u64>(),
                f.bytes,
                f.shared_ids,
            )?;
        }
        Ok(csv)
    }

    /// `learn.md`: the command line and base, then a row per setting.
    fn markdown(&self, base: &Scenario, runs: &[Run]) -> Result<String> {
        let mut md = String::new();
        writeln!(
            md,
            "Produced by `{}`: {} agents, policy {}, comm {}, round {} ticks ({} seeds each, median).\n",
            experiment::command_line(),
            base.agents,
            base.policy.name(),
            base.comm.name(),
            base.fl.round,
            self.seeds
        )?;
        md += &experiment::base_block(base, "learning setting and seed");
        writeln!(
            md,
            "| setting | test accuracy | loss L | M_SUM loss | delta | wrong-mode ticks | ticks to 100 % | updates aggregated / made | honest delivery | replaced at the center / given up by the robots | learning bytes per round |"
        )?;
        writeln!(
            md,
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
        )?;
        for (k, setting) in self.settings.iter().enumerate() {
            let g: Vec<&Run> = runs.iter().filter(|r| r.setting == k).collect();
            let f = |x: &dyn Fn(&Run) -> f64| super::median_f64(g.iter().map(|r| x(r)).collect());
            let fl = |r: &Run| r.summary.fl.clone().expect("typed dirt");
            writeln!(
                md,
                "| {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.0} | {:.0} | {:.0} / {:.0} | {:.2} | {:.0} / {:.0} | {:.0} |",
                setting.name(),
                f(&|r| fl(r).accuracy),
                f(&|r| fl(r).loss),
                f(&|r| fl(r).central_loss),
                f(&|r| fl(r).delta),
                f(&|r| r.summary.wrong_mode_ticks.unwrap_or(0) as f64),
                f(&|r| r.summary.ticks_to_100.unwrap_or(u64::MAX) as f64),
                f(&|r| fl(r).updates_aggregated as f64),
                f(&|r| fl(r).updates_made as f64),
                f(&|r| fl(r).honest_delivery),
                f(&|r| fl(r).updates_superseded as f64),
                f(&|r| fl(r).updates_abandoned as f64),
                f(&|r| fl(r).bytes as f64 * base.fl.round as f64 / r.summary.ticks.max(1) as f64),
            )?;
        }
        writeln!(
            md,
            "\n`test accuracy` and `loss` are the global model's for fedavg, M_SUM's for central (the \
             robots themselves learn as in local), the split model's for vertical (the center's, after the last step aired; on full readings; M_SUM there is fitted on the shared cells' joined readings), else the mean of the robots' final models (gossip too); `delta` = |L − L_SUM| (Eq. 9.15); `central` is the pooled baseline and not \
             privacy-preserving. `honest delivery`: the share of the honest robots' updates whose fate was decided that were aggregated; `replaced at the center`: updates the center held until a newer one of the same robot replaced them, never averaged; `given up by the robots`: updates given up unacknowledged (replaced by a newer one or too old; some reached the center, so the two overlap); `learning bytes per round`: \
             updates, global models and relays or gossip aired per `fl.round` ticks, and for vertical the partial logits, gradients, block gradients and models aired."
        )?;
        Ok(md)
    }

    /// Per medium, two figures of every setting over it (robust aggregators, Byzantine robots
    /// and quantized updates too): test accuracy per round and updates aggregated per round
    /// (`fl.round` ticks), the median over seeds with its inter-quartile band.
    fn figures(&self, base: &Scenario, runs: &[Run]) -> Result<()> {
        let mut media: Vec<String> = self.settings.iter().map(Setting::medium).collect();
        media.sort();
        media.dedup();
        type Pick = fn(&Run) -> &[(u32, f64)];
        let kinds: [(&str, &str, &str, f64, Pick); 2] = [
            (
                "accuracy-per-round",
                "test accuracy per round",
                "test accuracy (%), median and inter-quartile range over seeds",
                100.0,
                |r| &r.curve,
            ),
            (
                "delivered-per-round",
                "updates aggregated per round",
                "updates aggregated in the round's ticks, median and IQR over seeds",
                1.0,
                |r| &r.delivered,
            ),
        ];
        for medium in media {
            for (stem, title, y_desc, scale, pick) in kinds {
                let series = self.series_of(runs, &medium, scale, pick);
                let stem = format!("{stem}-{medium}");
                figure::chart(
                    &self.out.join(format!("{stem}.svg")),
                    &self.out.join(format!("{stem}.png")),
                    &Chart {
                        title: &format!(
                            "{title}, {} agents, {medium} (median and IQR of {} seeds)",
                            base.agents, self.seeds
                        ),
                        x_desc: "round (accuracy of fedavg async: global version)",
                        y_desc,
                        series: &series,
                        marks: true,
                        x_integer: true,
                    },
                )?;
            }
        }
        Ok(())
    }

    /// Each setting over `medium`: the median and quartiles over seeds of `pick`'s curve.
    fn series_of(
        &self,
        runs: &[Run],
        medium: &str,
        scale: f64,
        pick: fn(&Run) -> &[(u32, f64)],
    ) -> BTreeMap<String, figure::Series> {
        let mut series: BTreeMap<String, figure::Series> = BTreeMap::new();
        for (k, setting) in self.settings.iter().enumerate() {
            if setting.medium() != medium {
                continue;
            }
            let g: Vec<&Run> = runs.iter().filter(|r| r.setting == k).collect();
            let rounds = g.iter().map(|r| pick(r).len()).min().unwrap_or(0);
            let mut s = figure::Series::default();
            for i in 0..rounds {
                let round = pick(g[0])[i].0 as f64;
                let v = g.iter().map(|r| scale * pick(r)[i].1).collect();
                if let Some((q1, m, q3)) = figure::quartiles(v) {
                    s.points.push((round, m));
                    s.band.push((round, q1, q3));
                }
            }
            series.insert(setting.name(), s);
        }
        series
    }
}

/// Updates aggregated in each round's ticks (round p: ticks p · round ..< (p + 1) · round),
/// from the run's time series, for the rounds the run reached.
fn delivered_per_round(
    series: &robowire_world::timeseries::Timeseries,
    round: u64,
) -> Vec<(u32, f64)> {
    let mut out: Vec<(u32, f64)> = Vec::new();
    for row in series.rows() {
        let p = (row.tick / round.max(1)) as u32;
        while out.len() <= p as usize {
            out.push((out.len() as u32, 0.0));
        }
        if let Some((_, n, _, _)) = row.fl {
            out[p as usize].1 += n as f64;
        }
    }
    out
}

/// One run of the grid, in-process, with the accuracy of the setting's model per round: the
/// global model's for fedavg (from the fusion center's rounds), M_SUM's for central (trained
/// each round on the samples so far), else the mean of the robots' own models.
fn run_one(
    k: usize,
    s: &Scenario,
    grid: &Grid,
    (record, out, i): (&experiment::RecordArgs, &std::path::Path, usize),
) -> Result<Run> {
    let test = crate::fl::test_set(s, grid);
    let mut central = Pooled::new(TrainParams::from_config(&s.fl));
    let mut curve = Vec::new();
    let round = s.fl.round as u64;
    let mut r = record
        .run(
            out,
            i,
            s,
            grid,
            |_| {},
            |t, agents| {
                if t.0 < round
                    || t.0 % round != s.fl.deadline as u64
                    || matches!(s.fl.mode, FlMode::Fedavg | FlMode::Vertical)
                {
                    return;
                }
                let acc = if s.fl.mode == FlMode::Central {
                    let pooled: Vec<Sample> = agents
                        .iter()
                        .flat_map(|a| a.learner().samples().to_vec())
                        .collect();
                    if s.fl.model == ModelKind::Tree {
                        Classifier::fit(&pooled, KINDS, &TreeParams::default()).accuracy(&test)
                    } else {
                        central.train_round(&pooled);
                        central.model().accuracy(&test)
                    }
                } else {
                    agents
                        .iter()
                        .map(|a| a.learner().accuracy(&test))
                        .sum::<f64>()
                        / agents.len().max(1) as f64
                };
                curve.push(((t.0 / round) as u32, acc));
            },
        )?
        .result;
    let summary = Summary::new(s, &r, r.wall_seconds, "in-process");
    let series = std::mem::take(&mut r.timeseries);
    if s.fl.mode == FlMode::Vertical {
        // Steps, several a round: each round's accuracy is that of its last step.
        let steps = robowire_proto::vertical::VflSchedule::new(&s.fl, s.medium.latency).steps();
        curve.clear();
        for x in &r.medium.fl.rounds {
            let round = ((x.round as u64 - 1) / steps + 1) as u32;
            match curve.last_mut() {
                Some(last) if last.0 == round => last.1 = x.accuracy,
                _ => curve.push((round, x.accuracy)),
            }
        }
    }
    if s.fl.mode == FlMode::Fedavg {
        curve = r
            .medium
            .fl
            .rounds
            .iter()
            .map(|x| (x.round, x.accuracy))
            .collect();
    }
    Ok(Run {
        setting: k,
        summary,
        curve,
        delivered: delivered_per_round(&series, round),
        series,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn updates_aggregated_are_summed_per_round() {
        use robowire_world::timeseries::{Row, Timeseries};
        let mut ts = Timeseries::default();
        let rows = [
            (5, None),
            (12, Some((1, 2, 0.5, 0.1))),
            (15, Some((2, 3, 0.5, 0.1))),
            (31, Some((3, 1, 0.5, 0.1))),
        ];
        for (tick, fl) in rows {
            ts.push(Row {
                tick,
                fl,
                ..Row::default()
            });
        }
        // Rounds of 10 ticks: 0..9 nothing, 10..19 2 + 3, 20..29 nothing, 30..39 1.
        assert_eq!(
            delivered_per_round(&ts, 10),
            vec![(0, 0.0), (1, 5.0), (2, 0.0), (3, 1.0)]
        );
    }
}
