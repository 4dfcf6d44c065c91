//! What crosses the autopilot's seam besides the [`crate::Tick`]: the operator's
//! [`Command`]s in, the [`Event`]s of a tick out (with the [`RecoveryReason`] of a recovery),
//! and what the vehicle is doing ([`Activity`]).

use super::*;

/// Why a hop was recovered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecoveryReason {
    /// The estimate left the plan's reference by more than `max_error`.
    Diverged,
    /// The tilt exceeded `max_tilt` (when set).
    Tilted,
    /// A motor command stayed saturated for `max_saturation`.
    Saturated,
}

impl RecoveryReason {
    /// A small code for fixed-size messages.
    pub fn code(self) -> u32 {
        match self {
            Self::Diverged => 1,
            Self::Tilted => 2,
            Self::Saturated => 3,
        }
    }

    /// The reason of a code.
    pub fn from_code(code: u32) -> Option<Self> {
        match code {
            1 => Some(Self::Diverged),
            2 => Some(Self::Tilted),
            3 => Some(Self::Saturated),
            _ => None,
        }
    }

    /// Its name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Diverged => "diverged",
            Self::Tilted => "tilted",
            Self::Saturated => "saturated",
        }
    }
}

/// An operator's command, applied at the next tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// Take off and fly the mission (before take-off), or resume it (when paused).
    Start,
    /// Stop where the vehicle is and hover until [`Command::Start`].
    Pause,
    /// Give up the rest of the mission, fly back to the take-off point and land there.
    ReturnHome,
    /// Land below the vehicle now.
    Land,
}

/// What the autopilot did in a tick. Its JSON spelling (serde, tagged by `kind` in snake
/// case, points as `[x, y, z]`, an infinite frontier as `null`) is the one the Python bindings
/// and the logs use.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    /// Motors on, the mission starts.
    TakeOff,
    /// A candidate was confirmed and handed to the planner.
    Detected {
        /// Candidate id.
        candidate: u32,
        /// The detection that started it.
        #[serde(default)]
        first_detection: Option<u64>,
    },
    /// The planner made a new plan ([`Autopilot::plan`]).
    PlanChanged {
        /// Wall time of the decision (s, by the clock passed to the tick).
        seconds: f64,
    },
    /// A decision was taken: how far the mission is.
    Progress {
        /// Flowers handled.
        handled: usize,
        /// Flowers known.
        known: usize,
        /// x up to which the row is surveyed (m; infinite without perception).
        #[serde(with = "finite_or_null", default = "infinite")]
        frontier: f64,
    },
    /// A survey climb over the block ahead starts.
    Survey {
        /// x of the survey point (m).
        x: f64,
    },
    /// A hop starts.
    HopStarted {
        /// Its target (m).
        target: Point3<f64>,
        /// Its duration (s).
        duration: f64,
    },
    /// A hop ended: settled at its target, or the settle time ran out.
    Arrived {
        /// The hop's target (m).
        target: Point3<f64>,
        /// Whether the vehicle settled there.
        settled: bool,
    },
    /// Hovering above a candidate for a closer look.
    Looking {
        /// Candidate id.
        candidate: u32,
    },
    /// A candidate was not seen from close by where it should be (its flower's approach):
    /// dropped from the plan, not visited (perception).
    NotThere {
        /// Candidate id.
        candidate: u32,
    },
    /// Holding (or on the ground) until a fleet's boundary zone its next hop crosses is its
    /// own ([`crate::Zone`]).
    Waiting {
        /// The zone's id.
        zone: u32,
    },
    /// The battery is down to the reserve plus the way home: flying home to swap it.
    BatteryLow {
        /// Its state of charge (0–1).
        soc: f64,
    },
    /// Landed at home for a battery swap (motors off until a full one is in).
    Swapping,
    /// A full battery is in: the mission goes on where it stopped.
    Resumed,
    /// Hovering at a flower's pose for the dwell time.
    Pollinating {
        /// Candidate id.
        candidate: u32,
    },
    /// A flower was handled: pollinated if it `settled` (and dwelt), given up otherwise.
    FlowerDone {
        /// Candidate id.
        candidate: u32,
        /// Whether the vehicle settled at its pose.
        settled: bool,
    },
    /// A hop was failing: stopped, hovering to fly it again slower.
    Recovery {
        /// The hop's target (m).
        target: Point3<f64>,
        /// Why.
        reason: RecoveryReason,
    },
    /// Paused: hovering in place.
    Paused,
    /// Flying back to the take-off point to land there.
    ReturningHome,
    /// Descending to land.
    Landing,
    /// Landed and the motors are off: the mission is done.
    MissionDone,
}

/// What the vehicle is doing ([`Autopilot::activity`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activity {
    /// On the ground, before take-off.
    Idle,
    /// Between two decisions (not seen after a tick).
    Deciding,
    /// Flying a hop to a flower's pollination pose.
    FlyingToFlower,
    /// At the end of a hop to a flower: waiting to settle at its pose.
    Settling,
    /// Hovering at a flower's pose for the dwell.
    Dwelling,
    /// Flying a hop that is not to a flower (survey, transit, landing, recovery).
    Flying,
    /// Holding position (paused).
    Hovering,
    /// Hovering above a candidate for a closer look.
    Looking,
    /// Landed, motors off.
    Off,
}

fn infinite() -> f64 {
    f64::INFINITY
}

/// A number that may be infinite as JSON: `null` for +∞ (JSON has no infinity).
mod finite_or_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
    }
}
