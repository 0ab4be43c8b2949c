//! `random`: a uniform random walk over the free neighbour cells.

use super::{Decision, Policy, View};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use robowire_proto::geom::Action;

/// Picks uniformly among the moves into free cells without a robot; stays when boxed in.
#[derive(Clone, Copy, Debug, Default)]
pub struct RandomWalk;

impl Policy for RandomWalk {
    fn name(&self) -> &'static str {
        "random"
    }

    fn decide(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Decision {
        let action = view
            .open_moves()
            .choose(rng)
            .copied()
            .unwrap_or(Action::Stay);
        Decision { action, goal: None }
    }
}
