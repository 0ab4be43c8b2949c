//! `robowire bench`: measures, in one run on this machine, the full runtime's tick rate
//! (multi-process and in-process), the bare lockstep barrier over iceoryx2 and over Unix
//! sockets, the iceoryx2 event ping-pong round trip, and the peak RSS of each process kind.
//! Benchmarks report figures; nothing here asserts a speed.

mod barrier;
mod pingpong;
mod sharing;
mod sockets;

use crate::engine;
use crate::launcher::{self, Launch, ProcessRecord};
use anyhow::{bail, Context, Result};
use clap::Args;
use robowire_proto::ids::AgentId;
use robowire_proto::map::Grid;
use robowire_proto::scenario::Scenario;
use robowire_proto::transport::Domain;
use robowire_world::result::WorldResult;
use serde::Serialize;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

/// `robowire bench`
#[derive(Args, Debug)]
pub struct BenchCmd {
    /// Agent counts to measure, comma-separated
    #[arg(long, default_value = "1,8,32", value_delimiter = ',')]
    agents: Vec<usize>,
    /// Ticks of each bare-barrier measurement
    #[arg(long, default_value_t = 5000)]
    barrier_ticks: u64,
    /// Round trips of each ping-pong measurement
    #[arg(long, default_value_t = 20000)]
    pingpong_iters: usize,
    /// Repetitions of each measurement; the median is reported
    #[arg(long, default_value_t = 3)]
    repeat: usize,
    /// Also write the figures as JSON to this file
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Floors of the sharing table (.map files or folders of them, comma-separated); skipped
    /// when the default folder is not there
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "maps/corpus",
        value_name = "FILE|DIR"
    )]
    sharing_maps: Vec<PathBuf>,
    /// Measure the sharing table only
    #[arg(long)]
    only_sharing: bool,
}

/// `robowire bench-node`: one side of a benchmark (started by `robowire bench`).
#[derive(Args, Debug)]
pub struct BenchNodeCmd {
    /// barrier-world | barrier-broker | barrier-agent | socket-world | socket-broker |
    /// socket-agent | ping | pong
    role: String,
    #[arg(long, default_value = "")]
    domain: String,
    #[arg(long, default_value_t = 1)]
    agents: usize,
    #[arg(long, default_value_t = 1000)]
    ticks: u64,
    #[arg(long, default_value_t = 0)]
    id: u16,
    #[arg(long)]
    dir: Option<PathBuf>,
    #[arg(long)]
    cpu: Option<usize>,
    #[arg(long, default_value_t = 10000)]
    iters: usize,
}

impl BenchNodeCmd {
    /// Runs one side.
    pub fn execute(self) -> Result<std::process::ExitCode> {
        if let Some(cpu) = self.cpu {
            pingpong::pin(cpu)?;
        }
        let domain =
            || Domain::new(&self.domain).with_context(|| format!("--domain {}", self.domain));
        let dir = || self.dir.clone().context("--dir is needed");
        match self.role.as_str() {
            "barrier-world" => println!("{}", barrier::world(&domain()?, self.agents, self.ticks)?),
            "barrier-broker" => barrier::broker(&domain()?, self.agents)?,
            "barrier-agent" => barrier::agent(&domain()?, self.agents, AgentId(self.id))?,
            "socket-world" => println!("{}", sockets::world(&dir()?, self.agents, self.ticks)?),
            "socket-broker" => sockets::broker(&dir()?, self.agents)?,
            "socket-agent" => sockets::agent(&dir()?, AgentId(self.id))?,
            "ping" => {
                let (median, p99) = pingpong::side_a(&domain()?, self.iters)?;
                println!("{median} {p99}");
            }
            "pong" => pingpong::side_b(&domain()?, Duration::from_secs(2))?,
            other => bail!("unknown bench role `{other}`"),
        }
        Ok(std::process::ExitCode::SUCCESS)
    }
}

struct Kids(Vec<Child>);

