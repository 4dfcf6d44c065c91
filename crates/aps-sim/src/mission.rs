//! The coupled pollination mission (formulation §4): the onboard [`Autopilot`] (planner,
//! flight controller, detection map, survey) flying in the simulated [`World`] (rapier vehicle,
//! wind, detector, estimate noise), judged by the [`Referee`], in lock step one pilot period at
//! a time ([`Mission::step`]; [`fly_mission`] runs one to its end). ARCHITECTURE.md draws the
//! data flow.
//!
//! The mission logic is the autopilot's (see [`aps_autopilot`]); the outcome of each flower is
//! the referee's, on the truth: *pollinated* when the vehicle settled and stayed within the
//! reach tolerance of the true flower's pose through the dwell, *missed* when not, a *false
//! positive visited* when the candidate came from clutter, a *duplicate* when its flower was
//! already pollinated. A crash (ground impact, tilt, a non-finite state, leaving the field)
//! ends the mission with that outcome; so do the time limit and a stop request (Ctrl-C). The
//! summary is always returned, partial if the mission ended early.
//!
//! Every random draw comes from the mission seed, so the same seed and settings give the same
//! mission bit for bit; wall-clock figures (solve times) come from the injected [`Clock`] and
//! are recorded only when `record_timings` is on.

use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{Point3, Vector3, Vector4};
use serde::{Deserialize, Serialize};

use aps_autopilot::{Autopilot, AutopilotSettings, Command, MissionArea, Tick};
use aps_control::qfcp::rest_state;
use aps_core::camera::{CameraFrame, DetectorSettings};
use aps_core::clock::{Clock, MAX_SECONDS};
use aps_core::flowers::{FieldBounds, Flower, FlowerMap};
use aps_core::model::{Control, GRAVITY, State};
use aps_core::random::stream_seed;
use aps_core::vehicle::{Vehicle, VehicleSpec};

use crate::SimError;
use crate::detector::{Detector, TrueDetection};
use crate::referee::Referee;
use crate::vehicle::SimSettings;
use crate::world::{World, WorldSettings};

/// Settings of a mission: one settings type per part, composed. [`Default`] is the paper's row
/// with the defaults of docs/formulation.md and a light breeze across the row (1 m/s steady,
/// 0.3 m/s gusts).
///
/// It reads from and writes to a configuration (serde) as it is, except what a mission
/// configuration gives elsewhere: the seed, the field, and the log settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MissionSettings {
    /// Seed of every random draw (detector, clutter, gusts, estimate noise). Default 0.
    #[serde(skip)]
    pub seed: u64,
    /// The field. `None` takes the map's bounding box when the map is known up front
    /// (`autopilot.perception` off); a perception mission must give it. Default `None`.
    #[serde(skip)]
    pub field: Option<FieldBounds>,
    /// Take-off point on the ground (m); `None`: the field's start edge, mid-width.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start: Option<Point3<f64>>,
    /// Landing point on the ground (m); `None`: the field's end edge, mid-width.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub end: Option<Point3<f64>>,
    /// Give up after this much simulated time (s). Default 3600.
    pub max_time: f64,
    /// The onboard side: mission logic, planner, flight controller.
    pub autopilot: AutopilotSettings,
    /// The camera as it truly is (the simulator's detector: field of view, rate, recall,
    /// precision, position noise) and the onboard map's merging of its detections.
    pub detector: DetectorSettings,
    /// The autopilot's belief about the camera, when it differs from the truth (a camera
    /// calibrated wrong: noisier, or missing more, than the autopilot thinks): its detection
    /// map weighs, gates and confirms detections by this, its survey altitude comes from this
    /// field of view. `None` (the default): the autopilot knows the camera as it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera_belief: Option<DetectorSettings>,
    /// The vehicle simulation (its wind seed is derived from `seed`).
    pub sim: SimSettings,
    /// How the controller's output is held between its updates at the physics rate.
    pub hold: Hold,
    /// Noise of the state estimate the autopilot sees (standard deviations, seeded); flowers
    /// are still judged on the true state. Default: none.
    pub estimate_noise: EstimateNoise,
    /// Refuse to fly a vehicle that cannot hold position in the configured wind with margin
    /// ([`aps_core::vehicle::Envelope`]). Default true; false flies anyway (to study where a
    /// vehicle fails).
    pub check_envelope: bool,
    /// Rate of state samples for observers and logs (Hz). Default 50.
    #[serde(skip)]
    pub log_rate_hz: f64,
    /// Record wall-clock solve times (off: they are recorded as 0 so that outputs are
    /// bit-identical between runs). Default true.
    #[serde(skip)]
    pub record_timings: bool,
}

