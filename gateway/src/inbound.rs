//! Samples from the network, checked and published in the local domain on the thread Zenoh
//! delivers them on, with the wake-ups they need. iceoryx2 ports belong to the thread that
//! made them, so each delivering thread keeps its own node (`gateway.in-<n>`) and ports, made
//! at its first sample: no hand-over to another thread between the network and the robot.
//!
//! Publishers of one service on several threads do not reorder what a robot sees: each tick
//! brings one step per agent (the next comes only after the next observation), and an inbox
//! is published before the observation that follows it, whichever thread publishes either.

use crate::export::Counters;
use crate::route::{check, Drop, Kind, Service};
use crate::GatewayError;
use robowire_proto::ids::AgentId;
use robowire_proto::services;
use robowire_proto::transport::{Countdown, Domain, Endpoint, Gate, Outlet, Ringer, Shape};
use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, RwLock};

/// What the delivering threads share with the shell.
#[derive(Debug)]
pub(crate) struct Inbound {
    pub domain: Domain,
    pub prefix: String,
    pub counters: Arc<Counters>,
    /// The agents served: the same set as the export threads' `Ctx::served`.
    pub served: Arc<RwLock<BTreeSet<AgentId>>>,
    /// Hub: the broker runs (it collects the tick's steps; else the world does).
    pub broker_here: AtomicBool,
}

/// One thread's ports in one domain, opened when first needed.
struct Ports {
    ep: Endpoint,
    /// Hub: one publisher of steps per remote agent (each with its own queue at the world).
    steps: BTreeMap<AgentId, Outlet>,
    /// Spoke: observations and inbox publishers of each local agent.
    agents: BTreeMap<AgentId, (Outlet, Outlet)>,
    /// Spoke: the host's gate, which the local agents wait on (the shell creates it).
    gate: Option<Gate>,
    world_wake: Option<Ringer>,
    broker_wake: Option<Ringer>,
    countdown: Option<Countdown>,
}

static THREADS: AtomicU64 = AtomicU64::new(0);

fn ring(r: &Option<Ringer>) -> Result<(), GatewayError> {
    if let Some(r) = r {
        r.ring()?;
    }
    Ok(())
}

thread_local! {
    /// This thread's ports, by domain name.
    static PORTS: RefCell<BTreeMap<String, Ports>> = const { RefCell::new(BTreeMap::new()) };
}

impl Inbound {
    /// A sample from the network: checked, published locally, and the wake-up rung.
    pub fn on_sample(&self, key: &str, bytes: &[u8]) {
        let Some(service) = Service::of_key(&self.prefix, key) else {
            return self.counters.dropped(Drop::NotServed, key);
        };
        let kind = match check(service, bytes) {
            Ok(k) => k,
            Err(why) => return self.counters.dropped(why, key),
        };
        let a = match kind {
            Kind::Step(a, _) | Kind::Hello(a) | Kind::ForAgent(a) | Kind::Inbox(a) => a,
        };
        if !self.served.read().is_ok_and(|s| s.contains(&a)) {
            // A hello is said again until the agent is taken in; anything else is lost.
            let why = match kind {
                Kind::Hello(_) => Drop::NotReady,
                _ => Drop::NotServed,
            };
            return self.counters.dropped(why, key);
        }
        let result = PORTS.with(|cell| {
            let mut all = cell.borrow_mut();
            if !all.contains_key(self.domain.name()) {
                let n = THREADS.fetch_add(1, Ordering::Relaxed);
                let ep = Endpoint::join(&self.domain, &format!("gateway.in-{n}"))?;
                all.insert(self.domain.name().to_string(), Ports::new(ep));
            }
            let ports = all.get_mut(self.domain.name()).expect("just made");
            match kind {
                Kind::Step(..) | Kind::Hello(_) => {
                    let broker = self.broker_here.load(Ordering::Relaxed);
                    ports.step((&self.domain, broker), a, kind, bytes)
                }
                _ => ports.for_agent(&self.domain, a, kind, bytes),
            }
        });
        match result {
            Ok(()) => drop(self.counters.received.fetch_add(1, Ordering::Relaxed)),
            Err(e) => {
                self.counters.undeliverable.fetch_add(1, Ordering::Relaxed);
                tracing::error!(key, error = %e, "gateway_publish_failed");
            }
        }
    }
}

impl Ports {
    fn new(ep: Endpoint) -> Ports {
        Ports {
            ep,
            steps: BTreeMap::new(),
            agents: BTreeMap::new(),
            world_wake: None,
            broker_wake: None,
            countdown: None,
            gate: None,
        }
    }

    /// Hub: a remote agent's step or hello, published as its own; a step counts the agent off
    /// the tick (and rings the collector when it completes the tick), a hello wakes the world.
    fn step(
        &mut self,
        (d, broker): (&Domain, bool),
        a: AgentId,
        kind: Kind,
        bytes: &[u8],
    ) -> Result<(), GatewayError> {
        if let std::collections::btree_map::Entry::Vacant(e) = self.steps.entry(a) {
            e.insert(self.ep.outlet(services::STEPS, Shape::many_to_few(1))?);
        }
        if self.world_wake.is_none() {
            self.world_wake = Some(self.ep.ringer(services::WORLD_WAKE, 1)?);
        }
        if self.broker_wake.is_none() {
            self.broker_wake = self.ep.ringer(services::BROKER_WAKE, 1).ok();
        }
        if self.countdown.is_none() {
            self.countdown = Countdown::open(d).ok();
        }
        if let Some(o) = self.steps.get_mut(&a) {
            o.send_raw(bytes)?;
        }
        let complete = match kind {
            Kind::Step(_, t) => self.countdown.as_ref().is_none_or(|c| c.count_off(t.0, 1)),
            _ => false,
        };
        // The tick's collector (the broker when it runs) is rung as an agent here would;
        // the world too, which then reads the steps while the broker works (measured faster
        // across hosts than leaving the world asleep until the broker is done).
        if complete && broker {
            ring(&self.broker_wake)?;
        }
        if complete || matches!(kind, Kind::Hello(_)) {
            ring(&self.world_wake)?;
        }
        Ok(())
    }

    /// Spoke: the world's observation or the broker's inbox for a local agent; an observation
    /// (or a shutdown) opens the host's gate, which wakes the agents.
    fn for_agent(
        &mut self,
        d: &Domain,
        a: AgentId,
        kind: Kind,
        bytes: &[u8],
    ) -> Result<(), GatewayError> {
        if let std::collections::btree_map::Entry::Vacant(e) = self.agents.entry(a) {
            let obs = self
                .ep
                .outlet(&services::observations(a), Shape::one_to_one())?;
            let inbox = self.ep.outlet(&services::inbox(a), Shape::one_to_one())?;
            e.insert((obs, inbox));
        }
        let Some((obs, inbox)) = self.agents.get_mut(&a) else {
            return Ok(());
        };
        match kind {
            Kind::Inbox(_) => drop(inbox.send_raw(bytes)?),
            _ => {
                obs.send_raw(bytes)?;
                if self.gate.is_none() {
                    self.gate = Gate::open(d).ok();
                }
                // No gate yet: the agents look again at their next timeout.
                if let Some(g) = &self.gate {
                    g.open_all()?;
                }
            }
        }
        Ok(())
    }
}
