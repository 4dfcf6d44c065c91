//! Exact solvers: brute force (reference), the paper's MTZ mixed-integer program, and a fast
//! Held–Karp branch and bound; with the `highs` feature, MTZ and DFJ on HiGHS.

mod brute;
mod held_karp;
#[cfg(feature = "highs")]
mod highs;
mod mtz;

pub use brute::{BRUTE_FORCE_MAX, brute_force};
pub use held_karp::{ExactSettings, HeldKarp};
#[cfg(feature = "highs")]
pub use highs::{HighsDfj, HighsMtz, HighsSettings};
pub use mtz::{Mtz, MtzSettings};
