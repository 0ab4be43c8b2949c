//! The runtime rows of `robowire bench`: per agent count and workload, the full runtime as
//! processes and in-process (one thread and one per core), the bare barriers of the same
//! run, the ideal bound min(bare barrier, cores × in-process rate) and the full runtime's share
//! of it, and each process kind's peak RSS; then a large in-process row.

use crate::engine::{self, Threads};
use crate::launcher::{self, Launch, ProcessRecord};
use anyhow::{bail, Result};
use robowire_proto::map::Grid;
use robowire_proto::scenario::{PolicyKind, Scenario};
use robowire_proto::transport::Domain;
use robowire_world::result::WorldResult;
use serde::Serialize;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Ticks of a default-scenario run at most: its sharing makes long runs slow at 128 robots.
pub const DEFAULT_MAX_TICKS: u64 = 300;
/// Ticks of the large row.
pub const LARGE_TICKS: u64 = 300;
/// Robots of the large row.
pub const LARGE_AGENTS: u16 = 256;

/// What the robots run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Workload {
    /// `frontier` on the default floor without radio sharing or learning: the protocol's
    /// reference, independent of the default policy.
    Frontier,
    /// The embedded default scenario (tidy, sharing over the multi-wall radio, federated
    /// learning), at most [`DEFAULT_MAX_TICKS`] ticks.
    Default,
}

impl Workload {
    /// Its name in tables and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Workload::Frontier => "frontier",
            Workload::Default => "default",
        }
    }

    /// Parses a name of [`Workload::name`].
    pub fn parse(s: &str) -> Result<Workload, String> {
        match s {
            "frontier" => Ok(Workload::Frontier),
            "default" => Ok(Workload::Default),
            other => Err(format!("unknown workload `{other}`: frontier or default")),
        }
    }

    /// The scenario of `agents` robots.
    pub fn scenario(&self, agents: usize) -> Result<Scenario> {
        Ok(match self {
            Workload::Frontier => Scenario {
                agents: agents as u16,
                policy: PolicyKind::Frontier,
                ..Scenario::default()
            },
            Workload::Default => {
                let mut s =
                    Scenario::from_toml(crate::scenario_args::DEFAULT_SCENARIO, "embedded")?;
                s.agents = agents as u16;
                s.max_ticks = DEFAULT_MAX_TICKS;
                s
            }
        })
    }
}

/// The figures of one agent count and workload.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// What the robots run.
    pub workload: Workload,
    /// Robots.
    pub agents: usize,
    /// Full runtime as processes.
    pub process_ticks_per_s: f64,
    /// Full runtime in-process, one thread.
    pub in_process_ticks_per_s: f64,
    /// Full runtime in-process, one thread per core.
    pub in_process_all_cores_ticks_per_s: f64,
    /// The bare barrier over iceoryx2, N agents.
    pub barrier_ticks_per_s: f64,
    /// The bare barrier over Unix sockets.
    pub socket_barrier_ticks_per_s: f64,
    /// min(bare barrier, cores × in-process one-thread rate).
    pub ideal_ticks_per_s: f64,
    /// Full runtime / ideal bound: the median of each repetition's ratio.
    pub full_over_ideal: f64,
    /// Full runtime / bare barrier over iceoryx2: the median of each repetition's ratio.
    pub full_over_bare: f64,
    /// Bare barrier over iceoryx2 / over sockets: the median of each repetition's ratio.
    pub iceoryx2_over_sockets: f64,
    /// Ticks the run played.
    pub run_ticks: u64,
    /// Peak RSS of the world process, KiB.
    pub peak_rss_kib_world: u64,
    /// Peak RSS of the broker process, KiB.
    pub peak_rss_kib_broker: u64,
    /// The largest peak RSS of an agent process, KiB.
    pub peak_rss_kib_agent_max: u64,
    /// The most anonymous memory (heap, stacks) an agent process held at its end, KiB.
    pub rss_anon_kib_agent_max: u64,
    /// The most file-backed resident memory (mostly the shared executable) of an agent
    /// process at its end, KiB.
    pub rss_file_kib_agent_max: u64,
}

