//! Export threads: each blocks on one local wake-up (iceoryx2 ports belong to the thread that
//! made them), drains the services it serves, checks every sample and puts it on its Zenoh key.
//!
//! - on the hub, one thread per remote agent, woken by the agent's own wake-up, forwards its
//!   inbox and observations (inbox first, so an agent never sees a tick's observation before
//!   that tick's frames, as on one host);
//! - on a spoke, one thread woken by the broker's wake-up forwards the local agents' steps, and
//!   a relay turns the world's wake-up (an agent's hello, a step without a broker) into the
//!   broker's.

use crate::route::{check, Drop, Kind, Service};
use crate::GatewayError;
use robowire_proto::ids::AgentId;
use robowire_proto::services;
use robowire_proto::transport::{Domain, Endpoint, GateWait, Inlet, Shape, Wake};
use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, RwLock};
use std::thread::JoinHandle;
use zenoh::Wait;

/// Counters the shell and its threads share.
#[derive(Debug, Default)]
pub(crate) struct Counters {
    pub sent: AtomicU64,
    pub received: AtomicU64,
    pub unsent: AtomicU64,
    pub undeliverable: AtomicU64,
    pub dropped: [AtomicU64; Drop::ALL.len()],
}

impl Counters {
    pub fn dropped(&self, why: Drop, service: &str) {
        self.dropped[why as usize].fetch_add(1, Ordering::Relaxed);
        tracing::warn!(service, reason = why.name(), "gateway_dropped");
    }
}

/// What an export thread needs from the shell.
#[derive(Clone)]
pub(crate) struct Ctx {
    pub domain: Domain,
    pub session: zenoh::Session,
    pub prefix: String,
    pub counters: Arc<Counters>,
    /// The agents served: on the hub, remote agents whose export runs; on a spoke, local
    /// agents whose keys are subscribed and whose token is declared (their steps may go out).
    pub served: Arc<RwLock<BTreeSet<AgentId>>>,
}

/// What a thread exports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Export {
    /// Hub: one remote agent's inbox and observations.
    Agent(AgentId),
    /// Spoke: the local agents' steps.
    Steps,
    /// Spoke: the world's wake-up, rung on as the broker's.
    Relay,
}

/// A running export thread.
pub(crate) struct Running {
    stop: Arc<AtomicBool>,
    join: Option<JoinHandle<()>>,
}

impl Running {
    /// Stops the thread and waits for it (at most one bell timer period).
    pub fn stop(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(j) = self.join.take() {
            let _ = j.join();
        }
    }
}

/// Maps a Zenoh error to the gateway's, saying what was being done.
pub(crate) fn zenoh_err(what: String) -> impl FnOnce(zenoh::Error) -> GatewayError {
    move |e| GatewayError::Zenoh {
        what,
        detail: e.to_string(),
    }
}

/// A reliable, unbatched publisher of `service` that never delivers to this session.
fn publisher(
    ctx: &Ctx,
    service: Service,
) -> Result<zenoh::pubsub::Publisher<'static>, GatewayError> {
    let key = service.key(&ctx.prefix);
    ctx.session
        .declare_publisher(key.clone())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(true)
        .allowed_destination(zenoh::sample::Locality::Remote)
        .wait()
        .map_err(zenoh_err(format!("publisher {key}")))
}

/// Starts the thread; returns once its ports are open (or with the reason they are not).
pub(crate) fn spawn(what: Export, ctx: Ctx) -> Result<Running, GatewayError> {
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = mpsc::channel();
    let flag = stop.clone();
    let join = std::thread::Builder::new()
        .name(format!("gw-{what:?}"))
        .spawn(move || {
            let result = match what {
                Export::Agent(a) => agent(a, &ctx, &flag, &ready_tx),
                Export::Steps => steps(&ctx, &flag, &ready_tx),
                Export::Relay => relay(&ctx, &flag, &ready_tx),
            };
            if let Err(e) = result {
                // Before the ports were open the error goes to the shell; after, to the log.
                if ready_tx.send(Err(e.to_string())).is_err() {
                    tracing::warn!(export = ?what, error = %e, "gateway_export_failed");
                }
            }
        })
        .map_err(|e| GatewayError::Zenoh {
            what: "export thread".into(),
            detail: e.to_string(),
        })?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(Running {
            stop,
            join: Some(join),
        }),
        Ok(Err(why)) => {
            let _ = join.join();
            Err(GatewayError::Zenoh {
                what: format!("export {what:?}"),
                detail: why,
            })
        }
        Err(_) => Err(GatewayError::Zenoh {
            what: format!("export {what:?}"),
            detail: "the thread died".into(),
        }),
    }
}

type Ready = mpsc::Sender<Result<(), String>>;