/// Standard deviations of the state-estimate noise, per axis, white at the control rate.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimateNoise {
    /// Position (m).
    pub position: f64,
    /// Attitude angles (rad).
    pub attitude: f64,
    /// Velocity (m/s).
    pub velocity: f64,
    /// Angle rates (rad/s).
    pub rate: f64,
}

impl EstimateNoise {
    /// Whether any noise is on.
    pub fn is_on(&self) -> bool {
        self.position > 0.0 || self.attitude > 0.0 || self.velocity > 0.0 || self.rate > 0.0
    }
}

/// How controls are held between controller updates (the physics runs faster).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hold {
    /// Constant until the next update (the default; what a motor ESC does with a set-point).
    #[default]
    Zero,
    /// Extrapolated linearly from the last two updates: u(t) = u_k + (u_k − u_{k−1})·(t − t_k)/T.
    First,
}

impl Default for MissionSettings {
    fn default() -> Self {
        let mut sim = SimSettings::default();
        sim.wind.steady = Vector3::new(0.0, 1.0, 0.0);
        sim.wind.gust_std = 0.3;
        Self {
            seed: 0,
            field: None,
            start: None,
            end: None,
            max_time: 3600.0,
            autopilot: AutopilotSettings::default(),
            detector: DetectorSettings::default(),
            camera_belief: None,
            sim,
            hold: Hold::Zero,
            estimate_noise: EstimateNoise::default(),
            check_envelope: true,
            log_rate_hz: 50.0,
            record_timings: true,
        }
    }
}

impl MissionSettings {
    /// The camera as the autopilot believes it is: [`Self::camera_belief`], or the truth.
    pub fn onboard_camera(&self) -> &DetectorSettings {
        self.camera_belief.as_ref().unwrap_or(&self.detector)
    }

    /// Checks every setting (the nested ones included) without flying.
    pub fn validate(&self) -> Result<(), MissionError> {
        if !(self.max_time.is_finite() && self.max_time > 0.0 && self.max_time <= MAX_SECONDS) {
            return Err(MissionError::Setting {
                setting: "max_time",
                message: format!(
                    "must be positive and at most {MAX_SECONDS:e} s, got {}",
                    self.max_time
                ),
            });
        }
        if !(self.log_rate_hz.is_finite() && self.log_rate_hz > 0.0) {
            return Err(MissionError::Setting {
                setting: "log_rate_hz",
                message: format!("must be positive and finite, got {}", self.log_rate_hz),
            });
        }
        for (setting, p) in [("start", self.start), ("end", self.end)] {
            if let Some(p) = p
                && !p.iter().all(|v| v.is_finite())
            {
                return Err(MissionError::Setting {
                    setting,
                    message: format!("must be finite, got {p}"),
                });
            }
        }
        let n = &self.estimate_noise;
        for (setting, v) in [
            ("estimate_noise.position", n.position),
            ("estimate_noise.attitude", n.attitude),
            ("estimate_noise.velocity", n.velocity),
            ("estimate_noise.rate", n.rate),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(MissionError::Setting {
                    setting,
                    message: format!("must be ≥ 0 and finite, got {v}"),
                });
            }
        }
        if let Some(f) = self.field {
            f.validate().map_err(|e| MissionError::Setting {
                setting: "field",
                message: e.to_string(),
            })?;
        }
        self.autopilot.validate()?;
        self.detector.validate().map_err(SimError::from)?;
        if let Some(b) = &self.camera_belief {
            b.validate().map_err(|e| MissionError::Setting {
                setting: "camera_belief",
                message: format!("{}: {}", e.setting, e.message),
            })?;
        }
        self.sim.validate()?;
        Ok(())
    }
}

/// What happened to a true flower.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlowerOutcome {
    /// Reached and pollinated.
    Pollinated,
    /// Visited but not reached within tolerance.
    Missed,
    /// Never detected (perception mode).
    Undetected,
    /// Known but not visited (the mission ended early).
    NotVisited,
}

