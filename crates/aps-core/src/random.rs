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
