//! # aps-autopilot — the onboard side of a pollination mission
//!
//! [`Autopilot`] is a steppable state machine that owns what runs on the drone: the
//! receding-horizon planner ([`aps_plan::horizon`]), the [`Pilot`] (flight MPC + tracker), the
//! [`DetectionMap`] built from the camera, and the survey of the row. Each call of
//! [`Autopilot::tick`], once per pilot period, takes only what a real drone has — the time, its
//! state estimate and the camera frame taken since the last tick — and writes everything it
//! decided into one [`Tick`]: the motor commands for the next period, what happened meanwhile
//! (its events) and, when it replanned, the new plan.
//! [`Autopilot::command`] takes the operator's commands (start, pause, return home, land).
//! It knows nothing of a simulator, a log or a transport: the simulated world, the referee and
//! the process adapters live elsewhere (`aps-sim`).
//!
//! **Why a crate of its own.** It needs both the planner and the controller, and `aps-plan` and
//! `aps-control` depend on `aps-core` only; it must not sit in `aps-sim` (rapier, mcap), which
//! it would otherwise share with the simulated world it must not see.
//!
//! **The mission logic** (formulation §4). Ask the planner what is next. For a flower: fly a hop
//! to its pollination pose (the candidate's latest estimated position + standoff) in
//! max(min hop time, distance / cruise speed); settle until the estimate is within half the
//! reach tolerance and slower than the reach speed; hover for the dwell time. A hop that does not
//! settle in time is flown again (`retries`), then the flower is given up. With perception on
//! the vehicle surveys the row block by block: when the planner has nothing left in the surveyed
//! part it climbs to the survey altitude (where the camera footprint spans the field's width)
//! over the next block. The *frontier* is the x up to which the row has been seen across its
//! whole width. When every known flower is handled and the row is surveyed, it flies to the end
//! point, lands and turns the motors off.
//!
//! **Recovery.** While a hop is flown the autopilot watches it ([`RecoverySettings`]): an
//! estimate more than 1 m off the plan's reference or a motor command saturated for half a
//! second (or a tilt beyond a set limit, off by default) stops the hop ([`Event::Recovery`]); the vehicle hovers where it
//! is until settled and flies the hop again twice as slowly, at most three times per hop.
//!
//! **Allocation.** Every buffer is reserved in [`Autopilot::new`]: a tick that neither replans
//! nor starts a hop of a new length allocates nothing of its own (the QP solver Clarabel makes
//! one or two small allocations per re-solve, see `aps-control`'s allocation tests). Replans
//! run the path planner, which allocates its working sets.

#![warn(missing_docs)]

pub mod checkpoint;
pub mod ipc;
pub mod map;
#[cfg(feature = "ipc")]
pub mod node;
pub mod tick;

use aps_control::ControlError;
use aps_control::mpc::MpcAction;
use aps_control::pilot::{Pilot, PilotSettings};
use aps_control::qfcp::rest_state;
use aps_core::camera::{CameraFrame, DetectorSettings};
use aps_core::clock::{Clock, MAX_SECONDS};
use aps_core::flowers::{DEFAULT_FLOWER_HEIGHT, FieldBounds, Flower};
use aps_core::model::{Control, State, VEL};
use aps_core::vehicle::{Mixer, Vehicle, VehicleSpec};
use aps_plan::PlanError;
use aps_plan::horizon::{HorizonSettings, Next, RecedingHorizon};
use nalgebra::{Point3, Vector3, Vector4};

pub use checkpoint::{CHECKPOINT_VERSION, CandidateState, Checkpoint, Report};
pub use map::{Candidate, DetectionMap};
pub use tick::{PlanUpdate, Tick};

/// Settings of the autopilot. [`Default`] is the paper's mission with the defaults of
/// docs/formulation.md.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AutopilotSettings {
    /// Height of the pollination pose above a flower (m). Default 0.3.
    pub standoff: f64,
    /// The pose counts as reached within this distance (m). Default 0.15.
    pub reach_tolerance: f64,
    /// … and below this speed (m/s). Default 0.3.
    pub reach_speed: f64,
    /// Longest wait after a hop's end to settle at the pose (s). Default 2.
    pub settle_time: f64,
    /// Hover time at a flower for pollination (s). Default 0.5.
    pub dwell: f64,
    /// Extra hops to a flower not reached. Default 1.
    pub retries: u32,
    /// Height of transit and landing approaches (m). Default 1.
    pub cruise_altitude: f64,
    /// Discover flowers in flight with the camera (false: the whole map is known). Default true.
    pub perception: bool,
    /// Survey altitude (m); `None`: the height at which the footprint spans the field's width
    /// plus 1 m.
    pub survey_altitude: Option<f64>,
    /// Most candidates the detection map holds (reserved at set-up). Default 4096.
    pub max_candidates: usize,
    /// A candidate this close (horizontally, m) to one already visited is taken for the same
    /// flower seen again and not flown to (perception only; 0 flies to every candidate).
    /// Default 0.04.
    pub revisit_radius: f64,
    /// In-flight recovery from a diverging or saturating hop.
    pub recovery: RecoverySettings,
    /// A closer look at candidates placed too imprecisely to pollinate.
    pub closer_look: LookSettings,
    /// The flight controller.
    pub pilot: PilotSettings,
    /// The path planner (its `row_end` is set from the field).
    pub planner: HorizonSettings,
}