/// How a mission ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "reason")]
pub enum MissionEnd {
    /// The row is done and the vehicle landed at the end point.
    Completed,
    /// The vehicle crashed (why).
    Crashed(String),
    /// The simulated-time limit was reached.
    TimeLimit,
    /// Stopped on request (Ctrl-C).
    Interrupted,
    /// The autopilot was lost (its process died or stopped answering): the world's own hover
    /// stabiliser held the vehicle, then landed it (what happened).
    Failsafe(String),
}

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
    /// Landed at the end point.
    Landed,
    /// The mission ended early (why).
    Ended {
        /// How.
        end: MissionEnd,
    },
}

/// Median, 99th percentile, largest and total of a set of times (s).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TimeStats {
    /// Number of samples.
    pub count: usize,
    /// Median (s).
    pub p50: f64,
    /// 99th percentile (s).
    pub p99: f64,
    /// Largest (s).
    pub max: f64,
    /// Sum (s).
    pub total: f64,
}

impl TimeStats {
    /// The statistics of `samples` (nearest-rank percentiles).
    pub fn of(samples: &[f64]) -> Self {
        if samples.is_empty() {
            return Self::default();
        }
        let mut v = samples.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Self {
            count: v.len(),
            p50: rank(0.5),
            p99: rank(0.99),
            max: v[v.len() - 1],
            total: v.iter().sum(),
        }
    }
}

/// Mean, RMS and largest of a set of distances (m).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Mean (m).
    pub mean: f64,
    /// Root mean square (m).
    pub rms: f64,
    /// 99th percentile (m).
    pub p99: f64,
    /// Largest (m).
    pub max: f64,
}

impl ErrorStats {
    /// The statistics of `samples`.
    pub fn of(samples: &[f64]) -> Self {
        if samples.is_empty() {
            return Self::default();
        }
        let n = samples.len() as f64;
        let t = TimeStats::of(samples);
        Self {
            mean: samples.iter().sum::<f64>() / n,
            rms: (samples.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
            p99: t.p99,
            max: t.max,
        }
    }
}

/// One true flower in the summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlowerRecord {
    /// Its id in the field.
    pub id: u32,
    /// Its true position (m).
    pub position: [f64; 3],
    /// What happened to it.
    pub outcome: FlowerOutcome,
    /// Largest distance of the vehicle from its pose during the dwell and when judged (m).
    pub error: Option<f64>,
    /// Mission time when it was judged (s).
    pub time: Option<f64>,
}

/// The mission's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissionSummary {
    /// How it ended.
    pub end: MissionEnd,
    /// The mission seed.
    pub seed: u64,
    /// Whether flowers were discovered in flight.
    pub perception: bool,
    /// True flowers in the field.
    pub flowers_in_field: usize,
    /// Clutter objects in the field.
    pub clutter_in_field: usize,
    /// True flowers with a confirmed candidate.
    pub detected: usize,
    /// Confirmed candidates.
    pub candidates: usize,
    /// Flowers pollinated.
    pub pollinated: usize,
    /// Flowers visited but missed.
    pub missed: usize,
    /// False positives visited (found empty).
    pub false_positives_visited: usize,
    /// Duplicate candidates of a flower already pollinated.
    pub duplicates_visited: usize,
    /// Every true flower.
    pub flowers: Vec<FlowerRecord>,
    /// The order in which candidates were visited (candidate ids).
    pub visit_order: Vec<u32>,
    /// Distance flown (m).
    pub path_length: f64,
    /// Simulated time (s).
    pub mission_time: f64,
    /// ∫ u1² dt of the thrust produced (N²·s), the paper's objective.
    pub energy_thrust_squared: f64,
    /// ∫ ΣFᵢ dt (N·s), proportional to rotor work at constant induced velocity.
    pub energy_thrust_impulse: f64,
    /// Deviation of the vehicle from the controller's reference, sampled at the control rate.
    pub tracking_error: ErrorStats,
    /// Distance from the target at each settled arrival.
    pub arrival_error: ErrorStats,
    /// Planner solve times.
    pub planner_seconds: TimeStats,
    /// Flight-control (QFCP) solve times.
    pub control_seconds: TimeStats,
    /// Hops flown.
    pub hops: usize,
    /// Failing hops the autopilot stopped, hovered out and flew again slower (or gave up).
    pub recoveries: usize,
    /// Times the world's failsafe took the vehicle over from a lost autopilot (runtime only;
    /// a mission that completed after one was resumed by a restarted autopilot).
    pub failsafe_takeovers: usize,
    /// Reports a resumed autopilot repeated from its checkpoint and the referee took once
    /// (runtime only; see [`Event::Repeated`]).
    #[serde(default)]
    pub repeated_reports: usize,
    /// Flowers reported done after a settled dwell the referee never saw start (no
    /// `Pollinating` report): judged missed. Always 0 with APS's own autopilot.
    #[serde(default)]
    pub unwatched_dwells: usize,
    /// Records of the log that no recorder took (runtime with a recorder node: none alive and
    /// none came back in time, or a failed stream); a mission with a loss exits with status 5.
    #[serde(default)]
    pub log_records_lost: u64,
    /// Motor commands that missed their tick in real time (the previous one was held for it);
    /// always 0 in lock step.
    pub late_commands: u64,
    /// Physics steps taken.
    pub physics_steps: u64,
    /// Wall time of the mission (s), 0 when timings are not recorded.
    pub wall_seconds: f64,
    /// Simulated seconds per wall second (0 when timings are not recorded).
    pub real_time_factor: f64,
}

