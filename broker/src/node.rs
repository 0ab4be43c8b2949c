//! The broker's process shell: collects each tick's steps from iceoryx2, runs the broker core
//! when every agent the world named has stepped (or the deadline passed), publishes every
//! `Inbox(t+1)` and then `MediumDone(t)`, and wakes the world.

use crate::links::Links;
use crate::relay::Broker;
use robowire_proto::agent_to_broker::AgentStep;
use robowire_proto::codec::{Message, Origin};
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::scenario::Scenario;
use robowire_proto::services;
use robowire_proto::transport::{
    Countdown, Domain, Endpoint, Follower, Inlet, Outlet, Ringer, Shape, Sleeper, Spin,
};
use robowire_proto::world_to_broker::TickStart;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use tracing::{debug, debug_span, info, warn};

use robowire_proto::services::POLL;

/// How often a broker not yet taken into the run reads its queues.
const JOINING_POLL: Duration = Duration::from_millis(1);

/// What the broker process needs.
#[derive(Clone, Debug)]
pub struct BrokerNodeConfig {
    /// The resolved scenario.
    pub scenario: Scenario,
    /// The domain.
    pub domain: Domain,
    /// Notifier bound of the world's and broker's wake-up events (must match the world's).
    pub wake_peers: usize,
    /// The floor (for channel models that see walls).
    pub grid: robowire_proto::map::Grid,
    /// The run's key for checking model updates.
    pub key: [u8; robowire_proto::learning::KEY_LEN],
    /// The held-out test set the fusion center evaluates global models on (`fedavg`; the
    /// launcher draws it from the world's truth).
    pub test: Vec<robowire_proto::learning::Sample>,
    /// How long it waits for a world to take it into a run before it gives up.
    pub startup_timeout: std::time::Duration,
    /// Fault injection: the process ends itself on reaching this tick, before closing it.
    pub fault: Option<robowire_proto::fault::FaultAt>,
    /// Resume from this checkpoint file if it exists, and write it (atomically) after every
    /// this many ticks (what `run --restart` asks).
    pub checkpoint: Option<(std::path::PathBuf, u64)>,
    /// How long to poll for the next tick or its steps before blocking
    /// ([`robowire_proto::transport::Spin`]).
    pub spin: std::time::Duration,
}

/// Where and how often the broker writes its checkpoint, and what names its run.
struct Saver {
    path: std::path::PathBuf,
    every: u64,
    scenario: u64,
    run: u64,
    /// The fusion center's version at the last checkpoint written.
    saved_version: std::cell::Cell<Option<u32>>,
}

impl Saver {
    /// Writes `core`'s checkpoint after tick `t` when one is due — every `every` ticks, and
    /// whenever the fusion center made a version, so that a restarted center knows every
    /// version a robot may hold (temp file and rename); a failure is logged, the run goes on.
    fn after(&self, core: &Broker, t: Tick) {
        let version = core.model_version();
        let new_version = version.is_some() && version != self.saved_version.get();
        if !new_version && !t.0.is_multiple_of(self.every.max(1)) {
            return;
        }
        self.saved_version.set(version);
        let bytes = core.checkpoint(t, self.scenario, self.run).encode();
        if let Err(e) = robowire_proto::files::write_atomic(&self.path, bytes) {
            warn!(tick = t.0, path = %self.path.display(), error = %e, "checkpoint_not_written");
            if new_version {
                // The one on disk lacks a version the robots will hold: a restart taking it
                // up would make another model under that number. Without it, the center
                // starts afresh, numbering its versions above every earlier one.
                let gone = std::fs::remove_file(&self.path);
                warn!(
                    tick = t.0,
                    path = %self.path.display(),
                    removed = gone.is_ok(),
                    "checkpoint_stale"
                );
            }
        }
    }

