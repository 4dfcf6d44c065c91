//! The coupled pollination mission (formulation §4): receding-horizon path planning, the flight MPC with
//! its feedback layer ([`aps_control::pilot`]), the rapier vehicle and the flower detector.
//!
//! **The loop.** Ask the planner what is next. For a flower: fly a hop to its pollination pose
//! (the flower's estimated position + standoff) in max(min hop time, distance / cruise speed);
//! settle until within half the reach tolerance and slower than the reach speed; hover for the
//! dwell time; the flower is *pollinated* when the vehicle is then within the reach tolerance of
//! the **true** flower's pose. A candidate that came from clutter is *found empty* (a false
//! positive visited). A vehicle that does not settle in time tries again (`retries`), then the
//! flower counts as *missed*.
//!
//! **Perception.** With perception on (the default) the planner knows only what the detector has
//! confirmed. The vehicle surveys the row block by block: when the planner has nothing left in
//! the surveyed part, it climbs to the survey altitude (where the camera footprint spans the
//! field's width) over the next block, then pollinates what it found there. The *frontier* is
//! the x up to which the row has been seen across its whole width. With perception off the whole
//! map is known up front (the paper's orthoimage case).
//!
//! **The end.** When every known flower is handled and the row is surveyed, the vehicle flies to
//! the end point and lands. A crash (ground impact, tilt, a non-finite state, leaving the field)
//! ends the mission with that outcome; so do the time limit and a stop request (Ctrl-C). The
//! summary is always returned, partial if the mission ended early.
//!
//! Every random draw comes from the mission seed, so the same seed and settings give the same
//! mission bit for bit; wall-clock figures (solve times) come from the injected [`Clock`] and
//! are recorded only when `record_timings` is on.

use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{Point3, Vector3, Vector4};
use serde::Serialize;

use aps_control::pilot::{Pilot, PilotSettings};
use aps_control::qfcp::rest_state;
use aps_core::clock::{Clock, MAX_SECONDS};
use aps_core::flowers::{FieldBounds, Flower, FlowerMap};
use aps_core::model::{Control, GRAVITY, POS, State, VEL};
use aps_core::random::stream_seed;
use aps_core::vehicle::VehicleParams;
use aps_plan::horizon::{HorizonSettings, Next, RecedingHorizon};

use crate::SimError;
use crate::detector::{Detection, DetectionMap, Detector, DetectorSettings, Source};
use crate::vehicle::{Crash, QuadSim, SimSettings};

/// Settings of a mission. [`Default`] is the paper's row with the defaults of docs/formulation.md.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionSettings {
    /// Seed of every random draw (detector, clutter, gusts). Default 0.
    pub seed: u64,
    /// The field. `None` takes the map's bounding box when the map is known up front
    /// (`perception` off); a perception mission must give it. Default `None`.
    pub field: Option<FieldBounds>,
    /// Take-off point on the ground (m); `None`: the field's start edge, mid-width.
    pub start: Option<Point3<f64>>,
    /// Landing point on the ground (m); `None`: the field's end edge, mid-width.
    pub end: Option<Point3<f64>>,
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
    /// Discover flowers in flight with the detector (false: the whole map is known). Default true.
    pub perception: bool,
    /// Survey altitude (m); `None`: the height at which the footprint spans the field's width
    /// plus 1 m.
    pub survey_altitude: Option<f64>,
    /// The detector.
    pub detector: DetectorSettings,
    /// The flight controller.
    pub pilot: PilotSettings,
    /// The path planner (its `row_end` is set from the field).
    pub planner: HorizonSettings,
    /// The vehicle simulation (its wind seed is derived from `seed`).
    pub sim: SimSettings,
    /// Give up after this much simulated time (s). Default 3600.
    pub max_time: f64,
    /// Rate of state samples for observers and logs (Hz). Default 50.
    pub log_rate_hz: f64,
    /// Record wall-clock solve times (off: they are recorded as 0 so that outputs are
    /// bit-identical between runs). Default true.
    pub record_timings: bool,
    /// How the controller's output is held between its updates at the physics rate.
    pub hold: Hold,
    /// Noise of the state estimate the controller sees (standard deviations, seeded); the
    /// outcome of a flower is still judged on the true state. Default: none.
    pub estimate_noise: EstimateNoise,
}

