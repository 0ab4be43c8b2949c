//! Counter-based randomness shared by the world's sensing and the medium's channel models: a
//! 64-bit mixer and the Box–Muller transform, so every random draw of a run is a pure
//! function of its inputs (seed, tick, who, what) and the processes and the in-process twin
//! draw the same numbers in any order.

/// FNV-1a, 64 bits: a short stable digest of bytes (not for security).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// A digest of a resolved scenario's TOML: what a checkpoint names its scenario by, so a
/// checkpoint of another scenario is refused.
pub fn scenario_digest(toml: &str) -> u64 {
    fnv1a(toml.as_bytes())
}

/// SplitMix64's finaliser (Steele, Lea and Flood): a bijective 64-bit mixer with good
/// avalanche; `mix(s)` is SplitMix64's output for state `s`.
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Two independent standard normal numbers from two uniforms in [0, 1) (the Box–Muller
/// transform): `r = √(−2 ln u1)`, `θ = 2π u2`, `(r cos θ, r sin θ)`; `u1` is kept above
/// 10⁻³⁰⁰ so its logarithm is finite.
pub fn normal_pair(u1: f64, u2: f64) -> (f64, f64) {
    let r = (-2.0 * u1.max(1e-300).ln()).sqrt();
    let a = 2.0 * std::f64::consts::PI * u2;
    (r * a.cos(), r * a.sin())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_gives_the_published_values() {
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn mix_is_splitmix64() {
        // SplitMix64 from state 0 first outputs 0xe220a8397b1dcdaf (its reference sequence),
        // and from the golden-ratio step itself 0x6e789e6aa1b965f4.
        assert_eq!(mix(0), 0xe220_a839_7b1d_cdaf);
        assert_eq!(mix(0x9e37_79b9_7f4a_7c15), 0x6e78_9e6a_a1b9_65f4);
    }

    #[test]
    fn box_muller_worked_by_hand() {
        // u1 = e^(−1/2): r = √(−2 · (−1/2)) = 1; u2 = 0: θ = 0 → (1, 0); u2 = 1/4: θ = π/2 →
        // (0, 1); u2 = 1/2 → (−1, 0).
        let u1 = (-0.5f64).exp();
        let close =
            |(a, b): (f64, f64), (x, y): (f64, f64)| (a - x).abs() < 1e-12 && (b - y).abs() < 1e-12;
        assert!(close(normal_pair(u1, 0.0), (1.0, 0.0)));
        assert!(close(normal_pair(u1, 0.25), (0.0, 1.0)));
        assert!(close(normal_pair(u1, 0.5), (-1.0, 0.0)));
        // u1 = 0 is kept finite: r = √(−2 ln 10⁻³⁰⁰) = √(600 ln 10) ≈ 37.17.
        assert!((normal_pair(0.0, 0.0).0 - (600.0 * 10f64.ln()).sqrt()).abs() < 1e-9);
    }
}