impl Drop for Kids {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn node(args: &[String]) -> Result<Child> {
    Command::new(std::env::current_exe()?)
        .arg("bench-node")
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .context("cannot start a bench node")
}

fn s(v: impl ToString) -> String {
    v.to_string()
}

/// Runs side processes, then the measuring one; returns what it printed.
fn measure(sides: Vec<Vec<String>>, main: Vec<String>) -> Result<String> {
    let mut kids = Kids(Vec::new());
    for a in sides {
        kids.0.push(node(&a)?);
    }
    let out = node(&main)?.wait_with_output()?;
    if !out.status.success() {
        bail!("bench node {main:?} failed");
    }
    for c in &mut kids.0 {
        let _ = c.wait();
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn barrier_rate(agents: usize, ticks: u64) -> Result<f64> {
    let d = Domain::new(&Domain::unique_name("bar"))?;
    let common = |role: &str| {
        vec![
            s(role),
            s("--domain"),
            s(d.name()),
            s("--agents"),
            s(agents),
        ]
    };
    let mut sides = vec![common("barrier-broker")];
    for i in 0..agents {
        let mut a = common("barrier-agent");
        a.extend([s("--id"), s(i)]);
        sides.push(a);
    }
    let mut main = common("barrier-world");
    main.extend([s("--ticks"), s(ticks)]);
    let r = measure(sides, main);
    let _ = d.remove_leftovers();
    Ok(r?.parse()?)
}

fn socket_rate(agents: usize, ticks: u64) -> Result<f64> {
    let dir = std::env::temp_dir().join(format!("robowire-sock-{}", Domain::unique_name("s")));
    std::fs::create_dir_all(&dir)?;
    let common = |role: &str| {
        vec![
            s(role),
            s("--dir"),
            dir.display().to_string(),
            s("--agents"),
            s(agents),
        ]
    };
    let mut main = common("socket-world");
    main.extend([s("--ticks"), s(ticks)]);
    // The world binds first; the others retry until it is there.
    let mut kids = Kids(vec![node(&main)?]);
    std::thread::sleep(Duration::from_millis(50));
    let mut sides = Kids(Vec::new());
    sides.0.push(node(&common("socket-broker"))?);
    for i in 0..agents {
        let mut a = common("socket-agent");
        a.extend([s("--id"), s(i)]);
        sides.0.push(node(&a)?);
    }
    let out = kids.0.remove(0).wait_with_output()?;
    for c in &mut sides.0 {
        let _ = c.wait();
    }
    let _ = std::fs::remove_dir_all(&dir);
    if !out.status.success() {
        bail!("socket barrier failed");
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().parse()?)
}

fn pingpong_rtt(cpu_a: usize, cpu_b: usize, iters: usize) -> Result<(f64, f64)> {
    let d = Domain::new(&Domain::unique_name("png"))?;
    let side = |role: &str, cpu: usize| {
        vec![
            s(role),
            s("--domain"),
            s(d.name()),
            s("--cpu"),
            s(cpu),
            s("--iters"),
            s(iters),
        ]
    };
    let r = measure(vec![side("pong", cpu_b)], side("ping", cpu_a));
    let _ = d.remove_leftovers();
    let r = r?;
    let mut it = r.split_whitespace().map(|x| x.parse::<f64>());
    Ok((
        it.next().context("no median")??,
        it.next().context("no p99")??,
    ))
}

/// The figures of one agent count.
#[derive(Clone, Debug, Serialize)]
struct Row {
    agents: usize,
    process_ticks_per_s: f64,
    in_process_ticks_per_s: f64,
    barrier_ticks_per_s: f64,
    socket_barrier_ticks_per_s: f64,
    run_ticks: u64,
    peak_rss_kib_world: u64,
    peak_rss_kib_broker: u64,
    peak_rss_kib_agent_max: u64,
}

#[derive(Clone, Debug, Serialize)]
struct Report {
    machine: String,
    rows: Vec<Row>,
    pingpong_same_core_us: (f64, f64),
    pingpong_across_cores_us: (f64, f64),
    sharing: Vec<sharing::SharingRow>,
}

fn full_runtime(agents: usize) -> Result<(f64, f64, u64, Vec<ProcessRecord>)> {
    // The reference workload: `frontier` on the default floor (independent of the
    // default policy, so figures stay comparable when the default changes).
    let scenario = Scenario {
        agents: agents as u16,
        policy: robowire_proto::scenario::PolicyKind::Frontier,
        ..Scenario::default()
    };
    let dir = std::env::temp_dir().join(format!("robowire-bench-{}", Domain::unique_name("rt")));
    std::fs::create_dir_all(&dir)?;
    std::fs::write(dir.join("scenario.toml"), scenario.to_toml())?;
    let finished = launcher::launch(
        &Launch {
            run_dir: &dir,
            domain: Domain::new(&Domain::unique_name("bnc"))?,
            agents: agents as u16,
            kill: Vec::new(),
            stop: Arc::new(AtomicBool::new(false)),
            startup_timeout_s: 60,
        },
        |_| {},
    )?;
    if !finished.world_ok {
        bail!("the benchmark run failed");
    }
    let r: WorldResult =
        serde_json::from_str(&std::fs::read_to_string(dir.join("world.result.json"))?)?;
    let procs: Vec<ProcessRecord> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("processes.json"))?)?;
    let process_rate = r.outcome.ticks as f64 / r.wall_seconds;
    let ip = engine::run(&scenario, Grid::default_floor(), |_| {})?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok((
        process_rate,
        ip.outcome.ticks as f64 / ip.wall_seconds,
        r.outcome.ticks,
        procs,
    ))
}

fn machine() -> String {
    let m = crate::summary::Machine::here();
    format!("{}, {} cores", m.cpu, m.cores)
}

fn rss_of(procs: &[ProcessRecord], pred: impl Fn(&str) -> bool) -> u64 {
    procs
        .iter()
        .filter(|p| pred(&p.name))
        .map(|p| p.peak_rss_kib)
        .max()
        .unwrap_or(0)
}

impl BenchCmd {
    /// Runs every measurement and prints the table.
    pub fn execute(self) -> Result<std::process::ExitCode> {
        let machine = machine();
        eprintln!(
            "robowire bench on {machine}; median of {} repetitions",
            self.repeat
        );
        let mut rows = Vec::new();
        let agents: &[usize] = if self.only_sharing {
            &[][..]
        } else {
            &self.agents[..]
        };
        for &n in agents {
            rows.push(self.runtime_row(n)?);
            eprintln!("  N = {n}: done");
        }
        let mut same = Vec::new();
        let mut across = Vec::new();
        for _ in 0..if self.only_sharing { 0 } else { self.repeat } {
            same.push(pingpong_rtt(0, 0, self.pingpong_iters)?);
            across.push(pingpong_rtt(0, 1, self.pingpong_iters)?);
        }
        let pick = |v: Vec<(f64, f64)>| {
            if v.is_empty() {
                return (0.0, 0.0);
            }
            (
                median(v.iter().map(|x| x.0).collect()),
                median(v.iter().map(|x| x.1).collect()),
            )
        };
        let default_maps = [PathBuf::from("maps/corpus")];
        let sharing = if self.sharing_maps == default_maps && !default_maps[0].is_dir() {
            eprintln!("  sharing: no maps/corpus here, skipped (give --sharing-maps)");
            Vec::new()
        } else {
            sharing::measure(
                &crate::cmd::floors::expand(&self.sharing_maps)?,
                self.repeat,
            )?
        };
        let report = Report {
            machine,
            rows,
            pingpong_same_core_us: pick(same),
            pingpong_across_cores_us: pick(across),
            sharing,
        };
        print!("{}", render(&report));
        if let Some(p) = &self.json {
            std::fs::write(p, serde_json::to_string_pretty(&report)? + "\n")
                .with_context(|| format!("--json {}", p.display()))?;
        }
        Ok(std::process::ExitCode::SUCCESS)
    }

