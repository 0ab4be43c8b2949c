//! `q-cep`: Q-learning with conditional exhaustive planning (the book's Sec. 8.3.4). When the
//! agent has moved more than `NB` steps without cleaning a new cell, it runs the grassfire
//! algorithm (Fig. 8.10) over its known free cells to the nearest cell with a positive reward,
//! reconstructs the path backwards from it and follows it. `NB` is learned online over
//! `A ≤ NB ≤ B` from the value of each trip (Eq. 8.24–8.26, see [`BlockSize`]). Every step
//! still updates the Q-table.

use super::qlearn::{has_positive, QLearner};
use super::{Decision, Policy, View};
use crate::learn::blocksize::BlockSize;
use crate::learn::qlearning::QParams;
use crate::plan::grassfire::Grassfire;
use rand::seq::SliceRandom;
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
pub struct Exhaustive {
    learner: QLearner,
    fire: Grassfire,
    nb: BlockSize,
    idle_moves: u32,
    phase: Phase,
    valuing: Option<Valuing>,
}

impl Exhaustive {
    /// CEP with block sizes `a..=b`; NB's learning rate and exploration are Q-learning's.
    pub fn new(params: QParams, a: u32, b: u32) -> Exhaustive {
        Exhaustive {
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

    fn finish_valuing(&mut self, rng: &mut ChaCha8Rng) {
        if let Some(v) = self.valuing.take() {
            self.nb.update(v.gain, v.cost, rng);
        }
    }
}

impl Policy for Exhaustive {
    fn name(&self) -> &'static str {
        "q-cep"
    }

    fn decide(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Decision {
        self.learner.learn(view);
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
                Some(next) if b.believed_dirty(goal) && b.is_free(next) && !view.robot_at(next) => {
                    if let Some(a) = Action::between(view.pos, next).filter(|a| *a != Action::Stay)
                    {
                        let mut d = self.learner.commit(view, a);
                        d.goal = Some(goal);
                        return d;
                    }
                    self.phase = Phase::Learning;
                }
                Some(_) => self.phase = Phase::Learning,
            }
        }
        if !has_positive(view) {
            return self.learner.commit(view, Action::Stay);
        }
        if self.idle_moves > self.nb.current() {
            let here = view.pos;
            let goals = self.fire.search(
                b,
                here,
                |q| b.is_free(q) && !view.robot_at(q),
                |q| q != here && b.believed_dirty(q),
            );
            if let Some(goal) = goals.choose(rng).copied() {
                let path: VecDeque<Pos> = self.fire.path_to(goal, rng).into();
                if let Some(a) = path.front().and_then(|n| Action::between(here, *n)) {
                    self.phase = Phase::Trip {
                        start: here,
                        goal,
                        path,
                    };
                    let mut d = self.learner.commit(view, a);
                    d.goal = Some(goal);
                    return d;
                }
            }
        }
        self.learner.choose(view, rng)
    }
}
