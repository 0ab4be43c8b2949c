//! `robowire world | broker | agent`: the process entry points.

use crate::logging;
use crate::scenario_args::ScenarioArgs;
use anyhow::{Context, Result};
use clap::Args;
use robowire_agent::node::{self as agent_node, AgentNodeConfig};
use robowire_broker::node::{self as broker_node, BrokerNodeConfig};
use robowire_proto::fault::{Fault, FaultAt};
use robowire_proto::ids::AgentId;
use robowire_proto::services::wake_peers;
use robowire_proto::transport::Domain;
use robowire_world::node::{self as world_node, WorldNodeConfig};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Flags every process shares.
#[derive(Args, Debug, Clone)]
pub struct ProcessArgs {
    /// iceoryx2 domain: processes of one run share it, different runs never see each other
    #[arg(long)]
    pub domain: String,
    /// Write the JSON-lines tracing log here [default: readable lines on stderr]
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// With `--fl fedavg`, a key file (64 hex digits, mode 0600): the broker's is the run's
    /// master key (`fl.key` in the run folder), an agent's its own MAC key (`fl-agent-<id>.key`);
    /// `robowire run` writes both
    #[arg(long, value_name = "FILE")]
    pub fl_key: Option<PathBuf>,
    /// A run folder for processes started by hand: the log, the recording's part and the
    /// process's result files go there under the names `robowire run` uses (explicit flags
    /// win), and `robowire collect DIR` completes it with summary.json, run.mcap and the report
    #[arg(long, value_name = "DIR")]
    pub run_dir: Option<PathBuf>,
    /// Record this process's part of the run (MCAP) here; `robowire run` merges the parts
    /// into run.mcap
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Ticks between two recorded grids (floor, believed maps)
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub record_every: u64,
    /// Seconds to wait at start-up: the world for every agent and the broker to say hello,
    /// an agent or the broker for a world to take it into a run; then it gives up, saying why
    #[arg(long, value_name = "S", default_value_t = 30,
          value_parser = clap::value_parser!(u64).range(1..=3600))]
    pub startup_timeout_s: u64,
    /// Microseconds the world and the broker poll for a tick's answers, yielding the CPU,
    /// before they block (0: block at once), 0..=100000
    #[arg(long, value_name = "US", default_value_t = robowire_proto::services::SPIN_US,
          value_parser = clap::value_parser!(u64).range(0..=100_000))]
    pub spin_us: u64,
    #[command(flatten)]
    pub scenario: ScenarioArgs,
}

/// Closes a process's recording; a failed one is logged, never the run's failure (the
/// launcher reports the part as broken when it merges).
fn close_recording(sink: crate::record::Sink) {
    if let Err(e) = sink.finish() {
        tracing::warn!(error = %format!("{e:#}"), "recording_failed");
    }
}

impl ProcessArgs {
    /// `explicit`, else `file` in the run folder, if there is one.
    fn file(&self, explicit: &Option<PathBuf>, file: &str) -> Option<PathBuf> {
        explicit
            .clone()
            .or_else(|| self.run_dir.as_ref().map(|d| d.join(file)))
    }

    /// Where this process (`world`, `broker`, `agent-<i>`) records its part.
    fn record_file(&self, name: &str) -> Option<PathBuf> {
        self.record.clone().or_else(|| {
            self.run_dir
                .as_ref()
                .map(|d| crate::launcher::part_file(d, name))
        })
    }

    fn setup(
        &self,
        name: &str,
    ) -> Result<(
        robowire_proto::scenario::Scenario,
        robowire_proto::map::Grid,
        Domain,
    )> {
        if let Some(dir) = &self.run_dir {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("--run-dir {}: cannot create it", dir.display()))?;
        }
        logging::init(
            self.file(&self.log, &format!("{name}.jsonl")).as_deref(),
            "info",
        )?;
        let (s, grid) = self.scenario.resolve()?;
        let domain =
            Domain::new(&self.domain).with_context(|| format!("--domain {}", self.domain))?;
        Ok((s, grid, domain))
    }

    /// The MAC key: from `--fl-key`, required with `fedavg`, else all zeros (unused).
    fn key(&self, s: &robowire_proto::scenario::Scenario) -> Result<[u8; 32]> {
        match &self.fl_key {
            Some(p) => crate::fl::read_key(p, "--fl-key"),
            None if s.fl.mode == robowire_proto::scenario::FlMode::Fedavg => anyhow::bail!(
                "--fl fedavg needs --fl-key FILE, the run's key shared by the broker and the agents"
            ),
            None => Ok([0; 32]),
        }
    }
}

