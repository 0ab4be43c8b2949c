//! The agent's process shell: sleeps on its wake-up event, reads `Observation(t)` and
//! `Inbox(t)`, runs the agent core, publishes exactly one `AgentStep(t)` and wakes the broker
//! (or the world, when the world says there is no broker).

use crate::brain::{Agent, AgentConfig};
use robowire_proto::agent_to_broker::Hello;
use robowire_proto::broker_to_agent::Inbox;
use robowire_proto::codec::{Envelope, Message, Origin};
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::scenario::Scenario;
use robowire_proto::services;
use robowire_proto::transport::{Domain, Endpoint, PeerState, Shape, Wake};
use robowire_proto::world_to_agent::Observation;
use std::collections::BTreeMap;
use std::time::Instant;
use tracing::{debug, info, info_span, warn};

use robowire_proto::services::{HELLO_EVERY, POLL, WORLD_CHECK_EVERY};

/// What an agent process needs.
#[derive(Clone, Debug)]
pub struct AgentNodeConfig {
    /// The resolved scenario.
    pub scenario: Scenario,
    /// The domain.
    pub domain: Domain,
    /// This agent.
    pub id: AgentId,
    /// Notifier bound of the world's and broker's wake-up events (must match the world's).
    pub wake_peers: usize,
    /// Notifier bound of the agent's own wake-up event (must match the world's).
    pub own_wake_peers: usize,
    /// Fault injection: abort the process (no cleanup, like a crash) on reaching this tick.
    pub crash_at_tick: Option<u64>,
    /// The run's key for signing model updates.
    pub key: [u8; robowire_proto::learning::KEY_LEN],
    /// With typed dirt: write the final model and samples here when the run ends.
    pub samples_out: Option<std::path::PathBuf>,
}

/// Why the agent process failed.
pub type AgentNodeError = robowire_proto::transport::FollowerError;

