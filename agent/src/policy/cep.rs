//! `q-cep`: Q-learning with conditional exhaustive planning (the book's Sec. 8.3.4). When the
//! agent has moved more than `NB` steps without cleaning a new cell, it runs the grassfire
//! algorithm (Fig. 8.10) over its known free cells to the nearest cell with a positive reward,
//! reconstructs the path backwards from it and follows it. `NB` is learned online over
//! `A ≤ NB ≤ B` from the value of each trip (Eq. 8.24–8.26, see [`BlockSize`]). Every step
//! still updates the Q-table.

use super::qlearn::{has_positive, nearest_positive, stop_or_make_way, QLearner};
use super::{Decision, Policy, View};
use crate::learn::blocksize::BlockSize;
use crate::learn::qlearning::QParams;
use crate::plan::grassfire::Grassfire;
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use robowire_proto::geom::{Action, Pos};
use std::collections::VecDeque;

/// What CEP is doing.
#[derive(Clone, Debug)]
enum Phase {
    /// Q-learning, counting moves without a new clean cell.
    Learning,
    /// Following a planned path from `start` to `goal`.
    Trip {
        start: Pos,
        goal: Pos,
        path: VecDeque<Pos>,
    },
}

/// A trip being valued: the NB steps after reaching the goal.
#[derive(Clone, Copy, Debug)]
struct Valuing {
    remaining: u32,
    gain: f64,
    cost: f64,
}

/// Conditional exhaustive planning over Q-learning.
#[derive(Clone, Debug)]
pub struct ConditionalExhaustive {
    learner: QLearner,
    fire: Grassfire,
    nb: BlockSize,
    idle_moves: u32,
    phase: Phase,
    valuing: Option<Valuing>,
}

impl ConditionalExhaustive {
    /// CEP with block sizes `a..=b`; NB's learning rate and exploration are Q-learning's.
    pub fn new(params: QParams, a: u32, b: u32) -> ConditionalExhaustive {
        ConditionalExhaustive {
            nb: BlockSize::new(a, b, params.alpha, params.epsilon),
            learner: QLearner::new(params),
            fire: Grassfire::new(),
            idle_moves: 0,
            phase: Phase::Learning,
            valuing: None,
        }
    }

    /// The block size in force.
    pub fn block_size(&self) -> u32 {
        self.nb.current()
    }

    fn e1(&self) -> f64 {
        -self.learner.params.r_minus
    }

    /// The grassfire search of Fig. 8.10: the nearest positive cells by moves through known
    /// free cells no robot stands on, claims left to closer peers (`qlearn::nearest_positive`).
    pub fn nearest_positive(&mut self, view: &View<'_>) -> Vec<Pos> {
        let b = view.belief;
        nearest_positive(&mut self.fire, view, |q| b.is_free(q) && !view.robot_at(q))
    }

    fn finish_valuing(&mut self, rng: &mut ChaCha8Rng) {
        if let Some(v) = self.valuing.take() {
            self.nb.update(v.gain, v.cost, rng);
        }
    }

    /// The reward of the step just taken (R+ when it cleaned a new cell, R− otherwise) goes to
    /// the trip being valued; moves without a new clean cell count towards NB.
    fn account(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) {
        let p = self.learner.params.clone();
        if let Some(o) = view.obs.last {
            // The step just taken earned R+ when it cleaned a new cell, R− otherwise.
            let r = if o.cleaned { p.r_plus } else { p.r_minus };
            if let Some(v) = self.valuing.as_mut() {
                v.gain += r;
                v.remaining = v.remaining.saturating_sub(1);
            }
            if self.valuing.is_some_and(|v| v.remaining == 0) {
                self.finish_valuing(rng);
            }
            if o.cleaned {
                self.idle_moves = 0;
            } else if o.moved {
                self.idle_moves += 1;
            }
        }
    }

