//! What a mission tells its observers as it flies: the judged events, the state samples, the
//! solver timings, and the [`MissionObserver`] that receives them (logs, progress bars); and
//! what the simulation side learns of an answer besides its tick ([`Answered`]).

use std::time::Duration;

use aps_core::flowers::FieldBounds;
use aps_core::model::{Control, State};
use nalgebra::{Point3, Vector3, Vector4};
use serde::{Deserialize, Serialize};

use crate::detector::{Detector, TrueDetection};
use crate::settings::MissionSettings;
use crate::summary::{MissionEnd, MissionSummary};

/// A mission event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Event {
    /// Motors on.
    TakeOff,
    /// A survey climb over the block ahead.
    Survey {
        /// x of the survey point (m).
        x: f64,
    },
    /// The detector confirmed a candidate.
    Detected {
        /// Candidate id.
        candidate: u32,
    },
    /// A flower was pollinated.
    Pollinated {
        /// True flower id.
        flower: u32,
        /// Candidate id.
        candidate: u32,
        /// Largest distance from the true pose during the dwell and at its end (m).
        error: f64,
    },
    /// A flower was visited and missed.
    Missed {
        /// True flower id (if the candidate was a flower).
        flower: Option<u32>,
        /// Candidate id.
        candidate: u32,
        /// Largest distance from the true pose during the dwell and at its end (m; NaN when
        /// the candidate cannot be traced to a detection).
        error: f64,
    },
    /// A candidate turned out to be clutter.
    FalsePositive {
        /// Candidate id.
        candidate: u32,
    },
    /// A second visit of an already pollinated flower (under another candidate), or of a
    /// candidate already judged.
    Duplicate {
        /// True flower id, when the candidate was a flower.
        flower: Option<u32>,
        /// Candidate id.
        candidate: u32,
    },
    /// The autopilot stopped a failing hop to hover and fly it again slower.
    Recovery {
        /// Why (`diverged`, `tilted` or `saturated`).
        reason: aps_autopilot::RecoveryReason,
    },
    /// A resumed autopilot repeated a report already taken (the take-off, a flower done, a
    /// candidate confirmed: the answer carrying it may have been lost with the autopilot);
    /// ignored.
    Repeated {
        /// Candidate id (`None`: the take-off).
        candidate: Option<u32>,
    },
    /// The world's failsafe took the vehicle over from a lost autopilot.
    Failsafe {
        /// Why (how the loss was noticed).
        reason: String,
        /// Wall time from the unanswered estimate (a dead or silent autopilot) or from the
        /// last heartbeat (a hung one) to the takeover (s).
        reaction: f64,
        /// Where it brakes to and holds the vehicle (m).
        hold: [f64; 3],
    },
    /// The failsafe's hold is over: it descends to land.
    FailsafeLanding,
    /// An autopilot answered again and has the vehicle back from the failsafe.
    FailsafeReleased,
    /// A fleet's drone took off for a wave after the first (told on its own channel): the
    /// boundary bands, the takeover of a lost drone's part, or (perception) the far part of
    /// a neighbour's strip it helps with.
    Wave {
        /// The wave (2, 3, …).
        wave: u8,
        /// The x-range of the field's whole width it flies (m).
        from: f64,
        /// See `from`.
        to: f64,
        /// The lost drone whose part it takes over, if any.
        takeover_of: Option<usize>,
    },
    /// The battery is down to the reserve plus the way home: the autopilot flies home to swap.
    BatteryLow {
        /// Its state of charge (0–1).
        soc: f64,
    },
    /// A fleet's drone holds where it is until the boundary zone its next hop crosses is its
    /// own (its neighbour is in it).
    Waiting {
        /// The zone (the boundary between drones `zone` and `zone` + 1).
        zone: u32,
    },
    /// A full battery was swapped in on the ground (after the swap time).
    BatterySwapped {
        /// Batteries swapped in so far.
        swaps: u32,
    },
    /// Landed at the end point.
    Landed,
    /// The mission ended early (why).
    Ended {
        /// How.
        end: MissionEnd,
    },
}

/// A sample of the flight, at the log rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Mission time (s).
    pub time: f64,
    /// The true state (the simulator's, not the estimate the autopilot saw).
    pub state: State,
    /// The controller's reference state.
    pub reference: State,
    /// The commanded controls.
    pub control: Control,
    /// The motor forces produced (N).
    pub motor_forces: Vector4<f64>,
    /// The wind at the vehicle (m/s).
    pub wind: Vector3<f64>,
    /// The battery's state of charge (0–1), if batteries are modelled.
    pub soc: Option<f64>,
}

/// Which solver a timing belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    /// The path planner.
    Planner,
    /// The flight MPC.
    Control,
}

/// Receives what happens during a mission (logs, progress bars). Every method has an empty
/// default.
pub trait MissionObserver {
    /// Once before take-off: the scene (true flowers and clutter) and the settings.
    fn start(&mut self, _detector: &Detector, _settings: &MissionSettings, _field: &FieldBounds) {}
    /// A state sample, at the log rate.
    fn sample(&mut self, _s: &Sample) {}
    /// The detections of one frame.
    fn detections(&mut self, _time: f64, _d: &[TrueDetection]) {}
    /// The confirmed candidates (id, position) and the planned visiting order (positions),
    /// after a replan.
    fn plan(&mut self, _time: f64, _candidates: &[(u32, Point3<f64>)], _order: &[Point3<f64>]) {}
    /// A solver ran.
    fn solve(&mut self, _time: f64, _solver: Solver, _seconds: f64, _status: &str) {}
    /// An event.
    fn event(&mut self, _time: f64, _e: &Event) {}
    /// Progress: flowers handled so far of those known.
    fn progress(&mut self, _time: f64, _handled: usize, _known: usize, _frontier: f64) {}
    /// Once at the end, with the summary (also after an early end).
    fn finish(&mut self, _summary: &MissionSummary) {}
    /// A fleet only: the calls that follow, up to the next `drone`, are about vehicle
    /// `vehicle` (its samples, detections, plans, solves and events). A world of one vehicle
    /// never calls it.
    fn drone(&mut self, _vehicle: usize) {}
}

/// An observer that does nothing.
#[derive(Debug, Default)]
pub struct NoObserver;

impl MissionObserver for NoObserver {}

/// What the simulation side learns about an answer besides the [`Tick`](aps_autopilot::Tick) (all off by default:
/// an answer on time from the autopilot that has the vehicle).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Answered {
    /// The answer missed its tick (real time): the commands are the last ones held.
    pub late: bool,
    /// The failsafe took the vehicle over in this tick.
    pub took_over: Option<Takeover>,
    /// The failsafe began its landing in this tick.
    pub landing: bool,
    /// An autopilot took the vehicle back from the failsafe in this tick: the tick is its
    /// answer, whose first `lost_events` events are those a lost autopilot sent for ticks it
    /// never answered.
    pub released: bool,
    /// See `released`.
    pub lost_events: usize,
}

/// A failsafe's takeover ([`Answered::took_over`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Takeover {
    /// Why (the autopilot died, hung, did not answer).
    pub reason: String,
    /// How long after the loss it was noticed.
    pub reaction: Duration,
    /// Where it holds the vehicle (m).
    pub hold: Point3<f64>,
    /// How long it holds there before landing (s).
    pub hold_time: f64,
}
