//! `robowire bench`: measures, in one run on this machine, the full runtime's tick rate
//! (multi-process and in-process), the bare lockstep barrier over iceoryx2 and over Unix
//! sockets, the iceoryx2 event ping-pong round trip, and the peak RSS of each process kind.
//! Benchmarks report figures; nothing here asserts a speed.

mod barrier;
mod hosts;
mod pingpong;
mod runtime;
mod sharing;
mod sockets;

use anyhow::{bail, Context, Result};
use clap::Args;
use robowire_proto::ids::AgentId;
use robowire_proto::transport::Domain;
use serde::Serialize;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// `robowire bench`
#[derive(Args, Debug)]
pub struct BenchCmd {
    /// Agent counts to measure, comma-separated
    #[arg(long, default_value = "1,8,32,64,128", value_delimiter = ',',
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1024))]
    agents: Vec<usize>,
    /// Workloads of the runtime rows, comma-separated: frontier (the default floor without
    /// radio) and default (the embedded default scenario, at most 300 ticks)
    #[arg(long, default_value = "frontier,default", value_delimiter = ',', value_parser = runtime::Workload::parse)]
    workloads: Vec<runtime::Workload>,
    /// Leave out the large in-process row (256 robots on a 256 x 256 floor)
    #[arg(long)]
    no_large: bool,
    /// Leave out the row across hosts (8 agents, half behind a gateway over loopback TCP)
    #[arg(long)]
    no_hosts: bool,
    /// Ticks of each bare-barrier measurement
    #[arg(long, default_value_t = 5000, value_parser = clap::builder::RangedU64ValueParser::<u64>::new().range(1..))]
    barrier_ticks: u64,
    /// Round trips of each ping-pong measurement
    #[arg(long, default_value_t = 20000, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pingpong_iters: usize,
    /// Microseconds the world and the broker poll before they block, in the runtime rows and
    /// the iceoryx2 barrier (as `robowire run --spin-us`), 0..=100000
    #[arg(long, value_name = "US", default_value_t = robowire_proto::services::SPIN_US,
          value_parser = clap::value_parser!(u64).range(0..=100_000))]
    spin_us: u64,
    /// Repetitions of each measurement; the median is reported
    #[arg(long, default_value_t = 3, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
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
    /// Measure the row across hosts only
    #[arg(long, conflicts_with_all = ["only_sharing", "no_hosts"])]
    only_hosts: bool,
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
    #[arg(long, default_value_t = 0)]
    spin_us: u64,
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
        let spin = Duration::from_micros(self.spin_us);
        match self.role.as_str() {
            "barrier-world" => println!(
                "{}",
                barrier::world(&domain()?, self.agents, self.ticks, spin)?
            ),
            "barrier-broker" => barrier::broker(&domain()?, self.agents, spin)?,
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

use runtime::median;

fn barrier_rate(agents: usize, ticks: u64, spin_us: u64) -> Result<f64> {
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
    let mut broker = common("barrier-broker");
    broker.extend([s("--spin-us"), s(spin_us)]);
    let mut sides = vec![broker];
    for i in 0..agents {
        let mut a = common("barrier-agent");
        a.extend([s("--id"), s(i)]);
        sides.push(a);
    }
    let mut main = common("barrier-world");
    main.extend([s("--ticks"), s(ticks), s("--spin-us"), s(spin_us)]);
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

#[derive(Clone, Debug, Serialize)]
struct Report {
    machine: String,
    rows: Vec<runtime::Row>,
    large: Option<runtime::LargeRow>,
    hosts: Option<hosts::HostsRow>,
    pingpong_same_core_us: (f64, f64),
    pingpong_across_cores_us: (f64, f64),
    sharing: Vec<sharing::SharingRow>,
}

fn machine() -> String {
    let m = crate::summary::Machine::here();
    format!("{}, {} cores", m.cpu, m.cores)
}

impl BenchCmd {
    /// Runs every measurement and prints the table.
    pub fn execute(self) -> Result<std::process::ExitCode> {
        let machine = machine();
        eprintln!(
            "robowire bench on {machine}; median of {} repetitions",
            self.repeat
        );
        let only = self.only_sharing || self.only_hosts;
        // The floors first: a bad --sharing-maps is told before minutes of measuring.
        let floors = self.sharing_floors()?;
        let (rows, large) = if only {
            (Vec::new(), None)
        } else {
            self.runtime_rows()?
        };
        let mut same = Vec::new();
        let mut across = Vec::new();
        for _ in 0..if only { 0 } else { self.repeat } {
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
        let sharing = match floors {
            Some(floors) => sharing::measure(&floors, self.repeat)?,
            None => Vec::new(),
        };
        let hosts = (!self.only_sharing && !self.no_hosts)
            .then(|| hosts::row(self.repeat))
            .transpose()?;
        let report = Report {
            machine,
            rows,
            large,
            hosts,
            pingpong_same_core_us: pick(same),
            pingpong_across_cores_us: pick(across),
            sharing,
        };
        print!("{}", render(&report));
        if let Some(p) = &self.json {
            robowire_proto::files::write_atomic(p, serde_json::to_string_pretty(&report)? + "\n")
                .with_context(|| format!("--json {}", p.display()))?;
        }
        Ok(std::process::ExitCode::SUCCESS)
    }

    /// The floors of the sharing rows (`--sharing-maps`), each checked; none with
    /// `--only-hosts`, or when the default `maps/corpus` is not here.
    fn sharing_floors(&self) -> Result<Option<Vec<PathBuf>>> {
        let default_maps = [PathBuf::from("maps/corpus")];
        if self.only_hosts {
            return Ok(None);
        }
        if self.sharing_maps == default_maps && !default_maps[0].is_dir() {
            eprintln!("  sharing: no maps/corpus here, skipped (give --sharing-maps)");
            return Ok(None);
        }
        Ok(Some(crate::cmd::floors::expand(&self.sharing_maps)?))
    }

    /// Per agent count, `repeat` repetitions of the barriers and every workload back to back,
    /// a row per workload from them; then the large row.
    fn runtime_rows(&self) -> Result<(Vec<runtime::Row>, Option<runtime::LargeRow>)> {
        let all = crate::engine::Threads::new(0)?;
        let mut rows = Vec::new();
        for &n in &self.agents {
            // Each repetition: the barriers, then every workload, back to back.
            let mut barriers = Vec::new();
            let mut reps = vec![Vec::new(); self.workloads.len()];
            for _ in 0..self.repeat {
                barriers.push((
                    barrier_rate(n, self.barrier_ticks, self.spin_us)?,
                    socket_rate(n, self.barrier_ticks)?,
                ));
                for (k, &w) in self.workloads.iter().enumerate() {
                    reps[k].push(runtime::rep(w, n, &all, self.spin_us)?);
                }
            }
            for (k, &w) in self.workloads.iter().enumerate() {
                rows.push(runtime::row(w, n, &reps[k], &barriers));
                eprintln!("  N = {n}, {}: done", w.name());
            }
        }
        let large = (!self.no_large)
            .then(|| runtime::large(self.repeat, &all))
            .transpose()?;
        Ok((rows, large))
    }
}

fn render(r: &Report) -> String {
    let mut out = format!("machine: {}\n", r.machine);
    if r.rows.is_empty() {
        if let Some(h) = &r.hosts {
            out += &hosts::render(h);
        }
    } else {
        out += &runtime::render(&r.rows, r.large.as_ref());
        if let Some(h) = &r.hosts {
            out += &hosts::render(h);
        }
        out += &format!(
            "\niceoryx2 event ping-pong round trip (median / p99): same core {:.1} / {:.1} µs, across cores {:.1} / {:.1} µs\n",
            r.pingpong_same_core_us.0, r.pingpong_same_core_us.1, r.pingpong_across_cores_us.0, r.pingpong_across_cores_us.1
        );
    }
    if !r.sharing.is_empty() {
        out += &sharing::render(&r.sharing);
    }
    out
}
