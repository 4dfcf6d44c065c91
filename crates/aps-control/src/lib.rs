//! # aps-control — flight control for the quadrotor
//!
//! The quadrotor flight-control problem of SPEC 3 as convex programs solved with Clarabel
//! (Problem 4, a 3-DoF SOCP; Problems 5 and 2, linearised 6-DoF QPs), solution validation by
//! re-simulation, and the shrinking-horizon flight MPC. Depends on `aps-core` only.
//!
//! The solvers arrive with the flight-control issue; this crate has no public items yet.
#![warn(missing_docs)]
