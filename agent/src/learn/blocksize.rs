//! Learning the block size NB of conditional exhaustive planning (the book's Eq. 8.24–8.26).
//!
//! Each candidate `NB ∈ [A, B]` has a value `V(NB)`. After a planned trip from `sP` to the goal
//! `sG` and the `NB` steps that follow it, the trip's cost is `Cost = md(sP, sG) · E1`
//! (Eq. 8.24), its gain `G` the rewards collected over those `NB` steps (Eq. 8.25), and
//! `V(NB) ← V(NB) + α [G − Cost − V(NB)]` (Eq. 8.26). The book prints the update with the
//! opposite sign before `Cost`, which would reward long trips; we read it as this typo's fix.
//! The next NB is the one of highest value, or with probability ε a uniformly random one.

use rand::Rng;

/// The block-size learner.
#[derive(Clone, Debug)]
pub struct BlockSize {
    a: u32,
    values: Vec<f64>,
    current: u32,
    alpha: f64,
    epsilon: f64,
}

impl BlockSize {
    /// Candidates `a..=b`, all valued 0, starting at `a`.
    pub fn new(a: u32, b: u32, alpha: f64, epsilon: f64) -> BlockSize {
        assert!(a >= 1 && a <= b, "need 1 ≤ A ≤ B");
        BlockSize {
            a,
            values: vec![0.0; (b - a + 1) as usize],
            current: a,
            alpha,
            epsilon,
        }
    }

    /// The block size in force.
    pub fn current(&self) -> u32 {
        self.current
    }

    /// `V(nb)`.
    pub fn value(&self, nb: u32) -> f64 {
        self.values[(nb - self.a) as usize]
    }

    /// `Cost` of Eq. 8.24: the Manhattan distance of the trip times E1.
    pub fn cost(manhattan: u32, e1: f64) -> f64 {
        manhattan as f64 * e1
    }

    /// Eq. 8.26 for the block size in force: `V ← V + α [G − Cost − V]`; then picks the next
    /// block size (ε-greedy over the values, ties to the smaller). Returns the new `V`.
    pub fn update(&mut self, gain: f64, cost: f64, rng: &mut impl Rng) -> f64 {
        let i = (self.current - self.a) as usize;
        self.values[i] += self.alpha * (gain - cost - self.values[i]);
        let v = self.values[i];
        self.current = if rng.gen_bool(self.epsilon.clamp(0.0, 1.0)) {
            self.a + rng.gen_range(0..self.values.len() as u32)
        } else {
            let mut best = 0;
            for (k, x) in self.values.iter().enumerate() {
                if *x > self.values[best] {
                    best = k;
                }
            }
            self.a + best as u32
        };
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_nb_value_update_worked_by_hand() {
        // A trip of Manhattan distance 6 with E1 = 0.5 costs 3 (Eq. 8.24). Over the NB = 4
        // steps after it the agent collected R+ three times and R− once: G = 3 · 1 − 0.5 = 2.5.
        // V(4) ← 0 + 0.1 · (2.5 − 3 − 0) = −0.05 (Eq. 8.26).
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut sut = BlockSize::new(4, 40, 0.1, 0.0);
        let cost = BlockSize::cost(6, 0.5);
        assert_eq!(cost, 3.0);
        let v = sut.update(2.5, cost, &mut rng);
        assert!((v - (-0.05)).abs() < 1e-12);
        assert!((sut.value(4) - (-0.05)).abs() < 1e-12);
        // With ε = 0 the next NB is the best valued: every other NB is still 0 > −0.05.
        assert_eq!(sut.current(), 5);
        // A good trip for NB = 5: V(5) ← 0 + 0.1 · (4 − 1 − 0) = 0.3, and NB stays 5.
        sut.update(4.0, 1.0, &mut rng);
        assert!((sut.value(5) - 0.3).abs() < 1e-12);
        assert_eq!(sut.current(), 5);
    }

    #[test]
    fn exploration_reaches_every_block_size() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut sut = BlockSize::new(4, 8, 0.1, 1.0);
        let mut seen = std::collections::HashSet::new();
        for _ in 0..200 {
            sut.update(0.0, 0.0, &mut rng);
            seen.insert(sut.current());
        }
        assert_eq!(seen.len(), 5);
    }
}