/// Standard deviations of the state-estimate noise, per axis, white at the control rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Hold {
    /// Constant until the next update (the default; what a motor ESC does with a set-point).
    #[default]
    Zero,
    /// Extrapolated linearly from the last two updates: u(t) = u_k + (u_k − u_{k−1})·(t − t_k)/T.
    First,
}

impl Default for MissionSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            field: None,
            start: None,
            end: None,
            standoff: 0.3,
            reach_tolerance: 0.15,
            reach_speed: 0.3,
            settle_time: 2.0,
            dwell: 0.5,
            retries: 1,
            cruise_altitude: 1.0,
            perception: true,
            survey_altitude: None,
            detector: DetectorSettings::default(),
            pilot: PilotSettings::default(),
            planner: HorizonSettings::default(),
            sim: SimSettings::default(),
            max_time: 3600.0,
            log_rate_hz: 50.0,
            record_timings: true,
            hold: Hold::Zero,
            estimate_noise: EstimateNoise::default(),
        }
    }
}

impl MissionSettings {
    /// Checks every setting (the nested ones included) without flying.
    pub fn validate(&self) -> Result<(), MissionError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        for (setting, v) in [
            ("settle_time", self.settle_time),
            ("max_time", self.max_time),
            ("dwell", self.dwell),
        ] {
            if v > MAX_SECONDS {
                return Err(MissionError::Setting {
                    setting,
                    message: format!("must be at most {MAX_SECONDS:e} s, got {v}"),
                });
            }
        }
        for (setting, v) in [
            ("standoff", self.standoff),
            ("reach_tolerance", self.reach_tolerance),
            ("reach_speed", self.reach_speed),
            ("settle_time", self.settle_time),
            ("cruise_altitude", self.cruise_altitude),
            ("max_time", self.max_time),
            ("log_rate_hz", self.log_rate_hz),
        ] {
            if !positive(v) {
                return Err(MissionError::Setting {
                    setting,
                    message: format!("must be positive and finite, got {v}"),
                });
            }
        }
        if !(self.dwell.is_finite() && self.dwell >= 0.0) {
            return Err(MissionError::Setting {
                setting: "dwell",
                message: format!("must be ≥ 0 s, got {}", self.dwell),
            });
        }
        if let Some(h) = self.survey_altitude
            && !positive(h)
        {
            return Err(MissionError::Setting {
                setting: "survey_altitude",
                message: format!("must be positive, got {h}"),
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
        self.detector.validate()?;
        self.pilot.validate()?;
        self.planner.validate()?;
        self.sim.validate()?;
        Ok(())
    }
}

/// What happened to a true flower.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize)]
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
}

/// A mission event.
#[derive(Debug, Clone, PartialEq, Serialize)]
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
        /// Distance from the true pose (m).
        error: f64,
    },
    /// A flower was visited and missed.
    Missed {
        /// True flower id (if the candidate was a flower).
        flower: Option<u32>,
        /// Candidate id.
        candidate: u32,
        /// Distance from the true pose (m).
        error: f64,
    },
    /// A candidate turned out to be clutter.
    FalsePositive {
        /// Candidate id.
        candidate: u32,
    },
    /// A second candidate of an already pollinated flower.
    Duplicate {
        /// Candidate id.
        candidate: u32,
    },
    /// Landed at the end point.
    Landed,
    /// The mission ended early (why).
    Ended {
        /// How.
        end: MissionEnd,
    },
}

/// Median, 99th percentile, largest and total of a set of times (s).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlowerRecord {
    /// Its id in the field.
    pub id: u32,
    /// Its true position (m).
    pub position: [f64; 3],
    /// What happened to it.
    pub outcome: FlowerOutcome,
    /// Distance of the vehicle from its pose when judged (m).
    pub error: Option<f64>,
    /// Mission time when it was judged (s).
    pub time: Option<f64>,
}

/// The mission's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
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
}

/// A sample of the flight, at the log rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Mission time (s).
    pub time: f64,
    /// The measured state.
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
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
    fn detections(&mut self, _time: f64, _d: &[Detection]) {}
    /// The confirmed candidates and the planned visiting order (positions), after a replan.
    fn plan(&mut self, _time: f64, _map: &DetectionMap, _order: &[Point3<f64>]) {}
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

