//! The aggregation rules, pure functions of the updates.
//!
//! Aggregators, over the updates `w_k` with sample counts `n_k`:
//! - `mean` (FedAvg): `w = Σ n_k w_k / Σ n_k` (equal weights when every `n_k` is 0);
//! - `median`: the coordinate-wise median (the mean of the middle two for an even count);
//! - `trimmed`: per coordinate, drop the `⌈trim · K⌉` smallest and largest values (at most
//!   `(K − 1) / 2` each) and average the rest. Rounding up matters: with `trim` 0.2 and 2
//!   Byzantine robots of 8, rounding down kept one poisoned value per coordinate and the model
//!   collapsed (test accuracy 0.03 against 0.87 honest); rounding up drops both.
//!
//! The asynchronous schedule folds a buffer of updates into the global model with
//! [`fedbuff_step`] (FedBuff, Nguyen et al., AISTATS 2022, with FedAsync's polynomial staleness
//! weight) or, by default, averages every robot's latest model with [`latest_step`].

use robowire_proto::scenario::Aggregator;

/// Aggregates `updates` (weights, sample count) with `agg`. `None` without updates.
pub fn aggregate(updates: &[(Vec<f32>, u32)], agg: Aggregator, trim: f64) -> Option<Vec<f32>> {
    let dim = updates.first()?.0.len();
    let k = updates.len();
    let column = |j: usize| -> Vec<f64> {
        let mut c: Vec<f64> = updates.iter().map(|(w, _)| w[j] as f64).collect();
        c.sort_by(f64::total_cmp);
        c
    };
    let out = match agg {
        Aggregator::Mean => {
            let total: f64 = updates.iter().map(|(_, n)| *n as f64).sum();
            let weight = |n: u32| {
                if total > 0.0 {
                    n as f64 / total
                } else {
                    1.0 / k as f64
                }
            };
            (0..dim)
                .map(|j| {
                    let s: f64 = updates.iter().map(|(w, n)| weight(*n) * w[j] as f64).sum();
                    s as f32
                })
                .collect()
        }
        Aggregator::Median => (0..dim)
            .map(|j| {
                let c = column(j);
                let m = if k % 2 == 1 {
                    c[k / 2]
                } else {
                    0.5 * (c[k / 2 - 1] + c[k / 2])
                };
                m as f32
            })
            .collect(),
        Aggregator::Trimmed => {
            let cut = ((trim * k as f64 - 1e-9).ceil().max(0.0) as usize).min((k - 1) / 2);
            (0..dim)
                .map(|j| {
                    let c = column(j);
                    let kept = &c[cut..k - cut];
                    (kept.iter().sum::<f64>() / kept.len() as f64) as f32
                })
                .collect()
        }
    };
    Some(out)
}

/// FedAsync's polynomial staleness weight `s(τ) = (1 + τ)^(−1/2)`: an update trained from
/// the global model τ versions back counts `s(τ)` of a fresh one.
pub fn staleness_weight(tau: u32) -> f64 {
    1.0 / (1.0 + tau as f64).sqrt()
}

/// One buffered update as the step sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct Buffered {
    /// Its weights `w_k`.
    pub weights: Vec<f32>,
    /// Its sample count `n_k`.
    pub samples: u32,
    /// The weights of the global version it was trained from, `G_{b_k}`.
    pub base: Vec<f32>,
    /// Its staleness `τ_k = v − b_k`.
    pub tau: u32,
}

/// The FedBuff step: `G_{v+1} = G_v + η · Δ̄`, where each update's change is
/// `Δ_k = w_k − G_{b_k}` (against the version it was trained from), scaled by its staleness
/// weight `s(τ_k)` ([`staleness_weight`]), and `Δ̄` is `agg` over the scaled changes
/// `s(τ_k) Δ_k` — for `mean` weighted by sample counts, `Δ̄ = Σ_k (n_k / Σ_j n_j) s(τ_k) Δ_k`
/// (FedAvg of the changes); for `median` and `trimmed` coordinate-wise over them. With every
/// update fresh (τ = 0, all from `G_v`) and η = 1, `mean` gives FedAvg's `Σ n_k w_k / Σ n_k`.
/// `None` without updates.
pub fn fedbuff_step(
    global: &[f32],
    buffer: &[Buffered],
    agg: Aggregator,
    trim: f64,
    eta: f64,
) -> Option<Vec<f32>> {
    let scaled: Vec<(Vec<f32>, u32)> = buffer
        .iter()
        .map(|b| {
            let s = staleness_weight(b.tau);
            let delta = b
                .weights
                .iter()
                .zip(&b.base)
                .map(|(w, g)| (s * (*w as f64 - *g as f64)) as f32)
                .collect();
            (delta, b.samples)
        })
        .collect();
    let mean_delta = aggregate(&scaled, agg, trim)?;
    Some(
        global
            .iter()
            .zip(&mean_delta)
            .map(|(g, d)| (*g as f64 + eta * *d as f64) as f32)
            .collect(),
    )
}

