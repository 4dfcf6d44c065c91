//! The mission configuration file (`aps mission --config`, `--print-config`): every setting of a
//! mission as TOML sections, with defaults, checked and turned into [`MissionSettings`].

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::core::flowers::{BedsSpec, FieldBounds, FlowerMap};
use crate::plan::Method;
use crate::sim::detector::DetectorSettings;
use crate::sim::mission::{EstimateNoise, Hold, MissionSettings};

/// A generated flower map of `count` flowers in `bounds` at `height`: uniform (the paper's
/// test), or strawberry-like with `beds` parallel beds (`aps field`, and `[field]` without a map).
pub fn generate_map(
    count: usize,
    bounds: FieldBounds,
    height: f64,
    beds: Option<usize>,
    seed: u64,
) -> Result<FlowerMap, crate::core::MapError> {
    match beds {
        None => FlowerMap::uniform(count, bounds, height, seed),
        Some(beds) => {
            let spec = BedsSpec {
                bounds,
                beds,
                height,
                height_jitter: BedsSpec::default().height_jitter.min(height),
                ..BedsSpec::default()
            };
            FlowerMap::beds(count, &spec, seed)
        }
    }
}

/// The example configuration, every setting with its default (also `aps mission --print-config`).
pub const EXAMPLE_CONFIG: &str = include_str!("../examples/mission.toml");

/// A mission configuration file. Every key is optional; unknown keys are errors.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct MissionConfig {
    /// Seed of every random draw.
    pub seed: u64,
    /// The field and its flowers.
    pub field: FieldSection,
    /// The vehicle.
    pub vehicle: VehicleSection,
    /// The mission logic.
    pub mission: MissionSection,
    /// The path planner.
    pub planner: PlannerSection,
    /// The flight controller.
    pub control: ControlSection,
    /// The vehicle simulation.
    pub sim: SimSection,
    /// The wind.
    pub wind: WindSection,
    /// The flower detector.
    pub detector: DetectorSection,
    /// Logging.
    pub log: LogSection,
}

/// `[field]`
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct FieldSection {
    /// A flower map file (.csv, .geojson); when set, the generator settings are not used.
    pub map: Option<PathBuf>,
    /// Generator: "uniform" (the paper's test) or "beds".
    pub generator: String,
    /// Number of generated flowers.
    pub flowers: usize,
    /// Field length along x (m): the field is [0, length] × [0, width], the flowers' world and,
    /// with perception on, what the drone surveys (also over a map file).
    pub length: f64,
    /// Field width along y (m).
    pub width: f64,
    /// Flower height (m).
    pub height: f64,
    /// Beds (beds generator).
    pub beds: usize,
}

impl Default for FieldSection {
    fn default() -> Self {
        Self {
            map: None,
            generator: "uniform".into(),
            flowers: 100,
            length: 100.0,
            width: 10.0,
            height: crate::core::flowers::DEFAULT_FLOWER_HEIGHT,
            beds: 5,
        }
    }
}

/// `[vehicle]`
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleSection {
    /// A preset (paper, crazyflie), a .urdf or a .toml file.
    pub spec: String,
}

impl Default for VehicleSection {
    fn default() -> Self {
        Self {
            spec: "paper".into(),
        }
    }
}

/// `[mission]`
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct MissionSection {
    /// Discover flowers with the detector (false: the whole map is known).
    pub perception: bool,
    /// Take-off point [x, y] (m); default: the field's start edge, mid-width.
    pub start: Option<[f64; 2]>,
    /// Landing point [x, y] (m); default: the field's end edge, mid-width.
    pub end: Option<[f64; 2]>,
    /// Pollination pose height above a flower (m).
    pub standoff: f64,
    /// Reach tolerance (m).
    pub reach_tolerance: f64,
    /// Reach speed (m/s).
    pub reach_speed: f64,
    /// Longest settle time after a hop (s).
    pub settle_time: f64,
    /// Hover time at a flower (s).
    pub dwell: f64,
    /// Extra hops to a flower not reached.
    pub retries: u32,
    /// Transit altitude (m).
    pub cruise_altitude: f64,
    /// Survey altitude (m); default: the camera footprint spans the field's width + 1 m.
    pub survey_altitude: Option<f64>,
    /// Simulated-time limit (s).
    pub max_time: f64,
}

impl Default for MissionSection {
    fn default() -> Self {
        let d = MissionSettings::default();
        Self {
            perception: d.perception,
            start: None,
            end: None,
            standoff: d.standoff,
            reach_tolerance: d.reach_tolerance,
            reach_speed: d.reach_speed,
            settle_time: d.settle_time,
            dwell: d.dwell,
            retries: d.retries,
            cruise_altitude: d.cruise_altitude,
            survey_altitude: d.survey_altitude,
            max_time: d.max_time,
        }
    }
}