struct Flight<'a> {
    s: &'a MissionSettings,
    sim: QuadSim,
    pilot: Pilot,
    detector: Detector,
    map: DetectionMap,
    planner: RecedingHorizon,
    clock: &'a dyn Clock,
    stop: Option<&'a AtomicBool>,
    obs: &'a mut dyn MissionObserver,
    field: FieldBounds,
    mixer: aps_core::vehicle::Mixer,
    // Rates in ticks of the pilot period.
    substeps: usize,
    frame_every: u64,
    log_every: u64,
    tick: u64,
    last_forces: Option<Vector4<f64>>,
    noise_rng: rand_chacha::ChaCha8Rng,
    /// The latest state estimate the onboard side saw: its decisions (planning, legs, the
    /// survey frontier) use this, never the true state.
    seen: State,
    frontier: f64,
    survey_height: f64,
    // Buffers.
    frame: Vec<Detection>,
    confirmed: Vec<Flower>,
    // Records.
    tracking: Vec<f64>,
    arrivals: Vec<f64>,
    planner_times: Vec<f64>,
    control_times: Vec<f64>,
    path_length: f64,
    e_sq: f64,
    e_imp: f64,
    hops: usize,
}

/// A flight phase: its value, or how the mission ended during it; errors stop everything.
type Phase<T> = Result<Result<T, MissionEnd>, MissionError>;

