//! `q`: tabular Q-learning with ε-greedy selection (the book's Eq. 8.15–8.22), and the
//! bookkeeping the planning policies (`q-fdp`, `q-cep`) share with it: they plan some steps,
//! but every step taken still updates the Q-table.

use super::{Decision, View};
use crate::learn::qlearning::{reward, QParams, QTable};
use crate::plan::grassfire::Grassfire;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use robowire_proto::geom::{Action, Pos};

/// The action set `A(b)` of Eq. 8.16: stay, and the moves into known free neighbour cells
/// that no robot holds right now.
pub fn action_set(view: &View<'_>) -> Vec<Action> {
    let mut a = vec![Action::Stay];
    for m in Action::MOVES {
        let p = view.pos.step(m);
        if view.belief.is_free(p) && !view.robot_at(p) {
            a.push(m);
        }
    }
    a
}

/// Step 3's stop that does not block: a robot with no positive cell left stays, unless a
/// robot stands next to it; then it steps into a random free neighbour cell no robot holds.
/// The planners route round robots, so a robot stopped for good in a doorway walled off the
/// cells behind it from the robots still at work (8 `q-cep` robots on `twin-small`, seed 1,
/// stalled at 99.85 % until max-ticks, 143 408 robot-ticks idle).
pub fn stop_or_make_way(view: &View<'_>, rng: &mut ChaCha8Rng) -> Action {
    if view.obs.neighbours.iter().all(|n| n.robot.is_none()) {
        return Action::Stay;
    }
    view.open_moves()
        .choose(rng)
        .copied()
        .unwrap_or(Action::Stay)
}

/// Whether the agent's reward map still holds a positive cell (one not yet cleaned,
/// [`crate::belief::Belief::uncleaned`], other than the cell it stands on). Every cell the
/// agent sensed itself was sensed from a reachable neighbour; a cell known only from a peer's
/// map may lie beyond cells this agent does not know, so the planners may find no path to it
/// and leave it to the ε-greedy walk.
pub fn has_positive(view: &View<'_>) -> bool {
    let b = view.belief;
    if Action::MOVES.iter().any(|a| b.uncleaned(view.pos.step(*a))) {
        return true;
    }
    let mut any = false;
    b.for_each_free(|p| any |= p != view.pos && b.uncleaned(p));
    any
}

/// The planners' search (`q-fdp`'s window, `q-cep`'s grassfire): the nearest cells not yet
/// cleaned ([`crate::belief::Belief::uncleaned`]) by moves over `passable`, all at the
/// smallest distance. With sharing, cells near a goal a peer holds with a better claim
/// ([`View::claimed_by_other`]) are left to it unless no other such cell is in reach.
pub fn nearest_positive(
    fire: &mut Grassfire,
    view: &View<'_>,
    passable: impl Fn(Pos) -> bool + Copy,
) -> Vec<Pos> {
    let b = view.belief;
    let here = view.pos;
    let positive = |p: Pos| p != here && b.uncleaned(p);
    if !view.claims.is_empty() {
        let goals = fire.search(b, here, passable, |p| {
            positive(p) && !view.claimed_by_other(p)
        });
        if !goals.is_empty() {
            return goals;
        }
    }
    fire.search(b, here, passable, positive)
}

/// Q-learning state of one agent.
#[derive(Clone, Debug)]
pub struct QLearner {
    /// The parameters.
    pub params: QParams,
    /// The table.
    pub table: QTable,
    pending: Option<(Pos, Action, f64)>,
}

impl QLearner {
    /// A learner with these parameters and an empty table.
    pub fn new(params: QParams) -> QLearner {
        QLearner {
            table: QTable::new(params.q0),
            params,
            pending: None,
        }
    }

    /// Folds in the outcome of the previous step: `Q(b, a)` is updated with the reward
    /// recorded when it was chosen and the state `b'` the agent is in now.
    pub fn learn(&mut self, view: &View<'_>) {
        if let Some((b, a, r)) = self.pending.take() {
            let actions = action_set(view);
            self.table.update(b, a, r, view.pos, &actions, &self.params);
        }
    }

    /// Records the step about to be taken, with its reward from the reward map (Eq. 8.17):
    /// entering a cell not yet cleaned ([`crate::belief::Belief::uncleaned`]) earns R+,
    /// anything else (a clean cell, staying on the cell being cleaned now) R−.
    pub fn commit(&mut self, view: &View<'_>, action: Action) -> Decision {
        let target = view.pos.step(action);
        let r = reward(
            &self.params,
            action != Action::Stay && view.belief.uncleaned(target),
        );
        self.pending = Some((view.pos, action, r));
        Decision { action, goal: None }
    }

    /// The ε-greedy step (Eq. 8.21) over `A(b)`.
    pub fn choose(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Decision {
        let actions = action_set(view);
        let a = self
            .table
            .select(view.pos, &actions, self.params.epsilon, rng);
        self.commit(view, a)
    }
}

/// The `q` policy.
#[derive(Clone, Debug)]
pub struct QPolicy {
    learner: QLearner,
}

impl QPolicy {
    /// Q-learning with these parameters.
    pub fn new(params: QParams) -> QPolicy {
        QPolicy {
            learner: QLearner::new(params),
        }
    }
}

impl super::Policy for QPolicy {
    fn learned(&self) -> Vec<(Pos, Action, f64)> {
        self.learner.table.entries()
    }

    fn relearn(&mut self, table: &[(Pos, Action, f64)]) {
        self.learner.table.set_entries(table);
    }

    fn name(&self) -> &'static str {
        "q"
    }

    fn decide(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Decision {
        self.learner.learn(view);
        // Step 3 of the book's procedure: with no positive cell left in its reward map, stop.
        if !has_positive(view) {
            let a = stop_or_make_way(view, rng);
            return self.learner.commit(view, a);
        }
        self.learner.choose(view, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::belief::Belief;
    use robowire_proto::ids::{AgentId, Tick};

    #[test]
    fn a_q_robot_does_not_stop_while_a_peers_map_holds_cells_nobody_said_were_cleaned() {
        // Everything this agent sensed is clean; an aligned peer's map adds (5, 0), which
        // nobody reported cleaned.
        let mut b = Belief::new(0.0);
        for x in -1..=1 {
            b.read(Pos::new(x, 0), false);
        }
        let o = crate::policy::test_observation();
        let view = |b: &Belief| {
            has_positive(&View {
                tick: Tick(1),
                pos: Pos::new(0, 0),
                belief: b,
                obs: &o,
                me: AgentId(0),
                claims: &[],
                peer_pos: &[],
            })
        };
        assert!(!view(&b), "all clean: the book's step 3 stops");
        b.merge_free(Pos::new(5, 0), robowire_proto::ids::AgentId(1));
        assert!(view(&b));
        b.merge_cleaned(Pos::new(5, 0), robowire_proto::ids::AgentId(1));
        assert!(!view(&b), "the peer said it cleaned it");
    }
}