/// The step of `fl.average = "latest"`: `G_{v+1} = G_v + η · (w̄ − G_v)`, where `w̄` is `agg`
/// over the latest model `w_i` of every robot whose latest update is within the staleness
/// bound (the caller keeps them) — for `mean` weighted by sample counts, `w̄ = Σ_i n_i w_i /
/// Σ_i n_i`. With η = 1 the new version is FedAvg over every robot heard recently, as if all
/// had reached the center this round. The idea is MIFA's (Gu et al., NeurIPS 2021: keep each
/// device's latest update and average them all, so devices that are often out of reach are
/// not outvoted); here the models are averaged rather than their changes, since a robot's
/// local training ends near its own optimum and re-applying an old change would overshoot.
/// `None` without models.
pub fn latest_step(
    global: &[f32],
    latest: &[(Vec<f32>, u32)],
    agg: Aggregator,
    trim: f64,
    eta: f64,
) -> Option<Vec<f32>> {
    let mean = aggregate(latest, agg, trim)?;
    Some(
        global
            .iter()
            .zip(&mean)
            .map(|(g, w)| (*g as f64 + eta * (*w as f64 - *g as f64)) as f32)
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fedavg_weights_by_sample_counts() {
        // (1, 2) with 10 samples and (4, −1) with 30: (0.25·1 + 0.75·4, 0.25·2 − 0.75·1)
        // = (3.25, −0.25).
        let w = aggregate(
            &[(vec![1.0, 2.0], 10), (vec![4.0, -1.0], 30)],
            Aggregator::Mean,
            0.0,
        )
        .unwrap();
        assert_eq!(w, vec![3.25, -0.25]);
        // No samples anywhere: the plain mean.
        let w = aggregate(&[(vec![1.0], 0), (vec![3.0], 0)], Aggregator::Mean, 0.0).unwrap();
        assert_eq!(w, vec![2.0]);
        assert!(aggregate(&[], Aggregator::Mean, 0.0).is_none());
    }

    #[test]
    fn the_median_and_the_trimmed_mean_ignore_an_outlier() {
        let ups = [
            (vec![1.0], 5),
            (vec![2.0], 5),
            (vec![3.0], 5),
            (vec![4.0], 5),
            (vec![-100.0], 5),
        ];
        // Sorted: −100, 1, 2, 3, 4. Median 2; trim 0.2 of 5 drops ⌈1.0⌉ = 1 at each end:
        // (1+2+3)/3.
        assert_eq!(aggregate(&ups, Aggregator::Median, 0.0).unwrap(), vec![2.0]);
        assert_eq!(
            aggregate(&ups, Aggregator::Trimmed, 0.2).unwrap(),
            vec![2.0]
        );
        // An even count: the median is the mean of the middle two: 2.5 of (2, 3, 4, −100), 1.5 of (1, 2).
        assert_eq!(
            aggregate(&ups[1..], Aggregator::Median, 0.0).unwrap(),
            vec![2.5]
        );
        assert_eq!(
            aggregate(&ups[..2], Aggregator::Median, 0.0).unwrap(),
            vec![1.5]
        );
        // Mean for comparison: (1+2+3+4−100)/5 = −18.
        assert_eq!(aggregate(&ups, Aggregator::Mean, 0.0).unwrap(), vec![-18.0]);
        // Trim 0.2 of 8 drops ⌈1.6⌉ = 2 at each end: both outliers go, with 5 and 6, leaving
        // (1+2+3+4)/4 = 2.5 (rounding down would keep −40).
        let eight: Vec<(Vec<f32>, u32)> = [-50.0, -40.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
            .iter()
            .map(|v| (vec![*v], 1))
            .collect();
        assert_eq!(
            aggregate(&eight, Aggregator::Trimmed, 0.2).unwrap(),
            vec![2.5]
        );
    }

    #[test]
    fn the_staleness_weight_halves_at_three_versions() {
        // s(τ) = 1/√(1+τ): 1, 1/√2, 1/2 (τ = 3), 1/3 (τ = 8).
        assert_eq!(staleness_weight(0), 1.0);
        assert!((staleness_weight(1) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        assert_eq!(staleness_weight(3), 0.5);
        assert!((staleness_weight(8) - 1.0 / 3.0).abs() < 1e-12);
    }

    fn buffered(w: [f32; 2], samples: u32, base: [f32; 2], tau: u32) -> Buffered {
        Buffered {
            weights: w.to_vec(),
            samples,
            base: base.to_vec(),
            tau,
        }
    }

    #[test]
    fn a_fedbuff_step_by_hand() {
        // The center is at version 3 with G_3 = (2, 0); G_0 = (0, 0).
        // A: w = (4, 2) from G_3, 10 samples: τ = 0, Δ = (2, 2), s = 1.
        // B: w = (4, −4) from G_0, 30 samples: τ = 3, Δ = (4, −4), s = 1/2, sΔ = (2, −2).
        // Mean: Δ̄ = 0.25·(2, 2) + 0.75·(2, −2) = (2, −1); η = 1: G_4 = (4, −1);
        // η = 0.5: G_4 = (2, 0) + 0.5·(2, −1) = (3, −0.5).
        let g3 = [2.0, 0.0];
        let buf = [
            buffered([4.0, 2.0], 10, g3, 0),
            buffered([4.0, -4.0], 30, [0.0, 0.0], 3),
        ];
        let step = |eta| fedbuff_step(&g3, &buf, Aggregator::Mean, 0.0, eta).unwrap();
        assert_eq!(step(1.0), vec![4.0, -1.0]);
        assert_eq!(step(0.5), vec![3.0, -0.5]);
        // Median of two scaled changes: the mean of the middle two, ((2+2)/2, (2−2)/2) =
        // (2, 0), so G_4 = (4, 0).
        let m = fedbuff_step(&g3, &buf, Aggregator::Median, 0.0, 1.0).unwrap();
        assert_eq!(m, vec![4.0, 0.0]);
        assert!(fedbuff_step(&g3, &[], Aggregator::Mean, 0.0, 1.0).is_none());
    }

    #[test]
    fn fresh_updates_and_eta_one_are_fedavg() {
        // All from G = (1, 1), fresh: G + Σ p_k (w_k − G) = Σ p_k w_k, here (3.25, −0.25) as
        // in the FedAvg test above.
        let g = [1.0, 1.0];
        let buf = [
            buffered([1.0, 2.0], 10, g, 0),
            buffered([4.0, -1.0], 30, g, 0),
        ];
        let w = fedbuff_step(&g, &buf, Aggregator::Mean, 0.0, 1.0).unwrap();
        assert_eq!(w, vec![3.25, -0.25]);
    }

    #[test]
    fn a_latest_step_by_hand() {
        // G_v = (2, 0). Latest models: A (4, 2) with 10 samples, B (0, −4) with 30.
        // w̄ = 0.25·(4, 2) + 0.75·(0, −4) = (1, −2.5); η = 1: G_{v+1} = (1, −2.5);
        // η = 0.5: (2, 0) + 0.5·((1, −2.5) − (2, 0)) = (1.5, −1.25).
        let g = [2.0, 0.0];
        let latest = [(vec![4.0, 2.0], 10), (vec![0.0, -4.0], 30)];
        let step = |eta| latest_step(&g, &latest, Aggregator::Mean, 0.0, eta).unwrap();
        assert_eq!(step(1.0), vec![1.0, -2.5]);
        assert_eq!(step(0.5), vec![1.5, -1.25]);
        // The median of two: the mean of the middle two, ((4+0)/2, (2−4)/2) = (2, −1).
        let m = latest_step(&g, &latest, Aggregator::Median, 0.0, 1.0).unwrap();
        assert_eq!(m, vec![2.0, -1.0]);
        assert!(latest_step(&g, &[], Aggregator::Mean, 0.0, 1.0).is_none());
    }
}