/// Errors that stop a mission before take-off.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// The motors cannot lift the vehicle.
    #[error(
        "the vehicle cannot lift itself: its motors give {thrust:.3} N in all against a weight of {weight:.3} N (at least 1.2 × weight is needed to fly); raise f_max or lighten the vehicle"
    )]
    CannotLift {
        /// Σ F_max (N).
        thrust: f64,
        /// m·g (N).
        weight: f64,
    },
    /// The vehicle cannot hold position in the configured wind with margin.
    #[error(
        "the vehicle `{vehicle}` cannot hold position in this wind with margin: the design wind (steady {steady:.1} m/s + 3 × {gust_std:.1} m/s of gusts = {design_wind:.1} m/s) needs a lean of {tilt_deg:.0}° and {throttle_pct:.0}% of its thrust against its drag, beyond {limit}; it holds up to {max_design_wind:.1} m/s of design wind. Fly in less wind or with a vehicle of less drag per kilogram, or set mission.check_envelope = false to fly anyway (`aps vehicle` prints the envelope)"
    )]
    Envelope {
        /// The vehicle's name.
        vehicle: String,
        /// Steady wind speed (m/s).
        steady: f64,
        /// Gust standard deviation (m/s).
        gust_std: f64,
        /// The design wind (m/s).
        design_wind: f64,
        /// The lean it needs (°).
        tilt_deg: f64,
        /// The thrust it needs (% of Σ F_max).
        throttle_pct: f64,
        /// The limit it exceeds, in words.
        limit: String,
        /// The largest design wind within the margins (m/s).
        max_design_wind: f64,
    },
    /// A setting is out of range.
    #[error("invalid mission setting `{setting}`: {message}")]
    Setting {
        /// The setting.
        setting: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The flower map does not fit the field.
    #[error("flower map: {0}")]
    Map(String),
    /// The simulator rejected its settings.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The planner failed.
    #[error(transparent)]
    Plan(#[from] aps_plan::PlanError),
    /// The controller failed.
    #[error(transparent)]
    Control(#[from] aps_control::ControlError),
    /// The autopilot failed.
    #[error(transparent)]
    Autopilot(#[from] aps_autopilot::AutopilotError),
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
}

/// An observer that does nothing.
#[derive(Debug, Default)]
pub struct NoObserver;

impl MissionObserver for NoObserver {}

/// Where a mission over `map` takes place and the state at take-off (on the ground at the
/// start): the field (given, or the map's bounding box when the map is known up front), checked
/// to hold every flower. The world side and a separate autopilot process compute it alike.
pub fn take_off(
    map: &FlowerMap,
    settings: &MissionSettings,
) -> Result<(MissionArea, State), MissionError> {
    let field = match settings.field {
        Some(f) => f,
        None if map.is_empty() => {
            return Err(MissionError::Map(
                "the map is empty and no field is given: nothing to fly over".into(),
            ));
        }
        // Only a drone that knows the map up front may take the field from it: with
        // perception on, the flowers are what it is looking for.
        None if settings.autopilot.perception => {
            return Err(MissionError::Setting {
                setting: "field",
                message: "a perception mission needs the field it surveys (the true map is not known onboard); give `field`".into(),
            });
        }
        None => map.bounding_box(),
    };
    check_map_in_field(map, &field)?;
    let area = MissionArea::new(field, settings.start, settings.end);
    // The airframe rests on its 5 cm contact ball.
    let s = area.start;
    Ok((area, rest_state([s.x, s.y, s.z.max(0.05)])))
}

/// What the autopilot knows of the flowers before take-off: the whole map without perception,
/// nothing with it (it discovers them).
pub fn known_flowers<'m>(map: &'m FlowerMap, settings: &MissionSettings) -> &'m [Flower] {
    if settings.autopilot.perception {
        &[]
    } else {
        map.flowers()
    }
}

/// The autopilot of a mission over `map`, on the ground at the take-off point, as
/// [`Mission::new`] builds it: for a caller that runs it alone (the autopilot node, Python).
pub fn autopilot_of(
    vehicle: &Vehicle,
    map: &FlowerMap,
    settings: &MissionSettings,
) -> Result<Autopilot, MissionError> {
    let (area, x0) = take_off(map, settings)?;
    Ok(Autopilot::new(
        vehicle,
        settings.autopilot.clone(),
        settings.onboard_camera(),
        area,
        known_flowers(map, settings),
        &x0,
    )?)
}

/// The world of a mission over `map` (its wind, detector and estimate noise drawn from the
/// mission's seed, stepped every `period`), with the mission area and the state at take-off:
/// what [`SimSide`] flies, for a caller that steps the world itself.
pub fn world_of(
    vehicle: &Vehicle,
    map: &FlowerMap,
    settings: &MissionSettings,
    period: f64,
) -> Result<(World, MissionArea, State), MissionError> {
    let (area, x0) = take_off(map, settings)?;
    let mut sim = settings.sim;
    sim.wind.seed = stream_seed(settings.seed, "wind");
    let world_settings = WorldSettings {
        sim,
        detector: settings.detector,
        perception: settings.autopilot.perception,
        estimate_noise: settings.estimate_noise,
        hold: settings.hold,
        period,
        detector_seed: stream_seed(settings.seed, "detector"),
        noise_seed: stream_seed(settings.seed, "estimate"),
    };
    let world = World::new(vehicle, map, area.field, &world_settings, &x0)?;
    Ok((world, area, x0))
}

/// Checks that every flower of `map` lies in `field` (a mission's world must fit its field).
pub fn check_map_in_field(map: &FlowerMap, field: &FieldBounds) -> Result<(), MissionError> {
    match map
        .flowers()
        .iter()
        .find(|f| !field.contains(f.position.x, f.position.y))
    {
        Some(f) => Err(MissionError::Map(format!(
            "flower {} at ({:.2}, {:.2}) is outside the field x ∈ [{}, {}], y ∈ [{}, {}]; fix the map or widen the field",
            f.id, f.position.x, f.position.y, field.x_min, field.x_max, field.y_min, field.y_max
        ))),
        None => Ok(()),
    }
}

/// Flies a mission over the true flowers of `map` with `vehicle` (see [`Mission`]) to its end.
/// `clock` measures wall time only; `stop` (e.g. set by a Ctrl-C handler) ends the mission at
/// the next control step.
pub fn fly_mission(
    vehicle: &impl VehicleSpec,
    map: &FlowerMap,
    settings: &MissionSettings,
    clock: &dyn Clock,
    stop: Option<&AtomicBool>,
    observer: &mut dyn MissionObserver,
) -> Result<MissionSummary, MissionError> {
    let t_wall = clock.now();
    let mut mission = Mission::new(vehicle, map, settings)?;
    mission.start(observer)?;
    let end = loop {
        let stop = stop.is_some_and(|s| s.load(Ordering::Relaxed));
        if let Some(end) = mission.step(clock, stop, observer)? {
            break end;
        }
    };
    let wall = mission.timed((clock.now() - t_wall).as_secs_f64());
    Ok(mission.finish(end, wall, observer))
}

/// A mission in progress: the [`Autopilot`] flying in the simulated world ([`SimSide`]: the
/// [`World`] judged by the [`Referee`]), stepped in lock step one pilot period at a time
/// ([`Mission::step`]):
///
/// ```text
/// World ──estimate, camera frame──▶ Autopilot::tick ──motor commands──▶ World::step
///   │                                   │ events
///   └──────── truth ──────────▶ Referee::observe ──judged events──▶ observer (log, progress)
/// ```
///
/// A step is [`SimSide::sense`], the autopilot's tick, then [`SimSide::apply`]: a runtime that
/// puts the autopilot in another process calls the same two halves around a message exchange.
#[derive(Debug)]
pub struct Mission {
    sim: SimSide,
    autopilot: Autopilot,
    /// The autopilot's answer, reused by every step.
    tick: Tick,
}

/// What the world side hands the autopilot for one tick (with the camera frame,
/// [`SimSide::camera_frame`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensed {
    /// Mission time (s).
    pub time: f64,
    /// The state estimate.
    pub estimate: State,
}