/// `[planner]`
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerSection {
    /// "ga" (default), "paper-ga", "exact", "mtz" or "dfj" (see `aps plan --help`).
    pub method: Method,
    /// Distance horizon along the row (m).
    pub distance_horizon: f64,
    /// Longest time between replans (s).
    pub time_horizon: f64,
}

impl Default for PlannerSection {
    fn default() -> Self {
        let d = crate::plan::horizon::HorizonSettings::default();
        Self {
            method: Method::default(),
            distance_horizon: d.distance_horizon,
            time_horizon: d.time_horizon,
        }
    }
}

/// `[control]`
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ControlSection {
    /// 1 (Problem 2) or 2 (Problem 5, the paper's preferred).
    pub approach: u8,
    /// Node step (s).
    pub dt: f64,
    /// Intervals between re-solves.
    pub steps_per_solve: usize,
    /// Shortest hop (s).
    pub min_hop_time: f64,
    /// Cruise speed of long hops (m/s).
    pub cruise_speed: f64,
    /// Longest hop (s).
    pub max_hop_time: f64,
    /// The LQR feedback layer between re-solves.
    pub feedback: bool,
    /// Its rate (Hz).
    pub tracker_rate_hz: f64,
    /// Hold of the controls between controller updates: "zero" or "first".
    pub hold: String,
}

impl Default for ControlSection {
    fn default() -> Self {
        let d = crate::control::pilot::PilotSettings::default();
        Self {
            approach: 2,
            dt: d.dt,
            steps_per_solve: d.steps_per_solve,
            min_hop_time: d.min_hop_time,
            cruise_speed: d.cruise_speed,
            max_hop_time: d.max_hop_time,
            feedback: d.feedback,
            tracker_rate_hz: d.tracker.rate_hz,
            hold: "zero".into(),
        }
    }
}

/// `[sim]`
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SimSection {
    /// Physics step (s).
    pub physics_dt: f64,
    /// First-order motor lag.
    pub motor_lag: bool,
    /// Aerodynamic drag.
    pub drag: bool,
    /// Ground plane.
    pub ground: bool,
    /// Tilt crash limit (rad).
    pub max_tilt: f64,
    /// Ground-impact crash speed (m/s).
    pub crash_speed: f64,
    /// State-estimate noise seen by the controller: position (m), attitude (rad), velocity
    /// (m/s), angle rates (rad/s), standard deviations.
    pub estimate_noise: [f64; 4],
}

impl Default for SimSection {
    fn default() -> Self {
        let d = crate::sim::vehicle::SimSettings::default();
        Self {
            physics_dt: d.physics_dt,
            motor_lag: d.motor_lag,
            drag: d.drag,
            ground: d.ground,
            max_tilt: d.max_tilt,
            crash_speed: d.crash_speed,
            estimate_noise: [0.0; 4],
        }
    }
}

/// `[wind]`
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct WindSection {
    /// Steady wind [x, y, z] (m/s). Default: a light 1 m/s breeze across the row.
    pub steady: [f64; 3],
    /// Gust standard deviation (m/s).
    pub gust_std: f64,
    /// Gust time constant (s).
    pub gust_time_constant: f64,
}

impl Default for WindSection {
    fn default() -> Self {
        Self {
            steady: [0.0, 1.0, 0.0],
            gust_std: 0.3,
            gust_time_constant: 2.0,
        }
    }
}

/// `[detector]`
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorSection {
    /// Camera field of view (degrees, square).
    pub fov_deg: f64,
    /// Frames per second.
    pub rate_hz: f64,
    /// Per-frame detection probability of a flower in view.
    pub recall: f64,
    /// Share of true detections (sets the clutter).
    pub precision: f64,
    /// Position noise per axis (m).
    pub position_noise: f64,
    /// Closest focus distance (m).
    pub min_range: f64,
    /// Largest merge distance of detections (m).
    pub merge_radius: f64,
    /// Merge gate in standard deviations.
    pub merge_sigmas: f64,
    /// Detections to confirm a candidate.
    pub confirmations: u32,
}

impl Default for DetectorSection {
    fn default() -> Self {
        let d = DetectorSettings::default();
        Self {
            fov_deg: d.fov.to_degrees(),
            rate_hz: d.rate_hz,
            recall: d.recall,
            precision: d.precision,
            position_noise: d.position_noise,
            min_range: d.min_range,
            merge_radius: d.merge_radius,
            merge_sigmas: d.merge_sigmas,
            confirmations: d.confirmations,
        }
    }
}

/// `[log]`
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct LogSection {
    /// State samples per second.
    pub rate_hz: f64,
    /// Record wall-clock solve times (false: outputs are bit-identical between runs).
    pub timings: bool,
    /// Write the MCAP log.
    pub mcap: bool,
}

impl Default for LogSection {
    fn default() -> Self {
        Self {
            rate_hz: 50.0,
            timings: true,
            mcap: true,
        }
    }
}

