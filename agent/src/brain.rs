//! The agent core: one robot's brain as a deterministic state machine. [`Agent::step`] takes
//! the tick's observation and radio inbox and returns the tick's `AgentStep` (action and
//! outgoing frames). No clock, no I/O.

use crate::belief::Belief;
use crate::comm::align::Alignment;
use crate::comm::maps::split;
use crate::comm::team::Team;
use crate::policy::{self, Decision, Policy, View};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robowire_proto::agent_to_broker::AgentStep;
use robowire_proto::broker_to_agent::Inbox;
use robowire_proto::codec;
use robowire_proto::frame::{Beacon, FrameBody, FrameHeader, RadioFrame, Tracked};
use robowire_proto::geom::{Action, Pos};
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::scenario::PolicyKind;
use robowire_proto::scenario::{AlignMode, CommMode, PeerSilence};
use robowire_proto::world_to_agent::Observation;
use std::collections::BTreeMap;

/// What an agent needs to know at start.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentConfig {
    /// Its id.
    pub id: AgentId,
    /// Its policy.
    pub policy: PolicyKind,
    /// The run's seed (each agent derives its own stream from it and its id).
    pub seed: u64,
    /// The error probability of dirt readings (for its belief update).
    pub pe: f64,
    /// Send a beacon every this many ticks (0: never), with `comm = none`.
    pub beacon_period: u32,
    /// Sharing over the radio.
    pub comm: CommMode,
    /// With sharing, a keyframe every this many ticks.
    pub keyframe_period: u32,
    /// How offsets are found.
    pub align: AlignMode,
    /// What it makes of a silent peer.
    pub peer_silence: robowire_proto::scenario::PeerSilence,
    /// The policy's parameters.
    pub params: policy::PolicyParams,
    /// The dirt-sensing mission and its learning.
    pub fl: robowire_proto::scenario::FlConfig,
    /// Its MAC key for signing model updates and the center's public key.
    pub keys: robowire_proto::trust::RobotKeys,
    /// The medium's latency in ticks (when vertical FL's messages arrive).
    pub latency: u32,
}

impl AgentConfig {
    /// Agent `id`'s part of a scenario.
    pub fn from_scenario(s: &robowire_proto::scenario::Scenario, id: AgentId) -> AgentConfig {
        AgentConfig {
            id,
            policy: s.policy,
            seed: s.seed,
            pe: s.pe,
            beacon_period: s.beacon_period,
            comm: s.comm,
            keyframe_period: s.keyframe_period,
            align: s.align,
            peer_silence: s.peer_silence,
            params: policy::PolicyParams::from_scenario(s),
            fl: s.fl.clone(),
            keys: robowire_proto::trust::RobotKeys {
                mac: [0; robowire_proto::learning::KEY_LEN],
                center: [0; 32],
            },
            latency: s.medium.latency,
        }
    }
}

/// The last beacon heard from a peer (in the peer's own frame).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PeerSeen {
    /// When it was sent.
    pub tick: Tick,
    /// What it said.
    pub beacon: Beacon,
    /// `predict`: its heading and last move as it told them (a [`Tracked`] beacon).
    pub moves: Option<(Action, Action)>,
}

/// Counters of one agent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AgentStats {
    /// Frames sent.
    pub frames_sent: u64,
    /// Frames received and decoded.
    pub frames_received: u64,
    /// Frames received that did not decode (or claimed another sender than the medium says).
    pub frames_rejected: u64,
    /// Map frames missed (gaps in peers' sequence numbers).
    pub map_frames_missed: u64,
    /// Offsets found by rendezvous.
    pub offsets_rendezvous: u64,
    /// Offsets found by composing a peer's offsets.
    pub offsets_relayed: u64,
    /// Offsets found by grid matching (occupancy).
    pub offsets_matched: u64,
    /// Offsets taken from a peer's beacon listing this agent.
    pub offsets_mirrored: u64,
    /// Offsets proposed by both sides from cleaning evidence.
    pub offsets_cleaning: u64,
    /// Offsets taken back: a peer's facts contradicted this agent's sensing, an offset they
    /// were composed from went, or the peer they rest on took them back.
    pub offsets_retracted: u64,
    /// Grid matches tried.
    pub matches_tried: u64,
    /// Grid matches refused as ambiguous.
    pub matches_ambiguous: u64,
    /// Grid matches (or proposals) refused because the peer's aligned group refutes them.
    pub matches_refused: u64,
    /// Proposals withdrawn or not made because their found-clean cells support a proposal to
    /// another peer.
    pub proposals_withdrawn: u64,
    /// Peer facts merged into the own map.
    pub facts_merged: u64,
    /// Peer facts that contradicted what this agent knows (its own sensing: the peer's offset
    /// is taken back; another peer's word: the first word stands).
    pub facts_conflicting: u64,
    /// Model updates sent to the fusion center.
    pub updates_sent: u64,
    /// Global models received and adopted.
    pub globals_adopted: u64,
}

