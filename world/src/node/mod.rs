//! The world's process shell: moves the world core's values through iceoryx2 following the
//! tick protocol, waits on wake-ups, handles deadlines, dead agents and a dead broker.
//!
//! Per tick `t`: publish `TickStart(t)` to the broker, then each live agent's `Observation(t)`
//! with a wake-up; sleep until the broker's `MediumDone(t)` (which carries the actions of the
//! steps it took in time) or, without a broker, until every live agent's step arrived or the
//! deadline passed; then play the tick. While waiting, every timeout re-checks the domain's
//! nodes: a dead agent is dropped from the live set (and the broker told), a dead broker turns
//! the run broker-less (agents then wake the world directly).

use crate::paths::Paths;
use crate::result::WorldResult;
use crate::sim::{StepReport, World, WorldConfig, WorldConfigError};
use crate::timeseries::{Row, Timeseries};
use robowire_proto::broker_to_world::{MediumDone, MediumTotals};
use robowire_proto::codec::{Envelope, Message, Origin};
use robowire_proto::geom::Action;
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::map::Grid;
use robowire_proto::scenario::Scenario;
use robowire_proto::services;
use robowire_proto::services::wake_peers;
use robowire_proto::transport::{
    state_of, Countdown, Domain, Endpoint, Gate, Inlet, Outlet, PeerState, ProcessMark, Ringer,
    Shape, Sleeper, Spin, TransportError, Wake,
};
use robowire_proto::world_to_broker::TickStart;
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::time::{Duration, Instant};
use thiserror::Error;
use tracing::{debug, debug_span, info, warn};

pub use robowire_proto::services::POLL;

mod collect;
mod peers;

/// What the world process needs.
#[derive(Clone, Debug)]
pub struct WorldNodeConfig {
    /// The resolved scenario.
    pub scenario: Scenario,
    /// The domain.
    pub domain: Domain,
    /// How long to wait for every agent (and the broker) to say hello.
    pub startup_timeout: Duration,
    /// Run without a broker (no medium) instead of failing when none says hello in time.
    pub without_broker: bool,
    /// Print one JSON progress line per this interval to stdout (for the launcher).
    pub progress_every: Option<Duration>,
    /// The floor.
    pub grid: Grid,
    /// How long to poll for a tick's answers before blocking ([`Spin`]).
    pub spin: Duration,
}

/// Why the world process failed.
#[derive(Debug, Error)]
pub enum WorldNodeError {
    /// iceoryx2 failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The scenario does not fit the map.
    #[error(transparent)]
    Config(#[from] WorldConfigError),
    /// Not every agent said hello in time.
    #[error("agents {missing:?} did not join within {timeout:?}")]
    Startup {
        /// The agents that never said hello.
        missing: Vec<u16>,
        /// How long the world waited.
        timeout: Duration,
    },
    /// The broker never said hello (and the world was not told to run without one).
    #[error(
        "no broker joined within {0:?}: start `robowire broker` with the same --domain, or \
         give the world --without-broker to run with no medium"
    )]
    NoBroker(Duration),
    /// SIGINT or SIGTERM.
    #[error("stopped by a termination signal at tick {0}")]
    Terminated(u64),
    /// A process was started with another scenario than the world's.
    #[error(
        "{process} was started with another scenario than the world: {} differ{} (give every \
         process the same scenario file and flags)",
        keys.join(", "),
        if keys.len() == 1 { "s" } else { "" }
    )]
    ScenarioMismatch {
        /// `agent-3` or `broker`.
        process: String,
        /// The keys whose values differ.
        keys: Vec<String>,
    },
}

/// What an agent asked for in a tick: its move and its cleaning mode; and the offsets it
/// reported knowing.
type Command = (Action, Option<u8>, u16);

struct Ports {
    /// The steps of the tick still to come: the step that completes it wakes the broker.
    countdown: Countdown,
    observations: Vec<Outlet>,
    /// Opened once a tick, when every observation is out: it wakes all the agents at once.
    gate: Gate,
    steps: Inlet,
    to_broker: Outlet,
    from_broker: Inlet,
    broker_wake: Ringer,
}

