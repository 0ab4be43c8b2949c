//! `q-fdp`: Q-learning with fixed depth planning (the book's Sec. 8.3.3). Before the
//! ε-greedy step the agent looks at every cell within Manhattan distance `d` of its own
//! (Eq. 8.23, `md(s, s') = |x − x'| + |y − y'| ≤ d`) and, if one has a positive reward, steps
//! towards the nearest such cell, ties broken evenly at random; otherwise it falls back to
//! Q-learning. Every step still updates the Q-table.
//!
//! "Nearest" and "towards" are measured in moves through known free cells (a wavefront kept
//! inside the window), so the agent never steps into a wall towards a cell behind it; a cell
//! inside the window that is reachable only by leaving the window is left to Q-learning.

use super::qlearn::{has_positive, nearest_positive, stop_or_make_way, QLearner};
use super::{Decision, Policy, View};
use crate::learn::qlearning::QParams;
use crate::plan::grassfire::Grassfire;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use robowire_proto::geom::{Action, Pos};

/// The nearest positive cells within Manhattan distance `depth` of `view.pos`, by moves inside
/// the window (all cells at the smallest distance, for an even tie break). With sharing, cells
/// near a goal a peer holds with a better claim ([`View::claimed_by_other`]) are left to it
/// unless the window holds no other positive cell.
pub fn nearest_positive_within(fire: &mut Grassfire, view: &View<'_>, depth: u32) -> Vec<Pos> {
    let b = view.belief;
    let here = view.pos;
    nearest_positive(fire, view, |p| {
        b.is_free(p) && here.manhattan(p) <= depth && !view.robot_at(p)
    })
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
    fn learned(&self) -> Vec<(Pos, Action, f64)> {
        self.learner.table.entries()
    }

    fn relearn(&mut self, table: &[(Pos, Action, f64)]) {
        self.learner.table.set_entries(table);
    }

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
    use rand::SeedableRng;
    use robowire_proto::ids::Tick;
    use robowire_proto::world_to_agent::Observation;

    fn obs() -> Observation {
        crate::policy::test_observation()
    }

    /// The agent's view standing at its origin, with no peers.
    fn at_origin<'a>(b: &'a Belief, o: &'a Observation) -> View<'a> {
        View {
            tick: Tick(1),
            pos: Pos::new(0, 0),
            belief: b,
            obs: o,
            me: robowire_proto::ids::AgentId(0),
            claims: &[],
            peer_pos: &[],
        }
    }

    /// A 7 × 3 room, all read clean, with positive cells at (−2, 0) and (2, 0), both 2 moves
    /// from the agent at (0, 0), and (0, 4) outside the window d = 3 (md = 4).
    fn room() -> Belief {
        let mut b = Belief::new(0.0);
        for x in -3..=3 {
            for y in -1..=1 {
                b.read(Pos::new(x, y), false);
            }
        }
        b.read(Pos::new(0, 2), false);
        b.read(Pos::new(0, 3), false);
        b.read(Pos::new(0, 4), true);
        b.read(Pos::new(-2, 0), true);
        b.read(Pos::new(2, 0), true);
        b
    }

    #[test]
    fn fdp_steps_towards_the_nearest_positive_cell_with_ties_split_evenly() {
        let b = room();
        let o = obs();
        let view = at_origin(&b, &o);
        let mut sut = FixedDepth::new(QParams::default(), 3);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 4000;
        let mut left = 0;
        for _ in 0..n {
            let (a, goal) = sut
                .planned_step(&view, &mut rng)
                .expect("two cells within d = 3");
            match a {
                Action::Left => {
                    assert_eq!(goal, Pos::new(-2, 0));
                    left += 1;
                }
                Action::Right => assert_eq!(goal, Pos::new(2, 0)),
                other => panic!("stepped {other:?}, away from both nearest cells"),
            }
        }
        // Even ties: the share of left is 0.5 ± 3σ, σ = sqrt(0.25 / 4000) = 0.0079.
        let share = left as f64 / n as f64;
        assert!((share - 0.5).abs() < 0.024, "{share}");
    }

    #[test]
    fn fdp_ignores_cells_beyond_the_window_and_falls_back_to_q_learning() {
        let mut b = room();
        b.read(Pos::new(-2, 0), false);
        b.read(Pos::new(2, 0), false);
        let o = obs();
        let view = at_origin(&b, &o);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert!(FixedDepth::new(QParams::default(), 3)
            .planned_step(&view, &mut rng)
            .is_none());
        let (a, goal) = FixedDepth::new(QParams::default(), 4)
            .planned_step(&view, &mut rng)
            .unwrap();
        assert_eq!((a, goal), (Action::Back, Pos::new(0, 4)));
    }

    #[test]
    fn fdp_leaves_a_cell_a_closer_peer_claims_unless_nothing_else_is_in_the_window() {
        let b = room();
        let o = obs();
        // A peer 1 move from (2, 0) holds it: closer than this agent's 2.
        let claims = [crate::policy::Claim {
            goal: Pos::new(2, 0),
            holder: robowire_proto::ids::AgentId(1),
            holder_dist: 1,
        }];
        let view = View {
            claims: &claims,
            ..at_origin(&b, &o)
        };
        let mut sut = FixedDepth::new(QParams::default(), 3);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..50 {
            let (a, goal) = sut.planned_step(&view, &mut rng).unwrap();
            assert_eq!((a, goal), (Action::Left, Pos::new(-2, 0)));
        }
        // With (-2, 0) clean the claimed cell is the only one left: it is taken.
        let mut b = room();
        b.read(Pos::new(-2, 0), false);
        let view = View {
            claims: &claims,
            ..at_origin(&b, &o)
        };
        let (a, goal) = sut.planned_step(&view, &mut rng).unwrap();
        assert_eq!((a, goal), (Action::Right, Pos::new(2, 0)));
    }
}