impl Flight<'_> {
    fn now(&self) -> f64 {
        self.sim.time()
    }

    /// The true position (for judging and statistics only).
    fn position(&self) -> Point3<f64> {
        let x = self.sim.state();
        Point3::new(x[0], x[1], x[2])
    }

    /// Where the vehicle believes it is: its latest state estimate.
    fn believed_position(&self) -> Point3<f64> {
        Point3::new(self.seen[0], self.seen[1], self.seen[2])
    }

    /// The state the controller sees: the true state `x` plus the estimate noise.
    fn estimate(&mut self, mut x: State) -> State {
        let n = self.s.estimate_noise;
        if n.is_on() {
            use aps_core::random::standard_normal;
            for (i, sd) in [n.position, n.attitude, n.velocity, n.rate]
                .iter()
                .enumerate()
            {
                for j in 0..3 {
                    x[3 * i + j] += sd * standard_normal(&mut self.noise_rng);
                }
            }
        }
        x
    }

    fn timed(&self, seconds: f64) -> f64 {
        if self.s.record_timings { seconds } else { 0.0 }
    }

    /// One pilot period: control, physics substeps, bookkeeping, detector, logs.
    fn tick(&mut self, t_hop: f64) -> Phase<()> {
        let x = self.sim.state();
        let seen = self.estimate(x);
        self.seen = seen;
        let c0 = self.clock.now();
        let out = self.pilot.control(t_hop, &seen)?;
        if let Some((action, _)) = out.solve {
            let sec = self.timed((self.clock.now() - c0).as_secs_f64());
            self.control_times.push(sec);
            self.obs
                .solve(self.now(), Solver::Control, sec, &format!("{action:?}"));
        }
        self.tracking
            .push((out.reference.fixed_rows::<3>(POS) - x.fixed_rows::<3>(POS)).norm());
        let forces = self.mixer.forces_from_controls(&out.control);
        let slope = match (self.s.hold, self.last_forces) {
            (Hold::First, Some(prev)) => (forces - prev) / self.substeps as f64,
            _ => Vector4::zeros(),
        };
        self.last_forces = Some(forces);
        let before = Point3::new(x[0], x[1], x[2]);
        let dt = self.sim.dt();
        for j in 0..self.substeps {
            self.sim.step(&(forces + slope * j as f64))?;
            let f = self.sim.motor_forces().sum();
            self.e_sq += f * f * dt;
            self.e_imp += f * dt;
        }
        let state = self.sim.state();
        let after = Point3::new(state[0], state[1], state[2]);
        self.path_length += (after - before).norm();
        self.tick += 1;
        if self.tick.is_multiple_of(self.log_every) {
            let sample = Sample {
                time: self.now(),
                state,
                reference: out.reference,
                control: out.control,
                motor_forces: self.sim.motor_forces(),
                wind: self.sim.wind(),
            };
            self.obs.sample(&sample);
        }
        if self.s.perception && self.tick.is_multiple_of(self.frame_every) {
            self.camera_frame(after)?;
        }
        if let Some(c) = self.sim.crash() {
            let why = match c {
                Crash::GroundImpact(v) => format!("hit the ground at {v:.2} m/s"),
                Crash::Tilt(a) => format!("tilted {:.0}° (beyond the limit)", a.to_degrees()),
                Crash::NonFinite => "the simulated state became non-finite".into(),
            };
            return Ok(Err(MissionEnd::Crashed(why)));
        }
        let f = &self.field;
        let margin = 10.0;
        if after.x < f.x_min - margin
            || after.x > f.x_max + margin
            || after.y < f.y_min - margin
            || after.y > f.y_max + margin
            || after.z > self.survey_height + 20.0
        {
            return Ok(Err(MissionEnd::Crashed(format!(
                "left the field (at {:.1}, {:.1}, {:.1})",
                after.x, after.y, after.z
            ))));
        }
        if self.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            return Ok(Err(MissionEnd::Interrupted));
        }
        if self.now() > self.s.max_time {
            return Ok(Err(MissionEnd::TimeLimit));
        }
        Ok(Ok(()))
    }

    /// One camera frame from `cam` (the vehicle's true position: the world renders the image);
    /// the survey frontier moves by where the vehicle believes the camera was.
    fn camera_frame(&mut self, cam: Point3<f64>) -> Result<(), MissionError> {
        let mut frame = std::mem::take(&mut self.frame);
        self.detector.frame(cam, &mut frame);
        if !frame.is_empty() {
            self.obs.detections(self.now(), &frame);
        }
        self.confirmed.clear();
        self.map.merge(&frame, &mut self.confirmed);
        self.frame = frame;
        if !self.confirmed.is_empty() {
            // The planner takes them at its next decision.
            self.planner.add(&self.confirmed)?;
            for i in 0..self.confirmed.len() {
                let e = Event::Detected {
                    candidate: self.confirmed[i].id,
                };
                self.obs.event(self.now(), &e);
            }
        }
        // The frontier moves when the footprint spans the field's width without a gap behind.
        let z_obj = aps_core::flowers::DEFAULT_FLOWER_HEIGHT;
        let cam = self.believed_position();
        let half = self.detector.settings().half_footprint(cam.z - z_obj);
        let f = &self.field;
        if half >= (cam.y - f.y_min).max(f.y_max - cam.y) && cam.x - half <= self.frontier + 1e-9 {
            self.frontier = self.frontier.max(cam.x + half);
        }
        Ok(())
    }

    /// Flies a hop to `target` at rest, then settles there (within half the reach tolerance and
    /// slow) for up to the settle time. Returns whether it settled.
    fn fly_to(&mut self, target: Point3<f64>) -> Phase<bool> {
        let goal = rest_state([target.x, target.y, target.z]);
        let x = self.estimate(self.sim.state());
        self.seen = x;
        let duration = self.pilot.start_hop(&x, &goal)?;
        self.hops += 1;
        let h = self.pilot.period();
        let mut k: u64 = 0;
        let settle_ticks = ((duration + self.s.settle_time) / h).round() as u64;
        let hop_ticks = (duration / h).round() as u64;
        loop {
            let t = k as f64 * h;
            if let Err(end) = self.tick(t)? {
                return Ok(Err(end));
            }
            k += 1;
            if k >= hop_ticks {
                // The vehicle decides on its estimate; the statistics use the truth.
                let truth = self.sim.state();
                let x = if self.s.estimate_noise.is_on() {
                    self.estimate(truth)
                } else {
                    truth
                };
                let believed = (Point3::new(x[0], x[1], x[2]) - target).norm();
                let err = (Point3::new(truth[0], truth[1], truth[2]) - target).norm();
                if believed <= 0.5 * self.s.reach_tolerance
                    && x.fixed_rows::<3>(VEL).norm() <= self.s.reach_speed
                {
                    self.arrivals.push(err);
                    return Ok(Ok(true));
                }
                if k >= settle_ticks {
                    self.arrivals.push(err);
                    return Ok(Ok(false));
                }
            }
        }
    }

    /// Holds the current hop's target for `seconds`.
    fn hold(&mut self, seconds: f64) -> Phase<()> {
        let h = self.pilot.period();
        let t0 = self.pilot.hop_duration().unwrap_or(0.0) + self.s.settle_time;
        for k in 0..(seconds / h).round() as u64 {
            if let Err(end) = self.tick(t0 + k as f64 * h)? {
                return Ok(Err(end));
            }
        }
        Ok(Ok(()))
    }

    /// Flies to `target` in legs no longer than the pilot's longest hop allows.
    fn travel(&mut self, target: Point3<f64>) -> Phase<bool> {
        let reach = self.s.pilot.cruise_speed * self.s.pilot.max_hop_time;
        loop {
            let p = self.believed_position();
            let d = target - p;
            if d.norm() <= reach {
                return self.fly_to(target);
            }
            let leg = p + d * (reach / d.norm());
            if let Err(end) = self.fly_to(leg)? {
                return Ok(Err(end));
            }
        }
    }

    fn replan_and_next(&mut self) -> Result<Next, MissionError> {
        let before = self.planner.stats().replans;
        let c0 = self.clock.now();
        let next = self.planner.next(self.believed_position(), self.now())?;
        if self.planner.stats().replans > before {
            let sec = self.timed((self.clock.now() - c0).as_secs_f64());
            self.planner_times.push(sec);
            self.obs
                .solve(self.now(), Solver::Planner, sec, "replanned");
            let order: Vec<Point3<f64>> = self
                .planner
                .plan()
                .iter()
                .filter_map(|id| self.map.get(*id).map(|c| c.position))
                .collect();
            self.obs.plan(self.now(), &self.map, &order);
        }
        Ok(next)
    }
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