/// Runs the agent until the world says the run is over.
pub fn run(cfg: &AgentNodeConfig) -> Result<(), AgentNodeError> {
    let s = &cfg.scenario;
    let n = s.agents as usize;
    let id = cfg.id;
    let _agent_span = info_span!("agent", agent_id = id.0).entered();
    let ep = Endpoint::create(&cfg.domain, &services::agent_node(id))?;
    let observations = ep.inlet(&services::observations(id), Shape::one_to_one())?;
    let inbox = ep.inlet(&services::inbox(id), Shape::one_to_one())?;
    let mut steps = ep.outlet(services::STEPS, Shape::many_to_few(n))?;
    let broker_wake = ep.ringer(services::BROKER_WAKE, cfg.wake_peers)?;
    let world_wake = ep.ringer(services::WORLD_WAKE, cfg.wake_peers)?;
    let bell = ep.bell(&services::agent_wake(id), cfg.own_wake_peers)?;
    let mut agent_cfg = AgentConfig::from_scenario(s, id);
    agent_cfg.key = cfg.key;
    let mut core = Agent::new(agent_cfg);
    let mut seq = 0u32;
    let mut envelope = |tick: Tick, body: Message| {
        seq = seq.wrapping_add(1);
        Envelope {
            from: Origin::Agent(id),
            tick,
            seq,
            body,
        }
    };
    bell.with_sleeper(|sleeper| {
        let mut joined = false;
        let mut last_hello = Instant::now() - HELLO_EVERY;
        let mut last_world_check = Instant::now();
        let mut inboxes: BTreeMap<Tick, Inbox> = BTreeMap::new();
        let mut last_tick = Tick(0);
        loop {
            if !joined && last_hello.elapsed() >= HELLO_EVERY {
                last_hello = Instant::now();
                let env = envelope(
                    Tick(0),
                    Message::Hello(Hello {
                        pid: std::process::id(),
                    }),
                );
                if let Err(e) = steps.send(&env) {
                    debug!(error = %e, "hello_not_sent");
                }
                let _ = world_wake.ring();
            }
            // Only the newest observation counts: an agent that fell behind catches up.
            let mut latest: Option<Observation> = None;
            while let Some(msg) = observations.receive()? {
                match msg {
                    Ok(Envelope {
                        body: Message::Observation(o),
                        ..
                    }) => {
                        if latest.as_ref().is_some_and(|l| l.tick >= o.tick) {
                            continue;
                        }
                        latest = Some(o);
                    }
                    Ok(Envelope {
                        body: Message::Shutdown { reason },
                        ..
                    }) => {
                        let st = core.stats();
                        info!(
                            %reason,
                            frames_sent = st.frames_sent,
                            frames_received = st.frames_received,
                            frames_rejected = st.frames_rejected,
                            map_frames_missed = st.map_frames_missed,
                            offsets_rendezvous = st.offsets_rendezvous,
                            offsets_relayed = st.offsets_relayed,
                            offsets_matched = st.offsets_matched,
                            offsets_mirrored = st.offsets_mirrored,
                            offsets_cleaning = st.offsets_cleaning,
                            matches_tried = st.matches_tried,
                            matches_ambiguous = st.matches_ambiguous,
                            matches_refused = st.matches_refused,
                            proposals_withdrawn = st.proposals_withdrawn,
                            facts_merged = st.facts_merged,
                            facts_conflicting = st.facts_conflicting,
                            updates_sent = st.updates_sent,
                            globals_adopted = st.globals_adopted,
                            "agent_shutdown"
                        );
                        if let Some(path) = &cfg.samples_out {
                            let file = core.learner().model_file();
                            let json = serde_json::to_vec(&file).expect("serialises");
                            if let Err(e) = std::fs::write(path, json) {
                                warn!(path = %path.display(), error = %e, "samples_not_written");
                            }
                        }
                        return Ok(());
                    }
                    Ok(_) => {}
                    Err(e) => {
                        warn!(service = observations.service(), error = %e, "malformed_message")
                    }
                }
            }
            if let Some(obs) = latest.filter(|o| o.tick > last_tick) {
                joined = true;
                // Inbox(t) is published before MediumDone(t-1), hence before Observation(t):
                // having seen the observation, the inbox is there to read.
                while let Some(msg) = inbox.receive()? {
                    match msg {
                        Ok(Envelope {
                            body: Message::Inbox(i),
                            ..
                        }) => {
                            inboxes.insert(i.tick, i);
                        }
                        Ok(_) => {}
                        Err(e) => warn!(service = inbox.service(), error = %e, "malformed_message"),
                    }
                }

                let t = obs.tick;
                if cfg.crash_at_tick.is_some_and(|k| t.0 >= k) {
                    warn!(tick = t.0, "crash_injected");
                    std::process::abort();
                }
                let _span = info_span!("tick", tick = t.0).entered();
                let inbox_t = inboxes.remove(&t).unwrap_or(Inbox {
                    tick: t,
                    frames: Vec::new(),
                });
                inboxes.retain(|k, _| *k > t);
                let step = core.step(&obs, &inbox_t);
                debug!(
                    action = step.action.name(),
                    x = core.pos().x,
                    y = core.pos().y,
                    frames_in = inbox_t.frames.len(),
                    frames_out = step.frames.len(),
                    "step"
                );
                let env = envelope(t, Message::Step(step));
                steps.send(&env)?;
                if obs.broker_alive {
                    broker_wake.ring()?;
                } else {
                    world_wake.ring()?;
                }
                last_tick = t;
                continue;
            }
            match sleeper.sleep(if joined {
                POLL
            } else {
                HELLO_EVERY.min(POLL * 5)
            })? {
                Wake::Terminate => return Err(AgentNodeError::Terminated),
                Wake::Notified => {}
                Wake::Timeout => {
                    if last_world_check.elapsed() >= WORLD_CHECK_EVERY {
                        last_world_check = Instant::now();
                        if joined && ep.peer(services::WORLD_NODE)? != PeerState::Alive {
                            return Err(AgentNodeError::WorldGone(last_tick.0));
                        }
                    }
                }
            }
        }
    })?
}