/// The large in-process row.
#[derive(Clone, Debug, Serialize)]
pub struct LargeRow {
    /// The floor.
    pub map: String,
    /// Robots.
    pub agents: u16,
    /// Ticks played.
    pub ticks: u64,
    /// One thread.
    pub one_thread_ticks_per_s: f64,
    /// One thread per core.
    pub all_cores_ticks_per_s: f64,
    /// The threads of the second figure.
    pub threads: usize,
}

/// Median of `v` (the upper one of an even count).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn rate(r: &WorldResult) -> f64 {
    r.outcome.ticks as f64 / r.wall_seconds.max(1e-9)
}

/// A fresh bench run folder holding `s` as `scenario.toml`, and a fresh domain name.
pub fn bench_dir(s: &Scenario, tag: &str) -> Result<(std::path::PathBuf, String)> {
    let name = Domain::unique_name(tag);
    let dir = std::env::temp_dir().join(format!("robowire-bench-{name}"));
    std::fs::create_dir_all(&dir)?;
    robowire_proto::files::write_atomic(dir.join("scenario.toml"), s.to_toml())?;
    Ok((dir, name))
}

/// Launches the run of `dir` (from [`bench_dir`]) in domain `name` as processes, with no
/// recording (the bench measures the runtime), the world's `RUST_LOG` set to `world_log` and
/// the last agents behind a gateway when `remote` says so; the world's result.
pub fn launched(
    s: &Scenario,
    (dir, name): (&std::path::Path, &str),
    remote: Option<launcher::Remote>,
    world_log: Option<&str>,
    spin_us: u64,
) -> Result<WorldResult> {
    let finished = launcher::launch(
        &Launch {
            run_dir: dir,
            domain: Domain::new(name)?,
            agents: s.agents,
            kill: Vec::new(),
            pause: Vec::new(),
            stop: Arc::new(AtomicBool::new(false)),
            startup_timeout_s: 120,
            restart: None,
            remote,
            world_log,
            record_every: None,
            spin_us,
        },
        |_| {},
    )?;
    if !finished.world_ok {
        bail!("the benchmark run of {} agents failed", s.agents);
    }
    Ok(serde_json::from_str(&std::fs::read_to_string(
        dir.join("world.result.json"),
    )?)?)
}

/// One run as processes: its tick rate, ticks and the processes' records.
fn as_processes(s: &Scenario, spin_us: u64) -> Result<(f64, u64, Vec<ProcessRecord>)> {
    let (dir, name) = bench_dir(s, "bnc")?;
    let r = launched(s, (&dir, &name), None, None, spin_us)?;
    let procs: Vec<ProcessRecord> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("processes.json"))?)?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok((rate(&r), r.outcome.ticks, procs))
}

fn rss_of(procs: &[ProcessRecord], pred: impl Fn(&str) -> bool) -> u64 {
    most(procs, pred, |p| p.peak_rss_kib)
}

/// The largest of a figure over the processes whose name `pred` takes (0 if none has it).
fn most(
    procs: &[ProcessRecord],
    pred: impl Fn(&str) -> bool,
    figure: impl Fn(&ProcessRecord) -> Option<u64>,
) -> u64 {
    procs
        .iter()
        .filter(|p| pred(&p.name))
        .filter_map(figure)
        .max()
        .unwrap_or(0)
}

/// One repetition of a row: the full runtime as processes and in-process, measured right
/// after that repetition's barriers.
#[derive(Clone, Debug)]
pub struct Rep {
    process: f64,
    in_process: f64,
    all_cores: f64,
    ticks: u64,
    procs: Vec<ProcessRecord>,
}

/// One repetition of `workload` with `n` agents.
pub fn rep(workload: Workload, n: usize, all: &Threads, spin_us: u64) -> Result<Rep> {
    let s = workload.scenario(n)?;
    let (process, ticks, procs) = as_processes(&s, spin_us)?;
    Ok(Rep {
        process,
        in_process: rate(&engine::run(&s, Grid::default_floor(), |_| {})?),
        all_cores: rate(&engine::run_on(&s, Grid::default_floor(), all, |_| {})?),
        ticks,
        procs,
    })
}

