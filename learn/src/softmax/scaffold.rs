//! SCAFFOLD's drift correction for the robots' local training (Karimireddy et al., "SCAFFOLD:
//! Stochastic Controlled Averaging for Federated Learning", ICML 2020, Algorithm 1 with the
//! control update of option II). Robots whose data differ (the non-iid sensor: each robot's
//! readings shifted by its own calibration) pull the averaged model away from the pooled
//! optimum when each trains several local steps on its own samples (client drift). SCAFFOLD
//! gives every robot a control variate `c_i` (its estimate of its own gradient) and the center
//! one `c` (their average); each local step follows the corrected gradient
//!
//! `y ← y − η (g_i(y) − c_i + c)`,
//!
//! so that every robot moves along the fleet's gradient rather than its own, and after the
//! `K` steps from the model `x` it started from, the robot's control becomes
//!
//! `c_i⁺ = c_i − c + (x − y) / (K η)`
//!
//! (the mean corrected gradient plus `c_i − c`, that is the mean of its own gradients). The
//! center's `c` is the average of the robots' controls, aggregated as the weights are.

use super::{Softmax, TrainParams};
use rand::Rng;
use robowire_proto::learning::Sample;

/// Trains `model` on `samples` with the correction `c − c_i` (`mine` = `c_i`, `center` = `c`,
/// each row-major like [`Softmax::weights`]) and returns the robot's new control `c_i⁺`;
/// `mine` unchanged when no step was taken (no samples).
pub fn train(
    model: &mut Softmax,
    samples: &[Sample],
    p: &TrainParams,
    rng: &mut impl Rng,
    (mine, center): (&[f32], &[f32]),
) -> Vec<f32> {
    let (classes, features) = (model.classes(), model.features());
    let shape = |v: &[f32]| {
        Softmax::from_weights(classes, features, v)
            .expect("a control of the model's shape")
            .w
    };
    let (c_i, c) = (shape(mine), shape(center));
    let x = model.w.clone();
    let steps = model.train_with(samples, p, rng, Some(&(&c - &c_i)));
    if steps == 0 {
        return mine.to_vec();
    }
    let next = c_i - c + (x - &model.w) / (steps as f64 * p.lr);
    Softmax { w: next }.weights()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn sample(x: &[f32], y: u8) -> Sample {
        Sample { x: x.to_vec(), y }
    }

    #[test]
    fn one_step_by_hand() {
        // Two classes, one feature: W is 2 x 2 (feature, bias), zero at the start. One sample
        // x = 1 of class 0: p = (1/2, 1/2), so g = (p − e_0) x̃ᵀ = [[−1/2, −1/2], [1/2, 1/2]]
        // (no L2). With c_i = 0 and c = [[1, 0], [0, 0]] the corrected gradient is
        // [[1/2, −1/2], [1/2, 1/2]]; one step of η = 0.5 gives y = [[−1/4, 1/4], [−1/4, −1/4]],
        // and c_i⁺ = 0 − c + (0 − y) / (1 · 0.5) = [[−1 + 1/2, −1/2], [1/2, 1/2]]: the
        // robot's own gradient g, as option II says after a single step.
        let mut m = Softmax::zeros(2, 1);
        let p = TrainParams {
            lr: 0.5,
            epochs: 1,
            batch: 1,
            l2: 0.0,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let next = train(
            &mut m,
            &[sample(&[1.0], 0)],
            &p,
            &mut rng,
            (&[0.0; 4], &[1.0, 0.0, 0.0, 0.0]),
        );
        assert_eq!(m.weights(), vec![-0.25, 0.25, -0.25, -0.25]);
        assert_eq!(next, vec![-0.5, -0.5, 0.5, 0.5]);
    }

    #[test]
    fn without_samples_nothing_moves() {
        let mut m = Softmax::zeros(2, 1);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mine = [0.5, 0.0, 0.0, -0.5];
        let next = train(
            &mut m,
            &[],
            &TrainParams::default(),
            &mut rng,
            (&mine, &[0.0; 4]),
        );
        assert_eq!(next, mine.to_vec());
        assert_eq!(m, Softmax::zeros(2, 1));
    }

    /// Two robots whose readings of one kind are shifted apart: rounds of averaging with
    /// SCAFFOLD end nearer the pooled optimum than plain averaging with the same steps.
    #[test]
    fn corrected_rounds_end_nearer_the_pooled_optimum() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let robot = |shift: f32, rng: &mut rand_chacha::ChaCha8Rng| -> Vec<Sample> {
            (0..40)
                .map(|i| {
                    let y = (i % 2) as u8;
                    let x = if y == 0 { -1.0 } else { 1.0 } + shift + rng.gen_range(-0.8..0.8);
                    sample(&[x], y)
                })
                .collect()
        };
        let data = [robot(-1.5, &mut rng), robot(1.5, &mut rng)];
        let pooled: Vec<Sample> = data.concat();
        let mut best = Softmax::zeros(2, 1);
        best.fit(&pooled, 1e-3, 1e-12);
        let optimum = best.loss(&pooled, 1e-3);
        let p = TrainParams::default();
        let mean = |a: &[f32], b: &[f32]| -> Vec<f32> {
            a.iter().zip(b).map(|(x, y)| (x + y) / 2.0).collect()
        };
        let rounds = |corrected: bool, rng: &mut rand_chacha::ChaCha8Rng| -> f64 {
            let mut global = vec![0.0f32; 4];
            let mut controls = [vec![0.0f32; 4], vec![0.0f32; 4]];
            let mut center = vec![0.0f32; 4];
            for _ in 0..30 {
                let mut models = Vec::new();
                for (k, d) in data.iter().enumerate() {
                    let mut m = Softmax::from_weights(2, 1, &global).unwrap();
                    if corrected {
                        controls[k] = train(&mut m, d, &p, rng, (&controls[k], &center));
                    } else {
                        m.train(d, &p, rng);
                    }
                    models.push(m.weights());
                }
                global = mean(&models[0], &models[1]);
                center = mean(&controls[0], &controls[1]);
            }
            Softmax::from_weights(2, 1, &global)
                .unwrap()
                .loss(&pooled, 1e-3)
                - optimum
        };
        let (plain, scaffold) = (rounds(false, &mut rng), rounds(true, &mut rng));
        assert!(
            scaffold < plain / 2.0,
            "SCAFFOLD {scaffold} against FedAvg {plain}"
        );
    }
}
