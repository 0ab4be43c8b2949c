//! The fusion center of federated learning (Sec. 9.4), in the broker at the access point's
//! cell. Pure: it takes the updates the medium delivered to it, checks each one, aggregates the
//! accepted ones when the round's deadline passes, evaluates the global model on the held-out
//! test set, and hands back the global model to broadcast.
//!
//! Aggregators, over the accepted updates `w_k` with sample counts `n_k`:
//! - `mean` (FedAvg): `w = Σ n_k w_k / Σ n_k` (equal weights when every `n_k` is 0);
//! - `median`: the coordinate-wise median (the mean of the middle two for an even count);
//! - `trimmed`: per coordinate, drop the `⌈trim · K⌉` smallest and largest values (at most
//!   `(K − 1) / 2` each) and average the rest. Rounding up matters: with `trim` 0.2 and 2
//!   Byzantine robots of 8, rounding down kept one poisoned value per coordinate and the model
//!   collapsed (test accuracy 0.03 against 0.87 honest); rounding up drops both.

use robowire_learn::softmax::Softmax;
use robowire_proto::broker_to_world::{Rejection, RoundReport};
use robowire_proto::ids::AgentId;
use robowire_proto::learning::{GlobalModel, ModelUpdate, Sample, Weights, KEY_LEN};
use robowire_proto::scenario::{Aggregator, FlConfig};
use std::collections::BTreeMap;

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
            (0..dim)
                .map(|j| {
                    let s: f64 = updates
                        .iter()
                        .map(|(w, n)| {
                            let weight = if total > 0.0 {
                                *n as f64 / total
                            } else {
                                1.0 / k as f64
                            };
                            weight * w[j] as f64
                        })
                        .sum();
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

/// The fusion center's state.
pub struct Fusion {
    cfg: FlConfig,
    key: [u8; KEY_LEN],
    classes: usize,
    features: usize,
    test: Vec<Sample>,
    global: Softmax,
    closed: u32,
    accepted: BTreeMap<AgentId, (Vec<f32>, u32)>,
    /// Updates delivered to the center.
    pub received: u64,
    /// Updates rejected, by reason.
    pub rejected: BTreeMap<Rejection, u64>,
    /// Updates aggregated over the run.
    pub aggregated: u64,
    /// Every closed round.
    pub history: Vec<RoundReport>,
}

/// Without the key.
impl std::fmt::Debug for Fusion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fusion")
            .field("closed", &self.closed)
            .field("received", &self.received)
            .field("aggregated", &self.aggregated)
            .finish_non_exhaustive()
    }
}

impl Fusion {
    /// A center for `classes` × `features` softmax models, evaluating on `test`.
    pub fn new(
        cfg: &FlConfig,
        key: [u8; KEY_LEN],
        classes: usize,
        features: usize,
        test: Vec<Sample>,
    ) -> Fusion {
        Fusion {
            cfg: cfg.clone(),
            key,
            classes,
            features,
            test,
            global: Softmax::zeros(classes, features),
            closed: 0,
            accepted: BTreeMap::new(),
            received: 0,
            rejected: BTreeMap::new(),
            aggregated: 0,
            history: Vec::new(),
        }
    }

    /// The round open at `tick` (updates of round r are sent at tick r · round).
    fn round_of(&self, tick: u64) -> u32 {
        (tick / self.cfg.round as u64) as u32
    }

    /// Checks one delivered update from `from`; accepts it into the open round or says why not.
    pub fn receive(&mut self, tick: u64, from: AgentId, u: &ModelUpdate) -> Result<(), Rejection> {
        self.received += 1;
        match self.check(tick, from, u) {
            Ok(w) => {
                self.accepted.insert(from, (w, u.samples));
                Ok(())
            }
            Err(r) => {
                *self.rejected.entry(r).or_default() += 1;
                tracing::warn!(
                    tick,
                    from = from.0,
                    round = u.round,
                    reason = r.name(),
                    "fl_update_rejected"
                );
                Err(r)
            }
        }
    }

    fn check(&self, tick: u64, from: AgentId, u: &ModelUpdate) -> Result<Vec<f32>, Rejection> {
        if !u.verify(&self.key, from) {
            return Err(Rejection::BadMac);
        }
        if u.round != self.round_of(tick) || u.round <= self.closed {
            return Err(Rejection::WrongRound);
        }
        if u.weights.len() != self.classes * (self.features + 1) {
            return Err(Rejection::WrongDimension);
        }
        let w = u.weights.values();
        if !w.iter().all(|v| v.is_finite()) {
            return Err(Rejection::NonFinite);
        }
        let norm = w.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
        if norm > self.cfg.norm_bound {
            return Err(Rejection::Norm);
        }
        if self.accepted.contains_key(&from) {
            return Err(Rejection::Duplicate);
        }
        Ok(w)
    }

