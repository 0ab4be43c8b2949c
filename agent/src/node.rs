//! The agent's process shell: sleeps on its wake-up event, reads `Observation(t)` and
//! `Inbox(t)`, runs the agent core, publishes exactly one `AgentStep(t)` and wakes the broker
//! (or the world, when the world says there is no broker).

use crate::brain::{Agent, AgentConfig};
use robowire_proto::broker_to_agent::Inbox;
use robowire_proto::codec::{Envelope, Message, Origin};
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::scenario::Scenario;
use robowire_proto::services;
use robowire_proto::transport::{
    Countdown, Domain, Endpoint, Follower, GateWait, Inlet, Outlet, Ringer, Shape,
};
use robowire_proto::world_to_agent::Observation;
use std::collections::BTreeMap;
use tracing::{debug, debug_span, info, info_span, warn};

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
    /// How long it waits for a world to take it into a run before it gives up.
    pub startup_timeout: std::time::Duration,
    /// Fault injection: the process ends itself (abort or SIGKILL, no cleanup) on reaching
    /// this tick, before stepping it.
    pub fault: Option<robowire_proto::fault::FaultAt>,
    /// Fault injection: `(tick, ms)`: on reaching the tick the process stands still for that
    /// long before stepping it, as if stopped (SIGSTOP) and resumed.
    pub pause: Option<(u64, u64)>,
    /// Its MAC key for signing model updates and the center's public key.
    pub keys: robowire_proto::trust::RobotKeys,
    /// With typed dirt: write the final model and samples here when the run ends.
    pub samples_out: Option<std::path::PathBuf>,
    /// Resume from this checkpoint file if it exists, and write it (atomically) after every
    /// this many ticks.
    pub checkpoint: Option<(std::path::PathBuf, u64)>,
}

/// Why the agent process failed.
pub type AgentNodeError = robowire_proto::transport::FollowerError;

/// What a recording sees of the agent: the agent after each step, once the step is sent.
pub type Watch<'a> = dyn FnMut(&Agent, Tick) + 'a;

/// How often a step refused by a full subscriber queue is sent again, a millisecond apart.
pub const STEP_RESENDS: u32 = 20;

/// Runs the agent until the world says the run is over. `watch`, when given, sees the agent
/// after every step ([`Watch`]).
pub fn serve(
    cfg: &AgentNodeConfig,
    mut watch: Option<&mut Watch<'_>>,
) -> Result<(), AgentNodeError> {
    let s = &cfg.scenario;
    let n = s.agents as usize;
    let id = cfg.id;
    let _agent_span = info_span!("agent", agent_id = id.0).entered();
    if let Err(e) = robowire_proto::transport::run_as_batch() {
        warn!(error = %e, "batch_scheduling_refused");
    }
    let ep = Endpoint::create(&cfg.domain, &services::agent_node(id))?;
    let mut agent_cfg = AgentConfig::from_scenario(s, id);
    agent_cfg.keys = cfg.keys;
    let mut shell = Shell {
        observations: ep.inlet(&services::observations(id), Shape::one_to_one())?,
        inbox: ep.inlet(&services::inbox(id), Shape::one_to_one())?,
        steps: ep.outlet(services::STEPS, Shape::many_to_few(n))?,
        broker_wake: ep.ringer(services::BROKER_WAKE, cfg.wake_peers)?,
        world_wake: ep.ringer(services::WORLD_WAKE, cfg.wake_peers)?,
        core: Agent::new(agent_cfg),
        follower: Follower::new(
            Origin::Agent(id),
            s.to_toml(),
            cfg.startup_timeout,
            &cfg.domain,
        ),
        inboxes: BTreeMap::new(),
        last_tick: Tick(0),
        countdown: None,
    };
    let digest = crate::checkpoint::scenario_digest(&s.to_toml());
    if let Some((path, _)) = &cfg.checkpoint {
        resume(&mut shell.core, path, digest)?;
    }
    // The world wakes all its agents at once through the host's gate.
    let mut gate = GateWait::new(&cfg.domain);
    if let Some(f) = cfg.fault.filter(|f| f.tick == 0) {
        // Tick 0 is start-up: the process dies with its services open, before its hello.
        warn!(fault = f.fault.name(), "fault_injected_in_start_up");
        f.strike();
    }
    loop {
        shell.follower.hello(&mut shell.steps, &shell.world_wake);
        let seen = gate.look();
        match shell.read_observations()? {
            Read::Shutdown(reason) => {
                shell.shut_down(&reason, cfg.samples_out.as_deref());
                return Ok(());
            }
            Read::Observation(obs) if obs.tick > shell.last_tick => {
                if !shell.follower.joined() {
                    shell.follower.join();
                    shell.countdown = Countdown::open(&cfg.domain)
                        .inspect_err(|e| warn!(error = %e, "countdown_not_opened"))
                        .ok();
                }
                let t = obs.tick;
                if let Some((_, ms)) = cfg.pause.filter(|p| p.0 == t.0) {
                    warn!(tick = t.0, ms, "pause_injected");
                    std::thread::sleep(std::time::Duration::from_millis(ms));
                }
                shell.step(obs, cfg.fault)?;
                if let Some((path, _)) = cfg.checkpoint.as_ref().filter(|c| t.0 % c.1 == 0) {
                    save(&shell.core, path, t, digest);
                }
                if let Some(w) = &mut watch {
                    w(&shell.core, t);
                }
                continue;
            }
            Read::Observation(_) | Read::Nothing => {}
        }
        // An agent's waits have no deadline of their own (the world and the broker keep the
        // tick's): the timeout only bounds what a lost wake-up costs and paces the hellos.
        let wake = gate.wait(seen, services::AGENT_TIMER)?;
        let last = shell.last_tick.0;
        shell.follower.woke(&ep, wake, last)?;
    }
}