    /// Resumes `core` from the checkpoint, if there is one. A file that is there but does not
    /// decode, or is of another scenario or run, stops the process naming it.
    fn resume(&self, core: &mut Broker) -> Result<(), BrokerNodeError> {
        let fail = |why: &str| {
            BrokerNodeError::Checkpoint(format!(
                "{}: {why} (remove it to start afresh)",
                self.path.display()
            ))
        };
        let bytes = match std::fs::read(&self.path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => return Err(fail(&e.to_string())),
        };
        let cp = crate::checkpoint::BrokerCheckpoint::decode(&bytes)
            .map_err(|e| fail(&e.to_string()))?;
        core.restore(&cp, self.scenario, self.run)
            .map_err(|e| fail(&e))?;
        self.saved_version.set(core.model_version());
        info!(tick = cp.tick.0, path = %self.path.display(), "checkpoint_restored");
        Ok(())
    }
}

/// Why the broker process failed.
pub type BrokerNodeError = robowire_proto::transport::FollowerError;

/// What a recording sees of each closed tick: its start (the live robots and their true
/// cells) and every frame's fate.
pub type Watch<'a> = dyn FnMut(&TickStart, &[crate::links::Fate]) + 'a;

struct Ports {
    steps: Inlet,
    from_world: Inlet,
    to_world: Outlet,
    inboxes: Vec<Outlet>,
    world_wake: Ringer,
    /// The world's count of the tick's steps still to come (opened once a tick is open).
    countdown: Option<Countdown>,
    domain: Domain,
}

struct Open {
    start: TickStart,
    since: Instant,
}

impl Open {
    /// How long the tick waits for its steps.
    fn deadline(&self) -> Duration {
        Duration::from_millis(self.start.deadline_ms as u64)
    }
}

/// Runs the broker until the world says the run is over. Returns every frame's fate per link.
/// `watch`, when given, sees each closed tick's start and every frame's fate, after the tick's
/// messages are out (for a recording).
pub fn serve(
    cfg: &BrokerNodeConfig,
    mut watch: Option<&mut Watch<'_>>,
) -> Result<Links, BrokerNodeError> {
    let s = &cfg.scenario;
    let n = s.agents as usize;
    // The core first (keys, the test set, a checkpoint to resume from): once the steps inlet
    // is open, the robots' steps queue up in it until the loop reads them.
    let mut core = Broker::with_fusion(s, &cfg.grid, cfg.key, cfg.test.clone());
    if watch.is_some() {
        core.record_fates();
    }
    let saver = cfg.checkpoint.as_ref().map(|(path, every)| Saver {
        path: path.clone(),
        every: *every,
        scenario: robowire_proto::hash::scenario_digest(&s.to_toml()),
        run: crate::checkpoint::run_digest(&cfg.key),
        saved_version: std::cell::Cell::new(None),
    });
    if let Some(sv) = &saver {
        sv.resume(&mut core)?;
    }
    let ep = Endpoint::create(&cfg.domain, services::BROKER_NODE)?;
    let bell = ep.bell(services::BROKER_WAKE, cfg.wake_peers)?;
    // Fields are built in the order written: the steps inlet last, so the agents' hellos
    // do not pile up in its queue while the broker opens its n inbox services.
    let mut ports = Ports {
        from_world: ep.inlet(services::WORLD_TO_BROKER, Shape::one_to_one())?,
        to_world: ep.outlet(services::BROKER_TO_WORLD, Shape::one_to_one())?,
        inboxes: (0..n as u16)
            .map(|a| ep.outlet(&services::inbox(AgentId(a)), Shape::one_to_one()))
            .collect::<Result<_, _>>()?,
        world_wake: ep.ringer(services::WORLD_WAKE, cfg.wake_peers)?,
        countdown: None,
        domain: cfg.domain.clone(),
        steps: ep.inlet(services::STEPS, Shape::many_to_few(n))?,
    };
    if let Some(f) = cfg.fault.filter(|f| f.tick == 0) {
        // Tick 0 is start-up: the process dies with its services open, before its hello.
        warn!(fault = f.fault.name(), "fault_injected_in_start_up");
        f.strike();
    }
    let follower = Follower::new(
        Origin::Broker,
        s.to_toml(),
        cfg.startup_timeout,
        &cfg.domain,
    );
    bell.with_sleeper(|sleeper| {
        main(
            &ep,
            &mut ports,
            &mut core,
            (follower, sleeper, cfg.spin),
            &mut watch,
            cfg.fault,
            saver.as_ref(),
        )
    })??;
    Ok(core.links().clone())
}

