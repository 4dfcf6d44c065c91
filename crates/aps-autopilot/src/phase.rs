//! The autopilot's state machine: its phases, what follows a hop, why a leg is flown.

use nalgebra::Point3;

/// After a hop: what it was for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Then {
    /// A flower's pose, attempt `attempt` (0-based), flown again `retargets` times to the
    /// candidate's newer estimate; `predicted`: the detections of it the camera had predicted
    /// when the hop started (see `Autopilot::at_flower`).
    Flower {
        candidate: u32,
        attempt: u32,
        retargets: u32,
        predicted: f64,
    },
    /// A leg towards `goal`; `last` when the hop's target is the goal.
    Leg {
        goal: Point3<f64>,
        last: bool,
        purpose: Purpose,
    },
    /// The touchdown point: motors off on arrival.
    Touchdown,
    /// Hold here (paused).
    Hover,
    /// Hovering after a recovery; then the stopped hop again (`resume_hop`).
    Recover,
    /// Above a candidate for a closer look.
    Look { candidate: u32 },
    /// Straight up from the ground, on the way to a candidate's pose (then the hop to it).
    Lift { candidate: u32 },
}

/// Why a leg is flown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Purpose {
    /// To the survey point `x`; the frontier before it and the footprint's half side.
    Survey { x: f64, half: f64, before: f64 },
    /// Along the row.
    Transit,
    /// To the approach point above the touchdown point.
    Approach { touchdown: Point3<f64> },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Phase {
    /// On the ground, waiting for [`Command::Start`].
    Idle,
    /// Consult the planner.
    Decide,
    /// Flying a hop (tick `k` of it) and settling.
    Hop {
        target: Point3<f64>,
        k: u64,
        hop_ticks: u64,
        settle_ticks: u64,
        then: Then,
        /// Recoveries of this hop so far.
        recoveries: u32,
    },
    /// Hovering at a flower for the dwell (tick `k` of `n`, hop time from `t0`).
    Dwell {
        candidate: u32,
        k: u64,
        n: u64,
        t0: f64,
    },
    /// Holding the last hop's target (tick `k`, hop time from `t0`).
    Hover { k: u64, t0: f64 },
    /// Looking at a candidate from above (tick `k` of `n`, hop time from `t0`).
    Look { k: u64, n: u64, t0: f64 },
    /// Waiting to fly the hop to `target` (then `then`, after `recoveries`) until the fleet's
    /// boundary zones its path crosses are its own ([`crate::Zone`]): holding the last hop's
    /// end (tick `k`, hop time from `t0`), or on the ground (`grounded`: motors off).
    Wait {
        target: Point3<f64>,
        then: Then,
        recoveries: u32,
        k: u64,
        t0: f64,
        grounded: bool,
    },
    /// On the ground at home, motors off, until a full battery is in.
    Swap,
    /// Motors off.
    Off,
}
