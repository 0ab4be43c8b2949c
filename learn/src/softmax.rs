//! The robots' dirt classifier: multinomial logistic (softmax) regression over the sensor's
//! features, trained by mini-batch SGD on the agent's own samples (nalgebra).
//!
//! With weights `W` (K × (D + 1), the last column the bias) and `x̃ = (x, 1)`:
//! `p = softmax(W x̃)`, and the loss over n samples is the mean cross-entropy plus an L2 term,
//! `L(W) = −(1/n) Σ log p_{y_i}(x_i) + (λ/2) ‖W‖²` (bias included), whose gradient is
//! `∇L = (1/n) Σ (p(x_i) − e_{y_i}) x̃_iᵀ + λ W`. This is the local loss each robot minimises in
//! Sec. 9.4's horizontal federated learning; the loss of the federated model against the pooled
//! one is the δ of Eq. 9.15.

pub mod fit;
pub mod scaffold;

use nalgebra::{DMatrix, DVector};
use rand::seq::SliceRandom;
use rand::Rng;
use robowire_proto::learning::Sample;

/// Local training's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainParams {
    /// Learning rate of SGD.
    pub lr: f64,
    /// Passes over the samples per round.
    pub epochs: u32,
    /// Mini-batch size.
    pub batch: usize,
    /// L2 weight λ.
    pub l2: f64,
}

impl TrainParams {
    /// The `[fl]` table's training parameters.
    pub fn from_config(c: &robowire_proto::scenario::FlConfig) -> TrainParams {
        TrainParams {
            lr: c.lr,
            epochs: c.epochs,
            batch: c.batch as usize,
            l2: c.l2,
        }
    }
}

impl Default for TrainParams {
    fn default() -> Self {
        TrainParams {
            lr: 0.5,
            epochs: 5,
            batch: 16,
            l2: 1e-3,
        }
    }
}

/// A softmax regression model.
#[derive(Clone, Debug, PartialEq)]
pub struct Softmax {
    w: DMatrix<f64>,
}

impl Softmax {
    /// All weights zero: every class equally likely (the untrained prior).
    pub fn zeros(classes: usize, features: usize) -> Softmax {
        Softmax {
            w: DMatrix::zeros(classes, features + 1),
        }
    }

    /// Classes.
    pub fn classes(&self) -> usize {
        self.w.nrows()
    }

    /// Features.
    pub fn features(&self) -> usize {
        self.w.ncols() - 1
    }

    /// The weights, row-major (class by class, bias last in each row).
    pub fn weights(&self) -> Vec<f32> {
        let mut v = Vec::with_capacity(self.w.len());
        for r in 0..self.w.nrows() {
            for c in 0..self.w.ncols() {
                v.push(self.w[(r, c)] as f32);
            }
        }
        v
    }

    /// A model from row-major weights; `None` when the length does not fit.
    pub fn from_weights(classes: usize, features: usize, w: &[f32]) -> Option<Softmax> {
        (w.len() == classes * (features + 1)).then(|| Softmax {
            w: DMatrix::from_row_iterator(classes, features + 1, w.iter().map(|v| *v as f64)),
        })
    }

    fn input(x: &[f32]) -> DVector<f64> {
        DVector::from_iterator(x.len() + 1, x.iter().map(|v| *v as f64).chain([1.0]))
    }

    /// Class probabilities of `x`.
    pub fn probs(&self, x: &[f32]) -> DVector<f64> {
        let z = &self.w * Self::input(x);
        let m = z.max();
        let e = z.map(|v| (v - m).exp());
        let s = e.sum();
        e / s
    }

    /// The most probable class (the lowest index among ties).
    pub fn predict(&self, x: &[f32]) -> u8 {
        self.probs(x).imax() as u8
    }

    /// `L(W)` over `samples` (the module doc), with L2 weight `l2`.
    pub fn loss(&self, samples: &[Sample], l2: f64) -> f64 {
        if samples.is_empty() {
            return 0.5 * l2 * self.w.norm_squared();
        }
        let ce: f64 = samples
            .iter()
            .map(|s| -self.probs(&s.x)[s.y as usize].max(1e-300).ln())
            .sum::<f64>()
            / samples.len() as f64;
        ce + 0.5 * l2 * self.w.norm_squared()
    }

    /// Fraction of `samples` predicted right.
    pub fn accuracy(&self, samples: &[Sample]) -> f64 {
        if samples.is_empty() {
            return 0.0;
        }
        samples.iter().filter(|s| self.predict(&s.x) == s.y).count() as f64 / samples.len() as f64
    }

