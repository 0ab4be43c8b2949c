//! `tidy`, robowire's own policy. Like `frontier` it heads for the nearest cell believed dirty
//! (then the nearest frontier cell), following a cached path; unlike it, among the cells at
//! the smallest distance it takes the most *enclosed* one — the one with the most neighbours
//! that are not dirty free cells (walls, clean or unknown cells) — and, among those, the one
//! straight ahead. The robot then works along walls and the edge of what is clean, the way a
//! person sweeps a room, instead of leaving single dirty cells behind that cost a trip later.

use super::{Decision, Policy, View};
use crate::belief::Belief;
use crate::plan::grassfire::Grassfire;
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use robowire_proto::geom::{Action, Pos};
use robowire_proto::world_to_agent::Blocker;
use std::collections::VecDeque;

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
    fire: Grassfire,
    path: VecDeque<Pos>,
    goal: Option<Pos>,
    heading: Option<Action>,
    blocked_by_robot: u32,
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

    fn replan(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) {
        self.path.clear();
        self.goal = None;
        let b = view.belief;
        let here = view.pos;
        let passable = |p: Pos| b.is_free(p) && !view.robot_at(p);
        let mut goals = self
            .fire
            .search(b, here, passable, |p| p != here && b.believed_dirty(p));
        if goals.is_empty() {
            goals = self
                .fire
                .search(b, here, passable, |p| p != here && b.is_frontier(p));
        }
        if let Some(goal) = self.pick(b, here, &goals, rng) {
            self.goal = Some(goal);
            self.path = self.fire.path_to(goal, rng).into();
        }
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
        if self.path.front() == Some(&view.pos) {
            self.path.pop_front();
        }
        match view.obs.last.and_then(|o| o.blocker) {
            Some(Blocker::Robot(_)) => self.blocked_by_robot += 1,
            _ => self.blocked_by_robot = 0,
        }
        if self.blocked_by_robot >= 2 && rng.gen_bool(0.5) {
            self.path.clear();
            if let Some(a) = view.open_moves().choose(rng).copied() {
                return Decision {
                    action: a,
                    goal: self.goal,
                };
            }
        }
        // Re-plan whenever the next cell is reached: a freshly seen dirty neighbour may be a
        // better (more enclosed) choice than the rest of the old path.
        let usable = match (self.goal, self.path.front()) {
            (Some(goal), Some(next)) => {
                (b.believed_dirty(goal) || b.is_frontier(goal))
                    && !b.believed_dirty(*next)
                    && view.pos.manhattan(*next) == 1
                    && b.is_free(*next)
                    && !view.robot_at(*next)
                    && !Action::MOVES
                        .iter()
                        .any(|a| b.believed_dirty(view.pos.step(*a)))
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
