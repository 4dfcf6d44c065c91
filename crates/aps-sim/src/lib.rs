//! # aps-sim — simulation and the coupled pollination mission
//!
//! The rapier3d vehicle, wind and flower detector, the mission loop that couples the planner
//! (`aps-plan`) with the flight controller (`aps-control`), the MCAP recorder and the iceoryx2
//! process adapters (SPEC 4–7).
//!
//! The simulator arrives with the simulator issue; this crate has no public items yet.
#![warn(missing_docs)]
