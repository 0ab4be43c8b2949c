//! Decentralised averaging without a center (`--fl gossip`). Each round a robot mixes its
//! model with the models of the neighbours it heard during the last round, with
//! Metropolis–Hastings weights (Xiao and Boyd, "Fast linear iterations for distributed
//! averaging", 2004):
//!
//! `w_i ← W_ii w_i + Σ_{j ∈ N_i} W_ij w_j`, `W_ij = 1 / (1 + max(d_i, d_j))`,
//! `W_ii = 1 − Σ_{j ∈ N_i} W_ij`,
//!
//! where `d_i = |N_i|` is the number of neighbours robot i heard and `d_j` the degree neighbour j
//! announced with its model (the neighbours it heard in its own last round). The weights are
//! symmetric whenever both ends heard each other and agree on degrees, so the average of all
//! models is kept, and every weight is positive and at most 1/2. At a round's first tick it then
//! trains locally and broadcasts the result with its degree; between rounds it makes a mixing
//! step (mix, broadcast, no training) every `fl.retry` ticks, so that models spread over a sparse
//! radio graph: with one step per round, gossip over `multiwall` with the non-iid sensor reached
//! 0.766 test accuracy (fedavg 0.824), with a step every 5 ticks 0.830 (9 seeds). Pure: no I/O.

use robowire_proto::ids::AgentId;
use std::collections::BTreeMap;

/// The models heard since the last round: neighbour → (weights, its degree).
#[derive(Clone, Debug, Default)]
pub struct Neighbours {
    heard: BTreeMap<AgentId, (Vec<f32>, u16)>,
}

impl Neighbours {
    /// Keeps the newest model heard from `from`.
    pub fn hear(&mut self, from: AgentId, weights: Vec<f32>, degree: u16) {
        self.heard.insert(from, (weights, degree));
    }

    /// How many neighbours were heard.
    pub fn degree(&self) -> usize {
        self.heard.len()
    }

    /// Mixes `own` with the models heard (of `own`'s length; others are ignored) and forgets
    /// them; returns the degree used, `d_i`.
    pub fn mix(&mut self, own: &mut [f32]) -> u16 {
        let heard = std::mem::take(&mut self.heard);
        let fit: Vec<(Vec<f32>, u16)> = heard
            .into_values()
            .filter(|(w, _)| w.len() == own.len() && w.iter().all(|v| v.is_finite()))
            .collect();
        let d_i = fit.len() as f64;
        let mut out: Vec<f64> = own.iter().map(|v| *v as f64).collect();
        let mut kept = 1.0;
        for (w, d_j) in &fit {
            let wij = 1.0 / (1.0 + d_i.max(*d_j as f64));
            kept -= wij;
            for (o, v) in out.iter_mut().zip(w) {
                *o += wij * *v as f64;
            }
        }
        for (o, v) in own.iter_mut().zip(&out) {
            // out = w_i + Σ W_ij w_j so far; the own share is W_ii = kept, not 1.
            *o = (*v - (1.0 - kept) * *o as f64) as f32;
        }
        fit.len() as u16
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metropolis_hastings_weights_by_hand() {
        // d_i = 2; neighbours of degree 1 and 3: W = 1/(1+2) = 1/3 and 1/(1+3) = 1/4,
        // W_ii = 1 − 7/12 = 5/12. w_i = 12, w_a = 0, w_b = 24: 5/12·12 + 0 + 24/4 = 11.
        let mut n = Neighbours::default();
        n.hear(AgentId(1), vec![0.0], 1);
        n.hear(AgentId(2), vec![24.0], 3);
        let mut own = vec![12.0f32];
        assert_eq!(n.mix(&mut own), 2);
        assert!((own[0] - 11.0).abs() < 1e-5, "{}", own[0]);
        assert_eq!(n.degree(), 0, "forgotten after mixing");
    }

    #[test]
    fn two_robots_that_hear_each_other_meet_half_way_and_keep_the_average() {
        // d = 1 each: W = 1/2, so both become the mean (1 + 3)/2 = 2.
        let (mut a, mut b) = (Neighbours::default(), Neighbours::default());
        let (mut wa, mut wb) = (vec![1.0f32, -2.0], vec![3.0f32, 2.0]);
        a.hear(AgentId(1), wb.clone(), 1);
        b.hear(AgentId(0), wa.clone(), 1);
        a.mix(&mut wa);
        b.mix(&mut wb);
        assert_eq!(wa, vec![2.0, 0.0]);
        assert_eq!(wa, wb);
        // Nobody heard: the model is left as it is; a model of another shape is ignored.
        let mut alone = Neighbours::default();
        alone.hear(AgentId(5), vec![1.0], 0);
        let mut w = vec![7.0f32, 1.0];
        assert_eq!(alone.mix(&mut w), 0);
        assert_eq!(w, vec![7.0, 1.0]);
    }
}