impl Sensed {
    /// Where the estimate places the vehicle (and its camera) (m).
    pub fn position(&self) -> Point3<f64> {
        Point3::new(self.estimate[0], self.estimate[1], self.estimate[2])
    }
}

/// The simulation side of a mission: the world and the referee that judges it, and what the
/// observer is told. Everything but the autopilot.
#[derive(Debug)]
pub struct SimSide {
    world: World,
    referee: Referee,
    settings: MissionSettings,
    log_every: u64,
    vehicle: Vehicle,
    ground: f64,
    period: f64,
    /// The estimate handed out by the last [`Self::sense`] (the camera frame is placed at it).
    sensed: Point3<f64>,
}

impl SimSide {
    /// Builds and checks the world side; returns it with the mission area and the state at
    /// take-off, from which the autopilot is built.
    pub fn new(
        vehicle: &Vehicle,
        map: &FlowerMap,
        settings: &MissionSettings,
        period: f64,
    ) -> Result<(Self, MissionArea, State), MissionError> {
        settings.validate()?;
        let weight = vehicle.mass * GRAVITY;
        if 4.0 * vehicle.f_max < 1.2 * weight {
            return Err(MissionError::CannotLift {
                thrust: 4.0 * vehicle.f_max,
                weight,
            });
        }
        let wind = &settings.sim.wind;
        let envelope = vehicle.envelope(wind.steady.norm(), wind.gust_std);
        if settings.check_envelope
            && let Some(limit) = envelope.exceeded()
        {
            return Err(MissionError::Envelope {
                vehicle: vehicle.name.clone(),
                steady: envelope.steady,
                gust_std: envelope.gust_std,
                design_wind: envelope.design_wind,
                tilt_deg: envelope.hold_tilt.to_degrees(),
                throttle_pct: 100.0 * envelope.hold_throttle,
                limit: limit.describe(),
                max_design_wind: envelope.max_design_wind,
            });
        }
        let (world, area, x0) = world_of(vehicle, map, settings, period)?;
        let referee = Referee::new(map, settings, area.field);
        let log_every = ((1.0 / settings.log_rate_hz) / period).round().max(1.0) as u64;
        let side = Self {
            world,
            referee,
            settings: settings.clone(),
            log_every,
            vehicle: vehicle.clone(),
            ground: area.start.z,
            period,
            sensed: Point3::new(x0[0], x0[1], x0[2]),
        };
        Ok((side, area, x0))
    }