impl Default for AutopilotSettings {
    fn default() -> Self {
        Self {
            standoff: 0.3,
            reach_tolerance: 0.15,
            reach_speed: 0.3,
            settle_time: 2.0,
            dwell: 0.5,
            retries: 1,
            cruise_altitude: 1.0,
            perception: true,
            survey_altitude: None,
            max_candidates: 4096,
            revisit_radius: 0.04,
            recovery: RecoverySettings::default(),
            closer_look: LookSettings::default(),
            pilot: PilotSettings::default(),
            planner: HorizonSettings::default(),
        }
    }
}

impl AutopilotSettings {
    /// The survey altitude over `field` with `camera` (m): the setting, or the height at which
    /// the camera's footprint spans the field's width plus 1 m.
    pub fn survey_height(&self, camera: &DetectorSettings, field: &FieldBounds) -> f64 {
        self.survey_altitude
            .unwrap_or_else(|| DEFAULT_FLOWER_HEIGHT + camera.height_for_width(field.width() + 1.0))
    }

    /// Checks every setting (the nested ones included).
    pub fn validate(&self) -> Result<(), AutopilotError> {
        let bad = |setting: &'static str, message: String| {
            Err(AutopilotError::Setting { setting, message })
        };
        for (setting, v) in [("settle_time", self.settle_time), ("dwell", self.dwell)] {
            if v > MAX_SECONDS {
                return bad(
                    setting,
                    format!("must be at most {MAX_SECONDS:e} s, got {v}"),
                );
            }
        }
        for (setting, v) in [
            ("standoff", self.standoff),
            ("reach_tolerance", self.reach_tolerance),
            ("reach_speed", self.reach_speed),
            ("settle_time", self.settle_time),
            ("cruise_altitude", self.cruise_altitude),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(setting, format!("must be positive and finite, got {v}"));
            }
        }
        if !(self.revisit_radius.is_finite() && (0.0..=10.0).contains(&self.revisit_radius)) {
            return bad(
                "revisit_radius",
                format!("must be in [0, 10] m, got {}", self.revisit_radius),
            );
        }
        if !(self.dwell.is_finite() && self.dwell >= 0.0) {
            return bad("dwell", format!("must be ≥ 0 s, got {}", self.dwell));
        }
        if let Some(h) = self.survey_altitude
            && !(h.is_finite() && h > 0.0)
        {
            return bad("survey_altitude", format!("must be positive, got {h}"));
        }
        if self.max_candidates == 0 || self.max_candidates > 1 << 20 {
            return bad(
                "max_candidates",
                format!("must be from 1 to 2^20, got {}", self.max_candidates),
            );
        }
        self.recovery.validate()?;
        self.closer_look.validate()?;
        self.pilot.validate()?;
        self.planner.validate()?;
        Ok(())
    }
}

/// When a hop counts as failing and what the autopilot does then: it stops the hop, hovers
/// where it is until settled, and flies the hop again [`Self::slow_down`] times slower (each
/// recovery of the same hop slows it further), at most [`Self::max_per_hop`] times; then a
/// flower is given up and any other hop goes on as it is. Touch-down hops are not watched.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecoverySettings {
    /// Watch hops and recover. Default true.
    pub enabled: bool,
    /// Distance of the estimate from the plan's reference that counts as diverging (m).
    /// Default 1.
    pub max_error: f64,
    /// Tilt that counts as losing the attitude (rad), if set. Default `None`: on the fleet's
    /// missions a recovery started at a steep tilt (a new hop solved from there) did worse than
    /// the feedback alone, which usually catches the vehicle (the Crazyflie, seed 1: a crash at
    /// 118 s with a tilt trigger of 1 rad, all flowers but two without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_tilt: Option<f64>,
    /// Time with a motor command saturated (at 0 or F_max) without a break that counts as
    /// saturating (s). Default 0.5.
    pub max_saturation: f64,
    /// Factor by which a recovered hop is flown slower. Default 2.
    pub slow_down: f64,
    /// Recoveries of one hop at most. Default 3.
    pub max_per_hop: u32,
}

impl Default for RecoverySettings {
    fn default() -> Self {
        Self {
            enabled: true,
            max_error: 1.0,
            max_tilt: None,
            max_saturation: 0.5,
            slow_down: 2.0,
            max_per_hop: 3,
        }
    }
}

impl RecoverySettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), AutopilotError> {
        let bad = |setting: &'static str, message: String| {
            Err(AutopilotError::Setting { setting, message })
        };
        for (setting, v) in [
            ("recovery.max_error", self.max_error),
            ("recovery.max_saturation", self.max_saturation),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= MAX_SECONDS) {
                return bad(setting, format!("must be positive and finite, got {v}"));
            }
        }
        if let Some(t) = self.max_tilt
            && !(t.is_finite() && t > 0.0 && t < 1.5)
        {
            return bad(
                "recovery.max_tilt",
                format!("must be in (0, 1.5) rad, got {t}"),
            );
        }
        if !(self.slow_down.is_finite() && (1.0..=10.0).contains(&self.slow_down)) {
            return bad(
                "recovery.slow_down",
                format!("must be from 1 to 10, got {}", self.slow_down),
            );
        }
        Ok(())
    }
}

/// The closer look: before flying to the pollination pose of a candidate whose position is
/// less certain than [`Self::max_sigma`] (seen only from afar, where two flowers a few
/// centimetres apart are one candidate) and that has a neighbour within
/// [`Self::crowd_radius`], the vehicle hovers [`Self::height`] above it for
/// [`Self::time`]; from there the camera places it and its neighbours precisely, the map splits
/// what it had merged, and the planner decides again with what it now knows. Once per candidate.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LookSettings {
    /// Take closer looks. Default true.
    pub enabled: bool,
    /// A candidate whose standard deviation exceeds this gets a look (m). Default 0.02.
    pub max_sigma: f64,
    /// Height of the look above the candidate (m). Default 1.
    pub height: f64,
    /// Hover time of the look (s). Default 0.5 (5 frames at 10 Hz).
    pub time: f64,
    /// Only a candidate with another within this distance (m) gets a look: in a sparse field
    /// a lone candidate is flown to directly (its pollination pose sees it from close by
    /// anyway). 0: every imprecise candidate. Default 0.6.
    pub crowd_radius: f64,
}