/// One robot's brain.
pub struct Agent {
    cfg: AgentConfig,
    belief: Belief,
    pos: Pos,
    policy: Box<dyn Policy>,
    rng: ChaCha8Rng,
    seq: u32,
    last: Decision,
    stats: AgentStats,
    team: Team,
    map_seq: u32,
    learner: crate::learn::sensor::SensorLearner,
    /// Its heading (the direction of its last move before the latest) and its latest move.
    moves: (Action, Action),
}

impl std::fmt::Debug for Agent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Agent")
            .field("id", &self.cfg.id)
            .field("policy", &self.policy.name())
            .field("pos", &self.pos)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// The seed of agent `id`'s random stream in a run seeded `seed`.
pub fn agent_seed(seed: u64, id: AgentId) -> u64 {
    seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (id.0 as u64 + 1).wrapping_mul(0xd1b5_4a32_d192_ed03)
}

impl Agent {
    /// A fresh agent at the origin of its private frame.
    pub fn new(cfg: AgentConfig) -> Agent {
        Agent {
            belief: Belief::new(cfg.pe),
            pos: Pos::new(0, 0),
            policy: policy::make(cfg.policy, &cfg.params),
            rng: ChaCha8Rng::seed_from_u64(agent_seed(cfg.seed, cfg.id)),
            seq: 0,
            last: Decision::IDLE,
            stats: AgentStats::default(),
            team: Team::new(cfg.id),
            map_seq: 0,
            learner: crate::learn::sensor::SensorLearner::new(&cfg.fl, cfg.id, cfg.keys)
                .with_latency(cfg.latency),
            moves: (Action::Stay, Action::Stay),
            cfg,
        }
    }

    /// Its next frame and map-frame sequence numbers.
    pub(crate) fn counters(&self) -> (u32, u32) {
        (self.seq, self.map_seq)
    }

    /// Its policy's learned state (the Q-table of the Q-learning policies).
    pub(crate) fn policy_learned(&self) -> Vec<(Pos, robowire_proto::geom::Action, f64)> {
        self.policy.learned()
    }

    /// Takes over a checkpoint's map, model, Q-table and counters (checked by
    /// `Agent::restore`).
    pub(crate) fn resume(&mut self, cp: &crate::checkpoint::Checkpoint) -> Result<(), String> {
        if let Some(bad) = cp.q_table.iter().find(|(_, _, q)| !q.is_finite()) {
            return Err(format!(
                "the checkpoint's Q-table holds {} at {:?}",
                bad.2, bad.0
            ));
        }
        if !self.learner.owns(cp.outbox.as_ref()) {
            return Err("the checkpoint's unacknowledged update is not this robot's".into());
        }
        self.learner.restore(&cp.model, cp.adopted)?;
        self.learner.set_outbox(cp.outbox.as_ref());
        self.learner.relay.carry_on(&cp.relay);
        self.policy.relearn(&cp.q_table);
        self.belief = cp.belief.clone();
        self.seq = cp.seq;
        self.map_seq = cp.map_seq;
        Ok(())
    }

    /// Its id.
    pub fn id(&self) -> AgentId {
        self.cfg.id
    }

    /// Its keys.
    pub(crate) fn keys(&self) -> &robowire_proto::trust::RobotKeys {
        &self.cfg.keys
    }

    /// Its cell in its private frame.
    pub fn pos(&self) -> Pos {
        self.pos
    }

    /// Its private map.
    pub fn belief(&self) -> &Belief {
        &self.belief
    }

    /// The cell it headed for in its last step, in its private frame (none when it had none).
    pub fn goal(&self) -> Option<Pos> {
        self.last.goal
    }

    /// The last beacon heard from each peer.
    pub fn peers(&self) -> &BTreeMap<AgentId, PeerSeen> {
        self.team.peers()
    }

    /// Its counters.
    pub fn stats(&self) -> AgentStats {
        self.stats
    }

    /// Its dirt classifier and labelled samples.
    pub fn learner(&self) -> &crate::learn::sensor::SensorLearner {
        &self.learner
    }

