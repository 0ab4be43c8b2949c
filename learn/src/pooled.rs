//! M_SUM of Eq. 9.15: the softmax model trained on all robots' samples pooled, with the same
//! budget as the robots (one round of `epochs` passes per learning round), from a fixed seed so
//! that both engines and every experiment command get the same model from the same samples.

use crate::softmax::{Softmax, TrainParams};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robowire_proto::learning::{Sample, FEATURES, KINDS};

/// The seed of the pooled model's mini-batch order.
const SEED: u64 = 0x5c3;

/// The pooled model, trained round by round.
#[derive(Clone, Debug)]
pub struct Pooled {
    model: Softmax,
    params: TrainParams,
    rng: ChaCha8Rng,
}

impl Pooled {
    /// An untrained pooled model.
    pub fn new(params: TrainParams) -> Pooled {
        Pooled {
            model: Softmax::zeros(KINDS, FEATURES),
            params,
            rng: ChaCha8Rng::seed_from_u64(SEED),
        }
    }

    /// One learning round over `samples` (all robots' samples so far, pooled).
    pub fn train_round(&mut self, samples: &[Sample]) {
        self.model.train(samples, &self.params, &mut self.rng);
    }

    /// The model.
    pub fn model(&self) -> &Softmax {
        &self.model
    }

    /// M_SUM after `rounds` rounds (at least one) over the same `samples`.
    pub fn trained(params: TrainParams, samples: &[Sample], rounds: u64) -> Softmax {
        let mut p = Pooled::new(params);
        for _ in 0..rounds.max(1) {
            p.train_round(samples);
        }
        p.model
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples() -> Vec<Sample> {
        (0..60)
            .map(|i| {
                let y = (i % KINDS) as u8;
                let mut x = vec![0.0f32; FEATURES];
                x[y as usize] = 1.0 + 0.01 * i as f32;
                Sample { x, y }
            })
            .collect()
    }

    #[test]
    fn training_in_rounds_equals_training_at_once_and_learns() {
        let s = samples();
        let mut p = Pooled::new(TrainParams::default());
        p.train_round(&s);
        p.train_round(&s);
        let at_once = Pooled::trained(TrainParams::default(), &s, 2);
        assert_eq!(p.model().weights(), at_once.weights());
        assert!(at_once.accuracy(&s) > 0.9);
        assert_eq!(
            Pooled::trained(TrainParams::default(), &s, 0).weights(),
            Pooled::trained(TrainParams::default(), &s, 1).weights(),
            "at least one round"
        );
    }
}