/// The agent process's ports and state.
struct Shell {
    observations: Inlet,
    inbox: Inlet,
    steps: Outlet,
    broker_wake: Ringer,
    world_wake: Ringer,
    core: Agent,
    follower: Follower,
    inboxes: BTreeMap<Tick, Inbox>,
    last_tick: Tick,
    /// The world's count of the tick's steps still to come (opened on joining).
    countdown: Option<Countdown>,
}

/// What the world said since the last look.
enum Read {
    Nothing,
    Observation(Observation),
    Shutdown(String),
}

impl Shell {
    /// Drains the observations: only the newest counts, so an agent that fell behind catches
    /// up; a shutdown ends the run.
    fn read_observations(&mut self) -> Result<Read, AgentNodeError> {
        let mut latest: Option<Observation> = None;
        while let Some(msg) = self.observations.receive()? {
            let env = match msg {
                Ok(env) => env,
                Err(e) => {
                    let service = self.observations.service();
                    warn!(service, error = %e, "malformed_message");
                    continue;
                }
            };
            self.follower.heard(&env);
            match env.body {
                Message::Observation(o) if latest.as_ref().is_none_or(|l| l.tick < o.tick) => {
                    latest = Some(o);
                }
                Message::Shutdown { reason } => return Ok(Read::Shutdown(reason)),
                _ => {}
            }
        }
        Ok(latest.map_or(Read::Nothing, Read::Observation))
    }

    /// Inbox(t) is published before MediumDone(t-1), hence before Observation(t): having seen
    /// the observation, the inbox is there to read.
    fn read_inboxes(&mut self) -> Result<(), AgentNodeError> {
        while let Some(msg) = self.inbox.receive()? {
            match msg {
                Ok(Envelope {
                    body: Message::Inbox(i),
                    ..
                }) => {
                    self.inboxes.insert(i.tick, i);
                }
                Ok(_) => {}
                Err(e) => warn!(service = self.inbox.service(), error = %e, "malformed_message"),
            }
        }
        Ok(())
    }

