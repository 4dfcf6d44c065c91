//! # aps-plan — the visiting order over flower waypoints
//!
//! The open travelling-salesman path of SPEC 2 (fixed start, optional fixed end): the paper's
//! genetic algorithm, the MTZ mixed-integer program, a fast exact solver and the receding-horizon
//! planner. Depends on `aps-core` only.
//!
//! The solvers arrive with the path-planning issue; this crate has no public items yet.
#![warn(missing_docs)]