    /// Tells the observer what the scene is.
    pub fn start(&mut self, observer: &mut dyn MissionObserver) {
        observer.start(self.world.detector(), &self.settings, self.referee.field());
    }

    /// The first half of a step: the time and the state estimate for the autopilot (the
    /// camera frame taken with them is [`Self::camera_frame`]); the observer gets the frame's
    /// true detections.
    pub fn sense(&mut self, observer: &mut dyn MissionObserver) -> Sensed {
        let time = self.world.time();
        let estimate = self.world.estimate();
        if self.world.frame().is_some_and(|f| !f.is_empty()) {
            observer.detections(time, self.world.true_frame());
        }
        let sensed = Sensed { time, estimate };
        self.sensed = sensed.position();
        sensed
    }

    /// The camera frame of the last [`Self::sense`], if one was taken, placed where that
    /// estimate puts the camera (the onboard side knows no better).
    pub fn camera_frame(&self) -> Option<CameraFrame<'_>> {
        self.world.frame_at(self.sensed)
    }

    /// A wall time as recorded: 0 when timings are off.
    pub fn timed(&self, seconds: f64) -> f64 {
        self.referee.timed(seconds)
    }

    /// The second half of a step, with the autopilot's answer `tick` to the last
    /// [`Self::sense`]: its events are judged and told (its plan too, when it replanned), then
    /// its motor commands drive the world for one period. Returns how the mission ended, once
    /// it has (`stop`: a stop request).
    pub fn apply(
        &mut self,
        tick: &Tick,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        self.apply_after(tick, 0, stop, observer)
    }

    /// [`Self::apply`] of the tick that takes the vehicle back from the failsafe: its first
    /// `lost` events are those a lost autopilot sent for a tick it never answered, the rest
    /// the answering autopilot's (which, resumed from a checkpoint, begin with its repeats).
    pub fn apply_after(
        &mut self,
        tick: &Tick,
        lost: usize,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        let t = self.world.time();
        for (i, e) in tick.events().iter().enumerate() {
            if lost > 0 && i == lost {
                self.referee.autopilot_back();
            }
            match e {
                aps_autopilot::Event::PlanChanged { seconds } => {
                    observer.solve(t, Solver::Planner, self.timed(*seconds), "replanned");
                    if let Some(plan) = tick.plan() {
                        observer.plan(t, plan.candidates, plan.points);
                    }
                }
                aps_autopilot::Event::Progress {
                    handled,
                    known,
                    frontier,
                } => observer.progress(t, *handled, *known, *frontier),
                _ => {}
            }
            if let Some(judged) = self.referee.observe(t, e, &self.world) {
                observer.event(t, &judged);
            }
        }
        let world = &mut self.world;
        if tick.done {
            // Motors off: let it come to rest, then judge the landing.
            world.rest(0.5)?;
            let end = self.referee.landing(world);
            if end == MissionEnd::Completed {
                observer.event(world.time(), &Event::Landed);
            }
            return Ok(Some(end));
        }
        if let Some((action, seconds)) = tick.solve {
            self.referee.control_solve(seconds);
            let seconds = self.referee.timed(seconds);
            observer.solve(t, Solver::Control, seconds, &format!("{action:?}"));
        }
        self.referee.watch(&world.truth(), &tick.reference);
        world.step(&tick.motors)?;
        if world.ticks().is_multiple_of(self.log_every) {
            observer.sample(&Sample {
                time: world.time(),
                state: world.truth(),
                reference: tick.reference,
                control: tick.control,
                motor_forces: world.motor_forces(),
                wind: world.wind(),
            });
        }
        Ok(self.referee.check(world, stop))
    }

    /// Ends the mission that ended with `end`: tells the observer, and returns the summary;
    /// `wall` is the wall time it took (s).
    pub fn finish(
        self,
        end: MissionEnd,
        wall: f64,
        observer: &mut dyn MissionObserver,
    ) -> MissionSummary {
        if end != MissionEnd::Completed {
            observer.event(self.world.time(), &Event::Ended { end: end.clone() });
        }
        let summary = self.referee.summary(end, &self.world, wall);
        observer.finish(&summary);
        summary
    }

    /// The pilot period: mission time per step (s).
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Records a motor command that missed its tick in real time (counted in the summary).
    pub fn late_command(&mut self) {
        self.referee.late_command();
    }

    /// Records that the world's failsafe took the vehicle over (counted in the summary, told
    /// to the observer as [`Event::Failsafe`]).
    pub fn failsafe_took_over(
        &mut self,
        reason: &str,
        reaction: std::time::Duration,
        hold: Point3<f64>,
        observer: &mut dyn MissionObserver,
    ) {
        self.referee.failsafe_took_over(&self.world);
        observer.event(
            self.world.time(),
            &Event::Failsafe {
                reason: reason.to_string(),
                reaction: reaction.as_secs_f64(),
                hold: [hold.x, hold.y, hold.z],
            },
        );
    }

    /// The simulated world (truth included).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The world, to disturb it (e.g. [`World::displace`]).
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// The vehicle.
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// Height of the ground at the take-off point (m).
    pub fn ground(&self) -> f64 {
        self.ground
    }
}