/// The row of `workload` with `n` agents from its repetitions, each beside the barrier figures
/// (iceoryx2, sockets) measured just before it: rates are medians over the repetitions, the
/// ratios medians of each repetition's ratio (so that the machine's drift over a bench run,
/// up to 2× within the hour here, does not set a rate of one minute against one of another).
pub fn row(workload: Workload, n: usize, reps: &[Rep], barriers: &[(f64, f64)]) -> Row {
    let cores = crate::summary::Machine::here().cores.max(1) as f64;
    let ideal = |r: &Rep, b: f64| b.min(cores * r.in_process);
    let pairs = || reps.iter().zip(barriers);
    let of = |f: fn(&Rep) -> f64| median(reps.iter().map(f).collect());
    let (barrier, sockets) = (
        median(barriers.iter().map(|b| b.0).collect()),
        median(barriers.iter().map(|b| b.1).collect()),
    );
    let in_process = of(|r| r.in_process);
    let procs = reps.last().map(|r| r.procs.clone()).unwrap_or_default();
    Row {
        workload,
        agents: n,
        process_ticks_per_s: of(|r| r.process),
        in_process_ticks_per_s: in_process,
        in_process_all_cores_ticks_per_s: of(|r| r.all_cores),
        barrier_ticks_per_s: barrier,
        socket_barrier_ticks_per_s: sockets,
        ideal_ticks_per_s: barrier.min(cores * in_process),
        full_over_ideal: median(pairs().map(|(r, b)| r.process / ideal(r, b.0)).collect()),
        full_over_bare: median(pairs().map(|(r, b)| r.process / b.0).collect()),
        iceoryx2_over_sockets: median(barriers.iter().map(|b| b.0 / b.1).collect()),
        run_ticks: reps.last().map_or(0, |r| r.ticks),
        peak_rss_kib_world: rss_of(&procs, |n| n == "world"),
        peak_rss_kib_broker: rss_of(&procs, |n| n == "broker"),
        peak_rss_kib_agent_max: rss_of(&procs, |n| n.starts_with("agent-")),
        rss_anon_kib_agent_max: most(&procs, |n| n.starts_with("agent-"), |p| p.rss_anon_kib),
        rss_file_kib_agent_max: most(&procs, |n| n.starts_with("agent-"), |p| p.rss_file_kib),
    }
}

/// The large row: [`LARGE_AGENTS`] `frontier` robots without radio on the 256 x 256 scale
/// floor, in-process, one thread and `all`.
pub fn large(repeat: usize, all: &Threads) -> Result<LargeRow> {
    let spec = &robowire_world::corpus::SCALE[0];
    let grid = robowire_world::corpus::generate(spec);
    let s = Scenario {
        agents: LARGE_AGENTS,
        policy: PolicyKind::Frontier,
        max_ticks: LARGE_TICKS,
        ..Scenario::default()
    };
    let (mut one, mut many, mut ticks) = (Vec::new(), Vec::new(), 0);
    for _ in 0..repeat {
        let r = engine::run(&s, grid.clone(), |_| {})?;
        ticks = r.outcome.ticks;
        one.push(rate(&r));
        many.push(rate(&engine::run_on(&s, grid.clone(), all, |_| {})?));
    }
    Ok(LargeRow {
        map: spec.name(),
        agents: LARGE_AGENTS,
        ticks,
        one_thread_ticks_per_s: median(one),
        all_cores_ticks_per_s: median(many),
        threads: all.count(),
    })
}

/// Least-squares slope of `y` over `x` (KiB per agent); `None` with fewer than two x.
pub fn slope(points: &[(f64, f64)]) -> Option<f64> {
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (points.len() >= 2 && sxx > 0.0).then(|| sxy / sxx)
}

