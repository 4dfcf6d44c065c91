//! # aps-control — flight control for the quadrotor
//!
//! The quadrotor flight-control problem of formulation §3 as convex programs solved with Clarabel:
//! Problem 4 (a 3-DoF second-order-cone program) and the linearised 6-DoF QP (Problem 5,
//! "Approach 2", default; or Problem 2, "Approach 1"), with every solution validated by
//! re-simulation through the nonlinear model ([`qfcp`]), and a shrinking-horizon flight MPC
//! ([`mpc`]). Depends on `aps-core` only.
//!
//! ```
//! use aps_control::prelude::*;
//! use aps_core::vehicle::VehicleParams;
//!
//! // The paper's reference hop: from (0.3, 0.4, 1.5) at rest to the origin in 2 s, 10 nodes.
//! let s = QfcpSettings::paper();
//! let sol = solve(&VehicleParams::paper(), &rest_state([0.3, 0.4, 1.5]), &rest_state([0.0; 3]), &s).unwrap();
//! assert_eq!(sol.status, QfcpStatus::Solved);
//! assert!(sol.validation.unwrap().final_position_error < 0.2);
//! ```
#![warn(missing_docs)]

mod kkt;
pub mod mpc;
pub mod pilot;
mod problem;
pub mod qfcp;
mod sparse;
pub mod tracker;
pub mod workspace;

pub use qfcp::{QfcpSettings, QfcpSolution, QfcpStatus, solve, solve_with};

/// The names most users need first.
pub mod prelude {
    pub use crate::ControlError;
    pub use crate::mpc::{FlightMpc, MpcSettings};
    pub use crate::pilot::{Pilot, PilotSettings};
    pub use crate::qfcp::{
        Approach, Bounds, DeviationForm, QfcpSettings, QfcpSolution, QfcpStatus, rest_state, solve,
    };
    pub use crate::tracker::{Tracker, TrackerSettings};
}

/// Errors from flight control: bad settings or inputs. A problem without a solution is not an
/// error; it is a [`QfcpStatus`].
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// A setting is out of range.
    #[error("invalid setting `{setting}`: {message}")]
    Setting {
        /// The setting.
        setting: &'static str,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// An input (state) is malformed.
    #[error("invalid input: {0}")]
    Input(String),
    /// The vehicle parameters are invalid.
    #[error(transparent)]
    Vehicle(#[from] aps_core::VehicleError),
    /// A value the controller would pass on is NaN or infinite (never replaced silently).
    #[error("{what} is not finite (NaN or infinite); the controller does not pass it on")]
    NonFinite {
        /// Which value.
        what: &'static str,
    },
    /// Clarabel rejected the problem data.
    #[error("solver: {0}")]
    Solver(String),
}