    /// Its final model and samples for the run folder, with (for `vertical`) where agent 0's
    /// frame lies in its own as far as it knows.
    pub fn model_file(&self) -> crate::learn::sensor::ModelFile {
        let mut f = self.learner.model_file();
        f.frame0 = self.frame0();
        f
    }

    /// Where agent 0's frame lies in its own, as far as it knows (agent 0: the origin).
    fn frame0(&self) -> Option<Pos> {
        match self.cfg.id {
            AgentId(0) => Some(Pos::new(0, 0)),
            _ => self.team.alignment().offset(AgentId(0)),
        }
    }

    /// What it knows of other agents' frames.
    pub fn alignment(&self) -> &Alignment {
        self.team.alignment()
    }

    fn frame(&mut self, tick: Tick, body: FrameBody) -> Vec<u8> {
        let bytes = codec::encode_frame(&RadioFrame {
            header: FrameHeader {
                sender: self.cfg.id,
                tick,
                seq: self.seq,
            },
            body,
        });
        self.seq += 1;
        self.stats.frames_sent += 1;
        bytes
    }

    /// One tick: sense, hear, coordinate, decide, speak.
    pub fn step(&mut self, obs: &Observation, inbox: &Inbox) -> AgentStep {
        self.sense(obs);
        self.hear(obs.tick, inbox);
        let (claims, peer_pos) = self.coordinate(obs.tick);
        let view = View {
            tick: obs.tick,
            pos: self.pos,
            belief: &self.belief,
            obs,
            me: self.cfg.id,
            claims: &claims,
            peer_pos: &peer_pos,
        };
        self.last = self.policy.decide(&view, &mut self.rng);
        let mode = self.learner.choose(self.pos, obs.features.as_deref());
        AgentStep {
            tick: obs.tick,
            action: self.last.action,
            frames: self.speak(obs.tick),
            mode,
            offsets_known: self.alignment().count().min(u16::MAX as usize) as u16,
        }
    }

    fn share(&self) -> bool {
        self.cfg.comm == CommMode::Share
    }

    /// The last tick's outcome and this tick's observation: it stood on `pos` during the last
    /// tick and so cleaned it — unless, with typed dirt, its cleaning mode was wrong: then the
    /// cell is still dirty and the outcome names the true kind. With sharing, the robots next
    /// to it and the oracle's offsets.
    fn sense(&mut self, obs: &Observation) {
        if let Some(o) = obs.last {
            let (heading, latest) = self.moves;
            let heading = if latest == Action::Stay {
                heading
            } else {
                latest
            };
            self.moves = (heading, if o.moved { o.action } else { Action::Stay });
            self.learner.outcome(self.pos, &o);
            if o.wrong_mode.is_none() {
                self.belief.mark_cleaned(self.pos, o.cleaned);
            }
            if o.moved {
                self.pos = self.pos.step(o.action);
            }
        }
        if let Some(p) = obs.pose {
            // Restarted: carry on where the robot stands in its own frame.
            self.pos = p;
        }
        self.belief.observe(self.pos, obs);
        if self.share() {
            self.team.sense(obs, self.pos, &mut self.stats);
        }
    }

    /// The frames the medium delivered: peers' beacons and maps, the fusion center's model.
    fn hear(&mut self, now: Tick, inbox: &Inbox) {
        let share = self.share();
        for d in &inbox.frames {
            let from = d.from();
            let f = match d.frame_ref() {
                Ok(f) if f.header.sender == from && f.within_bounds() => f,
                Ok(_) | Err(_) => {
                    self.stats.frames_rejected += 1;
                    continue;
                }
            };
            self.stats.frames_received += 1;
            let sent = f.header.tick;
            match &f.body {
                FrameBody::Map(m) if share => {
                    self.stats.map_frames_missed += self.team.hear_map(from, m, sent);
                }
                FrameBody::Map(_) => {}
                FrameBody::Update(u) => {
                    self.learner.relay.hear_update(now.0, from, 0, u);
                }
                FrameBody::Global(g) => {
                    if self.learner.adopt(now, 0, g) {
                        self.stats.globals_adopted += 1;
                    }
                }
                FrameBody::Relay(r) => self.hear_relayed(now, r),
                FrameBody::Gossip(g) => self.learner.hear_gossip(from, g),
                FrameBody::Beacon(b) => {
                    let stats = &mut self.stats;
                    self.team.hear_beacon(from, sent, b, now, share, stats);
                }
                FrameBody::Tracked(t) => {
                    let stats = &mut self.stats;
                    self.team
                        .hear_beacon(from, sent, &t.beacon, now, share, stats);
                    self.team.hear_moves(from, sent, (t.heading, t.moved));
                }
                FrameBody::Retracted(list) if share => {
                    let (b, stats) = (&mut self.belief, &mut self.stats);
                    self.team.hear_retractions(from, list, now, b, stats);
                }
                FrameBody::Retracted(_) => {}
                FrameBody::Vertical(v) => self.learner.hear_vertical(now.0, from, v),
            }
        }
    }