    /// `∇L(W)` over `samples` (the module doc).
    pub fn gradient(&self, samples: &[&Sample], l2: f64) -> DMatrix<f64> {
        let mut g = DMatrix::zeros(self.w.nrows(), self.w.ncols());
        for s in samples {
            let x = Self::input(&s.x);
            let mut p = self.probs(&s.x);
            p[s.y as usize] -= 1.0;
            g += p * x.transpose();
        }
        if !samples.is_empty() {
            g /= samples.len() as f64;
        }
        g + l2 * &self.w
    }

    /// Local training: `epochs` passes of mini-batch SGD over `samples` in a random order.
    pub fn train(&mut self, samples: &[Sample], p: &TrainParams, rng: &mut impl Rng) {
        self.train_with(samples, p, rng, None);
    }

    /// [`Softmax::train`], each step's gradient plus `correction` (of the weights' shape) when
    /// given ([`scaffold`]). Returns the steps taken.
    fn train_with(
        &mut self,
        samples: &[Sample],
        p: &TrainParams,
        rng: &mut impl Rng,
        correction: Option<&DMatrix<f64>>,
    ) -> u32 {
        if samples.is_empty() {
            return 0;
        }
        let mut order: Vec<&Sample> = samples.iter().collect();
        let mut steps = 0;
        for _ in 0..p.epochs {
            order.shuffle(rng);
            for batch in order.chunks(p.batch.max(1)) {
                let mut g = self.gradient(batch, p.l2);
                if let Some(c) = correction {
                    g += c;
                }
                self.w -= p.lr * g;
                steps += 1;
            }
        }
        steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn sample(x: &[f32], y: u8) -> Sample {
        Sample { x: x.to_vec(), y }
    }

    #[test]
    fn zero_weights_give_equal_probabilities_and_loss_ln_k() {
        let m = Softmax::zeros(3, 2);
        let p = m.probs(&[0.4, -1.0]);
        assert!(p.iter().all(|v| (v - 1.0 / 3.0).abs() < 1e-12));
        // Cross-entropy of a uniform guess over 3 classes: ln 3 = 1.0986.
        let l = m.loss(&[sample(&[0.4, -1.0], 2)], 0.0);
        assert!((l - 3f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn a_hand_worked_gradient() {
        // K = 2, D = 1, W = 0: p = (0.5, 0.5). One sample x = 2, y = 0: x̃ = (2, 1),
        // p − e_y = (−0.5, 0.5), so ∇ = [[−1, −0.5], [1, 0.5]]; with λ = 0.1 and W = 0 the L2
        // term adds nothing.
        let m = Softmax::zeros(2, 1);
        let s = sample(&[2.0], 0);
        let g = m.gradient(&[&s], 0.1);
        let want = DMatrix::from_row_slice(2, 2, &[-1.0, -0.5, 1.0, 0.5]);
        assert!((g - want).norm() < 1e-12);
    }

    #[test]
    fn the_gradient_matches_finite_differences() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let samples: Vec<Sample> = (0..12)
            .map(|k| {
                let x: Vec<f32> = (0..4).map(|_| rng.gen_range(-1.0..1.0)).collect();
                sample(&x, (k % 3) as u8)
            })
            .collect();
        let w: Vec<f32> = (0..15).map(|_| rng.gen_range(-0.5..0.5)).collect();
        let m = Softmax::from_weights(3, 4, &w).unwrap();
        let l2 = 0.05;
        let refs: Vec<&Sample> = samples.iter().collect();
        let g = m.gradient(&refs, l2);
        let h = 1e-6;
        for r in 0..3 {
            for c in 0..5 {
                let mut plus = m.clone();
                plus.w[(r, c)] += h;
                let mut minus = m.clone();
                minus.w[(r, c)] -= h;
                let fd = (plus.loss(&samples, l2) - minus.loss(&samples, l2)) / (2.0 * h);
                assert!(
                    (fd - g[(r, c)]).abs() < 1e-6,
                    "({r},{c}): {fd} vs {}",
                    g[(r, c)]
                );
            }
        }
    }

    #[test]
    fn training_separates_two_clusters() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let samples: Vec<Sample> = (0..200)
            .map(|k| {
                let y = (k % 2) as u8;
                let c = if y == 0 { -1.0 } else { 1.0 };
                sample(&[c + rng.gen_range(-0.5..0.5), rng.gen_range(-1.0..1.0)], y)
            })
            .collect();
        let mut m = Softmax::zeros(2, 2);
        let before = m.loss(&samples, 0.0);
        m.train(&samples, &TrainParams::default(), &mut rng);
        assert!(m.loss(&samples, 0.0) < 0.3 * before);
        assert_eq!(m.accuracy(&samples), 1.0);
    }

    #[test]
    fn weights_round_trip_and_a_wrong_length_is_refused() {
        let w: Vec<f32> = (0..9).map(|v| v as f32).collect();
        let m = Softmax::from_weights(3, 2, &w).unwrap();
        assert_eq!(m.weights(), w);
        assert!(Softmax::from_weights(3, 3, &w).is_none());
    }
}
