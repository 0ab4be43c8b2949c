//! A robot's side of SCAFFOLD (`fl.correction = "scaffold"`, see
//! `robowire_learn::softmax::scaffold`): its own control variate `c_i`, the center's `c` from
//! the last global model it adopted, and the model it contributes — trained from each global
//! model it adopts with the corrected steps. The model it *acts* with (the mode it cleans a
//! cell in) stays the plainly trained one, fitted to its own sensor: the correction pulls a
//! model towards the fleet's optimum, which is what the global model needs and not what one
//! robot's calibration needs, above all when the center's control it holds is many versions old.
//!
//! A round is a SCAFFOLD round only when it starts from a global model adopted since the last
//! one (or from the prior, at the start): the correction `c − c_i` estimates the drift from
//! *that* model. A robot out of reach trains round after round from its own last model; applying
//! the same old correction again each time would add it up, so those rounds train plainly and
//! leave `c_i` as it was (over `multiwall`, 27 seeds: δ 0.078 corrected every round, 0.041 so).
//!
//! On the air an update's weights are the contributed model's followed by `c_i`, a global
//! model's the model's followed by `c`, so the MAC, the center's signature, relaying, the robust
//! aggregators and the checkpoints cover the controls as they cover the weights.

use robowire_learn::softmax::{scaffold, Softmax, TrainParams};
use robowire_proto::learning::{Sample, FEATURES, KINDS};

/// The model's weights: the length of each half of a SCAFFOLD vector.
pub const MODEL_LEN: usize = KINDS * (FEATURES + 1);

/// The two controls and the contributed model.
#[derive(Clone, Debug, PartialEq)]
pub struct Controls {
    /// Its own, `c_i` (zero at the start).
    pub mine: Vec<f32>,
    /// The center's, `c`, as of the last global model adopted (zero before the first).
    pub center: Vec<f32>,
    /// The model it contributes: the last global model adopted, trained on with corrected steps.
    pub contribution: Softmax,
    /// The next round starts from a global model adopted since the last round (a SCAFFOLD
    /// round); otherwise it trains plainly.
    pub from_global: bool,
}

/// [`Controls`] as a checkpoint keeps them.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ControlsFile {
    /// `c_i`.
    pub mine: Vec<f32>,
    /// `c`.
    pub center: Vec<f32>,
    /// The contributed model's weights, row-major.
    pub contribution: Vec<f32>,
    /// [`Controls::from_global`].
    pub from_global: bool,
}

impl Controls {
    /// Both zero, the untrained prior to contribute.
    pub fn new() -> Controls {
        Controls {
            mine: vec![0.0; MODEL_LEN],
            center: vec![0.0; MODEL_LEN],
            contribution: Softmax::zeros(KINDS, FEATURES),
            from_global: true,
        }
    }

    /// One round's local training of the contributed model: corrected, moving `c_i` on, when
    /// the round starts from a global model adopted since the last one; plain otherwise.
    pub fn train(&mut self, samples: &[Sample], p: &TrainParams, rng: &mut impl rand::Rng) {
        if !std::mem::replace(&mut self.from_global, false) {
            self.contribution.train(samples, p, rng);
            return;
        }
        let (mine, center) = (&self.mine, &self.center);
        self.mine = scaffold::train(&mut self.contribution, samples, p, rng, (mine, center));
    }

    /// The update's weights: the contributed model's, then `c_i`.
    pub fn update_weights(&self) -> Vec<f32> {
        let mut w = self.contribution.weights();
        w.extend_from_slice(&self.mine);
        w
    }

    /// Takes an adopted global model and the center's control that came with it.
    pub fn adopt(&mut self, model: &Softmax, center: &[f32]) {
        self.from_global = true;
        self.contribution = model.clone();
        self.center = center.to_vec();
    }

    /// A global model's weights split into the model's and the center's control; `None` when
    /// the length is not twice the model's.
    pub fn split(values: &[f32]) -> Option<(&[f32], &[f32])> {
        (values.len() == 2 * MODEL_LEN).then(|| values.split_at(MODEL_LEN))
    }

    /// As a checkpoint keeps them.
    pub fn file(&self) -> ControlsFile {
        ControlsFile {
            mine: self.mine.clone(),
            center: self.center.clone(),
            contribution: self.contribution.weights(),
            from_global: self.from_global,
        }
    }

    /// From a checkpoint; an error names what has the wrong length.
    pub fn from_file(f: &ControlsFile) -> Result<Controls, String> {
        let contribution = Softmax::from_weights(KINDS, FEATURES, &f.contribution);
        match contribution {
            Some(m) if f.mine.len() == MODEL_LEN && f.center.len() == MODEL_LEN => Ok(Controls {
                mine: f.mine.clone(),
                center: f.center.clone(),
                contribution: m,
                from_global: f.from_global,
            }),
            _ => Err(format!(
                "the checkpoint's controls have {}, {} and {} values, not {MODEL_LEN} each",
                f.mine.len(),
                f.center.len(),
                f.contribution.len()
            )),
        }
    }
}

impl Default for Controls {
    fn default() -> Controls {
        Controls::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_update_carries_the_model_then_its_control_and_a_global_splits_the_same_way() {
        let mut c = Controls::new();
        c.mine[0] = 0.25;
        let w = c.update_weights();
        assert_eq!(w.len(), 2 * MODEL_LEN);
        assert_eq!(w[MODEL_LEN], 0.25);
        let (m, ctl) = Controls::split(&w).unwrap();
        assert_eq!((m.len(), ctl[0]), (MODEL_LEN, 0.25));
        assert!(Controls::split(&w[..MODEL_LEN]).is_none(), "a plain model");
        assert_eq!(Controls::from_file(&c.file()), Ok(c.clone()));
        let mut bad = c.file();
        bad.contribution.pop();
        assert!(Controls::from_file(&bad).unwrap_err().contains("20"));
    }
}
