//! # aps-core — the shared vocabulary of APS
//!
//! Everything the planning, control and simulation crates agree on lives here, once:
//!
//! - [`flowers`]: flower maps with ids and 3-D positions, their CSV and GeoJSON file formats,
//!   and seeded generators (the paper's uniform 100 m × 10 m row, strawberry-like beds).
//! - [`vehicle`]: quadrotor parameters (mass, inertia, rotors, motor limits), the paper's vehicle
//!   as a preset, loading from URDF plus a TOML sidecar, and the motor mixer.
//! - [`model`]: the quadrotor model of the paper (formulation §3.1): dynamics, the linear/nonlinear split,
//!   analytic Jacobians, hover controls and an RK4 integrator.
//! - [`state`]: the state and control vectors, their parts, and gravity (re-exported by
//!   [`model`]).
//! - [`trajectory`]: time-stamped states and controls, with CSV export.
//! - [`camera`]: the camera's pose, its detections, and the detector settings.
//! - [`clock`]: injected time for algorithms with time limits.
//! - [`random`]: the seeded random streams.
//!
//! This crate has no solver, no physics engine and no IPC (the runtime's messages are
//! `aps-runtime`'s); it is pure data and pure functions.
//!
//! ```
//! use aps_core::prelude::*;
//!
//! let vehicle = VehicleParams::paper();
//! let model = QuadModel::from_vehicle(&vehicle);
//! let hover = model.hover_control();
//! // Hover is an equilibrium: the state derivative vanishes.
//! let xdot = model.derivative(&State::zeros(), &hover);
//! assert!(xdot.norm() < 1e-12);
//! ```
#![warn(missing_docs)]

pub mod camera;
pub mod clock;
pub mod error;
pub mod flowers;
pub mod model;
pub mod random;
pub mod state;
pub mod trajectory;
pub mod vehicle;

pub use error::{Error, Location, MapError, TrajectoryError, VehicleError};

/// The names most users need first.
pub mod prelude {
    pub use crate::clock::{Clock, MonotonicClock};
    pub use crate::error::{Error, MapError, TrajectoryError, VehicleError};
    pub use crate::flowers::{BedsSpec, FieldBounds, Flower, FlowerMap, GeoOrigin, MapFormat};
    pub use crate::model::{Control, GRAVITY, QuadModel, Rk4Report, State};
    pub use crate::trajectory::Trajectory;
    pub use crate::vehicle::{Mixer, Rotor, VehicleParams};
}
