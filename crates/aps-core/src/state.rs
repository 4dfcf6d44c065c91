//! The quantities every module of the crate shares: the quadrotor's state and control vectors,
//! the index of each part of the state, and gravity (formulation §3.1). [`crate::model`]
//! re-exports them where the paper's model is; they live here so that the vehicle, the model
//! and trajectories depend on them, not on each other.

use nalgebra::SVector;

/// Gravitational acceleration (m/s²), along −z.
pub const GRAVITY: f64 = 9.81;

/// The 12-dimensional state.
pub type State = SVector<f64, 12>;
/// The 4-dimensional control [u1, u2, u3, u4].
pub type Control = SVector<f64, 4>;

/// Index of the first position component (x) in [`State`].
pub const POS: usize = 0;
/// Index of the first attitude component (φ) in [`State`].
pub const ATT: usize = 3;
/// Index of the first velocity component (ẋ) in [`State`].
pub const VEL: usize = 6;
/// Index of the first body-rate component (φ̇) in [`State`].
pub const RATE: usize = 9;