    /// A frame a peer relayed: an update to carry on, or a global model to take and carry on.
    fn hear_relayed(&mut self, now: Tick, r: &robowire_proto::frame::Relayed) {
        match &r.item {
            robowire_proto::frame::RelayItem::Update(u) => {
                self.learner.relay.hear_update(now.0, r.origin, r.hops, u);
            }
            robowire_proto::frame::RelayItem::Global(g) => {
                if self.learner.adopt(now, r.hops, g) {
                    self.stats.globals_adopted += 1;
                }
            }
        }
    }

    /// With sharing: grid matching and proposals, merging aligned peers' facts, and the
    /// peers' goals and cells the policy plans around.
    fn coordinate(&mut self, now: Tick) -> (Vec<policy::Claim>, Vec<Pos>) {
        if !self.share() {
            return (Vec::new(), Vec::new());
        }
        if self.cfg.align == AlignMode::RendezvousMatch {
            self.team.try_match(now, &self.belief, &mut self.stats);
            self.team
                .check_proposals(now, &self.belief, &mut self.stats);
        }
        self.team.merge_into(&mut self.belief, now, &mut self.stats);
        let silence = self.cfg.peer_silence;
        if silence == PeerSilence::Predict {
            self.team.learn_moves(&self.belief);
        }
        self.team.claims_and_positions(now, silence, &self.belief)
    }

    /// What it sends: a model update at a round's start; with sharing a beacon every tick,
    /// the map changes and every `keyframe_period` ticks the whole map; without, a position
    /// beacon every `beacon_period` ticks.
    fn speak(&mut self, now: Tick) -> Vec<Vec<u8>> {
        let mut frames = Vec::new();
        let fresh = self.learner.round(now);
        let made = fresh.is_some();
        if let Some(update) = fresh {
            frames.push(self.frame(now, FrameBody::Update(update)));
            self.stats.updates_sent += 1;
        }
        if let Some(g) = self.learner.take_gossip(now) {
            frames.push(self.frame(now, FrameBody::Gossip(g)));
        }
        if self.share() {
            let beacon = self.team.beacon(self.pos, self.last.goal);
            let body = if self.cfg.peer_silence == PeerSilence::Predict {
                let (heading, moved) = self.moves;
                FrameBody::Tracked(Tracked {
                    beacon,
                    heading,
                    moved,
                })
            } else {
                FrameBody::Beacon(beacon)
            };
            frames.push(self.frame(now, body));
            let retracted = self.team.retractions();
            if !retracted.is_empty() {
                frames.push(self.frame(now, FrameBody::Retracted(retracted)));
            }
            let changes = self.belief.take_changes();
            let mut bodies = split(&changes, &mut self.map_seq, false);
            if changes.is_empty() {
                bodies.clear();
            }
            if now.0.is_multiple_of(self.cfg.keyframe_period.max(1) as u64) {
                bodies.extend(split(&self.belief.all_facts(), &mut self.map_seq, true));
            }
            for m in bodies {
                frames.push(self.frame(now, FrameBody::Map(m)));
            }
            self.belief.recycle_changes(changes);
        } else {
            self.belief.clear_changes();
            if self.cfg.beacon_period > 0 && now.0.is_multiple_of(self.cfg.beacon_period as u64) {
                let beacon = Beacon {
                    pos: self.pos,
                    goal: self.last.goal,
                    offsets: Vec::new(),
                    proposals: Vec::new(),
                };
                frames.push(self.frame(now, FrameBody::Beacon(beacon)));
            }
        }
        // Resends and relays last, so that they do not shift the other frames' draws.
        if let Some(update) = (!made).then(|| self.learner.resend(now)).flatten() {
            frames.push(self.frame(now, FrameBody::Update(update)));
            self.stats.updates_sent += 1;
        }
        for r in self.learner.relay_due(now) {
            frames.push(self.frame(now, FrameBody::Relay(r)));
        }
        let frame0 = self.frame0();
        for v in self.learner.vertical_due(now.0, frame0) {
            frames.push(self.frame(now, FrameBody::Vertical(v)));
        }
        frames
    }
}
