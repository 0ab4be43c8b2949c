//! Decision rules. Each policy is a pure module: it sees a [`View`] of the agent's private
//! knowledge and returns a [`Decision`]; no clock, no I/O. The book's learning policies
//! (Q-learning, fixed depth and conditional exhaustive planning) plug in here beside the
//! baselines, through [`make`].

mod cep;
mod fdp;
mod frontier;
mod qlearn;
mod random;
mod route;
mod tidy;

pub use cep::ConditionalExhaustive;
pub use fdp::{nearest_positive_within, FixedDepth};
pub use frontier::Frontier;
pub use qlearn::{action_set, QLearner, QPolicy};
pub use random::RandomWalk;
pub use route::Route;
pub use tidy::Tidy;

use crate::belief::Belief;
use rand_chacha::ChaCha8Rng;
use robowire_proto::geom::{Action, Pos};
use robowire_proto::ids::Tick;
use robowire_proto::scenario::PolicyKind;
use robowire_proto::world_to_agent::Observation;

/// A peer's goal, translated into this agent's frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Claim {
    /// The goal cell (this agent's frame).
    pub goal: Pos,
    /// The peer heading for it.
    pub holder: robowire_proto::ids::AgentId,
    /// The peer's Manhattan distance to it when it sent its beacon.
    pub holder_dist: u32,
}

/// Cells within this Manhattan distance of a claimed goal count as claimed.
pub const CLAIM_RADIUS: u32 = 1;

/// What a policy may look at: the agent's own knowledge, in its own frame.
#[derive(Debug)]
pub struct View<'a> {
    /// The current tick.
    pub tick: Tick,
    /// The agent's cell in its private frame (it cleans this cell during the tick).
    pub pos: Pos,
    /// The private map with dirt beliefs, with this tick's observation folded in.
    pub belief: &'a Belief,
    /// This tick's observation (neighbours, robots next to it, last outcome).
    pub obs: &'a Observation,
    /// This agent's id.
    pub me: robowire_proto::ids::AgentId,
    /// Goals of aligned peers (empty without sharing).
    pub claims: &'a [Claim],
    /// Aligned peers' last beaconed cells, in this agent's frame (empty without sharing).
    pub peer_pos: &'a [Pos],
}

impl View<'_> {
    /// Whether a robot stands on the neighbour cell reached by `action`.
    pub fn robot_towards(&self, action: Action) -> bool {
        Action::MOVES
            .iter()
            .position(|a| *a == action)
            .is_some_and(|k| self.obs.neighbours[k].robot.is_some())
    }

    /// The neighbours robots stand on: bit `k` for the one towards `Action::MOVES[k]`.
    pub fn robots_around(&self) -> u8 {
        (0..Action::MOVES.len())
            .filter(|k| self.obs.neighbours[*k].robot.is_some())
            .fold(0, |m, k| m | 1 << k)
    }

    /// The neighbour cell `p` holds a robot right now.
    pub fn robot_at(&self, p: Pos) -> bool {
        Action::between(self.pos, p).is_some_and(|a| a != Action::Stay && self.robot_towards(a))
    }

    /// `p` lies near a goal that a peer holds with a better claim: the peer is closer to its
    /// goal than this agent is to `p`, or as close with a lower id.
    pub fn claimed_by_other(&self, p: Pos) -> bool {
        let mine = self.pos.manhattan(p);
        self.claims.iter().any(|c| {
            c.goal.manhattan(p) <= CLAIM_RADIUS
                && (c.holder_dist < mine || (c.holder_dist == mine && c.holder < self.me))
        })
    }

    /// Moves into free neighbour cells without a robot.
    pub fn open_moves(&self) -> Vec<Action> {
        Action::MOVES
            .into_iter()
            .enumerate()
            .filter(|(k, _)| {
                let n = self.obs.neighbours[*k];
                !n.blocked && n.robot.is_none()
            })
            .map(|(_, a)| a)
            .collect()
    }
}

/// A policy's answer for one tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Decision {
    /// The action.
    pub action: Action,
    /// The cell it is heading for, if any (sent in beacons).
    pub goal: Option<Pos>,
}

impl Decision {
    /// Staying, with no goal: what an agent does when it believes nothing is left to clean.
    pub const IDLE: Decision = Decision {
        action: Action::Stay,
        goal: None,
    };
}

/// A decision rule.
pub trait Policy: Send {
    /// The policy's name, as `--policy` spells it.
    fn name(&self) -> &'static str;
    /// Chooses this tick's action.
    fn decide(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Decision;
    /// What it has learned, for a checkpoint: the Q-table of the Q-learning policies (pairs in
    /// a fixed order), nothing for the others.
    fn learned(&self) -> Vec<(Pos, Action, f64)> {
        Vec::new()
    }
    /// Takes a checkpoint's learned state back ([`Policy::learned`]).
    fn relearn(&mut self, _table: &[(Pos, Action, f64)]) {}
}

/// The parameters policies take from the scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct PolicyParams {
    /// Q-learning's parameters.
    pub q: crate::learn::qlearning::QParams,
    /// FDP's window d.
    pub fdp_depth: u32,
    /// CEP's block sizes A..=B.
    pub cep_range: (u32, u32),
}

impl PolicyParams {
    /// A scenario's policy parameters.
    pub fn from_scenario(s: &robowire_proto::scenario::Scenario) -> PolicyParams {
        PolicyParams {
            q: s.learning.clone(),
            fdp_depth: s.fdp_depth,
            cep_range: (s.cep_a, s.cep_b),
        }
    }
}

impl Default for PolicyParams {
    fn default() -> Self {
        PolicyParams::from_scenario(&robowire_proto::scenario::Scenario::default())
    }
}

/// The policy of a kind.
pub fn make(kind: PolicyKind, p: &PolicyParams) -> Box<dyn Policy> {
    match kind {
        PolicyKind::Random => Box::new(RandomWalk),
        PolicyKind::Frontier => Box::new(Frontier::new()),
        PolicyKind::Q => Box::new(QPolicy::new(p.q.clone())),
        PolicyKind::QFdp => Box::new(FixedDepth::new(p.q.clone(), p.fdp_depth)),
        PolicyKind::QCep => Box::new(ConditionalExhaustive::new(
            p.q.clone(),
            p.cep_range.0,
            p.cep_range.1,
        )),
        PolicyKind::Tidy => Box::new(Tidy::new()),
    }
}

/// An observation at tick 1 with four free, clean neighbours and no robots, for tests.
#[cfg(test)]
pub(crate) fn test_observation() -> Observation {
    let n = robowire_proto::world_to_agent::Neighbour {
        blocked: false,
        robot: None,
        dirty: false,
    };
    Observation {
        tick: Tick(1),
        here_dirty: false,
        neighbours: [n; 4],
        last: None,
        oracle: Vec::new(),
        broker_alive: false,
        features: None,
        pose: None,
    }
}