impl Default for LookSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            max_sigma: 0.02,
            height: 1.0,
            time: 0.5,
            crowd_radius: 0.6,
        }
    }
}

impl LookSettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), AutopilotError> {
        for (setting, v) in [
            ("closer_look.max_sigma", self.max_sigma),
            ("closer_look.height", self.height),
            ("closer_look.time", self.time),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 1000.0) {
                return Err(AutopilotError::Setting {
                    setting,
                    message: format!("must be positive and at most 1000, got {v}"),
                });
            }
        }
        if !(self.crowd_radius.is_finite() && (0.0..=100.0).contains(&self.crowd_radius)) {
            return Err(AutopilotError::Setting {
                setting: "closer_look.crowd_radius",
                message: format!("must be in [0, 100] m, got {}", self.crowd_radius),
            });
        }
        Ok(())
    }
}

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

/// Where the mission takes place: the field it surveys and the take-off and landing points
/// (on the ground).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionArea {
    /// The field.
    pub field: FieldBounds,
    /// Take-off point (m).
    pub start: Point3<f64>,
    /// Landing point (m).
    pub end: Point3<f64>,
}

impl MissionArea {
    /// `field` with the take-off point on its start edge and the landing point on its end
    /// edge, both at mid-width, unless given.
    pub fn new(field: FieldBounds, start: Option<Point3<f64>>, end: Option<Point3<f64>>) -> Self {
        let y_mid = 0.5 * (field.y_min + field.y_max);
        Self {
            field,
            start: start.unwrap_or(Point3::new(field.x_min, y_mid, 0.0)),
            end: end.unwrap_or(Point3::new(field.x_max, y_mid, 0.0)),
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

/// The motor part of a tick, before it is written into the caller's [`Tick`].
#[derive(Debug, Clone, Copy)]
struct Commanded {
    motors: Vector4<f64>,
    control: Control,
    reference: State,
    solve: Option<(MpcAction, f64)>,
    done: bool,
}

/// Errors of the autopilot.
#[derive(Debug, thiserror::Error)]
pub enum AutopilotError {
    /// A setting is out of range.
    #[error("invalid autopilot setting `{setting}`: {message}")]
    Setting {
        /// The setting.
        setting: &'static str,
        /// What is wrong.
        message: String,
    },
    /// An input of a tick is malformed.
    #[error("invalid autopilot input: {0}")]
    Input(String),
    /// A checkpoint to resume from does not fit this mission.
    #[error("cannot resume from the checkpoint: {0}")]
    Checkpoint(String),
    /// A command that cannot be obeyed in the current state.
    #[error("command {command:?} refused: {why}")]
    Command {
        /// The command.
        command: Command,
        /// Why.
        why: &'static str,
    },
    /// The vehicle parameters are invalid.
    #[error(transparent)]
    Vehicle(#[from] aps_core::VehicleError),
    /// The planner failed.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The controller failed.
    #[error(transparent)]
    Control(#[from] ControlError),
}

/// After a hop: what it was for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Then {
    /// A flower's pose, attempt `attempt` (0-based).
    Flower { candidate: u32, attempt: u32 },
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
}

/// Why a leg is flown.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Purpose {
    /// To the survey point `x`; the frontier before it and the footprint's half side.
    Survey { x: f64, half: f64, before: f64 },
    /// Along the row.
    Transit,
    /// To the approach point above the touchdown point.
    Approach { touchdown: Point3<f64> },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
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
    /// Motors off.
    Off,
}

/// Decisions in one tick before it flies: a planner that never hands out a hop is a bug, not a
/// hang.
const MAX_DECISIONS_PER_TICK: usize = 100_000;

/// The onboard autopilot (see the crate docs).
#[derive(Debug)]
pub struct Autopilot {
    s: AutopilotSettings,
    camera: DetectorSettings,
    area: MissionArea,
    mixer: Mixer,
    f_max: f64,
    pilot: Pilot,
    planner: RecedingHorizon,
    map: DetectionMap,
    phase: Phase,
    pending: Option<Command>,
    /// The latest state estimate: every decision uses it.
    seen: State,
    time: f64,
    frontier: f64,
    survey_height: f64,
    period: f64,
    events: Vec<Event>,
    confirmed: Vec<Flower>,
    plan_positions: Vec<Point3<f64>>,
    /// The reference of the last tick (for the divergence watch; `None` after a hop starts).
    last_reference: Option<State>,
    /// Ticks in a row with a motor command saturated.
    saturated_ticks: u64,
    /// The hop a recovery stopped: its target, what it was for and its recoveries so far.
    resume_hop: Option<(Point3<f64>, Then, u32)>,
    /// Per candidate id: had its closer look (reserved at set-up).
    looked: Vec<bool>,
    /// Candidates the map retracted in this frame (and what they were absorbed into).
    retracted: Vec<(u32, Option<u32>)>,
    /// Reports of the checkpoint resumed from, repeated in the first tick.
    repeat: Vec<Event>,
    /// Bumped by every change of the map that no event reports (a candidate retracted or
    /// absorbed, a visited mark passed on): see [`Self::revision`].
    revision: u64,
}

impl Autopilot {
    /// An autopilot for `vehicle` over `area`, with the camera described by `camera`; `known`
    /// are the flowers known up front (the whole map without perception; usually empty with
    /// perception). `initial` is the state estimate on the ground before take-off.
    pub fn new(
        vehicle: &impl VehicleSpec,
        settings: AutopilotSettings,
        camera: &DetectorSettings,
        area: MissionArea,
        known: &[Flower],
        initial: &State,
    ) -> Result<Self, AutopilotError> {
        settings.validate()?;
        camera.validate().map_err(|e| AutopilotError::Setting {
            setting: e.setting,
            message: e.message,
        })?;
        area.field.validate().map_err(|e| AutopilotError::Setting {
            setting: "field",
            message: e.to_string(),
        })?;
        for (setting, p) in [("start", area.start), ("end", area.end)] {
            if !p.iter().all(|v| v.is_finite()) {
                return Err(AutopilotError::Setting {
                    setting,
                    message: format!("must be finite, got {p}"),
                });
            }
        }
        if !initial.iter().all(|v| v.is_finite()) {
            return Err(AutopilotError::Input(
                "the initial state estimate has a non-finite entry".into(),
            ));
        }
        let vehicle = vehicle.checked()?;
        let vehicle: &Vehicle = &vehicle;
        let mixer = *vehicle.mixer();
        let pilot = Pilot::new(vehicle, settings.pilot.clone())?;
        let mut planner_settings = settings.planner;
        planner_settings.row_end = area.field.x_max;
        let mut planner = RecedingHorizon::new(planner_settings, known)?;
        planner.reserve(settings.max_candidates);
        let map = if settings.perception {
            DetectionMap::new(camera, settings.max_candidates)
        } else {
            DetectionMap::known(camera, settings.max_candidates, known)
        };
        let survey_height = settings.survey_height(camera, &area.field);
        let capacity = map.capacity();
        Ok(Self {
            frontier: if settings.perception {
                area.field.x_min
            } else {
                f64::INFINITY
            },
            period: pilot.period(),
            s: settings,
            camera: *camera,
            area,
            mixer,
            f_max: vehicle.f_max,
            pilot,
            planner,
            map,
            phase: Phase::Idle,
            pending: None,
            seen: *initial,
            time: 0.0,
            survey_height,
            events: Vec::with_capacity(256),
            confirmed: Vec::with_capacity(256),
            plan_positions: Vec::with_capacity(capacity),
            last_reference: None,
            saturated_ticks: 0,
            resume_hop: None,
            looked: vec![false; capacity],
            retracted: Vec::with_capacity(64),
            repeat: Vec::new(),
            revision: 0,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &AutopilotSettings {
        &self.s
    }

    /// The mission area.
    pub fn area(&self) -> &MissionArea {
        &self.area
    }

    /// The tick period (s): the pilot's.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The survey altitude (m).
    pub fn survey_height(&self) -> f64 {
        self.survey_height
    }

    /// x up to which the row is surveyed (m).
    pub fn frontier(&self) -> f64 {
        self.frontier
    }

    /// The onboard flower map.
    pub fn map(&self) -> &DetectionMap {
        &self.map
    }

    /// The planner.
    pub fn planner(&self) -> &RecedingHorizon {
        &self.planner
    }

    /// The current plan as positions, in visiting order.
    pub fn plan(&self) -> &[Point3<f64>] {
        &self.plan_positions
    }

    /// A counter of the changes of the detection map and the visited set that no event reports
    /// (a candidate retracted, or absorbed into a better placed one, which then inherits its
    /// visited mark). A checkpoint writer saves on every event of progress *and* whenever this
    /// moved: a resumed autopilot that missed an absorption would fly to the flower again
    /// under its other candidate.
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// What the vehicle is doing now (after the last tick).
    pub fn activity(&self) -> Activity {
        match self.phase {
            Phase::Idle => Activity::Idle,
            Phase::Decide => Activity::Deciding,
            Phase::Hop {
                k,
                hop_ticks,
                then: Then::Flower { .. },
                ..
            } => {
                if k < hop_ticks {
                    Activity::FlyingToFlower
                } else {
                    Activity::Settling
                }
            }
            Phase::Hop { .. } => Activity::Flying,
            Phase::Dwell { .. } => Activity::Dwelling,
            Phase::Hover { .. } => Activity::Hovering,
            Phase::Look { .. } => Activity::Looking,
            Phase::Off => Activity::Off,
        }
    }

    /// Whether the mission is over (landed, motors off).
    pub fn is_done(&self) -> bool {
        self.phase == Phase::Off
    }

    /// The progress so far, to resume from with [`Self::resume`] (allocates: call it when the
    /// progress changed, not every tick).
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            version: CHECKPOINT_VERSION,
            time: self.time,
            started: self.phase != Phase::Idle,
            done: self.phase == Phase::Off,
            frontier: self.frontier.is_finite().then_some(self.frontier),
            candidates: self.map.candidates().iter().map(Into::into).collect(),
            dropped: self.map.dropped(),
            visited: self.planner.visited().collect(),
            reports: self.events.iter().filter_map(Report::of).collect(),
        }
    }

    /// An autopilot that resumes the mission recorded in `checkpoint` (the other arguments as
    /// in [`Self::new`], with `estimate` the vehicle's state now). Its detection map, visited
    /// set and survey frontier are the checkpoint's; if the vehicle had taken off, the first
    /// tick plans afresh from where the vehicle is, without the Start command. A checkpoint
    /// that does not fit (another version, a map larger than the capacity, an unknown id, a
    /// whole-map checkpoint for a perception mission or the reverse) is refused.
    pub fn resume(
        vehicle: &impl VehicleSpec,
        settings: AutopilotSettings,
        camera: &DetectorSettings,
        area: MissionArea,
        known: &[Flower],
        checkpoint: &Checkpoint,
        estimate: &State,
    ) -> Result<Self, AutopilotError> {
        let bad = |m: String| AutopilotError::Checkpoint(m);
        if checkpoint.version != CHECKPOINT_VERSION {
            return Err(bad(format!(
                "it is version {}, this autopilot reads version {CHECKPOINT_VERSION}",
                checkpoint.version
            )));
        }
        if !checkpoint.time.is_finite() || checkpoint.time < 0.0 {
            return Err(bad(format!(
                "its time {} is not a mission time",
                checkpoint.time
            )));
        }
        let mut a = Self::new(vehicle, settings, camera, area, known, estimate)?;
        if a.s.perception != checkpoint.frontier.is_some() {
            return Err(bad(if a.s.perception {
                "it is of a mission without perception (no survey frontier)".into()
            } else {
                "it is of a mission with perception (it has a survey frontier)".into()
            }));
        }
        let candidates: Vec<Candidate> = checkpoint.candidates.iter().map(Into::into).collect();
        if !a.s.perception && candidates.as_slice() != a.map.candidates() {
            return Err(bad(
                "its flowers are not this mission's (another field or seed?)".into(),
            ));
        }
        a.map
            .restore(&candidates, checkpoint.dropped)
            .map_err(bad)?;
        if a.s.perception {
            let confirmed: Vec<Flower> = a
                .map
                .confirmed()
                .map(|(id, position)| Flower { id, position })
                .collect();
            a.planner.add(&confirmed)?;
        }
        for &id in &checkpoint.visited {
            if !a.planner.mark_visited(id) {
                return Err(bad(format!(
                    "it marks candidate {id} visited, which it does not know"
                )));
            }
        }
        if let Some(f) = checkpoint.frontier {
            if !f.is_finite() {
                return Err(bad(format!("its survey frontier {f} is not finite")));
            }
            a.frontier = f;
        }
        for r in &checkpoint.reports {
            let candidate = match *r {
                Report::TakeOff if !checkpoint.started => {
                    return Err(bad(
                        "it reports a take-off but says the vehicle has not taken off".into(),
                    ));
                }
                Report::TakeOff => continue,
                Report::FlowerDone { candidate, .. } | Report::Detected { candidate, .. } => {
                    candidate
                }
            };
            if a.map.get(candidate).is_none() {
                return Err(bad(format!(
                    "it reports candidate {candidate}, which it does not know"
                )));
            }
        }
        a.repeat = checkpoint.reports.iter().map(Report::event).collect();
        a.time = checkpoint.time;
        a.phase = if checkpoint.done {
            Phase::Off
        } else if checkpoint.started {
            Phase::Decide
        } else {
            Phase::Idle
        };
        Ok(a)
    }

    /// Takes an operator's command; it is applied at the next tick. A command that makes no sense
    /// now (start when flying, anything after landing) is refused.
    pub fn command(&mut self, command: Command) -> Result<(), AutopilotError> {
        let why = match (command, self.phase) {
            (_, Phase::Off) => Some("the mission is over"),
            (Command::Start, Phase::Idle | Phase::Hover { .. }) => None,
            (
                Command::Start,
                Phase::Hop {
                    then: Then::Hover, ..
                },
            ) => None,
            (Command::Start, _) => Some("the mission is already flying"),
            (_, Phase::Idle) => Some("the vehicle has not taken off"),
            _ => None,
        };
        match why {
            Some(why) => Err(AutopilotError::Command { command, why }),
            None => {
                self.pending = Some(command);
                Ok(())
            }
        }
    }

    /// A [`Tick`] with room for what this autopilot's ticks can give (events, a plan over its
    /// candidate capacity): keep one and hand it to every [`Self::tick`].
    pub fn new_tick(&self) -> Tick {
        Tick::with_capacity(self.events.capacity(), self.map.capacity())
    }

    /// One pilot period at mission time `time` (s) with the state estimate `estimate` and the
    /// camera frame taken since the last tick (`None`: no frame; a frame without detections
    /// still tells that its footprint was seen). Writes into `out` everything it decided: the
    /// motor commands for the next period, its events and, when it replanned, the new plan
    /// with the candidates confirmed. `clock` times the solves (wall time). On an error `out`
    /// holds the events of the tick so far and the motors off.
    pub fn tick(
        &mut self,
        time: f64,
        estimate: &State,
        frame: Option<&CameraFrame<'_>>,
        clock: &dyn Clock,
        out: &mut Tick,
    ) -> Result<(), AutopilotError> {
        out.clear();
        let r = self.decide_and_fly(time, estimate, frame, clock);
        let commanded = r
            .as_ref()
            .ok()
            .copied()
            .unwrap_or_else(|| self.motors_off());
        out.motors = commanded.motors;
        out.control = commanded.control;
        out.reference = commanded.reference;
        out.solve = commanded.solve;
        out.done = commanded.done;
        for e in &self.events {
            out.push_event(*e);
        }
        if self
            .events
            .iter()
            .any(|e| matches!(e, Event::PlanChanged { .. }))
        {
            out.set_plan(self.plan_positions.iter().copied(), self.map.confirmed());
        }
        r.map(|_| ())
    }

    fn decide_and_fly(
        &mut self,
        time: f64,
        estimate: &State,
        frame: Option<&CameraFrame<'_>>,
        clock: &dyn Clock,
    ) -> Result<Commanded, AutopilotError> {
        self.events.clear();
        // A resumed autopilot repeats its last checkpointed tick's reports (see `checkpoint`).
        self.events.append(&mut self.repeat);
        if !time.is_finite() || !estimate.iter().all(|v| v.is_finite()) {
            return Err(AutopilotError::Input(
                "the time or the state estimate has a non-finite entry".into(),
            ));
        }
        if let Some(frame) = frame {
            if !frame.camera.iter().all(|v| v.is_finite()) {
                return Err(AutopilotError::Input(
                    "the camera position of a frame is not finite".into(),
                ));
            }
            if let Some(d) = frame
                .detections
                .iter()
                .find(|d| !d.offset.iter().all(|v| v.is_finite()))
            {
                return Err(AutopilotError::Input(format!(
                    "detection {} has a non-finite offset",
                    d.id
                )));
            }
        }
        self.time = time;
        self.seen = *estimate;
        if let Some(frame) = frame
            && self.s.perception
        {
            self.camera_frame(frame)?;
        }
        if let Some(c) = self.pending.take() {
            self.obey(c)?;
        }
        if let Some(reason) = self.failing() {
            self.recover(reason)?;
        }
        let mut decisions = 0;
        loop {
            decisions += 1;
            if decisions > MAX_DECISIONS_PER_TICK {
                return Err(AutopilotError::Input(
                    "the planner handed out no flight in 100 000 decisions".into(),
                ));
            }
            match self.phase {
                Phase::Idle | Phase::Off => return Ok(self.motors_off()),
                Phase::Decide => self.decide(clock)?,
                Phase::Hop {
                    target,
                    k,
                    hop_ticks,
                    settle_ticks,
                    then,
                    ..
                } if k >= hop_ticks => {
                    let x = &self.seen;
                    let believed = (Point3::new(x[0], x[1], x[2]) - target).norm();
                    let settled = believed <= 0.5 * self.s.reach_tolerance
                        && x.fixed_rows::<3>(VEL).norm() <= self.s.reach_speed;
                    if settled || k >= settle_ticks {
                        self.events.push(Event::Arrived { target, settled });
                        self.after_hop(then, settled)?;
                    } else {
                        break;
                    }
                }
                Phase::Dwell {
                    candidate, k, n, ..
                } if k >= n => self.flower_done(candidate, true),
                Phase::Look { k, n, .. } if k >= n => self.phase = Phase::Decide,
                Phase::Hop { .. }
                | Phase::Dwell { .. }
                | Phase::Hover { .. }
                | Phase::Look { .. } => break,
            }
        }
        let h = self.period;
        let t_hop = match &mut self.phase {
            Phase::Hop { k, .. } => {
                *k += 1;
                (*k - 1) as f64 * h
            }
            Phase::Dwell { k, t0, .. } | Phase::Hover { k, t0 } | Phase::Look { k, t0, .. } => {
                *k += 1;
                *t0 + (*k - 1) as f64 * h
            }
            _ => 0.0,
        };
        let c0 = clock.now();
        let out = self.pilot.control(t_hop, estimate, clock)?;
        let solve = out
            .solve
            .map(|(action, _)| (action, (clock.now() - c0).as_secs_f64()));
        let f_max = self.f_max;
        let forces = self.mixer.forces_from_controls(&out.control);
        if forces.iter().any(|&f| f <= 0.0 || f >= f_max) {
            self.saturated_ticks += 1;
        } else {
            self.saturated_ticks = 0;
        }
        self.last_reference = Some(out.reference);
        Ok(Commanded {
            motors: forces.map(|f| f.clamp(0.0, f_max)),
            control: out.control,
            reference: out.reference,
            solve,
            done: false,
        })
    }

    fn motors_off(&self) -> Commanded {
        Commanded {
            motors: Vector4::zeros(),
            control: Control::zeros(),
            reference: self.seen,
            solve: None,
            done: self.phase == Phase::Off,
        }
    }

    fn believed_position(&self) -> Point3<f64> {
        Point3::new(self.seen[0], self.seen[1], self.seen[2])
    }

    /// A camera frame: merge, hand the confirmed candidates to the planner, move the frontier.
    fn camera_frame(&mut self, frame: &CameraFrame<'_>) -> Result<(), AutopilotError> {
        self.confirmed.clear();
        self.map.merge(frame, &mut self.confirmed);
        if !self.confirmed.is_empty() {
            // The planner takes them at its next decision.
            self.planner.add(&self.confirmed)?;
            for f in &self.confirmed {
                let first_detection = self.map.get(f.id).and_then(|c| c.first_detection);
                self.events.push(Event::Detected {
                    candidate: f.id,
                    first_detection,
                });
            }
        }
        self.retracted.clear();
        self.map.take_retracted(&mut self.retracted);
        if !self.retracted.is_empty() {
            self.revision += 1;
            // Seen no more where it should be, or one flower with a better candidate: off the
            // plan. A visited one stays visited and makes the candidate it was absorbed into
            // visited too (the same flower).
            let visited: Vec<u32> = self.planner.visited().collect();
            let mut remove = Vec::new();
            for &(id, into) in &self.retracted {
                if visited.contains(&id) {
                    if let Some(into) = into {
                        self.planner.mark_visited(into);
                    }
                } else {
                    remove.push(id);
                }
            }
            self.planner.remove(&remove);
        }
        // The frontier moves when the footprint spans the field's width without a gap behind.
        let cam = frame.camera;
        let half = self.camera.half_footprint(cam.z - DEFAULT_FLOWER_HEIGHT);
        let f = &self.area.field;
        if half >= (cam.y - f.y_min).max(f.y_max - cam.y) && cam.x - half <= self.frontier + 1e-9 {
            self.frontier = self.frontier.max(cam.x + half);
        }
        Ok(())
    }

    fn obey(&mut self, c: Command) -> Result<(), AutopilotError> {
        match c {
            Command::Start => {
                if self.phase == Phase::Idle {
                    self.events.push(Event::TakeOff);
                }
                self.phase = Phase::Decide;
            }
            Command::Pause => {
                self.events.push(Event::Paused);
                self.start_hop(self.believed_position(), Then::Hover)?;
            }
            Command::ReturnHome => {
                self.events.push(Event::ReturningHome);
                let s = self.area.start;
                let approach = Point3::new(s.x, s.y, s.z + self.s.cruise_altitude);
                let touchdown = Point3::new(s.x, s.y, s.z + 0.06);
                self.travel(approach, Purpose::Approach { touchdown })?;
            }
            Command::Land => {
                self.events.push(Event::Landing);
                let p = self.believed_position();
                let z = self.area.start.z.min(self.area.end.z);
                self.start_hop(Point3::new(p.x, p.y, z + 0.06), Then::Touchdown)?;
            }
        }
        Ok(())
    }

    /// Asks the planner what is next and starts it.
    fn decide(&mut self, clock: &dyn Clock) -> Result<(), AutopilotError> {
        let c0 = clock.now();
        let (next, replanned) = self
            .planner
            .decide(self.believed_position(), self.time, clock)?;
        if replanned {
            let seconds = (clock.now() - c0).as_secs_f64();
            self.plan_positions.clear();
            for id in self.planner.plan() {
                if let Some(c) = self.map.get(*id) {
                    self.plan_positions.push(c.position);
                }
            }
            self.events.push(Event::PlanChanged { seconds });
        }
        let (known, handled) = self.planner.counts();
        self.events.push(Event::Progress {
            handled,
            known,
            frontier: self.frontier,
        });
        let field = self.area.field;
        let survey_due = self.s.perception && self.frontier < field.x_max - 1e-6;
        match next {
            Next::Waypoint { id, .. } => {
                if self.map.get(id).is_none() || self.already_visited_there(id) {
                    self.planner.mark_visited(id);
                    return Ok(());
                }
                self.fly_to_flower(id, 0)?;
            }
            Next::Transit(_) | Next::Done if survey_due => {
                let half = self
                    .camera
                    .half_footprint(self.survey_height - DEFAULT_FLOWER_HEIGHT);
                let x = (self.frontier + half - 1.0)
                    .min(field.x_max - 0.5 * half)
                    .max(field.x_min);
                let x = x.max(self.frontier - half + 0.5);
                self.events.push(Event::Survey { x });
                let y_mid = 0.5 * (field.y_min + field.y_max);
                let purpose = Purpose::Survey {
                    x,
                    half,
                    before: self.frontier,
                };
                self.travel(Point3::new(x, y_mid, self.survey_height), purpose)?;
            }
            Next::Transit(p) => {
                let target = Point3::new(p.x, p.y, self.s.cruise_altitude.max(p.z));
                self.travel(target, Purpose::Transit)?;
            }
            Next::Done => {
                let e = self.area.end;
                let approach = Point3::new(e.x, e.y, e.z + self.s.cruise_altitude);
                let touchdown = Point3::new(e.x, e.y, e.z + 0.06);
                self.travel(approach, Purpose::Approach { touchdown })?;
            }
        }
        Ok(())
    }

    /// Whether candidate `id` lies within `revisit_radius` of a candidate already visited
    /// (both at their latest estimates): then it is most likely the flower pollinated there,
    /// seen again, and is not flown to. Perception only.
    fn already_visited_there(&self, id: u32) -> bool {
        let r = self.s.revisit_radius;
        if !self.s.perception || r <= 0.0 {
            return false;
        }
        let Some(c) = self.map.get(id) else {
            return false;
        };
        self.planner.visited().any(|v| {
            v != id
                && self.map.get(v).is_some_and(|o| {
                    (o.position.x - c.position.x).hypot(o.position.y - c.position.y) <= r
                })
        })
    }

    /// A hop to the pose of candidate `id` at its latest estimate.
    fn fly_to_flower(&mut self, candidate: u32, attempt: u32) -> Result<(), AutopilotError> {
        let Some(c) = self.map.get(candidate) else {
            self.flower_done(candidate, false);
            return Ok(());
        };
        let look = &self.s.closer_look;
        let slot = candidate as usize;
        if self.s.perception
            && look.enabled
            && c.sigma > look.max_sigma
            && self.looked.get(slot) == Some(&false)
            && (look.crowd_radius <= 0.0
                || self.map.candidates().iter().any(|o| {
                    o.id != candidate
                        && !o.retracted
                        && (o.position.x - c.position.x).hypot(o.position.y - c.position.y)
                            <= look.crowd_radius
                }))
        {
            self.looked[slot] = true;
            let above = c.position + Vector3::new(0.0, 0.0, look.height.max(self.s.standoff));
            return self.start_hop(above, Then::Look { candidate });
        }
        let pose = c.position + Vector3::new(0.0, 0.0, self.s.standoff);
        self.start_hop(pose, Then::Flower { candidate, attempt })
    }

    fn flower_done(&mut self, candidate: u32, settled: bool) {
        self.planner.mark_visited(candidate);
        // Absorbed while flown to: the candidate it became is the same flower.
        if let Some(into) = self.map.get(candidate).and_then(|c| c.absorbed_into) {
            self.planner.mark_visited(into);
        }
        self.events.push(Event::FlowerDone { candidate, settled });
        self.phase = Phase::Decide;
    }

    /// Flies towards `goal` in legs no longer than the pilot's longest hop allows.
    fn travel(&mut self, goal: Point3<f64>, purpose: Purpose) -> Result<(), AutopilotError> {
        let reach = self.s.pilot.cruise_speed * self.s.pilot.max_hop_time;
        let p = self.believed_position();
        let d = goal - p;
        if d.norm() <= reach {
            return self.start_hop(
                goal,
                Then::Leg {
                    goal,
                    last: true,
                    purpose,
                },
            );
        }
        let leg = p + d * (reach / d.norm());
        self.start_hop(
            leg,
            Then::Leg {
                goal,
                last: false,
                purpose,
            },
        )
    }

    fn start_hop(&mut self, target: Point3<f64>, then: Then) -> Result<(), AutopilotError> {
        self.start_hop_recovered(target, then, 0)
    }

    /// A hop after `recoveries` recoveries of it: slowed `slow_down^recoveries` times.
    fn start_hop_recovered(
        &mut self,
        target: Point3<f64>,
        then: Then,
        recoveries: u32,
    ) -> Result<(), AutopilotError> {
        let goal = rest_state([target.x, target.y, target.z]);
        let slower = self.s.recovery.slow_down.powi(recoveries as i32);
        let duration = self.pilot.start_hop_slower(&self.seen, &goal, slower)?;
        let h = self.period;
        self.events.push(Event::HopStarted { target, duration });
        self.phase = Phase::Hop {
            target,
            k: 0,
            hop_ticks: (duration / h).round() as u64,
            settle_ticks: ((duration + self.s.settle_time) / h).round() as u64,
            then,
            recoveries,
        };
        self.last_reference = None;
        self.saturated_ticks = 0;
        Ok(())
    }

    /// Why the hop being flown is failing, if it is (see [`RecoverySettings`]).
    fn failing(&self) -> Option<RecoveryReason> {
        let r = &self.s.recovery;
        let Phase::Hop { then, .. } = self.phase else {
            return None;
        };
        if !r.enabled || matches!(then, Then::Touchdown | Then::Recover) {
            return None;
        }
        let x = &self.seen;
        if r.max_tilt.is_some_and(|max| aps_core::model::tilt(x) > max) {
            return Some(RecoveryReason::Tilted);
        }
        if let Some(reference) = &self.last_reference {
            let error = (x.fixed_rows::<3>(0) - reference.fixed_rows::<3>(0)).norm();
            if error > r.max_error {
                return Some(RecoveryReason::Diverged);
            }
        }
        if self.saturated_ticks as f64 * self.period >= r.max_saturation {
            return Some(RecoveryReason::Saturated);
        }
        None
    }

    /// Stops the failing hop and hovers where the vehicle is; the hop is flown again slower
    /// once settled, or given up after too many recoveries.
    fn recover(&mut self, reason: RecoveryReason) -> Result<(), AutopilotError> {
        let Phase::Hop {
            target,
            then,
            recoveries,
            ..
        } = self.phase
        else {
            return Ok(());
        };
        self.events.push(Event::Recovery { target, reason });
        if recoveries >= self.s.recovery.max_per_hop {
            // Give the hop up: a flower is missed, any other hop counts as ended.
            self.resume_hop = None;
            self.events.push(Event::Arrived {
                target,
                settled: false,
            });
            return match then {
                Then::Flower { candidate, .. } => {
                    self.flower_done(candidate, false);
                    Ok(())
                }
                other => self.after_hop(other, false),
            };
        }
        self.resume_hop = Some((target, then, recoveries + 1));
        self.start_hop(self.believed_position(), Then::Recover)
    }

    fn after_hop(&mut self, then: Then, settled: bool) -> Result<(), AutopilotError> {
        match then {
            Then::Flower { candidate, attempt } => {
                if settled {
                    let n = (self.s.dwell / self.period).round() as u64;
                    if self.s.dwell > 0.0 {
                        self.events.push(Event::Pollinating { candidate });
                        let t0 = self.pilot.hop_duration().unwrap_or(0.0) + self.s.settle_time;
                        self.phase = Phase::Dwell {
                            candidate,
                            k: 0,
                            n,
                            t0,
                        };
                    } else {
                        self.flower_done(candidate, true);
                    }
                } else if attempt < self.s.retries {
                    self.fly_to_flower(candidate, attempt + 1)?;
                } else {
                    self.flower_done(candidate, false);
                }
            }
            Then::Leg {
                goal,
                last: false,
                purpose,
            } => self.travel(goal, purpose)?,
            Then::Leg { purpose, .. } => match purpose {
                Purpose::Survey { x, half, before } => {
                    if self.frontier <= before + 1e-9 {
                        // The survey point could not see further (e.g. a footprint too small):
                        // take its footprint as seen to avoid looping.
                        self.frontier = (x + half).max(before + half);
                    }
                    self.phase = Phase::Decide;
                }
                Purpose::Transit => self.phase = Phase::Decide,
                Purpose::Approach { touchdown } => self.start_hop(touchdown, Then::Touchdown)?,
            },
            Then::Touchdown => {
                self.events.push(Event::MissionDone);
                self.phase = Phase::Off;
            }
            Then::Hover => {
                let t0 = self.pilot.hop_duration().unwrap_or(0.0) + self.s.settle_time;
                self.phase = Phase::Hover { k: 0, t0 };
            }
            Then::Look { candidate } => {
                self.events.push(Event::Looking { candidate });
                let n = (self.s.closer_look.time / self.period).round() as u64;
                let t0 = self.pilot.hop_duration().unwrap_or(0.0) + self.s.settle_time;
                self.phase = Phase::Look { k: 0, n, t0 };
            }
            Then::Recover => match self.resume_hop.take() {
                Some((target, then, recoveries)) => {
                    self.start_hop_recovered(target, then, recoveries)?;
                }
                None => self.phase = Phase::Decide,
            },
        }
        Ok(())
    }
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