impl MissionConfig {
    /// Reads a configuration file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the configuration {}", path.display()))?;
        toml::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "{}: {}\n(see `aps mission --print-config` for every key and its default)",
                path.display(),
                e
            )
        })
    }

    /// The flower map: the map file, or the generator.
    pub fn flower_map(&self) -> Result<(FlowerMap, FieldBounds)> {
        let f = &self.field;
        let bounds = FieldBounds::new(f.length, f.width);
        if let Some(path) = &f.map {
            let map = FlowerMap::read(path)
                .with_context(|| format!("cannot load the flower map {}", path.display()))?;
            if map.is_empty() {
                bail!("the flower map {} has no flowers", path.display());
            }
            if self.mission.perception {
                // The drone surveys the configured field: where the flowers are is what it is
                // looking for, so the map (the simulated world) may not set the field.
                return Ok((map, bounds));
            }
            // A map known up front: its own extent is onboard knowledge.
            let b = map.bounding_box();
            // The map's own extent, grown by a metre so that edge flowers are inside.
            let field = FieldBounds {
                x_min: b.x_min - 1.0,
                x_max: b.x_max + 1.0,
                y_min: b.y_min - 1.0,
                y_max: b.y_max + 1.0,
            };
            return Ok((map, field));
        }
        let beds = match f.generator.as_str() {
            "uniform" => None,
            "beds" => Some(f.beds),
            other => bail!("field.generator: unknown generator `{other}`; use uniform or beds"),
        };
        Ok((
            generate_map(f.flowers, bounds, f.height, beds, self.seed)?,
            bounds,
        ))
    }

    /// The library settings.
    pub fn settings(&self, field: FieldBounds) -> Result<MissionSettings> {
        let d = MissionSettings::default();
        let m = &self.mission;
        let mut pilot = d.pilot.clone();
        pilot.qfcp.approach = match self.control.approach {
            1 => crate::control::qfcp::Approach::One,
            2 => crate::control::qfcp::Approach::Two,
            a => bail!("control.approach must be 1 or 2, got {a}"),
        };
        pilot.dt = self.control.dt;
        pilot.steps_per_solve = self.control.steps_per_solve;
        pilot.min_hop_time = self.control.min_hop_time;
        pilot.cruise_speed = self.control.cruise_speed;
        pilot.max_hop_time = self.control.max_hop_time;
        pilot.feedback = self.control.feedback;
        pilot.tracker.rate_hz = self.control.tracker_rate_hz;
        self.planner.method.check_available()?;
        let mut planner = d.planner;
        planner.method = self.planner.method;
        planner.distance_horizon = self.planner.distance_horizon;
        planner.time_horizon = self.planner.time_horizon;
        let mut sim = d.sim;
        sim.physics_dt = self.sim.physics_dt;
        sim.motor_lag = self.sim.motor_lag;
        sim.drag = self.sim.drag;
        sim.ground = self.sim.ground;
        sim.max_tilt = self.sim.max_tilt;
        sim.crash_speed = self.sim.crash_speed;
        sim.wind.steady = Vector3::from(self.wind.steady);
        sim.wind.gust_std = self.wind.gust_std;
        sim.wind.gust_time_constant = self.wind.gust_time_constant;
        let ds = &self.detector;
        let detector = DetectorSettings {
            fov: ds.fov_deg.to_radians(),
            rate_hz: ds.rate_hz,
            recall: ds.recall,
            precision: ds.precision,
            position_noise: ds.position_noise,
            min_range: ds.min_range,
            merge_radius: ds.merge_radius,
            merge_sigmas: ds.merge_sigmas,
            confirmations: ds.confirmations,
        };
        let s = MissionSettings {
            seed: self.seed,
            field: Some(field),
            start: m.start.map(|p| Point3::new(p[0], p[1], 0.0)),
            end: m.end.map(|p| Point3::new(p[0], p[1], 0.0)),
            standoff: m.standoff,
            reach_tolerance: m.reach_tolerance,
            reach_speed: m.reach_speed,
            settle_time: m.settle_time,
            dwell: m.dwell,
            retries: m.retries,
            cruise_altitude: m.cruise_altitude,
            perception: m.perception,
            survey_altitude: m.survey_altitude,
            detector,
            pilot,
            planner,
            sim,
            max_time: m.max_time,
            log_rate_hz: self.log.rate_hz,
            record_timings: self.log.timings,
            estimate_noise: EstimateNoise {
                position: self.sim.estimate_noise[0],
                attitude: self.sim.estimate_noise[1],
                velocity: self.sim.estimate_noise[2],
                rate: self.sim.estimate_noise[3],
            },
            hold: match self.control.hold.as_str() {
                "zero" => Hold::Zero,
                "first" => Hold::First,
                other => bail!("control.hold: unknown hold `{other}`; use zero or first"),
            },
        };
        s.validate()?;
        Ok(s)
    }
}
