//! `robowire run`: one experiment, with its run folder.

use crate::engine;
use crate::launcher::{self, Launch};
use crate::logging;
use crate::scenario_args::ScenarioArgs;
use crate::summary::Summary;
use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use robowire_proto::map::Grid;
use robowire_proto::scenario::Scenario;
use robowire_proto::transport::Domain;
use robowire_world::result::WorldResult;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// `robowire run`
#[derive(Args, Debug)]
pub struct RunCmd {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Run folder; an earlier run's logs and results in it are replaced [default:
    /// runs/<UTC time>-<seed>]
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// iceoryx2 domain of the run's processes [default: a fresh unique name]
    #[arg(long)]
    domain: Option<String>,
    /// Run the same cores in this one process (no iceoryx2), for sweeps and tests
    #[arg(long)]
    in_process: bool,
    /// With --in-process: threads that step the agents, 0 = one per core (the trace is the
    /// same with any number)
    #[arg(long, default_value_t = 0, requires = "in_process")]
    threads: usize,
    /// Fault injection: the process SIGKILLs itself on reaching TICK, before its part of it,
    /// so the same faults give the same run (repeatable), e.g. agent-3@200 or broker@500; @0
    /// kills it during start-up
    #[arg(long, value_name = "NAME@TICK", value_parser = parse_kill)]
    kill: Vec<(String, u64)>,
    /// Fault injection: the agent stands still for MS milliseconds on reaching TICK, before
    /// stepping it, as if stopped and resumed (repeatable), e.g. agent-2@100:1000
    #[arg(long, value_name = "NAME@TICK:MS", value_parser = parse_pause)]
    pause: Vec<(String, (u64, u64))>,
    /// Restart policy for agents and the broker: `never`, or `on-failure[:N]` (N restarts per
    /// process at most, default 3): a process that dies during the run is started again after a
    /// backoff, an agent resuming from its checkpoint (written every 50 ticks)
    #[arg(long, value_name = "POLICY", default_value = "never", value_parser = parse_restart)]
    restart: RestartPolicy,
    /// Microseconds the world and the broker poll for a tick's answers, yielding the CPU,
    /// before they block (0: block at once), 0..=100000
    #[arg(long, value_name = "US", default_value_t = robowire_proto::services::SPIN_US,
          value_parser = clap::value_parser!(u64).range(0..=100_000))]
    spin_us: u64,
    /// Seconds the world waits for every process to join, 1..=3600
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=3600))]
    startup_timeout_s: u64,
    /// Print only the summary (no progress)
    #[arg(long, short)]
    quiet: bool,
    #[command(flatten)]
    remote: launcher::RemoteArgs,
    /// Do not record run.mcap (the Foxglove / Rerun recording)
    #[arg(long)]
    no_record: bool,
    /// Ticks between two recorded grids in run.mcap (the floor, each robot's believed map)
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    record_every: u64,
}

fn parse_pause(s: &str) -> Result<(String, (u64, u64)), String> {
    let (name, rest) = s
        .split_once('@')
        .ok_or_else(|| format!("`{s}`: expected agent-<id>@TICK:MS, e.g. agent-2@100:1000"))?;
    if robowire_proto::services::agent_of_node(name).is_none() {
        return Err(format!(
            "`{s}`: `{name}` is not `agent-<id>` (only agents pause)"
        ));
    }
    Ok((name.to_string(), super::nodes::parse_pause(rest)?))
}

fn parse_kill(s: &str) -> Result<(String, u64), String> {
    let (name, t) = s
        .split_once('@')
        .ok_or_else(|| format!("`{s}`: expected NAME@TICK, e.g. agent-3@200 or broker@500"))?;
    let ok = name == "broker" || robowire_proto::services::agent_of_node(name).is_some();
    if !ok {
        return Err(format!(
            "`{s}`: `{name}` is neither `broker` nor `agent-<id>`"
        ));
    }
    let t = t
        .parse()
        .map_err(|_| format!("`{s}`: `{t}` is not a tick"))?;
    Ok((name.to_string(), t))
}

/// What the user sees while a run goes: a progress bar on a terminal, else a plain line per
/// second (nothing with `--quiet`).
struct Console {
    bar: Option<ProgressBar>,
    last_line: Instant,
    quiet: bool,
}

