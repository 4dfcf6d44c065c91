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
//! **At the flower** (perception). Settled at a flower's pose, the autopilot first reads what
//! the close-by frames of the approach made of the candidate: one no close frame saw (its most
//! precise detection still coarser than one from twice the standoff) is not there
//! ([`Event::NotThere`]: dropped, not visited); one now within `revisit_radius` of a visited
//! candidate is that flower seen again (marked visited); one whose estimate moved more than half
//! the reach tolerance from the aim, or more than half the revisit radius with another candidate
//! within the reach tolerance (a crowd), is flown to again ([`MAX_RETARGETS`] times at most).
//! The candidate dwelt at is then pinned where it was pollinated ([`DetectionMap::pin`]): a
//! flower pollinated is where the map keeps it, so that a second candidate of that flower is
//! known for it and a neighbour's is not (measured on 400 flowers in 8 beds: 5 duplicate visits
//! before, 0 after).
//!
//! **Images** (`perception = "images"`, [`Perception`]). When the camera hands over its image
//! instead of detections ([`CameraFrame::image`]), the onboard detector
//! ([`aps_vision::FrameDetector`], [`VisionSettings`]) finds the flowers in it and the map
//! merges them as it merges the statistical camera's detections.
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
//! An image's detection runs the vision detector, which keeps its buffers from frame to frame
//! (not counted by the allocation tests).

#![warn(missing_docs)]

mod battery;
pub mod checkpoint;
mod event;
mod logic;
pub mod map;
mod phase;
mod settings;
pub mod tick;
mod zones;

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
pub use event::{Activity, Command, Event, RecoveryReason};
pub use logic::{LIFT_OFF_REACH, MAX_KEEP_OUT, MAX_RETARGETS, NOT_THERE_PREDICTED};
pub use map::{Candidate, DetectionMap};
pub use settings::{
    AutopilotSettings, BatterySettings, LookSettings, Perception, RecoverySettings, VisionSettings,
};
pub use tick::{PlanUpdate, Tick};
pub use zones::{MAX_ZONES, Zone};

use phase::{Phase, Purpose, Then};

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
    /// A fleet's drone: the part of the field whose flowers are its own (its strip); what it
    /// finds outside is left to the others and never planned. `None`: the whole field.
    pub claim: Option<FieldBounds>,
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
            claim: None,
        }
    }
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
    /// The onboard detector (`perception = "images"`) and its buffers.
    vision: Option<Vision>,
    /// Where the other drones of a fleet pollinated flowers (their broadcasts,
    /// [`Autopilot::peer_visited`]); reserved at set-up, at most `max_candidates`.
    peer_visits: Vec<Point3<f64>>,
    /// Places no hop may aim near ([`Autopilot::keep_out`]): where and how far (m).
    keep_out: Vec<(Point3<f64>, f64)>,
    /// A fleet's boundary zones it keeps to ([`Autopilot::add_zone`]).
    zones: Vec<Zone>,
    /// The battery's last state of charge ([`Autopilot::battery`]), the power hover draws (W)
    /// and where the battery has the mission.
    soc: Option<f64>,
    hover_w: f64,
    swap: battery::Swap,
}

/// The onboard detector over camera images and what it found in the last one.
#[derive(Debug)]
struct Vision {
    detector: aps_vision::FrameDetector,
    found: Vec<aps_vision::FrameFlower>,
    detections: Vec<aps_core::camera::Detection>,
    /// The next detection's id: counted from [`VISION_IDS`], apart from any the world gives.
    next_id: u64,
}

/// The first id of the onboard detector's detections.
pub const VISION_IDS: u64 = 1 << 48;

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
        let map = if settings.perception.is_on() {
            DetectionMap::new(camera, settings.max_candidates)
        } else {
            DetectionMap::known(camera, settings.max_candidates, known)
        };
        let survey_height = settings.survey_height(camera, &area.field);
        let capacity = map.capacity();
        let vision = if settings.perception == Perception::Images {
            let bad = |e: aps_vision::VisionError| AutopilotError::Setting {
                setting: "vision.detector",
                message: e.to_string(),
            };
            let detector = aps_vision::detector_by_name(&settings.vision.detector).map_err(bad)?;
            Some(Vision {
                detector: aps_vision::FrameDetector::new(detector, settings.vision.target_gsd)
                    .map_err(bad)?,
                found: Vec::with_capacity(256),
                detections: Vec::with_capacity(256),
                next_id: VISION_IDS,
            })
        } else {
            None
        };
        Ok(Self {
            frontier: if settings.perception.is_on() {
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
            vision,
            peer_visits: Vec::with_capacity(capacity),
            keep_out: Vec::with_capacity(MAX_KEEP_OUT),
            zones: Vec::with_capacity(MAX_ZONES),
            soc: None,
            hover_w: aps_core::vehicle::power::hover_power(vehicle),
            swap: battery::Swap::Flying,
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
            // Lifting off is the first part of flying to a flower.
            Phase::Hop {
                then: Then::Lift { .. },
                ..
            } => Activity::FlyingToFlower,
            Phase::Hop { .. } => Activity::Flying,
            Phase::Dwell { .. } => Activity::Dwelling,
            Phase::Hover { .. }
            | Phase::Wait {
                grounded: false, ..
            } => Activity::Hovering,
            Phase::Wait { grounded: true, .. } | Phase::Swap => Activity::Idle,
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
        if a.s.perception.is_on() != checkpoint.frontier.is_some() {
            return Err(bad(if a.s.perception.is_on() {
                "it is of a mission without perception (no survey frontier)".into()
            } else {
                "it is of a mission with perception (it has a survey frontier)".into()
            }));
        }
        let candidates: Vec<Candidate> = checkpoint.candidates.iter().map(Into::into).collect();
        if !a.s.perception.is_on() && candidates.as_slice() != a.map.candidates() {
            return Err(bad(
                "its flowers are not this mission's (another field or seed?)".into(),
            ));
        }
        a.map
            .restore(&candidates, checkpoint.dropped)
            .map_err(bad)?;
        if a.s.perception.is_on() {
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
            && self.s.perception.is_on()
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
                Phase::Swap => {
                    if !self.swapped() {
                        return Ok(self.motors_off());
                    }
                }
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
                        self.after_hop(then, settled, target)?;
                    } else {
                        break;
                    }
                }
                Phase::Dwell {
                    candidate, k, n, ..
                } if k >= n => self.flower_done(candidate, true),
                Phase::Look { k, n, .. } if k >= n => self.phase = Phase::Decide,
                Phase::Wait {
                    target,
                    then,
                    recoveries,
                    grounded,
                    ..
                } => {
                    if self.zones_clear(target) {
                        self.start_hop_recovered(target, then, recoveries)?;
                    } else if grounded {
                        return Ok(self.motors_off());
                    } else {
                        break;
                    }
                }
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
            Phase::Dwell { k, t0, .. }
            | Phase::Hover { k, t0 }
            | Phase::Look { k, t0, .. }
            | Phase::Wait { k, t0, .. } => {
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
}