impl Mission {
    /// Builds and checks the three parts before take-off.
    pub fn new(
        vehicle: &impl VehicleSpec,
        map: &FlowerMap,
        settings: &MissionSettings,
    ) -> Result<Self, MissionError> {
        settings.validate()?;
        // Checked once; the autopilot, its pilot and MPCs, and the world take it as it is.
        let vehicle = vehicle.checked().map_err(SimError::from)?;
        let vehicle: &Vehicle = &vehicle;
        let period = settings.autopilot.pilot.tracker.period();
        let (sim, area, x0) = SimSide::new(vehicle, map, settings, period)?;
        let autopilot = Autopilot::new(
            vehicle,
            settings.autopilot.clone(),
            settings.onboard_camera(),
            area,
            known_flowers(map, settings),
            &x0,
        )?;
        let tick = autopilot.new_tick();
        Ok(Self {
            sim,
            autopilot,
            tick,
        })
    }

    /// Tells the observer what the scene is and commands the take-off.
    pub fn start(&mut self, observer: &mut dyn MissionObserver) -> Result<(), MissionError> {
        self.sim.start(observer);
        self.autopilot.command(Command::Start)?;
        Ok(())
    }

    /// One pilot period: [`SimSide::sense`], the autopilot's tick, [`SimSide::apply`]. Returns
    /// how the mission ended, once it has (`stop`: a stop request).
    pub fn step(
        &mut self,
        clock: &dyn Clock,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        self.step_inner(clock, stop, observer, None)
    }

