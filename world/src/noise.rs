//! Counter-based randomness: a uniform number from `(seed, a, b, c)` alone, so a sensor reading
//! does not depend on the order in which observations are produced, on which agents are alive,
//! or on the engine (processes or in-process).

pub use robowire_proto::hash::mix;

/// A uniform number in [0, 1) determined by `(seed, a, b, c)`.
pub fn unit(seed: u64, a: u64, b: u64, c: u64) -> f64 {
    let h = mix(mix(mix(seed ^ 0x5157_4a1d) ^ a) ^ b.rotate_left(17)) ^ c.rotate_left(41);
    (mix(h) >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_is_deterministic_and_roughly_uniform() {
        assert_eq!(unit(1, 2, 3, 4), unit(1, 2, 3, 4));
        assert_ne!(unit(1, 2, 3, 4), unit(1, 2, 3, 5));
        let n = 100_000;
        let mean: f64 = (0..n).map(|i| unit(7, i, 0, 0)).sum::<f64>() / n as f64;
        // the standard error of the mean of U(0,1) over 1e5 draws is 0.0009
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
    }
}