/// What a recording sees of the run: the world before the first tick (no row yet) and after
/// each tick, with the tick's row.
pub type Watch<'a> = dyn FnMut(&World, Option<&Row>) + 'a;

struct Run<'a> {
    /// Sees the world after every tick (for a recording).
    watch: Option<&'a mut Watch<'a>>,
    ep: Endpoint,
    ports: Ports,
    world: World,
    cfg: &'a WorldNodeConfig,
    /// This process's id and space token ([`Domain::host`]), for every envelope.
    pid: u32,
    host: u64,
    seq: u32,
    broker_alive: bool,
    medium: MediumTotals,
    brokerless_ticks: u64,
    /// Past start-up: a broker's hello now is a restarted broker's.
    running: bool,
    /// A restarted broker said hello during a tick: it takes part from the next one.
    broker_back: bool,
    broker_rejoins: u64,
    malformed: u64,
    joins: BTreeSet<AgentId>,
    /// The pid each agent said hello with, to recognise a restarted process.
    pids: BTreeMap<AgentId, u32>,
    /// The processes of the agents and the broker as their hellos named them: their liveness
    /// is read from `/proc`, not from a listing of every node of the domain.
    marks: BTreeMap<AgentId, ProcessMark>,
    broker_mark: Option<ProcessMark>,
    /// Live agents whose process was replaced by a new one during the tick.
    replaced: BTreeSet<AgentId>,
    last_peer_check: Instant,
    /// Polls before blocking while a tick's answers are due.
    spin: Spin,
    /// The broker's `MediumDone` of the tick being played.
    last_done: Option<MediumDone>,
    /// Every tick's row so far.
    series: Timeseries,
    /// Every robot's cell after every tick so far.
    paths: Paths,
    /// The world's resolved scenario as TOML, to compare every hello's with.
    scenario_toml: String,
    /// Agents refused for another scenario, with the keys that differ.
    refused: BTreeMap<AgentId, Vec<String>>,
    /// The broker, when refused for another scenario.
    broker_refused: Option<Vec<String>>,
}

/// Runs the world process until the run ends. Returns what it reports. `watch`, when given,
/// sees the world before the first tick and after each ([`Watch`]).
pub fn serve<'a>(
    cfg: &'a WorldNodeConfig,
    watch: Option<&'a mut Watch<'a>>,
) -> Result<WorldResult, WorldNodeError> {
    let s = &cfg.scenario;
    let world = World::new(cfg.grid.clone(), &WorldConfig::from_scenario(s))?;
    let n = s.agents as usize;
    let ep = Endpoint::create(&cfg.domain, services::WORLD_NODE)?;
    let ids = || (0..n as u16).map(AgentId);
    // Built in the order written: the steps inlet last, so hellos do not pile up in its
    // queue while the world opens its 2n per-agent services.
    let ports = Ports {
        countdown: Countdown::create(&cfg.domain)?,
        observations: ids()
            .map(|a| ep.outlet(&services::observations(a), Shape::one_to_one()))
            .collect::<Result<_, _>>()?,
        gate: Gate::create(&cfg.domain)?,
        to_broker: ep.outlet(services::WORLD_TO_BROKER, Shape::one_to_one())?,
        from_broker: ep.inlet(services::BROKER_TO_WORLD, Shape::one_to_one())?,
        broker_wake: ep.ringer(services::BROKER_WAKE, wake_peers(n))?,
        steps: ep.inlet(services::STEPS, Shape::many_to_few(n))?,
    };
    let bell = ep.bell(services::WORLD_WAKE, wake_peers(n))?;
    let mut run = Run {
        watch,
        ep,
        ports,
        world,
        cfg,
        pid: std::process::id(),
        host: cfg.domain.host(),
        seq: 0,
        broker_alive: false,
        medium: MediumTotals::default(),
        brokerless_ticks: 0,
        running: false,
        broker_back: false,
        broker_rejoins: 0,
        malformed: 0,
        joins: BTreeSet::new(),
        pids: BTreeMap::new(),
        marks: BTreeMap::new(),
        broker_mark: None,
        replaced: BTreeSet::new(),
        last_peer_check: Instant::now(),
        spin: Spin::new(cfg.spin),
        last_done: None,
        series: Timeseries::default(),
        paths: Paths::default(),
        scenario_toml: s.to_toml(),
        refused: BTreeMap::new(),
        broker_refused: None,
    };
    let mut wall_seconds = 0.0;
    let result = bell.with_sleeper(|sleeper| run.main(sleeper, &mut wall_seconds))?;
    let reason = match &result {
        Ok(_) => "run over".to_string(),
        Err(e) => e.to_string(),
    };
    run.shutdown(&reason);
    result?;
    Ok(WorldResult {
        outcome: run.world.outcome(),
        medium: run.medium,
        brokerless_ticks: run.brokerless_ticks,
        broker_rejoins: run.broker_rejoins,
        undeliverable: run.ep.undeliverable(),
        malformed_messages: run.malformed,
        wall_seconds,
        origins: run.world.origins().iter().map(|p| [p.x, p.y]).collect(),
        offsets: Default::default(),
        fl: None,
        timeseries: std::mem::take(&mut run.series),
        paths: std::mem::take(&mut run.paths),
    })
}

