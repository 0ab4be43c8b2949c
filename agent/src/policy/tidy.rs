//! `tidy`, robowire's own policy. Like `frontier` it heads for the nearest cell believed dirty
//! (then the nearest frontier cell), following a cached path; unlike it, among the cells at
//! the smallest distance it takes the most *enclosed* one — the one with the most neighbours
//! that are not dirty free cells (walls, clean or unknown cells) — and, among those, the one
//! straight ahead. The robot then works along walls and the edge of what is clean, the way a
//! person sweeps a room, instead of leaving single dirty cells behind that cost a trip later.
//! With noisy readings (pe > 0), once nothing is believed dirty or unexplored, it checks the
//! cells it never stood on whose clean readings are few, so a misread cell is not left dirty.

use super::route::Route;
use super::{Decision, Policy, View};
use crate::belief::Belief;
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use robowire_proto::geom::{Action, Pos};

/// With noisy readings, cells never stood on with a posterior above this are checked in the
/// end: one or two net clean readings leave p = 0.5 or 0.1, many leave p < 0.002.
pub const VERIFY_ABOVE: f64 = 0.05;

/// How enclosed `p` is: its 4-neighbours that are not cells believed dirty.
pub fn enclosure(b: &Belief, p: Pos) -> u32 {
    Action::MOVES
        .iter()
        .filter(|a| !b.believed_dirty(p.step(**a)))
        .count() as u32
}

/// The `tidy` policy.
#[derive(Clone, Debug, Default)]
pub struct Tidy {
    route: Route,
    heading: Option<Action>,
}

impl Tidy {
    /// A tidy robot with no plan yet.
    pub fn new() -> Tidy {
        Tidy::default()
    }

    /// Picks among equally near goals: most enclosed first, then straight ahead, then at random.
    pub fn pick(&self, b: &Belief, here: Pos, goals: &[Pos], rng: &mut impl Rng) -> Option<Pos> {
        let ahead = self.heading.map(|h| here.step(h));
        let score = |g: &Pos| 2 * enclosure(b, *g) + u32::from(Some(*g) == ahead);
        let best = goals.iter().map(score).max()?;
        let ties: Vec<Pos> = goals.iter().copied().filter(|g| score(g) == best).collect();
        ties.choose(rng).copied()
    }

    fn worth(b: &Belief, p: Pos) -> bool {
        b.believed_dirty(p) || b.is_frontier(p) || Self::to_verify(b, p)
    }

    fn to_verify(b: &Belief, p: Pos) -> bool {
        b.noisy() && !b.visited(p) && b.p_dirty(p) > VERIFY_ABOVE
    }

    fn replan(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) {
        let b = view.belief;
        let here = view.pos;
        let mut goals = self.route.nearest_dirty_or_frontier(view);
        if goals.is_empty() && b.noisy() {
            // Nothing believed dirty, nothing unexplored: with noisy readings, check the cells
            // it never stood on whose clean readings do not yet make them surely clean.
            goals = self.route.nearest(view, |p| Self::to_verify(b, p));
        }
        let goal = self.pick(b, here, &goals, rng);
        self.route.set(goal, rng);
    }
}

impl Policy for Tidy {
    fn name(&self) -> &'static str {
        "tidy"
    }

    fn decide(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Decision {
        let b = view.belief;
        if let Some(o) = view.obs.last {
            if o.moved {
                self.heading = Some(o.action);
            }
        }
        if let Some(d) = self.route.begin(view, rng) {
            return d;
        }
        // Re-plan whenever a dirty neighbour shows up: it may be a better (more enclosed)
        // choice than the rest of the old path.
        let left = self.route.path.len() as u32;
        let usable = self.route.goal.is_some_and(|g| {
            Self::worth(b, g) && !view.claimed_by_other(g) && !self.route.yields(view, g, left)
        }) && self.route.next_is_open(view)
            && self
                .route
                .path
                .front()
                .is_some_and(|n| !b.believed_dirty(*n))
            && !Action::MOVES
                .iter()
                .any(|a| b.believed_dirty(view.pos.step(*a)));
        if !usable {
            self.replan(view, rng);
        }
        self.route.next(view)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn of_two_equally_near_cells_the_one_by_the_wall_is_taken() {
        let mut b = Belief::new(0.0);
        // Row y = 0: a wall above; cells (-1,0) and (1,0) dirty; (1,0) has the wall at (1,-1)
        // and (2,0); (-1,0) has dirty cells around it.
        for p in [
            Pos::new(-1, 0),
            Pos::new(1, 0),
            Pos::new(-2, 0),
            Pos::new(-1, 1),
            Pos::new(-1, -1),
        ] {
            b.read(p, true);
        }
        b.mark_obstacle(Pos::new(1, -1));
        b.mark_obstacle(Pos::new(2, 0));
        b.read(Pos::new(1, 1), false);
        let sut = Tidy::new();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..20 {
            let g = sut.pick(
                &b,
                Pos::new(0, 0),
                &[Pos::new(-1, 0), Pos::new(1, 0)],
                &mut rng,
            );
            assert_eq!(g, Some(Pos::new(1, 0)));
        }
    }
}
