//! `frontier`: nearest-frontier exploration, the classic baseline. A breadth-first search
//! through known free cells finds the nearest cell believed dirty (ties at random); when none
//! is reachable, the nearest frontier cell bordering the unknown (so an area whose boundary a
//! peer already cleaned is still explored). The agent follows the path there and searches
//! again when it arrives, when the goal is no longer worth it, or when its way is blocked.
//! With nothing left to visit it stays (the book's termination, step 3).

use super::route::Route;
use super::{Decision, Policy, View};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use robowire_proto::geom::Pos;

/// A goal of the frontier explorer: believed dirty, or on the frontier of the known map.
pub fn worth_visiting(b: &crate::belief::Belief, p: Pos) -> bool {
    b.believed_dirty(p) || b.is_frontier(p)
}

/// Nearest-frontier exploration with a cached path.
#[derive(Clone, Debug, Default)]
pub struct Frontier {
    route: Route,
}

impl Frontier {
    /// A frontier explorer with no plan yet.
    pub fn new() -> Frontier {
        Frontier::default()
    }

    fn replan(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) {
        let goals = self.route.nearest_dirty_or_frontier(view);
        let goal = goals.choose(rng).copied();
        self.route.set(goal, rng);
    }
}

impl Policy for Frontier {
    fn name(&self) -> &'static str {
        "frontier"
    }

    fn decide(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Decision {
        if let Some(d) = self.route.begin(view, rng) {
            return d;
        }
        let usable = self
            .route
            .goal
            .is_some_and(|g| worth_visiting(view.belief, g))
            && self.route.next_is_open(view);
        if !usable {
            self.replan(view, rng);
        }
        self.route.next(view)
    }
}