impl Console {
    fn new(quiet: bool, max_ticks: u64) -> Console {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = ProgressBar::new(max_ticks);
            b.set_style(
                ProgressStyle::with_template("{spinner} [{elapsed_precise}] tick {pos} {msg}")
                    .expect("valid template"),
            );
            b
        });
        Console {
            bar,
            last_line: Instant::now(),
            quiet,
        }
    }

    fn update(&mut self, tick: u64, coverage: f64, live: u64) {
        if let Some(b) = &self.bar {
            b.set_position(tick);
            b.set_message(format!(
                "coverage {:.1} %  live agents {live}",
                100.0 * coverage
            ));
        } else if !self.quiet && self.last_line.elapsed() >= Duration::from_secs(1) {
            self.last_line = Instant::now();
            eprintln!(
                "tick {tick}  coverage {:.1} %  live agents {live}",
                100.0 * coverage
            );
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl RunCmd {
    /// Runs the experiment.
    pub fn execute(self) -> Result<ExitCode> {
        let (s, grid) = self.scenario.resolve()?;
        let names = self
            .kill
            .iter()
            .map(|k| &k.0)
            .chain(self.pause.iter().map(|p| &p.0));
        for name in names {
            if let Some(a) =
                robowire_proto::services::agent_of_node(name).filter(|a| a.0 >= s.agents)
            {
                bail!(
                    "--kill/--pause {name}@..: there is no agent {a} among {} agents",
                    s.agents
                );
            }
        }
        if self.in_process && self.remote.remote_agents > 0 {
            bail!(
                "--remote-agents runs agents as processes on another host; not with --in-process"
            );
        }
        let run_dir = self.prepare_run_dir(&s)?;
        logging::init(Some(&run_dir.join("launcher.jsonl")), "info")?;
        let stop = Arc::new(AtomicBool::new(false));
        signal_hook::flag::register(signal_hook::consts::SIGINT, stop.clone())?;
        signal_hook::flag::register(signal_hook::consts::SIGTERM, stop.clone())?;
        let mut console = Console::new(self.quiet, s.max_ticks);
        let (result, engine_name): (WorldResult, &str) = if self.in_process {
            let mut last = Instant::now();
            let threads = engine::Threads::new(self.threads).context("--threads")?;
            tracing::info!(threads = threads.count(), "in_process_engine");
            let mut rec = self.recording(&run_dir, &grid, &s);
            let f = engine::run_finished(
                &s,
                grid,
                &threads,
                |rep| {
                    if last.elapsed() >= Duration::from_millis(100) || rep.end.is_some() {
                        last = Instant::now();
                        console.update(rep.tick.0, rep.coverage, s.agents as u64);
                    }
                },
                rec.as_mut(),
            )?;
            super::run_files::write_in_process(&run_dir, &f, rec)?;
            (f.result, "in-process")
        } else {
            match self.as_processes(&s, &grid, &run_dir, &stop, &mut console)? {
                Some(r) => (r, "process"),
                None => {
                    console.finish();
                    eprintln!(
                        "interrupted: children stopped, shared memory removed; run folder {}",
                        run_dir.display()
                    );
                    return Ok(ExitCode::from(130));
                }
            }
        };
        console.finish();
        let summary = Summary::new(&s, &result, result.wall_seconds, engine_name)
            .with_provenance(super::experiment::command_line());
        super::run_files::write_summary(&run_dir, &summary)?;
        if stop.load(Ordering::Relaxed) {
            return Ok(ExitCode::from(130));
        }
        super::run_files::present(&run_dir, &summary, !self.no_record)
    }

    /// The in-process recording into `run.mcap`, unless `--no-record`; one that cannot be
    /// created is a warning (the run goes on without it).
    fn recording(
        &self,
        run_dir: &Path,
        grid: &Grid,
        s: &robowire_proto::scenario::Scenario,
    ) -> Option<crate::record::roles::InProcess> {
        if self.no_record {
            return None;
        }
        let path = run_dir.join("run.mcap");
        crate::record::roles::InProcess::create(&path, self.record_every, grid, s)
            .map_err(|e| eprintln!("warning: no recording: {e:#}"))
            .ok()
    }

    /// Creates the run folder (removing an earlier run's files, and saying so) and writes the
    /// resolved scenario into it.
    fn prepare_run_dir(&self, s: &Scenario) -> Result<PathBuf> {
        let run_dir = self
            .out
            .clone()
            .unwrap_or_else(|| launcher::default_run_dir(s.seed));
        std::fs::create_dir_all(&run_dir).with_context(|| {
            format!("--out {}: cannot create the run folder", run_dir.display())
        })?;
        let removed = launcher::clear_run_files(&run_dir)?;
        if removed > 0 && !self.quiet {
            eprintln!(
                "--out {}: replacing the {removed} files of an earlier run",
                run_dir.display()
            );
        }
        robowire_proto::files::write_atomic(run_dir.join("scenario.toml"), s.to_toml())
            .with_context(|| format!("cannot write {}", run_dir.join("scenario.toml").display()))?;
        Ok(run_dir)
    }

    /// The run as processes: launched and supervised, then the world's result completed with
    /// the offsets from the agents' logs and the learning evaluation from their sample files.
    /// `None` when interrupted.
    fn as_processes(
        &self,
        s: &Scenario,
        grid: &Grid,
        run_dir: &Path,
        stop: &Arc<AtomicBool>,
        console: &mut Console,
    ) -> Result<Option<WorldResult>> {
        let domain_name = self
            .domain
            .clone()
            .unwrap_or_else(|| Domain::unique_name("run"));
        let domain =
            Domain::new(&domain_name).with_context(|| format!("--domain {domain_name}"))?;
        let finished = launcher::launch(
            &Launch {
                run_dir,
                domain,
                agents: s.agents,
                kill: self.kill.clone(),
                pause: self.pause.clone(),
                stop: stop.clone(),
                startup_timeout_s: self.startup_timeout_s,
                record_every: (!self.no_record).then_some(self.record_every),
                restart: self.restart.0,
                remote: self.remote.check(s.agents, &domain_name)?.map(|mut r| {
                    r.measure = s.net_latency_ms.is_none();
                    r
                }),
                world_log: None,
                spin_us: self.spin_us,
            },
            |p| console.update(p.tick, p.coverage, p.live),
        )?;
        if finished.interrupted {
            return Ok(None);
        }
        super::run_files::complete(run_dir, s, grid, !self.no_record).map(Some)
    }
}

/// `--restart`: the most restarts per process (`None`: never).
#[derive(Clone, Copy, Debug)]
pub struct RestartPolicy(pub Option<u32>);

/// `never` or `on-failure[:N]`.
fn parse_restart(s: &str) -> Result<RestartPolicy, String> {
    match s.split_once(':') {
        None if s == "never" => Ok(RestartPolicy(None)),
        None if s == "on-failure" => Ok(RestartPolicy(Some(3))),
        Some(("on-failure", n)) => match n.parse::<u32>() {
            Ok(n) if (1..=100).contains(&n) => Ok(RestartPolicy(Some(n))),
            _ => Err(format!("`{s}`: N must be within 1..=100")),
        },
        _ => Err(format!("`{s}`: expected never or on-failure[:N]")),
    }
}
