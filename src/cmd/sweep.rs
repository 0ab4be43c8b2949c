//! `robowire sweep`: a grid of policies × agents × seeds × pe, each run in-process, spread over
//! all cores. Writes `sweep.csv` (one row per run, the summary's keys), `results.md` (medians
//! per policy, agents and pe) and, per agent count and pe, a figure like the book's Fig. 8.11:
//! coverage (%) over time, one curve per policy (median over seeds), as SVG and PNG.

use crate::engine;
use crate::figure;
use crate::scenario_args::ScenarioArgs;
use crate::summary::Summary;
use anyhow::{bail, Context, Result};
use clap::Args;
use robowire_proto::scenario::PolicyKind;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

/// `robowire sweep`
#[derive(Args, Debug)]
pub struct SweepCmd {
    /// Policies, comma-separated [default: all]
    #[arg(long, value_delimiter = ',')]
    policies: Vec<PolicyKind>,
    /// Agent counts, comma-separated
    #[arg(long = "agents-list", value_delimiter = ',', default_value = "1,2,4,8")]
    agents_list: Vec<u16>,
    /// Seeds 1..=N
    #[arg(long, default_value_t = 9)]
    seeds: u64,
    /// Reading error probabilities, comma-separated
    #[arg(long = "pe-list", value_delimiter = ',', default_value = "0,0.1")]
    pe_list: Vec<f64>,
    /// Output folder
    #[arg(long, value_name = "DIR", default_value = "sweep")]
    out: PathBuf,
    /// Worker threads [default: all cores]
    #[arg(long)]
    jobs: Option<usize>,
    /// The base scenario (map, max ticks, learning parameters, ...); its agents, policy, seed
    /// and pe are replaced by the grid's
    #[command(flatten)]
    scenario: ScenarioArgs,
}

struct Run {
    summary: Summary,
    curve: Vec<f32>,
}

impl SweepCmd {
    /// Runs the grid.
    pub fn execute(self) -> Result<ExitCode> {
        let (base, grid) = self.scenario.resolve()?;
        let policies = if self.policies.is_empty() {
            PolicyKind::ALL.to_vec()
        } else {
            self.policies.clone()
        };
        if self.seeds == 0 {
            bail!("--seeds 0: need at least one seed");
        }
        for pe in &self.pe_list {
            if !(0.0..=1.0).contains(pe) {
                bail!("--pe-list {pe}: must be a probability within [0, 1]");
            }
        }
        let mut cells = Vec::new();
        for &policy in &policies {
            for &agents in &self.agents_list {
                if !(1..=1024).contains(&agents) {
                    bail!("--agents-list {agents}: must be within 1..=1024");
                }
                for &pe in &self.pe_list {
                    for seed in 1..=self.seeds {
                        let mut s = base.clone();
                        s.policy = policy;
                        s.agents = agents;
                        s.pe = pe;
                        s.seed = seed;
                        s.starts.clear();
                        cells.push(s);
                    }
                }
            }
        }
        std::fs::create_dir_all(&self.out)
            .with_context(|| format!("--out {}", self.out.display()))?;
        let runs: Vec<Run> =
            super::pool::map(&cells, super::pool::jobs(self.jobs), "sweep", |s| {
                let mut curve = Vec::new();
                let r = engine::run(s, grid.clone(), |rep| curve.push(rep.coverage as f32))?;
                let summary = Summary::new(s, &r, r.wall_seconds, "in-process");
                Ok(Run { summary, curve })
            })?;
        // sweep.csv: the summary's keys, one row per run.
        let mut csv = String::new();
        let rows: Vec<serde_json::Map<String, serde_json::Value>> = runs
            .iter()
            .map(|r| {
                serde_json::to_value(&r.summary)
                    .expect("serialises")
                    .as_object()
                    .cloned()
                    .expect("an object")
            })
            .collect();
        let keys: Vec<String> = rows[0].keys().cloned().collect();
        csv += &keys.join(",");
        csv.push('\n');
        for row in &rows {
            let vals: Vec<String> = keys
                .iter()
                .map(|k| match &row[k] {
                    serde_json::Value::Null => String::new(),
                    serde_json::Value::String(s) => format!("\"{}\"", s.replace('"', "\"\"")),
                    v @ serde_json::Value::Object(_) => {
                        format!("\"{}\"", v.to_string().replace('"', "\"\""))
                    }
                    v => v.to_string(),
                })
                .collect();
            csv += &vals.join(",");
            csv.push('\n');
        }
        std::fs::write(self.out.join("sweep.csv"), csv)?;
        // results.md and the figures.
        let mut md = String::new();
        let cmd: Vec<String> = std::env::args().collect();
        writeln!(
            md,
            "Produced by `{}` ({} seeds each, median).\n",
            cmd.join(" "),
            self.seeds
        )?;
        writeln!(
            md,
            "| pe | agents | lower bound | {} |",
            policies
                .iter()
                .map(|p| format!("{p}: ticks to 95 % / 100 % (×LB)"))
                .collect::<Vec<_>>()
                .join(" | ")
        )?;
        writeln!(md, "|---:|---:|---:|{}", "---|".repeat(policies.len()))?;
        for &pe in &self.pe_list {
            for &agents in &self.agents_list {
                let mut line = String::new();
                let mut lb = 0;
                let mut curves = BTreeMap::new();
                for &policy in &policies {
                    let group: Vec<&Run> = runs
                        .iter()
                        .filter(|r| {
                            r.summary.policy == policy.name()
                                && r.summary.agents == agents
                                && r.summary.pe == pe
                        })
                        .collect();
                    lb = group[0].summary.lower_bound;
                    let t95 =
                        super::median_opt(group.iter().map(|r| r.summary.ticks_to_95).collect());
                    let t100 =
                        super::median_opt(group.iter().map(|r| r.summary.ticks_to_100).collect());
                    let show =
                        |t: Option<u64>| t.map_or("not reached".to_string(), |t| t.to_string());
                    let ratio = t100.map_or(String::new(), |t| {
                        format!(" ({:.2}×)", t as f64 / lb as f64)
                    });
                    write!(line, " {} / {}{} |", show(t95), show(t100), ratio)?;
                    curves.insert(
                        policy.name().to_string(),
                        figure::median_curve(
                            &group.iter().map(|r| r.curve.as_slice()).collect::<Vec<_>>(),
                        ),
                    );
                }
                writeln!(md, "| {pe} | {agents} | {lb} |{line}")?;
                let stem = format!("coverage-n{agents}-pe{pe}");
                let title = format!(
                    "coverage over time, {agents} agents, pe = {pe} (median of {} seeds)",
                    self.seeds
                );
                figure::coverage(
                    &self.out.join(format!("{stem}.svg")),
                    &self.out.join(format!("{stem}.png")),
                    &title,
                    &curves,
                )?;
            }
        }
        std::fs::write(self.out.join("results.md"), &md)?;
        print!("{md}");
        eprintln!(
            "sweep: wrote {}/sweep.csv, results.md and coverage-*.svg/png",
            self.out.display()
        );
        Ok(ExitCode::SUCCESS)
    }
}
