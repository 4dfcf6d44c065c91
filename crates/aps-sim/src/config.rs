//! The mission configuration file (`aps mission --config`, `--print-config`): the library's
//! [`MissionSettings`] (section `[mission]` and its subsections, one per settings type) plus the
//! seed, the field, the vehicle and the log.
//!
//! Every key is optional. A key left out takes the default mission's value, also inside a
//! section that is given (a `[mission.autopilot.pilot.qfcp]` with only `approach` keeps the
//! mission's motor bounds, not the bare solver's): the file is laid over the serialised
//! defaults before it is read. Unknown keys are errors.

use std::path::{Path, PathBuf};

use aps_autopilot::Perception;
use aps_control::qfcp::Approach;
use aps_plan::Method;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::mission::{MissionError, MissionSettings};
use aps_core::flowers::{BedsSpec, FieldBounds, FlowerMap};

/// A generated flower map of `count` flowers in `bounds` at `height`: uniform (the paper's
/// test), or strawberry-like with `beds` parallel beds (`aps field`, and `[field]` without a map).
pub fn generate_map(
    count: usize,
    bounds: FieldBounds,
    height: f64,
    beds: Option<usize>,
    seed: u64,
) -> Result<FlowerMap, aps_core::MapError> {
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
pub const EXAMPLE_CONFIG: &str = include_str!("../../../examples/mission.toml");

/// What can be wrong with a mission configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("cannot read the configuration {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a valid configuration.
    #[error(
        "{origin}: {message}\n(see `aps mission --print-config` for every key and its default)"
    )]
    Parse {
        /// The file, or where the text came from.
        origin: String,
        /// What is wrong (with its line when the TOML parser knows it).
        message: String,
    },
    /// The flower map file cannot be loaded.
    #[error("cannot load the flower map {path}: {source}")]
    Map {
        /// The file.
        path: PathBuf,
        /// Why.
        source: aps_core::MapError,
    },
    /// The flower map file has no flowers.
    #[error("the flower map {0} has no flowers")]
    EmptyMap(PathBuf),
    /// The generator settings are invalid.
    #[error("field: {0}")]
    Field(String),
    /// A generated map could not be made.
    #[error(transparent)]
    Generate(#[from] aps_core::MapError),
    /// The planner method is not available in this build.
    #[error(transparent)]
    Method(#[from] aps_plan::PlanError),
    /// A mission setting is out of range.
    #[error(transparent)]
    Mission(#[from] MissionError),
    /// An override ([`Overrides`]) cannot be laid over this configuration.
    #[error("{option}: {message}")]
    Override {
        /// The option (`aps mission --<option>`, the Python keyword of the same name).
        option: &'static str,
        /// What is wrong and what to do.
        message: String,
    },
}

/// `aps mission`'s options over a configuration file (the Python `Mission` and `run_mission`
/// keywords of the same names): each one that is set replaces what the file says. One
/// definition for the command line and the Python package.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// A flower map file instead of `[field] map` or the generator.
    pub map: Option<PathBuf>,
    /// The generator's flower count (not with a map file).
    pub flowers: Option<usize>,
    /// The seed of every random draw.
    pub seed: Option<u64>,
    /// A steady wind along +y (m/s), with gusts of 0.3 × its speed (one σ per axis).
    pub wind: Option<f64>,
    /// The autopilot's perception: off (the whole map known), the statistical camera's
    /// detections, or images (the onboard detector on the camera's frames). The file's
    /// spellings: `false`/`"off"`, `true`/`"detections"`, `"images"`.
    pub perception: Option<Perception>,
    /// The path planner inside the receding horizon.
    pub planner: Option<Method>,
    /// The flight-control approach (1: Problem 2, 2: Problem 5).
    pub approach: Option<Approach>,
    /// The vehicle: a preset, a .urdf or a .toml file.
    pub vehicle: Option<String>,
    /// No wall-clock timings in the outputs (bit-identical between runs).
    pub repeatable: bool,
}

pub use crate::wind::GUST_PER_WIND;

impl Overrides {
    /// Lays the overrides that are set over `config`.
    pub fn apply(&self, config: &mut MissionConfig) -> Result<(), ConfigError> {
        if let Some(m) = &self.map {
            config.field.map = Some(m.clone());
        }
        if let Some(n) = self.flowers {
            if config.field.map.is_some() {
                return Err(ConfigError::Override {
                    option: "flowers",
                    message: "sets the generator's count; it cannot be used with a map file \
                              (`map`, or `[field] map` in the configuration)"
                        .into(),
                });
            }
            config.field.flowers = n;
        }
        if let Some(s) = self.seed {
            config.seed = s;
        }
        if let Some(w) = self.wind {
            if !w.is_finite() {
                return Err(ConfigError::Override {
                    option: "wind",
                    message: format!("must be a finite speed in m/s, got {w}"),
                });
            }
            config.mission.sim.wind.steady = Vector3::new(0.0, w, 0.0);
            config.mission.sim.wind.gust_std = GUST_PER_WIND * w.abs();
        }
        if let Some(p) = self.perception {
            config.mission.autopilot.perception = p;
        }
        if let Some(m) = self.planner {
            config.mission.autopilot.planner.method = m;
        }
        if let Some(a) = self.approach {
            config.mission.autopilot.pilot.qfcp.approach = a;
        }
        if let Some(v) = &self.vehicle {
            config.vehicle.spec = v.clone();
        }
        if self.repeatable {
            config.log.timings = false;
        }
        Ok(())
    }
}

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
    /// Logging.
    pub log: LogSection,
    /// The mission: the library settings.
    pub mission: MissionSettings,
}

