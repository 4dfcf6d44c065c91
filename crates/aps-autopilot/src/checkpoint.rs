//! The autopilot's progress as data, so that a restarted autopilot resumes the mission where
//! the last one stopped: [`crate::Autopilot::checkpoint`] takes it, [`crate::Autopilot::resume`] builds an
//! autopilot from it.
//!
//! **Why a checkpoint, not a replay of the recorded stream.** The progress is small (the
//! detection map, the visited set, the survey frontier: a few kB for a 100-flower row) and
//! changes only a few times a second; the autopilot's own copy, written atomically by its node
//! after each change, is enough to resume without re-visiting a flower, needs no recorder to be
//! running, and works the same onboard, where the recorder may be the first thing to go. The
//! hop in flight is not saved: the resumed autopilot plans afresh from the vehicle's state
//! (held in place by the world's failsafe meanwhile). A flower whose dwell was interrupted was
//! never reported done, so it is flown to again — the one visit that counts.
//!
//! **Exactly once.** The node writes the checkpoint *ahead* of the tick's answer: what the
//! world may judge (a flower done) is on disk before any message of that tick leaves. A kill
//! after the write and before the answer loses the report, not the progress; so the checkpoint
//! also keeps the tick's reports ([`Checkpoint::reports`]) and a resumed autopilot repeats them
//! in its first tick. The receiver (the referee) takes a report of a candidate it has already
//! judged as a repeat, not as a second visit: at-least-once delivery to an idempotent receiver
//! is exactly-once progress. (The other choice, rebuilding progress from the world's judged
//! events, would make the autopilot depend on a referee that a real field does not have.)

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::map::Candidate;

/// Format version written into every checkpoint; a checkpoint of another version is refused.
pub const CHECKPOINT_VERSION: u32 = 3;

/// One candidate of the detection map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CandidateState {
    /// Its id in the planner's map.
    pub id: u32,
    /// Weighted mean of its detections (m).
    pub position: [f64; 3],
    /// Standard deviation of that mean per axis (m; 0 for a flower known up front).
    pub sigma: f64,
    /// Σ 1/σᵢ² over its detections (1/m²; absent for a flower known up front: infinite).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub info: Option<f64>,
    /// Standard deviation of its most precise detection (m).
    pub best: f64,
    /// Detections merged into it.
    pub hits: u32,
    /// Detections the camera's views of it predicted.
    pub expected: f64,
    /// Retracted after being confirmed, or absorbed.
    #[serde(default)]
    pub retracted: bool,
    /// The candidate it was absorbed into.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub absorbed_into: Option<u32>,
    /// The detection that started it (absent for a flower known up front).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_detection: Option<u64>,
    /// Confirmed and handed to the planner.
    pub confirmed: bool,
}

impl From<&Candidate> for CandidateState {
    fn from(c: &Candidate) -> Self {
        Self {
            id: c.id,
            position: [c.position.x, c.position.y, c.position.z],
            sigma: c.sigma,
            info: c.info.is_finite().then_some(c.info),
            best: c.best,
            hits: c.hits,
            expected: c.expected,
            retracted: c.retracted,
            absorbed_into: c.absorbed_into,
            first_detection: c.first_detection,
            confirmed: c.confirmed,
        }
    }
}

impl From<&CandidateState> for Candidate {
    fn from(c: &CandidateState) -> Self {
        Self {
            id: c.id,
            position: Point3::from(c.position),
            sigma: c.sigma,
            info: c.info.unwrap_or(f64::INFINITY),
            best: c.best,
            hits: c.hits,
            expected: c.expected,
            retracted: c.retracted,
            absorbed_into: c.absorbed_into,
            first_detection: c.first_detection,
            confirmed: c.confirmed,
        }
    }
}

/// The autopilot's progress through a mission (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    /// [`CHECKPOINT_VERSION`].
    pub version: u32,
    /// Mission time of the tick it was taken at (s).
    pub time: f64,
    /// Whether the vehicle has taken off.
    pub started: bool,
    /// Whether the mission is over (landed, motors off).
    pub done: bool,
    /// The survey frontier: the x up to which the row has been seen across its width (absent
    /// when the whole map was known up front).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frontier: Option<f64>,
    /// The detection map.
    pub candidates: Vec<CandidateState>,
    /// Detections dropped because the map was full.
    pub dropped: u64,
    /// Candidates handled (pollinated, or given up), in the order they are known.
    pub visited: Vec<u32>,
    /// What the tick the checkpoint was taken at reported for the world to judge (take-off,
    /// flowers done, candidates confirmed): repeated by a resumed autopilot in its first tick, since the
    /// answer carrying them may not have left (see the module docs).
    #[serde(default)]
    pub reports: Vec<Report>,
}

/// A report of the autopilot that the world judges, kept in a [`Checkpoint`] to be repeated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case", deny_unknown_fields)]
pub enum Report {
    /// [`crate::Event::TakeOff`]: a kill in the take-off tick, after its checkpoint, leaves a
    /// world that never heard of the take-off (and goes on offering it).
    TakeOff,
    /// [`crate::Event::FlowerDone`].
    FlowerDone {
        /// Candidate id.
        candidate: u32,
        /// Whether the vehicle settled at its pose.
        settled: bool,
    },
    /// [`crate::Event::Detected`].
    Detected {
        /// Candidate id.
        candidate: u32,
        /// The detection that started it.
        first_detection: Option<u64>,
    },
}

impl Report {
    /// The report of `event`, if it is one the world judges.
    pub fn of(event: &crate::Event) -> Option<Self> {
        match *event {
            crate::Event::TakeOff => Some(Self::TakeOff),
            crate::Event::FlowerDone { candidate, settled } => {
                Some(Self::FlowerDone { candidate, settled })
            }
            crate::Event::Detected {
                candidate,
                first_detection,
            } => Some(Self::Detected {
                candidate,
                first_detection,
            }),
            _ => None,
        }
    }

    /// The event it reports.
    pub fn event(&self) -> crate::Event {
        match *self {
            Self::TakeOff => crate::Event::TakeOff,
            Self::FlowerDone { candidate, settled } => {
                crate::Event::FlowerDone { candidate, settled }
            }
            Self::Detected {
                candidate,
                first_detection,
            } => crate::Event::Detected {
                candidate,
                first_detection,
            },
        }
    }
}