/// Flies a mission over the true flowers of `map` with `vehicle`. `clock` measures wall time
/// only; `stop` (e.g. set by a Ctrl-C handler) ends the mission at the next control step.
pub fn fly_mission(
    vehicle: &VehicleParams,
    map: &FlowerMap,
    settings: &MissionSettings,
    clock: &dyn Clock,
    stop: Option<&AtomicBool>,
    observer: &mut dyn MissionObserver,
) -> Result<MissionSummary, MissionError> {
    let t_wall = clock.now();
    settings.validate()?;
    let mixer = vehicle.validate().map_err(SimError::from)?;
    let weight = vehicle.mass * GRAVITY;
    if 4.0 * vehicle.f_max < 1.2 * weight {
        return Err(MissionError::CannotLift {
            thrust: 4.0 * vehicle.f_max,
            weight,
        });
    }
    let field = match settings.field {
        Some(f) => f,
        None if map.is_empty() => {
            return Err(MissionError::Map(
                "the map is empty and no field is given: nothing to fly over".into(),
            ));
        }
        // Only a drone that knows the map up front may take the field from it: with perception
        // on, the flowers are what it is looking for.
        None if settings.perception => {
            return Err(MissionError::Setting {
                setting: "field",
                message: "a perception mission needs the field it surveys (the true map is not known onboard); give `field`".into(),
            });
        }
        None => map.bounding_box(),
    };
    check_map_in_field(map, &field)?;
    let y_mid = 0.5 * (field.y_min + field.y_max);
    let start = settings
        .start
        .unwrap_or(Point3::new(field.x_min, y_mid, 0.0));
    let end = settings.end.unwrap_or(Point3::new(field.x_max, y_mid, 0.0));
    // The airframe rests on its 5 cm contact ball.
    let x0 = rest_state([start.x, start.y, start.z.max(0.05)]);
    let mut sim_settings = settings.sim;
    sim_settings.wind.seed = stream_seed(settings.seed, "wind");
    let sim = QuadSim::new(vehicle, sim_settings, &x0)?;
    let pilot = Pilot::new(vehicle, settings.pilot.clone())?;
    let detector = Detector::new(
        settings.detector,
        map.flowers(),
        field,
        stream_seed(settings.seed, "detector"),
    )?;
    let mut planner_settings = settings.planner;
    planner_settings.row_end = field.x_max;
    let (dmap, initial) = if settings.perception {
        (DetectionMap::new(&settings.detector), Vec::new())
    } else {
        (
            DetectionMap::known(&settings.detector, map.flowers()),
            map.flowers().to_vec(),
        )
    };
    let planner = RecedingHorizon::new(planner_settings, &initial)?;
    let period = pilot.period();
    let substeps = (period / sim.dt()).round().max(1.0) as usize;
    let ticks = |hz: f64| ((1.0 / hz) / period).round().max(1.0) as u64;
    let z_obj = aps_core::flowers::DEFAULT_FLOWER_HEIGHT;
    let survey_height = settings
        .survey_altitude
        .unwrap_or_else(|| z_obj + settings.detector.height_for_width(field.width() + 1.0));
    let mut f = Flight {
        s: settings,
        sim,
        pilot,
        detector,
        map: dmap,
        planner,
        clock,
        stop,
        obs: observer,
        field,
        mixer,
        substeps,
        frame_every: ticks(settings.detector.rate_hz),
        log_every: ticks(settings.log_rate_hz),
        tick: 0,
        last_forces: None,
        noise_rng: {
            use rand::SeedableRng;
            rand_chacha::ChaCha8Rng::seed_from_u64(stream_seed(settings.seed, "estimate"))
        },
        // At take-off the vehicle knows where it stands.
        seen: x0,
        frontier: if settings.perception {
            field.x_min
        } else {
            f64::INFINITY
        },
        survey_height,
        frame: Vec::with_capacity(64),
        confirmed: Vec::with_capacity(64),
        tracking: Vec::new(),
        arrivals: Vec::new(),
        planner_times: Vec::new(),
        control_times: Vec::new(),
        path_length: 0.0,
        e_sq: 0.0,
        e_imp: 0.0,
        hops: 0,
    };
    f.obs.start(&f.detector, settings, &field);
    f.obs.event(0.0, &Event::TakeOff);

    // Per-flower judgement, by true flower id.
    let mut judged: std::collections::BTreeMap<u32, (FlowerOutcome, f64, f64)> =
        std::collections::BTreeMap::new();
    let mut visit_order = Vec::new();
    let (mut false_pos, mut dups) = (0usize, 0usize);
    let end_state = 'mission: loop {
        let next = f.replan_and_next()?;
        let (known, visited) = f.planner.counts();
        f.obs.progress(f.now(), visited, known, f.frontier);
        let survey_due = settings.perception && f.frontier < field.x_max - 1e-6;
        match next {
            Next::Waypoint { id, .. } => {
                let Some(cand) = f.map.get(id).copied() else {
                    f.planner.mark_visited(id);
                    continue;
                };
                let mut settled = false;
                for _ in 0..=settings.retries {
                    // Fly to the latest estimate of the candidate.
                    let est = f.map.get(id).map(|c| c.position).unwrap_or(cand.position);
                    let pose = est + Vector3::new(0.0, 0.0, settings.standoff);
                    match f.fly_to(pose)? {
                        Err(e) => break 'mission e,
                        Ok(true) => {
                            settled = true;
                            break;
                        }
                        Ok(false) => {}
                    }
                }
                if settled
                    && settings.dwell > 0.0
                    && let Err(e) = f.hold(settings.dwell)?
                {
                    break 'mission e;
                }
                f.planner.mark_visited(id);
                visit_order.push(id);
                let t = f.now();
                let p = f.position();
                let up = Vector3::new(0.0, 0.0, settings.standoff);
                let event = match cand.source {
                    Source::Clutter(_) => {
                        false_pos += 1;
                        Event::FalsePositive { candidate: id }
                    }
                    Source::Flower(fid) => {
                        let true_pose = map.get(fid).map(|fl| fl.position + up).unwrap_or(p);
                        let error = (p - true_pose).norm();
                        let already = judged
                            .get(&fid)
                            .is_some_and(|j| j.0 == FlowerOutcome::Pollinated);
                        if already {
                            dups += 1;
                            Event::Duplicate { candidate: id }
                        } else if settled && error <= settings.reach_tolerance {
                            judged.insert(fid, (FlowerOutcome::Pollinated, error, t));
                            Event::Pollinated {
                                flower: fid,
                                candidate: id,
                                error,
                            }
                        } else {
                            judged.insert(fid, (FlowerOutcome::Missed, error, t));
                            Event::Missed {
                                flower: Some(fid),
                                candidate: id,
                                error,
                            }
                        }
                    }
                };
                f.obs.event(t, &event);
            }
            Next::Transit(_) | Next::Done if survey_due => {
                let half = settings.detector.half_footprint(f.survey_height - z_obj);
                let x = (f.frontier + half - 1.0)
                    .min(field.x_max - 0.5 * half)
                    .max(field.x_min);
                let x = x.max(f.frontier - half + 0.5);
                f.obs.event(f.now(), &Event::Survey { x });
                let before = f.frontier;
                if let Err(e) = f.travel(Point3::new(x, y_mid, f.survey_height))? {
                    break 'mission e;
                }
                if f.frontier <= before + 1e-9 {
                    // The survey point could not see further (e.g. a tilt-free footprint too
                    // small): take the survey point's footprint as seen to avoid looping.
                    f.frontier = (x + half).max(before + half);
                }
            }
            Next::Transit(p) => {
                let target = Point3::new(p.x, p.y, settings.cruise_altitude.max(p.z));
                if let Err(e) = f.travel(target)? {
                    break 'mission e;
                }
            }
            Next::Done => {
                let approach = Point3::new(end.x, end.y, end.z + settings.cruise_altitude);
                if let Err(e) = f.travel(approach)? {
                    break 'mission e;
                }
                if let Err(e) = f.fly_to(Point3::new(end.x, end.y, end.z + 0.06))? {
                    break 'mission e;
                }
                // Motors off and let it rest.
                for _ in 0..(0.5 / f.sim.dt()) as usize {
                    f.sim.step(&Vector4::zeros())?;
                }
                if let Some(c) = f.sim.crash() {
                    break 'mission MissionEnd::Crashed(format!("on landing: {c:?}"));
                }
                f.obs.event(f.now(), &Event::Landed);
                break 'mission MissionEnd::Completed;
            }
        }
    };
    if end_state != MissionEnd::Completed {
        f.obs.event(
            f.now(),
            &Event::Ended {
                end: end_state.clone(),
            },
        );
    }

    // The summary.
    let detected_ids: std::collections::BTreeSet<u32> = f
        .map
        .candidates()
        .iter()
        .filter(|c| c.confirmed)
        .filter_map(|c| match c.source {
            Source::Flower(id) => Some(id),
            Source::Clutter(_) => None,
        })
        .collect();
    let flowers: Vec<FlowerRecord> = map
        .flowers()
        .iter()
        .map(|fl| {
            let (outcome, error, time) = match judged.get(&fl.id) {
                Some(&(o, e, t)) => (o, Some(e), Some(t)),
                None if detected_ids.contains(&fl.id) => (FlowerOutcome::NotVisited, None, None),
                None => (FlowerOutcome::Undetected, None, None),
            };
            FlowerRecord {
                id: fl.id,
                position: [fl.position.x, fl.position.y, fl.position.z],
                outcome,
                error,
                time,
            }
        })
        .collect();
    let count = |o: FlowerOutcome| flowers.iter().filter(|r| r.outcome == o).count();
    let wall = f.timed((clock.now() - t_wall).as_secs_f64());
    let mission_time = f.now();
    let summary = MissionSummary {
        end: end_state,
        seed: settings.seed,
        perception: settings.perception,
        flowers_in_field: map.len(),
        clutter_in_field: f.detector.clutter(),
        detected: detected_ids.len(),
        candidates: f.map.candidates().iter().filter(|c| c.confirmed).count(),
        pollinated: count(FlowerOutcome::Pollinated),
        missed: count(FlowerOutcome::Missed),
        false_positives_visited: false_pos,
        duplicates_visited: dups,
        flowers,
        visit_order,
        path_length: f.path_length,
        mission_time,
        energy_thrust_squared: f.e_sq,
        energy_thrust_impulse: f.e_imp,
        tracking_error: ErrorStats::of(&f.tracking),
        arrival_error: ErrorStats::of(&f.arrivals),
        planner_seconds: TimeStats::of(&f.planner_times),
        control_seconds: TimeStats::of(&f.control_times),
        hops: f.hops,
        physics_steps: f.sim.steps(),
        wall_seconds: wall,
        real_time_factor: if wall > 0.0 { mission_time / wall } else { 0.0 },
    };
    f.obs.finish(&summary);
    Ok(summary)
}