/// `[field]`
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct FieldSection {
    /// A flower map file (.csv, .geojson); when set, the generator settings are not used.
    #[serde(skip_serializing_if = "Option::is_none")]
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
            height: aps_core::flowers::DEFAULT_FLOWER_HEIGHT,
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
        let d = MissionSettings::default();
        Self {
            rate_hz: d.log_rate_hz,
            timings: d.record_timings,
            mcap: true,
        }
    }
}

/// Lays `over` onto `base`, table by table: keys of `over` replace or add to those of `base`.
fn overlay(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => overlay(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

impl MissionConfig {
    /// Reads a configuration file.
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Reads a configuration from TOML text (`origin` names it in errors).
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let bad = |message: String| ConfigError::Parse {
            origin: origin.to_string(),
            message,
        };
        // First as it is: syntax errors and unknown keys are reported with their line.
        toml::from_str::<MissionConfig>(text).map_err(|e| bad(e.to_string()))?;
        let over: toml::Table = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        Self::from_table(over, origin)
    }

    /// Reads a configuration from a table of its sections (the Python `config` dict; `origin`
    /// names it in errors), laid over the default mission as [`Self::parse`] lays a file.
    pub fn from_table(over: toml::Table, origin: &str) -> Result<Self, ConfigError> {
        let bad = |message: String| ConfigError::Parse {
            origin: origin.to_string(),
            message,
        };
        // As it is first: unknown keys and wrong types are named before the overlay.
        MissionConfig::deserialize(over.clone()).map_err(|e| bad(e.to_string()))?;
        // Then laid over the default mission, so that a key left out of a given section keeps
        // the mission's default rather than its type's.
        let mut base = toml::Table::try_from(MissionConfig::default())
            .map_err(|e| bad(format!("cannot serialise the defaults: {e}")))?;
        overlay(&mut base, over);
        MissionConfig::deserialize(base).map_err(|e| bad(e.to_string()))
    }

    /// The configuration as TOML (what `aps mission` writes next to its outputs).
    pub fn to_toml(&self) -> Result<String, ConfigError> {
        toml::to_string_pretty(self).map_err(|e| ConfigError::Parse {
            origin: "the configuration".into(),
            message: format!("cannot be written as TOML: {e}"),
        })
    }

    /// The flower map: the map file, or the generator.
    pub fn flower_map(&self) -> Result<(FlowerMap, FieldBounds), ConfigError> {
        let f = &self.field;
        let bounds = FieldBounds::new(f.length, f.width);
        if let Some(path) = &f.map {
            let map = FlowerMap::read(path).map_err(|source| ConfigError::Map {
                path: path.clone(),
                source,
            })?;
            if map.is_empty() {
                return Err(ConfigError::EmptyMap(path.clone()));
            }
            if self.mission.autopilot.perception.is_on() {
                // The drone surveys the configured field: where the flowers are is what it is
                // looking for, so the map (the simulated world) may not set the field.
                return Ok((map, bounds));
            }
            // A map known up front: its own extent, grown by a metre so that edge flowers are
            // inside, is onboard knowledge.
            let b = map.bounding_box();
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
            other => {
                return Err(ConfigError::Field(format!(
                    "unknown generator `{other}`; use uniform or beds"
                )));
            }
        };
        Ok((
            generate_map(f.flowers, bounds, f.height, beds, self.seed)?,
            bounds,
        ))
    }

    /// The library settings of the mission over `field`, checked.
    pub fn settings(&self, field: FieldBounds) -> Result<MissionSettings, ConfigError> {
        self.mission.autopilot.planner.method.check_available()?;
        let s = MissionSettings {
            seed: self.seed,
            field: Some(field),
            log_rate_hz: self.log.rate_hz,
            record_timings: self.log.timings,
            ..self.mission.clone()
        };
        s.validate()?;
        Ok(s)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Every key path of a TOML table, `a.b.c` style.
    fn keys(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
        for (k, v) in t {
            let path = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(t) => keys(t, &path, out),
                _ => out.push(path),
            }
        }
    }

    #[test]
    fn the_example_configuration_is_the_default_and_documents_every_key() {
        let example = MissionConfig::parse(EXAMPLE_CONFIG, "examples/mission.toml").unwrap();
        assert_eq!(example, MissionConfig::default());
        let mut documented = Vec::new();
        keys(
            &toml::from_str(EXAMPLE_CONFIG).unwrap(),
            "",
            &mut documented,
        );
        let mut all = Vec::new();
        keys(
            &toml::Table::try_from(MissionConfig::default()).unwrap(),
            "",
            &mut all,
        );
        let missing: Vec<&String> = all.iter().filter(|k| !documented.contains(k)).collect();
        assert!(
            missing.is_empty(),
            "not in examples/mission.toml: {missing:?}"
        );
    }

    #[test]
    fn a_key_left_out_of_a_given_section_keeps_the_missions_default() {
        let c = MissionConfig::parse(
            "[mission.autopilot.pilot.qfcp]\napproach = \"one\"\n[mission.sim]\ndrag = false\n",
            "test",
        )
        .unwrap();
        let d = MissionConfig::default();
        let q = &c.mission.autopilot.pilot.qfcp;
        assert_eq!(q.approach, aps_control::qfcp::Approach::One);
        // The mission's motor bounds (QfcpSettings' one default), not the paper's set-up's.
        assert_eq!(q.bounds, d.mission.autopilot.pilot.qfcp.bounds);
        assert_eq!(q.bounds, aps_control::qfcp::Bounds::Motor);
        // The mission's breeze, not the bare simulator's calm.
        assert!(!c.mission.sim.drag);
        assert_eq!(c.mission.sim.wind, d.mission.sim.wind);
        assert!(c.mission.sim.wind.steady.y > 0.0);
    }

    #[test]
    fn a_table_reads_as_its_toml_text_does() {
        let text = "seed = 3\n[mission.autopilot.pilot.qfcp]\napproach = \"one\"\n";
        let table: toml::Table = toml::from_str(text).unwrap();
        assert_eq!(
            MissionConfig::from_table(table, "dict").unwrap(),
            MissionConfig::parse(text, "text").unwrap()
        );
        let table: toml::Table = toml::from_str("[mission]\nmax_tme = 3.0\n").unwrap();
        let e = MissionConfig::from_table(table, "the dict")
            .unwrap_err()
            .to_string();
        assert!(e.contains("the dict") && e.contains("max_tme"), "{e}");
    }

    #[test]
    fn overrides_replace_what_the_file_says_and_refuse_what_cannot_be() {
        let mut c = MissionConfig::parse("seed = 4\n[field]\nflowers = 7\n", "t").unwrap();
        Overrides::default().apply(&mut c).unwrap();
        assert_eq!((c.seed, c.field.flowers), (4, 7));
        let o = Overrides {
            flowers: Some(12),
            seed: Some(9),
            wind: Some(-2.0),
            perception: Some(Perception::Off),
            planner: Some(Method::Exact),
            approach: Some(Approach::One),
            vehicle: Some("crazyflie".into()),
            repeatable: true,
            ..Overrides::default()
        };
        o.apply(&mut c).unwrap();
        assert_eq!((c.seed, c.field.flowers), (9, 12));
        assert_eq!(c.mission.sim.wind.steady, Vector3::new(0.0, -2.0, 0.0));
        assert!((c.mission.sim.wind.gust_std - 0.6).abs() < 1e-15);
        assert!(!c.mission.autopilot.perception.is_on() && !c.log.timings);
        assert_eq!(c.mission.autopilot.planner.method, Method::Exact);
        assert_eq!(c.mission.autopilot.pilot.qfcp.approach, Approach::One);
        assert_eq!(c.vehicle.spec, "crazyflie");
        let with_map = Overrides {
            map: Some("f.csv".into()),
            flowers: Some(3),
            ..Overrides::default()
        };
        let e = with_map.apply(&mut c).unwrap_err().to_string();
        assert!(e.starts_with("flowers:") && e.contains("map file"), "{e}");
        let gale = Overrides {
            wind: Some(f64::NAN),
            ..Overrides::default()
        };
        let e = gale
            .apply(&mut MissionConfig::default())
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("wind:") && e.contains("finite"), "{e}");
    }

    #[test]
    fn unknown_keys_and_bad_values_are_errors_with_their_line() {
        let e = MissionConfig::parse("[mission.autopilot]\nstandof = 0.3\n", "my.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("my.toml") && e.contains("standof"), "{e}");
        assert!(e.contains("line 2"), "{e}");
        // A hop's node count and duration are the pilot's, per hop: not keys of the file.
        for key in ["nodes = 12", "duration = 3.0"] {
            let text = format!("[mission.autopilot.pilot.qfcp]\n{key}\n");
            let e = MissionConfig::parse(&text, "t").unwrap_err().to_string();
            assert!(e.contains("unknown field") && e.contains(&key[..4]), "{e}");
        }
        let e = MissionConfig::parse("[mission.autopilot.planner.plan]\ntime_limit = -1\n", "t")
            .unwrap_err()
            .to_string();
        assert!(e.contains("duration"), "{e}");
        let c = MissionConfig::parse("[mission.autopilot]\ndwell = -1.0\n", "t").unwrap();
        let e = c
            .settings(FieldBounds::new(10.0, 5.0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("dwell"), "{e}");
    }
}
