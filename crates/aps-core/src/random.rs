//! Seeded random helpers shared by the generators and the simulator.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// A standard normal sample (Box–Muller; the second value of the pair is not used).
pub fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    // 1 − U keeps the argument of ln in (0, 1].
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// An independent seed for one named random stream of a run seeded with `seed` (FNV-1a of the
/// name, mixed with the seed by SplitMix64). Streams with different names never share draws,
/// even when the run's parts (say the flower generator and the detector) get the same seed.
pub fn stream_seed(seed: u64, stream: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in stream.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    let mut z = seed ^ h;
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_by_name_and_seed() {
        assert_ne!(stream_seed(0, "detector"), stream_seed(0, "wind"));
        assert_ne!(stream_seed(0, "detector"), stream_seed(1, "detector"));
        assert_ne!(stream_seed(0, "detector"), 0);
        assert_eq!(stream_seed(7, "wind"), stream_seed(7, "wind"));
    }
}