    /// One tick: read the inbox, run the core, publish the step and wake the broker (or the
    /// world, when it says there is no broker).
    fn step(
        &mut self,
        obs: Observation,
        fault: Option<robowire_proto::fault::FaultAt>,
    ) -> Result<(), AgentNodeError> {
        self.read_inboxes()?;
        let t = obs.tick;
        if let Some(f) = fault.filter(|f| f.due(t.0)) {
            warn!(tick = t.0, fault = f.fault.name(), "fault_injected");
            f.strike();
        }
        // Debug level: a span at the default level cost an agent process as much as its
        // robot's step; every warning inside carries its tick.
        let _span = debug_span!("tick", tick = t.0).entered();
        let inbox_t = self.inboxes.remove(&t).unwrap_or(Inbox {
            tick: t,
            frames: Vec::new(),
        });
        self.inboxes.retain(|k, _| *k > t);
        let step = self.core.step(&obs, &inbox_t);
        debug!(
            action = step.action.name(),
            x = self.core.pos().x,
            y = self.core.pos().y,
            frames_in = inbox_t.frames.len(),
            frames_out = step.frames.len(),
            "step"
        );
        let env = self.follower.envelope(t, Message::Step(step));
        self.publish_step(t, &env);
        // The collector (the broker, or the world without one) is woken once a tick, by the
        // step that completes it; without the shared count, by every step.
        if self.countdown.as_ref().is_none_or(|c| c.count_off(t.0, 1)) {
            if obs.broker_alive {
                self.broker_wake.ring()?;
            } else {
                self.world_wake.ring()?;
            }
        }
        self.last_tick = t;
        Ok(())
    }

    /// Publishes the step. A subscriber whose queue is full (one that has not read for a
    /// while) refuses it while the others have it; sent again every millisecond, up to
    /// [`STEP_RESENDS`] times, it reaches the one behind once that one reads (a duplicate is
    /// harmless: world and broker keep one step per agent and tick). Still refused, the tick
    /// counts this agent late where the step is missing.
    fn publish_step(&mut self, t: Tick, env: &Envelope) {
        let mut resent = 0;
        while let Err(e) = self.steps.send(env) {
            if resent == STEP_RESENDS {
                warn!(tick = t.0, error = %e, resent, "step_not_delivered");
                return;
            }
            resent += 1;
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        if resent > 0 {
            warn!(tick = t.0, resent, "step_resent");
        }
    }

    /// The run is over: log the counters and write the samples file if asked.
    fn shut_down(&self, reason: &str, samples_out: Option<&std::path::Path>) {
        let st = self.core.stats();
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
        if let Some(path) = samples_out {
            let file = self.core.model_file();
            let json = serde_json::to_vec(&file).expect("serialises");
            if let Err(e) = robowire_proto::files::write_atomic(path, json) {
                warn!(path = %path.display(), error = %e, "samples_not_written");
            }
        }
    }
}

/// Resumes `agent` from the checkpoint at `path`, if there is one. A file that is there but
/// does not decode, or is another robot's or scenario's, stops the process naming it: the
/// file is only ever replaced whole (by rename), so it is not a torn write.
fn resume(agent: &mut Agent, path: &std::path::Path, digest: u64) -> Result<(), AgentNodeError> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(checkpoint_error(path, &e.to_string())),
    };
    let cp = crate::checkpoint::Checkpoint::decode(&bytes)
        .map_err(|e| checkpoint_error(path, &e.to_string()))?;
    agent
        .restore(&cp, digest)
        .map_err(|e| checkpoint_error(path, &e))?;
    info!(tick = cp.tick.0, path = %path.display(), "checkpoint_restored");
    Ok(())
}

fn checkpoint_error(path: &std::path::Path, why: &str) -> AgentNodeError {
    AgentNodeError::Checkpoint(format!(
        "{}: {why} (remove it to start afresh)",
        path.display()
    ))
}

/// Writes `agent`'s checkpoint after tick `t` (temp file and rename); a failure is logged, the
/// run goes on.
fn save(agent: &Agent, path: &std::path::Path, t: Tick, digest: u64) {
    let bytes = agent.checkpoint(t, digest).encode();
    if let Err(e) = robowire_proto::files::write_atomic(path, bytes) {
        warn!(path = %path.display(), error = %e, "checkpoint_not_written");
    }
}