    /// On a trip: the next step of its path, waiting half the time when a robot stands there;
    /// at the goal, the trip's valuing starts (Eq. 8.24–8.25). `None` when there is no trip or
    /// it ended (arrived, goal no longer positive or claimed, path blocked).
    fn follow_trip(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Option<Decision> {
        let b = view.belief;
        if let Phase::Trip { start, goal, path } = &mut self.phase {
            if path.front() == Some(&view.pos) {
                path.pop_front();
            }
            let (start, goal) = (*start, *goal);
            match path.front().copied() {
                None => {
                    // Arrived: value the trip over the next NB steps (Eq. 8.24–8.25).
                    self.finish_valuing(rng);
                    self.valuing = Some(Valuing {
                        remaining: self.nb.current(),
                        gain: 0.0,
                        cost: BlockSize::cost(start.manhattan(goal), self.e1()),
                    });
                    self.phase = Phase::Learning;
                    self.idle_moves = 0;
                }
                Some(next)
                    if b.uncleaned(goal) && b.is_free(next) && !view.claimed_by_other(goal) =>
                {
                    if view.robot_at(next) {
                        // Robots that all plan a way round each other every tick can dodge
                        // in lockstep for good (three q-cep robots did, for 16 000 ticks);
                        // waiting with probability 1/2 breaks the symmetry.
                        if rng.gen_bool(0.5) {
                            let mut d = self.learner.commit(view, Action::Stay);
                            d.goal = Some(goal);
                            return Some(d);
                        }
                    } else if let Some(a) =
                        Action::between(view.pos, next).filter(|a| *a != Action::Stay)
                    {
                        let mut d = self.learner.commit(view, a);
                        d.goal = Some(goal);
                        return Some(d);
                    }
                    self.phase = Phase::Learning;
                }
                Some(_) => self.phase = Phase::Learning,
            }
        }
        None
    }

    /// After more than NB moves without a new clean cell: a grassfire trip to the nearest
    /// positive cell, and its first step.
    fn plan_trip(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Option<Decision> {
        if self.idle_moves > self.nb.current() {
            let goals = self.nearest_positive(view);
            if let Some(goal) = goals.choose(rng).copied() {
                let path: VecDeque<Pos> = self.fire.path_to(goal, rng).into();
                if let Some(a) = path.front().and_then(|n| Action::between(view.pos, *n)) {
                    self.phase = Phase::Trip {
                        start: view.pos,
                        goal,
                        path,
                    };
                    let mut d = self.learner.commit(view, a);
                    d.goal = Some(goal);
                    return Some(d);
                }
            }
        }
        None
    }
}

impl Policy for ConditionalExhaustive {
    fn learned(&self) -> Vec<(Pos, Action, f64)> {
        self.learner.table.entries()
    }

    fn relearn(&mut self, table: &[(Pos, Action, f64)]) {
        self.learner.table.set_entries(table);
    }

    fn name(&self) -> &'static str {
        "q-cep"
    }

    fn decide(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Decision {
        self.learner.learn(view);
        self.account(view, rng);
        if let Some(d) = self.follow_trip(view, rng) {
            return d;
        }
        if !has_positive(view) {
            let a = stop_or_make_way(view, rng);
            return self.learner.commit(view, a);
        }
        if let Some(d) = self.plan_trip(view, rng) {
            return d;
        }
        self.learner.choose(view, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::belief::Belief;
    use crate::policy::Claim;
    use rand::SeedableRng;
    use robowire_proto::ids::{AgentId, Tick};
    use robowire_proto::world_to_agent::Observation;

    /// A hallway two cells high, x = −3..=5, read clean, with dirty cells at `dirty`.
    fn hall(dirty: &[Pos]) -> Belief {
        let mut b = Belief::new(0.0);
        for x in -3..=5 {
            for y in 0..=1 {
                let p = Pos::new(x, y);
                b.read(p, dirty.contains(&p));
            }
        }
        b
    }

    fn view<'a>(b: &'a Belief, o: &'a Observation, claims: &'a [Claim]) -> View<'a> {
        View {
            tick: Tick(1),
            pos: Pos::new(0, 0),
            belief: b,
            obs: o,
            me: AgentId(0),
            claims,
            peer_pos: &[],
        }
    }

    #[test]
    fn the_grassfire_leaves_a_cell_a_closer_peer_claims_unless_it_is_the_only_one() {
        let (east, west) = (Pos::new(2, 0), Pos::new(-2, 0));
        let b = hall(&[east, west]);
        let o = crate::policy::test_observation();
        let mut sut = ConditionalExhaustive::new(QParams::default(), 4, 40);
        let mut both = sut.nearest_positive(&view(&b, &o, &[]));
        both.sort();
        assert_eq!(both, vec![west, east]);
        let claims = [Claim {
            goal: east,
            holder: AgentId(1),
            holder_dist: 0,
        }];
        assert_eq!(sut.nearest_positive(&view(&b, &o, &claims)), vec![west]);
        let b = hall(&[east]);
        assert_eq!(sut.nearest_positive(&view(&b, &o, &claims)), vec![east]);
    }

    #[test]
    fn a_trip_blocked_by_a_robot_waits_half_the_time_and_otherwise_goes_round_it() {
        // On a trip east to (4, 0) along y = 0, a robot stands on (1, 0). Waiting keeps the
        // trip; replanning (the agent has lingered long) finds the way round through y = 1.
        let goal = Pos::new(4, 0);
        let b = hall(&[goal]);
        let mut o = crate::policy::test_observation();
        let east = Action::MOVES
            .iter()
            .position(|a| *a == Action::between(Pos::new(0, 0), Pos::new(1, 0)).unwrap())
            .unwrap();
        o.neighbours[east].robot = Some(AgentId(1));
        let up = Action::between(Pos::new(0, 0), Pos::new(0, 1)).unwrap();
        let mut trip = ConditionalExhaustive::new(QParams::default(), 4, 40);
        trip.idle_moves = 1000;
        trip.phase = Phase::Trip {
            start: Pos::new(-3, 0),
            goal,
            path: (1..=4).map(|x| Pos::new(x, 0)).collect(),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 2000;
        let mut waited = 0;
        for _ in 0..n {
            let mut sut = trip.clone();
            let d = sut.decide(&view(&b, &o, &[]), &mut rng);
            assert_eq!(d.goal, Some(goal));
            match d.action {
                Action::Stay => {
                    waited += 1;
                    assert!(matches!(sut.phase, Phase::Trip { .. }));
                }
                a => assert_eq!(a, up, "round the robot"),
            }
        }
        // 0.5 ± 3σ, σ = sqrt(0.25 / 2000) = 0.011.
        let share = waited as f64 / n as f64;
        assert!((share - 0.5).abs() < 0.034, "{share}");
    }
}