/// `robowire world`
#[derive(Args, Debug)]
pub struct WorldCmd {
    #[command(flatten)]
    common: ProcessArgs,
    /// Write the world's result (JSON) here [default: print it on stdout]
    #[arg(long, value_name = "FILE")]
    result: Option<PathBuf>,
    /// Write the per-tick time series (CSV) here
    #[arg(long, value_name = "FILE")]
    timeseries: Option<PathBuf>,
    /// Write every robot's true cell after every tick (CSV) here
    #[arg(long, value_name = "FILE")]
    paths: Option<PathBuf>,
    /// Print a JSON progress line on stdout every this many ms (0: never)
    #[arg(long, default_value_t = 0)]
    progress_ms: u64,
    /// Run without a broker: no medium, no radio, no learning over it (without this flag a
    /// world whose broker never says hello fails at the end of its start-up timeout)
    #[arg(long)]
    without_broker: bool,
}

impl WorldCmd {
    /// Runs the world process.
    pub fn execute(self) -> Result<ExitCode> {
        let (scenario, grid, domain) = self.common.setup("world")?;
        let parent = parent_pid();
        if let Some(dir) = &self.common.run_dir {
            let path = dir.join("scenario.toml");
            robowire_proto::files::write_atomic(&path, scenario.to_toml())
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        let cfg = WorldNodeConfig {
            scenario,
            domain,
            grid,
            startup_timeout: Duration::from_secs(self.common.startup_timeout_s),
            without_broker: self.without_broker,
            progress_every: (self.progress_ms > 0).then(|| Duration::from_millis(self.progress_ms)),
            spin: Duration::from_micros(self.common.spin_us),
        };
        let mut sink = crate::record::Sink::open(self.common.record_file("world").as_deref())?;
        let on = sink.is_on();
        let part = crate::record::roles::WorldPart {
            every: self.common.record_every,
        };
        let mut watch = |w: &robowire_world::sim::World,
                         row: Option<&robowire_world::timeseries::Row>| {
            sink.with(|rec| part.tick(rec, w, row));
        };
        let result = world_node::serve(&cfg, on.then_some(&mut watch as &mut world_node::Watch));
        close_recording(sink);
        clean_if_orphaned(&cfg.domain, parent);
        crate::logging::log_done();
        let result = result?;
        if let Some(path) = &self.common.file(&self.timeseries, "timeseries.csv") {
            robowire_proto::files::write_atomic(path, result.timeseries.to_csv())
                .with_context(|| format!("--timeseries {}", path.display()))?;
        }
        if let Some(path) = &self.common.file(&self.paths, "paths.csv") {
            robowire_proto::files::write_atomic(path, result.paths.to_csv())
                .with_context(|| format!("--paths {}", path.display()))?;
        }
        let json = serde_json::to_string_pretty(&result)?;
        match &self.common.file(&self.result, "world.result.json") {
            Some(path) => robowire_proto::files::write_atomic(path, json)
                .with_context(|| format!("--result {}", path.display()))?,
            None => println!("{json}"),
        }
        Ok(ExitCode::SUCCESS)
    }
}

/// This process's parent now.
fn parent_pid() -> i32 {
    // SAFETY: getppid(2) cannot fail.
    unsafe { libc::getppid() }
}

/// A process whose launcher died (its parent is no longer `parent`: the kernel's
/// `PR_SET_PDEATHSIG` stopped it) cleans the domain once the last process of it is gone, as
/// the launcher would have: the first to take the domain's lock waits (at most 3 s) for the
/// others' nodes to go, then removes the leftovers. The others find the lock held and leave.
fn clean_if_orphaned(domain: &Domain, parent: i32) {
    if parent_pid() == parent {
        return;
    }
    let Ok(_lock) = domain.lock() else {
        return;
    };
    let until = std::time::Instant::now() + Duration::from_secs(3);
    while !domain.live_nodes().is_empty() && std::time::Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
    if domain.live_nodes().is_empty() {
        match domain.remove_leftovers() {
            Ok(r) => tracing::info!(removed = %r, "orphan_cleaned_domain"),
            Err(e) => tracing::warn!(error = %e, "orphan_could_not_clean_domain"),
        }
    }
}

/// `TICK:MS`, e.g. `200:1000`.
pub fn parse_pause(s: &str) -> Result<(u64, u64), String> {
    let (t, ms) = s
        .split_once(':')
        .ok_or_else(|| format!("`{s}`: expected TICK:MS, e.g. 200:1000"))?;
    let num = |v: &str, what: &str| {
        v.parse::<u64>()
            .map_err(|_| format!("`{s}`: `{v}` is not a {what}"))
    };
    Ok((num(t, "tick")?, num(ms, "number of milliseconds")?))
}

/// A fault at `tick`, if one is given.
fn fault_at(tick: Option<u64>, fault: Fault) -> Option<FaultAt> {
    tick.map(|tick| FaultAt { tick, fault })
}

/// `robowire broker`
#[derive(Args, Debug)]
pub struct BrokerCmd {
    #[command(flatten)]
    common: ProcessArgs,
    /// Fault injection: SIGKILL this process at this tick, before it closes it (what `run
    /// --kill broker@TICK` does)
    #[arg(long, value_name = "TICK")]
    sigkill_at_tick: Option<u64>,
    /// Write every frame's fate per sender and receiver (CSV) here when the run ends
    #[arg(long, value_name = "FILE")]
    links: Option<PathBuf>,
    /// Resume from this checkpoint if it exists (the fusion center's versions, held updates
    /// and acknowledgements), and write it atomically every --checkpoint-every ticks (what
    /// `run --restart` passes)
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Ticks between two checkpoints
    #[arg(long, value_name = "K", default_value_t = 50,
          value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    checkpoint_every: u64,
}

impl BrokerCmd {
    /// Runs the broker process.
    pub fn execute(self) -> Result<ExitCode> {
        let (scenario, grid, domain) = self.common.setup("broker")?;
        let (parent, domain_c) = (parent_pid(), domain.clone());
        let key = self.common.key(&scenario)?;
        let wake_peers = wake_peers(scenario.agents as usize);
        let test = crate::fl::test_set(&scenario, &grid);
        let mut sink = crate::record::Sink::open(self.common.record_file("broker").as_deref())?;
        let on = sink.is_on();
        let part = crate::record::roles::BrokerPart {
            every: self.common.record_every,
            height: grid.height(),
            access_points: robowire_broker::relay::access_points(&grid, &scenario.fl)
                .map_err(|e| anyhow::anyhow!(e))?,
        };
        let mut watch = |start: &robowire_proto::world_to_broker::TickStart,
                         fates: &[robowire_broker::links::Fate]| {
            sink.with(|rec| part.tick(rec, start, fates));
        };
        let watch = on.then_some(&mut watch as &mut broker_node::Watch);
        let done = broker_node::serve(
            &BrokerNodeConfig {
                scenario,
                domain,
                wake_peers,
                grid,
                key,
                test,
                startup_timeout: Duration::from_secs(self.common.startup_timeout_s),
                fault: fault_at(self.sigkill_at_tick, Fault::Kill),
                checkpoint: self.checkpoint.map(|p| (p, self.checkpoint_every)),
                spin: Duration::from_micros(self.common.spin_us),
            },
            watch,
        );
        close_recording(sink);
        clean_if_orphaned(&domain_c, parent);
        crate::logging::log_done();
        let links = done?;
        if let Some(path) = &self.common.file(&self.links, "links.csv") {
            robowire_proto::files::write_atomic(path, links.to_csv())
                .with_context(|| format!("--links {}", path.display()))?;
        }
        Ok(ExitCode::SUCCESS)
    }
}

/// `robowire agent`
#[derive(Args, Debug)]
pub struct AgentCmd {
    /// This agent's id, 0..agents
    #[arg(long)]
    id: u16,
    /// Fault injection: abort this process (no cleanup, like a crash) at this tick
    #[arg(long, value_name = "TICK", conflicts_with = "sigkill_at_tick")]
    crash_at_tick: Option<u64>,
    /// Fault injection: SIGKILL this process at this tick, before it steps it (what `run
    /// --kill agent-<id>@TICK` does)
    #[arg(long, value_name = "TICK")]
    sigkill_at_tick: Option<u64>,
    /// Fault injection: stand still for MS milliseconds on reaching TICK, before stepping it,
    /// as if stopped and resumed (what `run --pause agent-<id>@TICK:MS` does)
    #[arg(long, value_name = "TICK:MS", value_parser = parse_pause)]
    pause_at_tick: Option<(u64, u64)>,
    /// With typed dirt: write the final model and the samples here when the run ends (for the
    /// evaluation only; samples never go over the medium)
    #[arg(long, value_name = "FILE")]
    samples_out: Option<PathBuf>,
    /// Resume from this checkpoint if it exists (its private map, dirt-sensor model and
    /// samples), and write it atomically every --checkpoint-every ticks (what `run --restart`
    /// passes)
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Ticks between two checkpoints
    #[arg(long, value_name = "K", default_value_t = 50,
          value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    checkpoint_every: u64,
    /// With `--fl fedavg`: the fusion center's public key (64 hex digits, what `robowire run`
    /// passes), to check the global models it signs
    #[arg(long, value_name = "HEX")]
    fl_center_key: Option<String>,
    #[command(flatten)]
    common: ProcessArgs,
}

impl AgentCmd {
    /// Its keys: its MAC key from `--fl-key` and the center's public key from
    /// `--fl-center-key`, both required with `fedavg`.
    fn keys(
        &self,
        s: &robowire_proto::scenario::Scenario,
    ) -> Result<robowire_proto::trust::RobotKeys> {
        let mac = self.common.key(s)?;
        let center = match &self.fl_center_key {
            Some(hex) => robowire_proto::learning::parse_key(hex)
                .map_err(|e| anyhow::anyhow!("--fl-center-key: {e}"))?,
            None if s.fl.mode == robowire_proto::scenario::FlMode::Fedavg => anyhow::bail!(
                "--fl fedavg needs --fl-center-key HEX, the fusion center's public key"
            ),
            None => [0; 32],
        };
        Ok(robowire_proto::trust::RobotKeys { mac, center })
    }

