//! System tests of the `aps` package: one integration binary, a module per area (ripgrep's
//! layout). Run with `cargo test --workspace`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod harness;

mod cli_field;
mod cli_launch;
mod cli_launch_fleet;
mod cli_map;
mod cli_mission;
mod cli_plan;
mod cli_qfcp;
mod cli_vehicle;
mod faults;
mod fleet;
mod fuzz;
mod late_beats;
mod vehicle_files;