    /// The runtime row of `n` agents: each measurement `--repeat` times, medians.
    fn runtime_row(&self, n: usize) -> Result<Row> {
        let mut pr = Vec::new();
        let mut ir = Vec::new();
        let mut br = Vec::new();
        let mut sr = Vec::new();
        let mut ticks = 0;
        let mut procs = Vec::new();
        for _ in 0..self.repeat {
            let (p, i, t, ps) = full_runtime(n)?;
            pr.push(p);
            ir.push(i);
            ticks = t;
            procs = ps;
            br.push(barrier_rate(n, self.barrier_ticks)?);
            sr.push(socket_rate(n, self.barrier_ticks)?);
        }
        Ok(Row {
            agents: n,
            process_ticks_per_s: median(pr),
            in_process_ticks_per_s: median(ir),
            barrier_ticks_per_s: median(br),
            socket_barrier_ticks_per_s: median(sr),
            run_ticks: ticks,
            peak_rss_kib_world: rss_of(&procs, |n| n == "world"),
            peak_rss_kib_broker: rss_of(&procs, |n| n == "broker"),
            peak_rss_kib_agent_max: rss_of(&procs, |n| n.starts_with("agent-")),
        })
    }
}

fn render_runtime(r: &Report) -> String {
    let mut out = String::from("\n");
    out += "| agents | full runtime, processes (ticks/s) | full runtime, in-process (ticks/s) | bare barrier, iceoryx2 (ticks/s) | bare barrier, Unix sockets (ticks/s) | full / bare | iceoryx2 / sockets | run length (ticks) | peak RSS world / broker / agent (MiB) |\n";
    out += "|---:|---:|---:|---:|---:|---:|---:|---:|---|\n";
    for row in &r.rows {
        out += &format!(
            "| {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} % | {:.2}× | {} | {:.1} / {:.1} / {:.1} |\n",
            row.agents,
            row.process_ticks_per_s,
            row.in_process_ticks_per_s,
            row.barrier_ticks_per_s,
            row.socket_barrier_ticks_per_s,
            100.0 * row.process_ticks_per_s / row.barrier_ticks_per_s,
            row.barrier_ticks_per_s / row.socket_barrier_ticks_per_s,
            row.run_ticks,
            row.peak_rss_kib_world as f64 / 1024.0,
            row.peak_rss_kib_broker as f64 / 1024.0,
            row.peak_rss_kib_agent_max as f64 / 1024.0,
        );
    }
    out += &format!(
        "\niceoryx2 event ping-pong round trip (median / p99): same core {:.1} / {:.1} µs, across cores {:.1} / {:.1} µs\n",
        r.pingpong_same_core_us.0, r.pingpong_same_core_us.1, r.pingpong_across_cores_us.0, r.pingpong_across_cores_us.1
    );
    out
}

fn render(r: &Report) -> String {
    let mut out = format!("machine: {}\n", r.machine);
    if !r.rows.is_empty() {
        out += &render_runtime(r);
    }
    if !r.sharing.is_empty() {
        out += &sharing::render(&r.sharing);
    }
    out
}
