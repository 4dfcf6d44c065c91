//! Exact solvers: brute force (reference), the paper's MTZ mixed-integer program, and a fast
//! Held–Karp branch and bound.

mod brute;
mod held_karp;
mod mtz;

pub use brute::{BRUTE_FORCE_MAX, brute_force};
pub use held_karp::{ExactSettings, HeldKarp};
pub use mtz::{Mtz, MtzSettings};
