//! # aps-runtime — the mission as processes
//!
//! The autopilot, the world and the recorder as separate processes over iceoryx2 shared memory
//! (formulation §7), with the failsafe that takes over when the autopilot is lost:
//!
//! - [`msg`]: the fixed-size messages (`#[repr(C)]`, bounded arrays, a header with the mission
//!   id, a sequence number and a time stamp) and the names of their services.
//! - [`bus`]: the transport — one iceoryx2 node per process, a publish–subscribe service and an
//!   event service per topic (event-driven, never busy polling), heartbeats and liveness.
//! - [`autopilot_msg`]: the autopilot's commands, events and tick outputs to and from their
//!   fixed-size forms (plain conversions, no transport).
//! - [`autopilot_node`]: the onboard autopilot as a node: it ticks on each state estimate and
//!   answers with its events, plan and motor commands, writing its checkpoint ahead of the
//!   answer so that a restarted node resumes without a flower lost or flown to twice.
//! - [`world_node`]: the simulated world as a node, in lock step or in real time, with the
//!   failsafe (hold, then land) when the autopilot dies, hangs or misses its deadline.
//! - [`records`]: the world's log stream to a recorder node that writes the MCAP file.
//!
//! The onboard crates (`aps-core`, `aps-plan`, `aps-control`, `aps-autopilot`) and the simulator
//! (`aps-sim`) know nothing of this crate: it sits on top of them, and the `aps node` and
//! `aps launch` commands sit on top of it.
#![warn(missing_docs)]

pub mod autopilot_msg;
pub mod autopilot_node;
pub mod bus;
pub mod fleet_msg;
pub mod msg;
pub mod records;
pub mod world_node;

/// Writes `line` and a newline to standard error in one write: the nodes of a mission share
/// one terminal, and `eprintln!` writes a formatted line in pieces, so two processes' lines
/// could interleave mid-line (seen in CI: the launcher's restart message cut by the world's).
pub fn say(line: &str) {
    use std::io::Write;
    let mut text = String::with_capacity(line.len() + 1);
    text.push_str(line);
    text.push('\n');
    // Standard error gone: there is nowhere to tell.
    let _ = std::io::stderr().lock().write_all(text.as_bytes());
}