    /// Runs one agent process.
    pub fn execute(self) -> Result<ExitCode> {
        let name = format!("agent-{}", self.id);
        let (scenario, _, domain) = self.common.setup(&name)?;
        let (parent, domain_c) = (parent_pid(), domain.clone());
        if self.id >= scenario.agents {
            anyhow::bail!(
                "--id {}: must be below --agents {}",
                self.id,
                scenario.agents
            );
        }
        let keys = self.keys(&scenario)?;
        let wake_peers = wake_peers(scenario.agents as usize);
        let mut sink = crate::record::Sink::open(self.common.record_file(&name).as_deref())?;
        let on = sink.is_on();
        let mut part = crate::record::roles::AgentPart::new(self.common.record_every);
        let mut watch = |a: &robowire_agent::brain::Agent, t: robowire_proto::ids::Tick| {
            sink.with(|rec| part.tick(rec, a, t.0));
        };
        let watch = on.then_some(&mut watch as &mut agent_node::Watch);
        let done = agent_node::serve(
            &AgentNodeConfig {
                scenario,
                domain,
                id: AgentId(self.id),
                wake_peers,
                startup_timeout: Duration::from_secs(self.common.startup_timeout_s),
                fault: fault_at(self.crash_at_tick, Fault::Abort)
                    .or(fault_at(self.sigkill_at_tick, Fault::Kill)),
                pause: self.pause_at_tick,
                keys,
                samples_out: self.common.file(
                    &self.samples_out,
                    &format!("samples-agent-{}.json", self.id),
                ),
                checkpoint: self.checkpoint.map(|p| (p, self.checkpoint_every)),
            },
            watch,
        );
        close_recording(sink);
        clean_if_orphaned(&domain_c, parent);
        crate::logging::log_done();
        done?;
        Ok(ExitCode::SUCCESS)
    }
}
