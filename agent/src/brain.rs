//! The agent core: one robot's brain as a deterministic state machine. [`Agent::step`] takes
//! the tick's observation and radio inbox and returns the tick's `AgentStep` (action and
//! outgoing frames). No clock, no I/O.

use crate::belief::Belief;
use crate::policy::{self, Decision, Policy, View};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robowire_proto::agent_to_broker::AgentStep;
use robowire_proto::broker_to_agent::Inbox;
use robowire_proto::codec;
use robowire_proto::frame::{Beacon, FrameBody, FrameHeader, RadioFrame};
use robowire_proto::geom::Pos;
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::scenario::PolicyKind;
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
    /// Send a beacon every this many ticks (0: never).
    pub beacon_period: u32,
    /// The policy's parameters.
    pub params: policy::PolicyParams,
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
            params: policy::PolicyParams::from_scenario(s),
        }
    }
}

/// The last beacon heard from a peer (in the peer's own frame).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PeerSeen {
    /// When it was sent.
    pub tick: Tick,
    /// What it said.
    pub beacon: Beacon,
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
    peers: BTreeMap<AgentId, PeerSeen>,
    stats: AgentStats,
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
            peers: BTreeMap::new(),
            stats: AgentStats::default(),
            cfg,
        }
    }

    /// Its id.
    pub fn id(&self) -> AgentId {
        self.cfg.id
    }

    /// Its cell in its private frame.
    pub fn pos(&self) -> Pos {
        self.pos
    }

    /// Its private map.
    pub fn belief(&self) -> &Belief {
        &self.belief
    }

    /// The last beacon heard from each peer.
    pub fn peers(&self) -> &BTreeMap<AgentId, PeerSeen> {
        &self.peers
    }

    /// Its counters.
    pub fn stats(&self) -> AgentStats {
        self.stats
    }

    /// The last decision (action and goal).
    pub fn last_decision(&self) -> Decision {
        self.last
    }

    /// One tick: fold in the observation and the inbox, decide, and say what to send.
    pub fn step(&mut self, obs: &Observation, inbox: &Inbox) -> AgentStep {
        if let Some(o) = obs.last {
            // It stood on `pos` during the last tick and so cleaned it.
            self.belief.mark_cleaned(self.pos);
            if o.moved {
                self.pos = self.pos.step(o.action);
            }
        }
        self.belief.observe(self.pos, obs);
        for d in &inbox.frames {
            match codec::decode_frame(&d.bytes) {
                Ok(f) if f.header.sender == d.from => {
                    self.stats.frames_received += 1;
                    match f.body {
                        FrameBody::Beacon(beacon) => {
                            self.peers.insert(
                                d.from,
                                PeerSeen {
                                    tick: f.header.tick,
                                    beacon,
                                },
                            );
                        }
                    }
                }
                Ok(_) | Err(_) => self.stats.frames_rejected += 1,
            }
        }
        let view = View {
            tick: obs.tick,
            pos: self.pos,
            belief: &self.belief,
            obs,
        };
        self.last = self.policy.decide(&view, &mut self.rng);
        let mut frames = Vec::new();
        if self.cfg.beacon_period > 0 && obs.tick.0.is_multiple_of(self.cfg.beacon_period as u64) {
            frames.push(codec::encode_frame(&RadioFrame {
                header: FrameHeader {
                    sender: self.cfg.id,
                    tick: obs.tick,
                    seq: self.seq,
                },
                body: FrameBody::Beacon(Beacon {
                    pos: self.pos,
                    goal: self.last.goal,
                }),
            }));
            self.seq += 1;
            self.stats.frames_sent += 1;
        }
        AgentStep {
            tick: obs.tick,
            action: self.last.action,
            frames,
        }
    }
}
