//! The settings of a mission ([`MissionSettings`], one settings type per part, composed) and
//! the errors that stop a mission before take-off ([`MissionError`]).

use aps_autopilot::AutopilotSettings;
use aps_core::camera::DetectorSettings;
use aps_core::clock::MAX_SECONDS;
use aps_core::flowers::FieldBounds;
use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::vehicle::SimSettings;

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
    /// The camera's images, as the world draws them for `autopilot.perception = "images"`.
    /// `None` (the default): [`ImagesSettings::default`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub images: Option<ImagesSettings>,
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

/// The camera's images (`autopilot.perception = "images"`): the world draws the field's scene
/// (`crate::ortho`) from the camera's true position, with the true camera's field of view and
/// lowest range (`detector.fov`, `detector.min_range`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImagesSettings {
    /// Side of a square frame (px). Default 3000 (3.8 mm/px from 5.7 m at 90°).
    pub pixels: usize,
    /// Frames per second. Default 2.
    pub rate_hz: f64,
    /// The scene and the camera's optics: mulch, sun, hidden and covered flowers,
    /// distractors, white balance, vignetting, blur, sensor noise, JPEG (`gsd` and
    /// `footprint` are the orthoimage's and unused here; the seed is the mission's).
    pub scene: crate::ortho::OrthoSettings,
}

impl Default for ImagesSettings {
    fn default() -> Self {
        Self {
            pixels: 3000,
            rate_hz: 2.0,
            scene: crate::ortho::OrthoSettings::default(),
        }
    }
}

impl ImagesSettings {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 100.0) {
            return Err(SimError::Setting {
                setting: "images.rate_hz",
                message: format!(
                    "must be in (0, 100] frames per second, got {}",
                    self.rate_hz
                ),
            });
        }
        self.scene.validate()?;
        crate::ortho::CameraSettings {
            pixels: self.pixels,
            ..crate::ortho::CameraSettings::default()
        }
        .validate()?;
        Ok(())
    }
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
        Self {
            seed: 0,
            field: None,
            start: None,
            end: None,
            max_time: 3600.0,
            autopilot: AutopilotSettings::default(),
            detector: DetectorSettings::default(),
            camera_belief: None,
            images: None,
            sim: SimSettings::default(),
            hold: Hold::Zero,
            estimate_noise: EstimateNoise::default(),
            check_envelope: true,
            log_rate_hz: 50.0,
            record_timings: true,
        }
    }
}

impl MissionSettings {
    /// The default mission over `field` with `seed` (the rest of the settings default).
    pub fn for_field(field: FieldBounds, seed: u64) -> Self {
        Self {
            seed,
            field: Some(field),
            ..Self::default()
        }
    }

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
        if let Some(i) = &self.images {
            i.validate()?;
        }
        Ok(())
    }

    /// The camera's images: [`Self::images`] or the defaults.
    pub fn images_or_default(&self) -> ImagesSettings {
        self.images.clone().unwrap_or_default()
    }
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