/// The runtime table, the RSS slopes and the large row, as Markdown.
pub fn render(rows: &[Row], large: Option<&LargeRow>) -> String {
    let mut out = String::from("\n| workload | agents | processes (ticks/s) | in-process, 1 thread | in-process, all cores | bare barrier, iceoryx2 | bare barrier, sockets | ideal bound | full / ideal | full / bare | iceoryx2 / sockets | agent-steps/s in-process (all cores) | run ticks | peak RSS world / broker / agent (MiB) | agent at its end: anonymous / file-backed (MiB) |\n");
    out += "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|\n";
    let mib = |k: u64| k as f64 / 1024.0;
    for r in rows {
        out += &format!(
            "| {} | {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} % | {:.0} % | {:.2}× | {:.0} | {} | {:.1} / {:.1} / {:.1} | {:.1} / {:.1} |\n",
            r.workload.name(),
            r.agents,
            r.process_ticks_per_s,
            r.in_process_ticks_per_s,
            r.in_process_all_cores_ticks_per_s,
            r.barrier_ticks_per_s,
            r.socket_barrier_ticks_per_s,
            r.ideal_ticks_per_s,
            100.0 * r.full_over_ideal,
            100.0 * r.full_over_bare,
            r.iceoryx2_over_sockets,
            r.in_process_all_cores_ticks_per_s * r.agents as f64,
            r.run_ticks,
            mib(r.peak_rss_kib_world),
            mib(r.peak_rss_kib_broker),
            mib(r.peak_rss_kib_agent_max),
            mib(r.rss_anon_kib_agent_max),
            mib(r.rss_file_kib_agent_max),
        );
    }
    for w in [Workload::Frontier, Workload::Default] {
        let of = |f: fn(&Row) -> u64| -> Vec<(f64, f64)> {
            rows.iter()
                .filter(|r| r.workload == w)
                .map(|r| (r.agents as f64, f(r) as f64))
                .collect()
        };
        if let (Some(world), Some(broker)) = (
            slope(&of(|r| r.peak_rss_kib_world)),
            slope(&of(|r| r.peak_rss_kib_broker)),
        ) {
            out += &format!(
                "\nPeak RSS, {}: world grows {world:.0} KiB and broker {broker:.0} KiB per agent (least squares over the rows).\n",
                w.name()
            );
        }
    }
    if let Some(l) = large {
        out += &format!(
            "\nLarge, in-process: {} frontier robots without radio on {} ({} ticks): {:.0} ticks/s on 1 thread, {:.0} on {} ({:.0} agent-steps/s).\n",
            l.agents, l.map, l.ticks, l.one_thread_ticks_per_s, l.all_cores_ticks_per_s, l.threads,
            l.all_cores_ticks_per_s * l.agents as f64
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rep(process: f64, in_process: f64) -> Rep {
        Rep {
            process,
            in_process,
            all_cores: in_process,
            ticks: 10,
            procs: Vec::new(),
        }
    }

    /// A ratio pairs each repetition with the barriers measured just before it: a machine that
    /// sped up between repetitions does not set a slow minute's rate against a fast one's.
    #[test]
    fn a_rows_ratios_are_medians_of_each_repetitions_ratio() {
        let reps = [rep(100.0, 1e9), rep(290.0, 1e9), rep(310.0, 1e9)];
        let barriers = [(200.0, 100.0), (580.0, 290.0), (320.0, 400.0)];
        let r = row(Workload::Frontier, 8, &reps, &barriers);
        assert_eq!(r.process_ticks_per_s, 290.0);
        assert_eq!(r.barrier_ticks_per_s, 320.0);
        assert_eq!(r.full_over_ideal, 0.5, "0.5, 0.5 and 0.97; not 290 / 320");
        assert_eq!(r.full_over_bare, 0.5);
        assert_eq!(r.iceoryx2_over_sockets, 2.0, "2, 2 and 0.8");
        // Where cores × the one-thread rate is below the barrier, it is the bound.
        let cores = crate::summary::Machine::here().cores.max(1) as f64;
        let slow = [rep(10.0 * cores, 40.0)];
        let r = row(Workload::Frontier, 8, &slow, &[(1e9, 1.0)]);
        assert_eq!(r.ideal_ticks_per_s, 40.0 * cores);
        assert_eq!(r.full_over_ideal, 0.25);
    }

    #[test]
    fn the_rss_slope_is_the_least_squares_line() {
        // y = 100 + 1000 x exactly: slope 1000; with ±10 around it, sxy / sxx = 4980 / 5.
        assert_eq!(slope(&[(1.0, 1100.0), (3.0, 3100.0)]), Some(1000.0));
        let s = slope(&[(1.0, 1110.0), (2.0, 2090.0), (3.0, 3110.0), (4.0, 4090.0)]).unwrap();
        assert!((s - 996.0).abs() < 1e-9, "{s}");
        assert_eq!(slope(&[(8.0, 1.0)]), None);
        assert_eq!(slope(&[(8.0, 1.0), (8.0, 2.0)]), None);
    }
}