    /// [`Self::step`] with the world driven by `motors` (N per motor; the motors clamp them to
    /// [0, F_max]) instead of the autopilot's commands: the autopilot still ticks (its plan,
    /// events and hops go on, judged as usual), so that a controller of one's own can fly in
    /// its place. Forces that are not finite are refused. Once the autopilot is done (motors
    /// off) the mission ends as usual.
    pub fn step_with_motors(
        &mut self,
        clock: &dyn Clock,
        stop: bool,
        observer: &mut dyn MissionObserver,
        motors: &Vector4<f64>,
    ) -> Result<Option<MissionEnd>, MissionError> {
        if motors.iter().any(|f| !f.is_finite()) {
            return Err(MissionError::Setting {
                setting: "motors",
                message: format!("motor forces must be finite numbers (N), got {motors:?}"),
            });
        }
        self.step_inner(clock, stop, observer, Some(motors))
    }

    fn step_inner(
        &mut self,
        clock: &dyn Clock,
        stop: bool,
        observer: &mut dyn MissionObserver,
        motors: Option<&Vector4<f64>>,
    ) -> Result<Option<MissionEnd>, MissionError> {
        let input = self.sim.sense(observer);
        self.autopilot.tick(
            input.time,
            &input.estimate,
            self.sim.camera_frame().as_ref(),
            clock,
            &mut self.tick,
        )?;
        if let Some(m) = motors {
            self.tick.motors = *m;
        }
        self.sim.apply(&self.tick, stop, observer)
    }

    /// The autopilot's answer in the last step.
    pub fn last_tick(&self) -> &Tick {
        &self.tick
    }

    /// Ends the mission that ended with `end` (from [`Self::step`], or a stop of the caller's):
    /// tells the observer, and returns the summary; `wall` is the wall time it took (s).
    pub fn finish(
        self,
        end: MissionEnd,
        wall: f64,
        observer: &mut dyn MissionObserver,
    ) -> MissionSummary {
        self.sim.finish(end, wall, observer)
    }

    /// A wall time as recorded: 0 when timings are off.
    pub fn timed(&self, seconds: f64) -> f64 {
        self.sim.timed(seconds)
    }

    /// The simulated world (truth included).
    pub fn world(&self) -> &World {
        self.sim.world()
    }

    /// The world, to disturb it (e.g. [`World::displace`]).
    pub fn world_mut(&mut self) -> &mut World {
        self.sim.world_mut()
    }

    /// The autopilot.
    pub fn autopilot(&self) -> &Autopilot {
        &self.autopilot
    }

    /// The autopilot, to command it ([`Autopilot::command`]).
    pub fn autopilot_mut(&mut self) -> &mut Autopilot {
        &mut self.autopilot
    }
}