fn main(
    ep: &Endpoint,
    ports: &mut Ports,
    core: &mut Broker,
    (mut follower, sleeper, spin): (Follower, &Sleeper<'_>, std::time::Duration),
    watch: &mut Option<&mut Watch<'_>>,
    fault: Option<robowire_proto::fault::FaultAt>,
    saver: Option<&Saver>,
) -> Result<(), BrokerNodeError> {
    let mut ticks = Ticks {
        fault,
        ..Ticks::default()
    };
    // Two waits, each polled while it ends within the budget: for the world's next tick
    // (its observations), and for the agents' steps.
    let (mut next, mut stepping) = (Spin::new(spin), Spin::new(spin));
    // This look follows a poll, not a wake-up.
    let mut polled = false;
    loop {
        follower.hello(&mut ports.to_world, &ports.world_wake);
        let was_open = ticks.open.is_some();
        // The world's word first: it is published before any step of its tick.
        if let Some(reason) = ticks.read_world(ports, &mut follower)? {
            info!(%reason, frames = core.totals().frames_sent, "broker_shutdown");
            return Ok(());
        }
        if !was_open && ticks.open.is_some() {
            next.finish();
            stepping.restart();
            if ports.countdown.is_none() {
                ports.countdown = Countdown::open(&ports.domain).ok();
            }
        }
        // Polling for the next tick, or while the count says steps are still to come, the
        // steps' subscriber (whose every look reads each agent's queue) is left alone, and so
        // is the tick, which nothing new can close: no step comes before its tick's start,
        // the last step rings anyway, and the deadline is judged by the next look, which
        // reads.
        let skip = polled && (ticks.open.is_none() || ticks.steps_pending(ports));
        polled = false;
        if !skip {
            ticks.read_steps(ports)?;
            if ticks.close_if_due(ports, core, (&mut follower, saver), watch)? {
                stepping.finish();
                next.restart();
                continue;
            }
        }
        let poll = match ticks.open {
            Some(_) => stepping.again(),
            None => ticks.closed > Tick(0) && next.again(),
        };
        if poll {
            polled = true;
            continue;
        }
        let timeout = match &ticks.open {
            Some(o) => o
                .deadline()
                .saturating_sub(o.since.elapsed())
                .clamp(Duration::from_millis(1), POLL),
            // Not yet taken into the run (at start-up, or restarted while the world plays
            // ticks without a broker, hundreds a second): no step rings it, and its queues of
            // steps (16 per robot) must not fill up with ticks it will never close, or the
            // step of the tick it is taken in at is refused and that tick waits out its
            // deadline. It drains them every millisecond until then.
            None if ticks.closed == Tick(0) => JOINING_POLL,
            None => POLL,
        };
        follower.sleep(ep, sleeper, timeout, ticks.closed.0)?;
    }
}

/// The ticks the broker follows: the one open (the world's `TickStart` and since when), the
/// last one closed, and the steps that arrived for open or later ticks.
#[derive(Default)]
struct Ticks {
    open: Option<Open>,
    closed: Tick,
    steps: BTreeMap<Tick, BTreeMap<AgentId, AgentStep>>,
    /// Fault injection: ends the process on reaching its tick.
    fault: Option<robowire_proto::fault::FaultAt>,
}

impl Ticks {
    /// Reads the world's messages: a `TickStart` opens its tick (and means the world took the
    /// broker in); a shutdown's reason is returned.
    fn read_world(
        &mut self,
        ports: &mut Ports,
        follower: &mut Follower,
    ) -> Result<Option<String>, BrokerNodeError> {
        while let Some(msg) = ports.from_world.receive()? {
            let env = match msg {
                Ok(env) => env,
                Err(e) => {
                    warn!(service = services::WORLD_TO_BROKER, error = %e, "malformed_message");
                    continue;
                }
            };
            follower.heard(&env);
            match env.body {
                Message::TickStart(start) if start.tick > self.closed => {
                    follower.join();
                    let since = match &self.open {
                        Some(o) if o.start.tick == start.tick => o.since,
                        _ => Instant::now(),
                    };
                    self.open = Some(Open { start, since });
                }
                Message::Shutdown { reason } => return Ok(Some(reason)),
                _ => {}
            }
        }
        Ok(None)
    }

    /// A tick is open, before its deadline, whose steps the world's count says are not all
    /// in yet (once the deadline passed, the tick closes with the steps read).
    fn steps_pending(&self, ports: &Ports) -> bool {
        self.open.as_ref().is_some_and(|o| {
            o.since.elapsed() < o.deadline()
                && ports
                    .countdown
                    .as_ref()
                    .is_some_and(|c| c.pending(o.start.tick.0))
        })
    }

    /// Keeps the agents' steps for ticks not yet closed.
    fn read_steps(&mut self, ports: &mut Ports) -> Result<(), BrokerNodeError> {
        while let Some(msg) = ports.steps.receive()? {
            match msg {
                Ok(env) => {
                    if let (Origin::Agent(a), Message::Step(step)) = (env.from, env.body) {
                        if step.tick > self.closed {
                            self.steps.entry(step.tick).or_default().insert(a, step);
                        }
                    }
                }
                Err(e) => warn!(service = services::STEPS, error = %e, "malformed_message"),
            }
        }
        Ok(())
    }

    /// Closes the open tick once every live agent has stepped or its deadline passed: runs
    /// the core, writes the checkpoint when one is due, publishes every inbox, then
    /// `MediumDone`, and wakes the world. Returns whether it closed one. The checkpoint goes
    /// first: a process killed between the two would otherwise have sent robots a global
    /// version its checkpoint lacks, and once restarted it would make a different model under
    /// the same number, against which FedBuff measures their updates.
    fn close_if_due(
        &mut self,
        ports: &mut Ports,
        core: &mut Broker,
        (follower, saver): (&mut Follower, Option<&Saver>),
        watch: &mut Option<&mut Watch<'_>>,
    ) -> Result<bool, BrokerNodeError> {
        let Some(o) = &self.open else {
            return Ok(false);
        };
        let t = o.start.tick;
        if let Some(f) = self.fault.filter(|f| f.due(t.0)) {
            warn!(tick = t.0, fault = f.fault.name(), "fault_injected");
            f.strike();
        }
        let live = o.start.live.len();
        let have = self.steps.get(&t).map_or(0, |m| {
            o.start.live.iter().filter(|a| m.contains_key(a)).count()
        });
        if have < live && o.since.elapsed() < o.deadline() {
            return Ok(false);
        }
        // Debug level: a span a tick at the default level cost an agent process as much as
        // its robot's step; every warning inside carries its tick.
        let _span = debug_span!("tick", tick = t.0).entered();
        let arrived: Vec<(AgentId, AgentStep)> = self
            .steps
            .remove(&t)
            .unwrap_or_default()
            .into_iter()
            .collect();
        if have < live {
            warn!(tick = t.0, have, live, "deadline_passed");
        }
        let mut out = core.step(&o.start, &arrived);
        if let Some(sv) = saver {
            sv.after(core, t);
        }
        let fates = std::mem::take(&mut out.fates);
        for (a, inbox) in out.inboxes {
            let env = follower.envelope(t, Message::Inbox(inbox));
            if let Some(outlet) = ports.inboxes.get_mut(a.index()) {
                if let Err(e) = outlet.send(&env) {
                    warn!(agent = a.0, tick = t.0, error = %e, "inbox_not_sent");
                }
            }
        }
        debug!(
            tick = t.0,
            frames_sent = out.done.frames_sent,
            frames_delivered = out.done.frames_delivered,
            "tick_closed"
        );
        let env = follower.envelope(t, Message::MediumDone(out.done));
        ports.to_world.send(&env)?;
        ports.world_wake.ring()?;
        if let Some(w) = watch {
            w(&o.start, &fates);
        }
        self.closed = t;
        self.steps.retain(|k, _| *k > t);
        self.open = None;
        Ok(true)
    }
}