    /// At each tick: when the open round's deadline is reached, aggregates what arrived,
    /// evaluates, and returns the global model to broadcast.
    pub fn tick(&mut self, tick: u64) -> Option<GlobalModel> {
        let r = self.cfg.round as u64;
        if tick < r || tick % r != self.cfg.deadline as u64 {
            return None;
        }
        let round = self.round_of(tick);
        self.closed = round;
        let updates: Vec<(Vec<f32>, u32)> =
            std::mem::take(&mut self.accepted).into_values().collect();
        let n = updates.len() as u32;
        if let Some(w) = aggregate(&updates, self.cfg.aggregator, self.cfg.trim) {
            self.global =
                Softmax::from_weights(self.classes, self.features, &w).expect("checked dimension");
        }
        self.aggregated += n as u64;
        let report = RoundReport {
            round,
            aggregated: n,
            accuracy: self.global.accuracy(&self.test),
            loss: self.global.loss(&self.test, 0.0),
        };
        tracing::info!(
            round,
            aggregated = n,
            accuracy = report.accuracy,
            loss = report.loss,
            "fl_round"
        );
        self.history.push(report);
        let w = self.global.weights();
        let weights = if self.cfg.quant == 8 {
            Weights::quantise(&w)
        } else {
            Weights::F32(w)
        };
        Some(GlobalModel { round, weights })
    }

    /// The current global model.
    pub fn global(&self) -> &Softmax {
        &self.global
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robowire_proto::scenario::FlMode;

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

    fn center() -> Fusion {
        let cfg = FlConfig {
            mode: FlMode::Fedavg,
            round: 10,
            deadline: 3,
            norm_bound: 10.0,
            ..FlConfig::default()
        };
        let test = vec![Sample {
            x: vec![1.0, 0.0],
            y: 1,
        }];
        Fusion::new(&cfg, [9; KEY_LEN], 2, 2, test)
    }

    fn update(key: u8, from: u16, round: u32, w: Vec<f32>) -> ModelUpdate {
        ModelUpdate::signed(&[key; KEY_LEN], AgentId(from), round, 4, Weights::F32(w))
    }

    #[test]
    fn every_rejection_reason() {
        let mut sut = center();
        let ok = vec![0.1; 6];
        assert_eq!(
            sut.receive(21, AgentId(0), &update(8, 0, 2, ok.clone())),
            Err(Rejection::BadMac)
        );
        assert_eq!(
            sut.receive(21, AgentId(1), &update(9, 0, 2, ok.clone())),
            Err(Rejection::BadMac),
            "signed by agent 0, claimed by agent 1"
        );
        assert_eq!(
            sut.receive(21, AgentId(0), &update(9, 0, 1, ok.clone())),
            Err(Rejection::WrongRound)
        );
        assert_eq!(
            sut.receive(21, AgentId(0), &update(9, 0, 2, vec![0.1; 5])),
            Err(Rejection::WrongDimension)
        );
        let mut nan = ok.clone();
        nan[3] = f32::NAN;
        assert_eq!(
            sut.receive(21, AgentId(0), &update(9, 0, 2, nan)),
            Err(Rejection::NonFinite)
        );
        // Norm of six 5.0s: √150 = 12.2 > 10.
        assert_eq!(
            sut.receive(21, AgentId(0), &update(9, 0, 2, vec![5.0; 6])),
            Err(Rejection::Norm)
        );
        assert_eq!(
            sut.receive(21, AgentId(0), &update(9, 0, 2, ok.clone())),
            Ok(())
        );
        assert_eq!(
            sut.receive(22, AgentId(0), &update(9, 0, 2, ok)),
            Err(Rejection::Duplicate)
        );
        assert_eq!(sut.rejected.values().sum::<u64>(), 7);
        assert_eq!(sut.received, 8);
    }

    #[test]
    fn a_round_closes_at_its_deadline_with_what_arrived() {
        let mut sut = center();
        sut.receive(
            20,
            AgentId(0),
            &update(9, 0, 2, vec![1.0, 0.0, 0.0, -1.0, 0.0, 0.0]),
        )
        .unwrap();
        sut.receive(
            21,
            AgentId(1),
            &update(9, 1, 2, vec![3.0, 0.0, 0.0, -3.0, 0.0, 0.0]),
        )
        .unwrap();
        assert!(sut.tick(22).is_none(), "before the deadline");
        let g = sut.tick(23).expect("the deadline: 20 + 3");
        assert_eq!(g.round, 2);
        // Equal sample counts: the mean (2, 0, 0, −2, 0, 0).
        assert_eq!(g.weights.values(), vec![2.0, 0.0, 0.0, -2.0, 0.0, 0.0]);
        // The test sample x = (1, 0), y = 1: scores (2, −2), so class 0 is predicted: wrong.
        assert_eq!(sut.history[0].accuracy, 0.0);
        assert_eq!(sut.history[0].aggregated, 2);
        // An update of round 2 arriving after the deadline is too late for round 2.
        assert_eq!(
            sut.receive(24, AgentId(2), &update(9, 2, 2, vec![0.0; 6])),
            Err(Rejection::WrongRound)
        );
    }
}
