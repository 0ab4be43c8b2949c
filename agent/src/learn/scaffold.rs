//! A robot's side of SCAFFOLD (`fl.correction = "scaffold"`, see
//! `robowire_learn::softmax::scaffold`): its own control variate `c_i`, the center's `c` from
//! the last global model it adopted, the corrected local training, and the layout on the air —
//! an update's weights are the model's followed by `c_i`, a global model's the model's followed
//! by `c`, so the MAC, the center's signature, quantisation and relaying cover the controls as
//! they cover the weights.

use robowire_learn::softmax::{scaffold, Softmax, TrainParams};
use robowire_proto::learning::{Sample, FEATURES, KINDS};

/// The model's weights: the length of each half of a SCAFFOLD vector.
pub const MODEL_LEN: usize = KINDS * (FEATURES + 1);

/// The two controls.
#[derive(Clone, Debug, PartialEq)]
pub struct Controls {
    /// Its own, `c_i` (zero at the start).
    pub mine: Vec<f32>,
    /// The center's, `c`, as of the last global model adopted (zero before the first).
    pub center: Vec<f32>,
}

impl Controls {
    /// Both zero.
    pub fn new() -> Controls {
        Controls {
            mine: vec![0.0; MODEL_LEN],
            center: vec![0.0; MODEL_LEN],
        }
    }

    /// One round's corrected local training of `model`, which moves `c_i` on.
    pub fn train(
        &mut self,
        model: &mut Softmax,
        samples: &[Sample],
        p: &TrainParams,
        rng: &mut impl rand::Rng,
    ) {
        self.mine = scaffold::train(model, samples, p, rng, (&self.mine, &self.center));
    }

    /// The update's weights: the model's, then `c_i`.
    pub fn update_weights(&self, model: &Softmax) -> Vec<f32> {
        let mut w = model.weights();
        w.extend_from_slice(&self.mine);
        w
    }

    /// A global model's weights split into the model's and the center's control; `None` when
    /// the length is not twice the model's.
    pub fn split(values: &[f32]) -> Option<(&[f32], &[f32])> {
        (values.len() == 2 * MODEL_LEN).then(|| values.split_at(MODEL_LEN))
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
        let model = Softmax::zeros(KINDS, FEATURES);
        let w = c.update_weights(&model);
        assert_eq!(w.len(), 2 * MODEL_LEN);
        assert_eq!(w[MODEL_LEN], 0.25);
        let (m, ctl) = Controls::split(&w).unwrap();
        assert_eq!((m.len(), ctl[0]), (MODEL_LEN, 0.25));
        assert!(Controls::split(&w[..MODEL_LEN]).is_none(), "a plain model");
    }
}
