//! The autopilot's settings: the mission logic's ([`AutopilotSettings`]), the recovery of a
//! failing hop ([`RecoverySettings`]) and the closer look ([`LookSettings`]).

use super::*;

/// How the autopilot perceives the flowers (`perception` in the mission file: `true`,
/// `"detections"`, `"images"` or `false`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Perception {
    /// The whole map is known up front (`false`).
    Off,
    /// The camera hands over detections (`true` or `"detections"`): the statistical model.
    #[default]
    Detections,
    /// The camera hands over images and the onboard detector finds the flowers (`"images"`).
    Images,
}

impl Perception {
    /// Every mode.
    pub const ALL: [Perception; 3] = [Perception::Off, Perception::Detections, Perception::Images];

    /// Whether flowers are discovered in flight (not [`Perception::Off`]).
    pub fn is_on(self) -> bool {
        self != Perception::Off
    }

    /// The mode of a name ([`Self::name`]), if it is one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Its name in a mission file.
    pub fn name(self) -> &'static str {
        match self {
            Perception::Off => "off",
            Perception::Detections => "detections",
            Perception::Images => "images",
        }
    }
}

impl From<bool> for Perception {
    fn from(on: bool) -> Self {
        if on {
            Perception::Detections
        } else {
            Perception::Off
        }
    }
}

impl serde::Serialize for Perception {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Perception::Off => s.serialize_bool(false),
            Perception::Detections => s.serialize_bool(true),
            Perception::Images => s.serialize_str("images"),
        }
    }
}

impl<'de> serde::Deserialize<'de> for Perception {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Perception;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(r#"true, false, "detections", "images" or "off""#)
            }
            fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<Perception, E> {
                Ok(v.into())
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Perception, E> {
                Perception::from_name(v)
                    .ok_or_else(|| E::invalid_value(serde::de::Unexpected::Str(v), &self))
            }
        }
        d.deserialize_any(V)
    }
}

/// The onboard detector of `perception = "images"` ([`aps_vision`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VisionSettings {
    /// `"classical"`, `"model"` (the shipped flowernet) or the path of an ONNX model (with its
    /// `.toml` beside it). Default `"classical"`.
    pub detector: String,
    /// The finest ground sampling distance handed to the detector (m per pixel): a finer frame
    /// (from low down) is binned to it. Default 0.0025.
    pub target_gsd: f64,
}

impl Default for VisionSettings {
    fn default() -> Self {
        Self {
            detector: "classical".into(),
            target_gsd: 0.0025,
        }
    }
}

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
    /// Discover flowers in flight with the camera: `true` (or `"detections"`: the camera hands
    /// over detections, the statistical model), `"images"` (it hands over its images and the
    /// onboard detector, [`Self::vision`], finds the flowers in them) or `false` (the whole map
    /// is known). Default true.
    pub perception: Perception,
    /// The onboard detector of `perception = "images"`.
    pub vision: VisionSettings,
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
    /// The battery: its capacity, the reserve it returns to swap at, the swap's time. Off by
    /// default (no capacity: an endless battery).
    pub battery: BatterySettings,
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
            perception: Perception::Detections,
            vision: VisionSettings::default(),
            survey_altitude: None,
            max_candidates: 4096,
            revisit_radius: 0.04,
            recovery: RecoverySettings::default(),
            closer_look: LookSettings::default(),
            battery: BatterySettings::default(),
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
        if !(self.vision.target_gsd.is_finite()
            && (0.0005..=0.05).contains(&self.vision.target_gsd))
        {
            return bad(
                "vision.target_gsd",
                format!(
                    "must be 0.0005–0.05 m per pixel, got {}",
                    self.vision.target_gsd
                ),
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
        self.battery.validate()?;
        self.pilot.validate()?;
        self.planner.validate()?;
        Ok(())
    }
}

/// The battery (`aps_core::vehicle::power`: the power drawn for the rotors' thrust). With a
/// capacity, the world drains it by the power its motors draw and tells the autopilot its state
/// of charge with each estimate; between hops, the autopilot flies home (its take-off point, a
/// fleet drone's pad) and lands when the charge left is down to the reserve plus what the
/// flight home takes (PX4's `BAT_CRIT_THR` return, with the way home priced in), waits there
/// for the swap, and goes on where it stopped once the new battery is in.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BatterySettings {
    /// Usable energy of a full battery (Wh). `None` (the default): no battery model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub capacity_wh: Option<f64>,
    /// The state of charge (0–1) kept in reserve on landing for the swap. Default 0.15 (PX4's
    /// `BAT_LOW_THR`; its `BAT_CRIT_THR`, 0.07, is where PX4 returns without pricing the way
    /// home).
    pub reserve: f64,
    /// How long a swap takes on the ground (s; the world's ground crew). Default 60.
    pub swap_time: f64,
}

impl Default for BatterySettings {
    fn default() -> Self {
        Self {
            capacity_wh: None,
            reserve: 0.15,
            swap_time: 60.0,
        }
    }
}

impl BatterySettings {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), AutopilotError> {
        let bad = |setting: &'static str, message: String| {
            Err(AutopilotError::Setting { setting, message })
        };
        if let Some(c) = self.capacity_wh
            && !(c.is_finite() && c > 0.0 && c <= 1e6)
        {
            return bad(
                "battery.capacity_wh",
                format!("must be a positive energy up to 1e6 Wh, got {c}"),
            );
        }
        if !(self.reserve.is_finite() && (0.0..0.9).contains(&self.reserve)) {
            return bad(
                "battery.reserve",
                format!(
                    "must be a state of charge in [0, 0.9), got {}",
                    self.reserve
                ),
            );
        }
        if !(self.swap_time.is_finite() && (0.0..=MAX_SECONDS).contains(&self.swap_time)) {
            return bad(
                "battery.swap_time",
                format!("must be ≥ 0 s, got {}", self.swap_time),
            );
        }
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
