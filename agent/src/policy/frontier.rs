//! `frontier`: nearest-frontier exploration, the classic baseline. A breadth-first search
//! through known free cells finds the nearest cell believed dirty (ties at random); when none
//! is reachable, the nearest frontier cell bordering the unknown (so an area whose boundary a
//! peer already cleaned is still explored). The agent follows the path there and searches
//! again when it arrives, when the goal is no longer worth it, or when its way is blocked.
//! With nothing left to visit it stays (the book's termination, step 3).

use super::{Decision, Policy, View};
use crate::plan::grassfire::Grassfire;
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use robowire_proto::geom::{Action, Pos};
use robowire_proto::world_to_agent::Blocker;
use std::collections::VecDeque;

/// A goal of the frontier explorer: believed dirty, or on the frontier of the known map.
pub fn worth_visiting(b: &crate::belief::Belief, p: Pos) -> bool {
    b.believed_dirty(p) || b.is_frontier(p)
}

/// Nearest-frontier exploration with a cached path.
#[derive(Clone, Debug, Default)]
pub struct Frontier {
    fire: Grassfire,
    path: VecDeque<Pos>,
    goal: Option<Pos>,
    blocked_by_robot: u32,
}

impl Frontier {
    /// A frontier explorer with no plan yet.
    pub fn new() -> Frontier {
        Frontier::default()
    }

    fn replan(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) {
        self.path.clear();
        self.goal = None;
        let b = view.belief;
        let passable = |p: Pos| b.is_free(p) && !view.robot_at(p);
        let mut goals = self.fire.search(b, view.pos, passable, |p| {
            p != view.pos && b.believed_dirty(p)
        });
        if goals.is_empty() {
            goals = self
                .fire
                .search(b, view.pos, passable, |p| p != view.pos && b.is_frontier(p));
        }
        if let Some(goal) = goals.choose(rng).copied() {
            self.goal = Some(goal);
            self.path = self.fire.path_to(goal, rng).into();
        }
    }
}

impl Policy for Frontier {
    fn name(&self) -> &'static str {
        "frontier"
    }

    fn decide(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Decision {
        let b = view.belief;
        if self.path.front() == Some(&view.pos) {
            self.path.pop_front();
        }
        match view.obs.last.and_then(|o| o.blocker) {
            Some(Blocker::Robot(_)) => self.blocked_by_robot += 1,
            _ => self.blocked_by_robot = 0,
        }
        // Two robots that keep blocking each other: step aside at random to break the tie.
        if self.blocked_by_robot >= 2 && rng.gen_bool(0.5) {
            self.path.clear();
            if let Some(a) = view.open_moves().choose(rng).copied() {
                return Decision {
                    action: a,
                    goal: self.goal,
                };
            }
        }
        let usable = match (self.goal, self.path.front()) {
            (Some(goal), Some(next)) => {
                worth_visiting(b, goal)
                    && view.pos.manhattan(*next) == 1
                    && b.is_free(*next)
                    && !view.robot_at(*next)
            }
            _ => false,
        };
        if !usable {
            self.replan(view, rng);
        }
        match self.path.front() {
            Some(next) => Decision {
                action: Action::between(view.pos, *next).expect("paths step to neighbours"),
                goal: self.goal,
            },
            None => Decision::IDLE,
        }
    }
}
