//! The broker's process shell: collects each tick's steps from iceoryx2, runs the broker core
//! when every agent the world named has stepped (or the deadline passed), publishes every
//! `Inbox(t+1)` and then `MediumDone(t)`, and wakes the world.

use crate::relay::Broker;
use robowire_proto::agent_to_broker::{AgentStep, Hello};
use robowire_proto::codec::{Envelope, Message, Origin};
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::scenario::Scenario;
use robowire_proto::services;
use robowire_proto::transport::{
    Domain, Endpoint, Inlet, Outlet, PeerState, Ringer, Shape, Sleeper, Wake,
};
use robowire_proto::world_to_broker::TickStart;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use tracing::{debug, info, info_span, warn};

use robowire_proto::services::{HELLO_EVERY, POLL, WORLD_CHECK_EVERY};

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
}

/// Why the broker process failed.
pub type BrokerNodeError = robowire_proto::transport::FollowerError;

struct Ports {
    steps: Inlet,
    from_world: Inlet,
    to_world: Outlet,
    inboxes: Vec<Outlet>,
    world_wake: Ringer,
}

struct Open {
    start: TickStart,
    since: Instant,
}

/// Runs the broker until the world says the run is over.
pub fn run(cfg: &BrokerNodeConfig) -> Result<(), BrokerNodeError> {
    let s = &cfg.scenario;
    let n = s.agents as usize;
    let ep = Endpoint::create(&cfg.domain, services::BROKER_NODE)?;
    let mut ports = Ports {
        steps: ep.inlet(services::STEPS, Shape::many_to_few(n))?,
        from_world: ep.inlet(services::WORLD_TO_BROKER, Shape::one_to_one())?,
        to_world: ep.outlet(services::BROKER_TO_WORLD, Shape::one_to_one())?,
        inboxes: (0..n as u16)
            .map(|a| ep.outlet(&services::inbox(AgentId(a)), Shape::one_to_one()))
            .collect::<Result<_, _>>()?,
        world_wake: ep.ringer(services::WORLD_WAKE, cfg.wake_peers)?,
    };
    let bell = ep.bell(services::BROKER_WAKE, cfg.wake_peers)?;
    let mut core = Broker::with_fusion(s, &cfg.grid, cfg.key, cfg.test.clone());
    bell.with_sleeper(|sleeper| main(&ep, &mut ports, &mut core, sleeper))?
}

fn main(
    ep: &Endpoint,
    ports: &mut Ports,
    core: &mut Broker,
    sleeper: &Sleeper<'_>,
) -> Result<(), BrokerNodeError> {
    let mut seq = 0u32;
    let mut envelope = |tick: Tick, body: Message| {
        seq = seq.wrapping_add(1);
        Envelope {
            from: Origin::Broker,
            tick,
            seq,
            body,
        }
    };
    let mut open: Option<Open> = None;
    let mut closed = Tick(0);
    let mut steps: BTreeMap<Tick, BTreeMap<AgentId, AgentStep>> = BTreeMap::new();
    let mut joined = false;
    let mut last_hello = Instant::now() - HELLO_EVERY;
    let mut last_world_check = Instant::now();
    loop {
        if !joined && last_hello.elapsed() >= HELLO_EVERY {
            last_hello = Instant::now();
            let env = envelope(
                Tick(0),
                Message::Hello(Hello {
                    pid: std::process::id(),
                }),
            );
            if let Err(e) = ports.to_world.send(&env) {
                debug!(error = %e, "hello_not_sent");
            }
            let _ = ports.world_wake.ring();
        }
        // The world's word first: it is published before any step of its tick.
        while let Some(msg) = ports.from_world.receive()? {
            match msg {
                Ok(env) => match env.body {
                    Message::TickStart(start) if start.tick > closed => {
                        joined = true;
                        let since = match &open {
                            Some(o) if o.start.tick == start.tick => o.since,
                            _ => Instant::now(),
                        };
                        open = Some(Open { start, since });
                    }
                    Message::Shutdown { reason } => {
                        info!(%reason, frames = core.totals().frames_sent, "broker_shutdown");
                        return Ok(());
                    }
                    _ => {}
                },
                Err(e) => {
                    warn!(service = services::WORLD_TO_BROKER, error = %e, "malformed_message")
                }
            }
        }
        while let Some(msg) = ports.steps.receive()? {
            match msg {
                Ok(env) => {
                    if let (Origin::Agent(a), Message::Step(step)) = (env.from, env.body) {
                        if step.tick > closed {
                            steps.entry(step.tick).or_default().insert(a, step);
                        }
                    }
                }
                Err(e) => warn!(service = services::STEPS, error = %e, "malformed_message"),
            }
        }
        if let Some(o) = &open {
            let t = o.start.tick;
            let have = steps.get(&t).map_or(0, |m| {
                o.start.live.iter().filter(|a| m.contains_key(a)).count()
            });
            let deadline = Duration::from_millis(o.start.deadline_ms as u64);
            if have == o.start.live.len() || o.since.elapsed() >= deadline {
                let _span = info_span!("tick", tick = t.0).entered();
                let arrived: Vec<(AgentId, AgentStep)> =
                    steps.remove(&t).unwrap_or_default().into_iter().collect();
                if have < o.start.live.len() {
                    warn!(
                        tick = t.0,
                        have,
                        live = o.start.live.len(),
                        "deadline_passed"
                    );
                }
                let out = core.step(&o.start, &arrived);
                for (a, inbox) in out.inboxes {
                    let env = envelope(t, Message::Inbox(inbox));
                    if let Some(outlet) = ports.inboxes.get_mut(a.index()) {
                        if let Err(e) = outlet.send(&env) {
                            warn!(agent = a.0, error = %e, "inbox_not_sent");
                        }
                    }
                }
                debug!(
                    tick = t.0,
                    frames_sent = out.done.frames_sent,
                    frames_delivered = out.done.frames_delivered,
                    "tick_closed"
                );
                let env = envelope(t, Message::MediumDone(out.done));
                ports.to_world.send(&env)?;
                ports.world_wake.ring()?;
                closed = t;
                steps.retain(|k, _| *k > t);
                open = None;
                continue;
            }
        }
        let timeout = match &open {
            Some(o) => Duration::from_millis(o.start.deadline_ms as u64)
                .saturating_sub(o.since.elapsed())
                .clamp(Duration::from_millis(1), POLL),
            None => POLL,
        };
        match sleeper.sleep(timeout)? {
            Wake::Terminate => return Err(BrokerNodeError::Terminated),
            Wake::Notified => {}
            Wake::Timeout => {
                if last_world_check.elapsed() >= WORLD_CHECK_EVERY {
                    last_world_check = Instant::now();
                    if joined && ep.peer(services::WORLD_NODE)? != PeerState::Alive {
                        return Err(BrokerNodeError::WorldGone(closed.0));
                    }
                }
            }
        }
    }
}
