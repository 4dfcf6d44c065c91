//! # APS — drone-enabled autonomous pollination
//!
//! The facade of the APS workspace: it re-exports the crates so that one dependency gives the
//! whole stack, and it holds the `aps` command-line tool (`src/main.rs`).
//!
//! - [`core`] (`aps-core`): flower maps, vehicle parameters, the quadrotor model, trajectories.
//! - [`plan`] (`aps-plan`): the visiting order over flowers.
//! - [`control`] (`aps-control`): flight control.
//! - [`autopilot`] (`aps-autopilot`): the onboard mission state machine.
//! - [`sim`] (`aps-sim`): the simulated world, the referee and the mission loop.
//! - [`runtime`] (`aps-runtime`): the mission as processes over iceoryx2 (bus, nodes, records).
//! - [`vision`] (`aps-vision`): flower perception from pixels.
#![warn(missing_docs)]

pub mod svg;

pub use aps_sim::config;

pub use aps_autopilot as autopilot;
pub use aps_control as control;
pub use aps_core as core;
pub use aps_plan as plan;
pub use aps_runtime as runtime;
pub use aps_sim as sim;
pub use aps_vision as vision;
