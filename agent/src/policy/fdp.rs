//! `q-fdp`: Q-learning with fixed depth planning (the book's Sec. 8.3.3). Before the
//! ε-greedy step the agent looks at every cell within Manhattan distance `d` of its own
//! (Eq. 8.23, `md(s, s') = |x − x'| + |y − y'| ≤ d`) and, if one has a positive reward, steps
//! towards the nearest such cell, ties broken evenly at random; otherwise it falls back to
//! Q-learning. Every step still updates the Q-table.
//!
//! "Nearest" and "towards" are measured in moves through known free cells (a wavefront kept
//! inside the window), so the agent never steps into a wall towards a cell behind it; a cell
//! inside the window that is reachable only by leaving the window is left to Q-learning.

use super::qlearn::{has_positive, QLearner};
use super::{Decision, Policy, View};
use crate::learn::qlearning::QParams;
use crate::plan::grassfire::Grassfire;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use robowire_proto::geom::{Action, Pos};

/// The nearest positive cells within Manhattan distance `depth` of `view.pos`, by moves inside
/// the window (all cells at the smallest distance, for an even tie break).
pub fn nearest_positive_within(fire: &mut Grassfire, view: &View<'_>, depth: u32) -> Vec<Pos> {
    let b = view.belief;
    let here = view.pos;
    fire.search(
        b,
        here,
        |p| b.is_free(p) && here.manhattan(p) <= depth && !view.robot_at(p),
        |p| p != here && b.believed_dirty(p),
    )
}

/// Fixed depth planning over Q-learning.
#[derive(Clone, Debug)]
pub struct FixedDepth {
    learner: QLearner,
    depth: u32,
    fire: Grassfire,
}

impl FixedDepth {
    /// FDP with window `depth` (the book's d).
    pub fn new(params: QParams, depth: u32) -> FixedDepth {
        FixedDepth {
            learner: QLearner::new(params),
            depth,
            fire: Grassfire::new(),
        }
    }

    /// The planned step, if a positive cell is within the window: towards one nearest cell
    /// chosen evenly at random.
    pub fn planned_step(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Option<(Action, Pos)> {
        let goals = nearest_positive_within(&mut self.fire, view, self.depth);
        let goal = *goals.choose(rng)?;
        let first = *self.fire.path_to(goal, rng).first()?;
        Some((Action::between(view.pos, first)?, goal))
    }
}

impl Policy for FixedDepth {
    fn name(&self) -> &'static str {
        "q-fdp"
    }

    fn decide(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Decision {
        self.learner.learn(view);
        if let Some((a, goal)) = self.planned_step(view, rng) {
            let mut d = self.learner.commit(view, a);
            d.goal = Some(goal);
            return d;
        }
        if !has_positive(view) {
            return self.learner.commit(view, Action::Stay);
        }
        self.learner.choose(view, rng)
    }
}