impl Run<'_> {
    fn envelope(&mut self, tick: Tick, body: Message) -> Envelope {
        self.seq = self.seq.wrapping_add(1);
        Envelope {
            from: Origin::World,
            tick,
            seq: self.seq,
            pid: self.pid,
            host: self.host,
            body,
        }
    }

    fn send_logged(outlet: &mut Outlet, env: &Envelope) {
        if let Err(e) = outlet.send(env) {
            warn!(error = %e, "send_failed");
        }
    }

    fn main(&mut self, sleeper: &Sleeper<'_>, wall: &mut f64) -> Result<(), WorldNodeError> {
        self.startup(sleeper)?;
        self.running = true;
        if self.cfg.progress_every.is_some() {
            // Tick 0: everyone joined (the launcher watches start-up until this line).
            self.progress_line(0, 0.0);
        }
        let mut last_progress = Instant::now();
        let started = Instant::now();
        loop {
            *wall = started.elapsed().as_secs_f64();
            let t = self.world.tick();
            let report = {
                // Debug level: a span a tick at the default level cost an agent process as much as
                // its robot's step; every warning inside carries its tick.
                let _span = debug_span!("tick", tick = t.0).entered();
                self.play(sleeper, t)?
            };
            debug!(
                tick = t.0,
                clean = report.clean,
                coverage = report.coverage,
                late = report.late,
                "tick_done"
            );
            let due = self
                .cfg
                .progress_every
                .is_some_and(|every| last_progress.elapsed() >= every);
            if due || report.end.is_some() {
                last_progress = Instant::now();
                let rate = t.0 as f64 / started.elapsed().as_secs_f64().max(1e-9);
                info!(
                    tick = t.0,
                    coverage = report.coverage,
                    ticks_per_second = rate,
                    "progress"
                );
                if self.cfg.progress_every.is_some() {
                    self.progress_line(t.0, report.coverage);
                }
            }
            if let Some(end) = report.end {
                *wall = started.elapsed().as_secs_f64();
                info!(
                    tick = t.0,
                    end = end.name(),
                    coverage = report.coverage,
                    "run_ended"
                );
                return Ok(());
            }
        }
    }

    fn startup(&mut self, sleeper: &Sleeper<'_>) -> Result<(), WorldNodeError> {
        let n = self.world.agents();
        let deadline = Instant::now() + self.cfg.startup_timeout;
        let mut joined = BTreeSet::new();
        loop {
            self.drain_steps(Tick(0), &mut BTreeMap::new(), &BTreeSet::new());
            joined.extend(std::mem::take(&mut self.joins));
            self.drain_broker(Tick(0), &mut None);
            if let Some(refusal) = self.refusal() {
                return Err(refusal);
            }
            if joined.len() == n && (self.broker_alive || self.cfg.without_broker) {
                break;
            }
            if Instant::now() >= deadline {
                if joined.len() < n {
                    let missing = (0..n as u16)
                        .filter(|a| !joined.contains(&AgentId(*a)))
                        .collect();
                    return Err(WorldNodeError::Startup {
                        missing,
                        timeout: self.cfg.startup_timeout,
                    });
                }
                return Err(WorldNodeError::NoBroker(self.cfg.startup_timeout));
            }
            if sleeper.sleep(POLL)? == Wake::Terminate {
                return Err(WorldNodeError::Terminated(0));
            }
        }
        info!(agents = n, broker = self.broker_alive, "all_joined");
        Ok(())
    }

    fn tick_start(&mut self, t: Tick, live: &BTreeSet<AgentId>) {
        let live: Vec<AgentId> = live.iter().copied().collect();
        let poses = live.iter().map(|a| self.world.pose(*a)).collect();
        let env = self.envelope(
            t,
            Message::TickStart(TickStart {
                tick: t,
                live,
                poses,
                deadline_ms: self.cfg.scenario.deadline_ms(),
            }),
        );
        Self::send_logged(&mut self.ports.to_broker, &env);
    }

    /// A JSON progress line on stdout, for the launcher.
    fn progress_line(&self, tick: u64, coverage: f64) {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(
            out,
            "{{\"tick\":{tick},\"coverage\":{coverage},\"live\":{}}}",
            self.world.live().len()
        );
        let _ = out.flush();
    }

    fn play(&mut self, sleeper: &Sleeper<'_>, t: Tick) -> Result<StepReport, WorldNodeError> {
        // Rejoins: a restarted agent said hello while its robot was counted dead.
        for a in std::mem::take(&mut self.joins) {
            if !self.world.is_alive(a) {
                info!(agent = a.0, tick = t.0, "agent_rejoined");
                self.world.rejoin(a);
            }
        }
        if std::mem::take(&mut self.broker_back) {
            self.broker_alive = true;
        }
        let mut live: BTreeSet<AgentId> = self.world.live().into_iter().collect();
        let with_broker = self.broker_alive;
        self.ports.countdown.arm(t.0, live.len() as u32);
        if with_broker {
            self.tick_start(t, &live);
        }
        for a in &live {
            let obs = self.world.observe(*a, with_broker);
            let env = self.envelope(t, Message::Observation(obs));
            Self::send_logged(&mut self.ports.observations[a.index()], &env);
        }
        // One wake-up for all: an agent woken one by one would compete for the CPU with the
        // world still writing the others' observations.
        if let Err(e) = self.ports.gate.open_all() {
            warn!(tick = t.0, error = %e, "ring_failed");
        }
        let actions = self.collect(sleeper, t, with_broker, &mut live)?;
        self.spin.finish();
        if !with_broker || !self.broker_alive {
            self.brokerless_ticks += 1;
        }
        let entries: Vec<(AgentId, Option<Action>)> = live
            .iter()
            .map(|a| (*a, actions.get(a).map(|c| c.0)))
            .collect();
        let mut modes = vec![None; self.world.agents()];
        for (a, (_, m, _)) in &actions {
            if let Some(slot) = modes.get_mut(a.index()) {
                *slot = *m;
            }
        }
        for (a, act) in &entries {
            if act.is_none() {
                warn!(agent = a.0, tick = t.0, "agent_late");
            }
        }
        if t.0 == 1 {
            self.paths.record(&self.world, 0);
            if let Some(w) = &mut self.watch {
                w(&self.world, None);
            }
        }
        let report = self.world.step_with_modes(&entries, &modes);
        let offsets = actions.values().map(|c| u64::from(c.2)).sum();
        let medium = self.last_done.take().filter(|d| d.tick == t);
        self.series
            .push(Row::of(&report, live.len(), medium.as_ref(), offsets));
        self.paths.record(&self.world, t.0);
        if let Some(w) = &mut self.watch {
            w(&self.world, self.series.last());
        }
        Ok(report)
    }

    fn shutdown(&mut self, reason: &str) {
        let t = self.world.tick();
        for a in 0..self.world.agents() {
            let env = self.envelope(
                t,
                Message::Shutdown {
                    reason: reason.to_string(),
                },
            );
            let _ = self.ports.observations[a].send(&env);
        }
        let _ = self.ports.gate.open_all();
        let env = self.envelope(
            t,
            Message::Shutdown {
                reason: reason.to_string(),
            },
        );
        let _ = self.ports.to_broker.send(&env);
        let _ = self.ports.broker_wake.ring();
    }
}