/// Drains `inlet`, checking each sample; the good ones are appended to `out` with their
/// service.
fn drain(ctx: &Ctx, inlet: &Inlet, service: Service, out: &mut Vec<(Service, Kind, Vec<u8>)>) {
    let mut buf = Vec::new();
    loop {
        match inlet.receive_bytes(&mut buf) {
            Ok(true) => match check(service, &buf) {
                Ok(kind) => out.push((service, kind, std::mem::take(&mut buf))),
                Err(why) => ctx.counters.dropped(why, inlet.service()),
            },
            Ok(false) => return,
            Err(e) => {
                tracing::warn!(error = %e, "gateway_receive_failed");
                return;
            }
        }
    }
}

fn put(ctx: &Ctx, publisher: &zenoh::pubsub::Publisher<'static>, bytes: Vec<u8>) {
    match publisher.put(bytes).wait() {
        Ok(()) => {
            ctx.counters.sent.fetch_add(1, Ordering::Relaxed);
        }
        Err(e) => {
            ctx.counters.unsent.fetch_add(1, Ordering::Relaxed);
            tracing::error!(key = %publisher.key_expr(), error = %e, "gateway_put_failed");
        }
    }
}

/// Hub: a remote agent's inbox and observations, woken by the world's gate as the agent
/// would be.
fn agent(a: AgentId, ctx: &Ctx, stop: &AtomicBool, ready: &Ready) -> Result<(), GatewayError> {
    let ep = Endpoint::join(&ctx.domain, &format!("gateway.out-{a}"))?;
    let inbox = ep.inlet(&services::inbox(a), Shape::one_to_one())?;
    let obs = ep.inlet(&services::observations(a), Shape::one_to_one())?;
    let mut gate = GateWait::new(&ctx.domain);
    let to_inbox = publisher(ctx, Service::Inbox(a))?;
    let to_obs = publisher(ctx, Service::Observations(a))?;
    let _ = ready.send(Ok(()));
    let (mut inboxes, mut observations) = (Vec::new(), Vec::new());
    while !stop.load(Ordering::Relaxed) {
        let seen = gate.look();
        // Inbox, observations, inbox again: an observation is published after its tick's
        // inbox, so every inbox that precedes a drained observation goes out before it.
        drain(ctx, &inbox, Service::Inbox(a), &mut inboxes);
        drain(ctx, &obs, Service::Observations(a), &mut observations);
        drain(ctx, &inbox, Service::Inbox(a), &mut inboxes);
        for (_, _, b) in inboxes.drain(..) {
            put(ctx, &to_inbox, b);
        }
        for (_, _, b) in observations.drain(..) {
            put(ctx, &to_obs, b);
        }
        if gate.wait(seen, services::POLL)? == Wake::Terminate {
            break;
        }
    }
    Ok(())
}

/// Spoke: the local agents' steps and hellos, woken by the broker's wake-up.
fn steps(ctx: &Ctx, stop: &AtomicBool, ready: &Ready) -> Result<(), GatewayError> {
    let ep = Endpoint::join(&ctx.domain, "gateway.steps")?;
    let inlet = ep.inlet(services::STEPS, Shape::many_to_few(1))?;
    let bell = ep.bell(services::BROKER_WAKE, 1)?;
    let to_hub = publisher(ctx, Service::Steps)?;
    bell.with_sleeper(|sleeper| {
        let _ = ready.send(Ok(()));
        let mut out = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            drain(ctx, &inlet, Service::Steps, &mut out);
            for (_, kind, bytes) in out.drain(..) {
                let a = match kind {
                    Kind::Step(a, _) | Kind::Hello(a) => a,
                    _ => continue,
                };
                if ctx.served.read().is_ok_and(|r| r.contains(&a)) {
                    put(ctx, &to_hub, bytes);
                } else if matches!(kind, Kind::Hello(_)) {
                    ctx.counters.dropped(Drop::NotReady, services::STEPS);
                } else {
                    ctx.counters.dropped(Drop::NotServed, services::STEPS);
                }
            }
            if sleeper.sleep(services::POLL)? == Wake::Terminate {
                break;
            }
        }
        Ok(())
    })?
}

/// Spoke: the world's wake-up rung on as the broker's, which the steps thread waits on.
fn relay(ctx: &Ctx, stop: &AtomicBool, ready: &Ready) -> Result<(), GatewayError> {
    let ep = Endpoint::join(&ctx.domain, "gateway.relay")?;
    let bell = ep.bell(services::WORLD_WAKE, 1)?;
    let ringer = ep.ringer(services::BROKER_WAKE, 1)?;
    bell.with_sleeper(|sleeper| {
        let _ = ready.send(Ok(()));
        while !stop.load(Ordering::Relaxed) {
            match sleeper.sleep(services::POLL)? {
                Wake::Notified => ringer.ring()?,
                Wake::Timeout => {}
                Wake::Terminate => break,
            }
        }
        Ok(())
    })?
}
