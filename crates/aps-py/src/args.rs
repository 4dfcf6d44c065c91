//! What the Python classes take, checked at the boundary with the package's messages: a
//! mission's configuration argument with `aps mission`'s overrides ([`Spec`]), and array-likes
//! of a fixed shape (any sequence or numpy array of numbers, read as numpy's `asarray` reads
//! it).

use std::path::PathBuf;

use nalgebra::Point3;

use aps_core::model::State;
use numpy::{AllowTypeChange, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

use crate::{Failure, Kind};

/// A mission as a Python class's constructor describes it: its configuration (a file's text,
/// or a dict's sections, or neither: the defaults), where that came from, and `aps mission`'s
/// overrides.
pub(crate) struct Spec {
    config: Option<String>,
    table: Option<toml::Table>,
    origin: String,
    flowers: Option<usize>,
    seed: Option<u64>,
    wind: Option<f64>,
    perception: Option<aps_autopilot::Perception>,
    vehicle: Option<String>,
    repeatable: bool,
    /// A fleet (`drones=K` and its settings; `aps.Mission`, `aps.run_mission`).
    pub(crate) fleet: Option<aps_sim::fleet::FleetSettings>,
}

/// A class's configuration argument: `None`, a path to a mission TOML file, or a dict of its
/// sections.
pub(crate) type Config<'a, 'py> = Option<&'a Bound<'py, PyAny>>;
/// A class's keyword arguments: `aps mission`'s overrides ([`Overrides`] says which).
pub(crate) type Kwargs<'a, 'py> = &'a Bound<'py, PyDict>;

/// Which of `aps mission`'s overrides a class takes as keyword arguments.
#[derive(Clone, Copy)]
pub(crate) enum Overrides {
    /// `flowers`, `seed`, `wind`, `perception`, `vehicle` and `repeatable`, and a fleet's
    /// `drones`, `lose`, `separation`, `margin` and `pad_spacing` (`aps.Mission`,
    /// `aps.run_mission`).
    Mission,
    /// The same but `repeatable`: the parts stepped from Python record no wall-clock times.
    Stepped,
    /// `vehicle` only (`aps.Pilot`).
    Vehicle,
}

impl Overrides {
    /// Builds a class from the parts of the mission that `config` and `overrides` describe
    /// (made repeatable: [`crate::stepped_parts`]), `f` run with the GIL released.
    pub(crate) fn build<T: Send>(
        self,
        py: Python<'_>,
        config: Config<'_, '_>,
        overrides: Option<Kwargs<'_, '_>>,
        f: impl FnOnce(crate::Parts) -> Result<T, Failure> + Send,
    ) -> PyResult<T> {
        let spec = Spec::given(config, overrides, self)?;
        crate::guarded(py, move || f(crate::stepped_parts(spec)?))
    }

    fn names(self) -> &'static [&'static str] {
        match self {
            Overrides::Mission => &[
                "flowers",
                "seed",
                "wind",
                "perception",
                "vehicle",
                "repeatable",
                "drones",
                "lose",
                "separation",
                "margin",
                "pad_spacing",
            ],
            Overrides::Stepped => &["flowers", "seed", "wind", "perception", "vehicle"],
            Overrides::Vehicle => &["vehicle"],
        }
    }
}

/// `lose=`: `(drone, t)` or `{"drone": …, "at": …}`.
fn lose_of(v: &Bound<'_, PyAny>) -> Result<aps_sim::fleet::LoseDrone, Failure> {
    let should = "lose must be (drone, t): a drone's number and a mission time (s)";
    let l = if let Ok((drone, at)) = v.extract::<(usize, f64)>() {
        aps_sim::fleet::LoseDrone { drone, at }
    } else {
        pythonize::depythonize::<aps_sim::fleet::LoseDrone>(v)
            .map_err(|e| Failure::invalid(format!("{should}, got {v} ({e})")))?
    };
    Ok(l)
}

/// An override's value, or what it should have been.
fn value<'py, T: FromPyObjectOwned<'py>>(
    v: &Bound<'py, PyAny>,
    name: &str,
    should: &str,
) -> Result<T, Failure> {
    v.extract()
        .map_err(|_| Failure::invalid(format!("{name} must be {should}, got {v}")))
}

impl Spec {
    /// The configuration argument and the overrides given as keywords (`None` values: not
    /// given); a keyword the class does not take is a `TypeError`, as Python has it.
    pub(crate) fn given(
        config: Config<'_, '_>,
        overrides: Option<Kwargs<'_, '_>>,
        takes: Overrides,
    ) -> PyResult<Self> {
        let (mut flowers, mut seed, mut wind, mut perception, mut vehicle) =
            (None, None, None, None, None);
        let mut repeatable = !matches!(takes, Overrides::Mission);
        let mut fleet = aps_sim::fleet::FleetSettings::default();
        let mut drones: Option<usize> = None;
        let mut fleet_only = Vec::new();
        for (k, v) in overrides.into_iter().flat_map(|d| d.iter()) {
            let k: String = k.extract()?;
            if !takes.names().contains(&k.as_str()) {
                return Err(PyTypeError::new_err(format!(
                    "unexpected keyword argument `{k}`: the overrides taken here are {}",
                    takes.names().join(", ")
                )));
            }
            if v.is_none() {
                continue;
            }
            match k.as_str() {
                "flowers" => flowers = Some(value(&v, "flowers", "a whole number ≥ 0")?),
                "seed" => seed = Some(value(&v, "seed", "a whole number ≥ 0")?),
                "wind" => wind = Some(value(&v, "wind", "a number (m/s)")?),
                "vehicle" => vehicle = Some(value(&v, "vehicle", "a preset or a file's path")?),
                "repeatable" => repeatable = value(&v, "repeatable", "True or False")?,
                "drones" => drones = Some(value(&v, "drones", "a whole number from 1 to 64")?),
                "lose" => {
                    fleet_only.push("lose");
                    fleet.lose = Some(lose_of(&v)?);
                }
                "separation" | "margin" | "pad_spacing" => {
                    let x: f64 = value(&v, &k, "a distance (m)")?;
                    match k.as_str() {
                        "separation" => fleet.separation = x,
                        "margin" => fleet.margin = x,
                        _ => fleet.pad_spacing = x,
                    }
                    fleet_only.push(match k.as_str() {
                        "separation" => "separation",
                        "margin" => "margin",
                        _ => "pad_spacing",
                    });
                }
                _ => perception = Some(v),
            }
        }
        if let (None, Some(k)) = (drones, fleet_only.first()) {
            return Err(
                Failure::invalid(format!("{k} is a fleet's setting: give drones=K too")).into(),
            );
        }
        let mut spec = Self::new(
            config,
            flowers,
            seed,
            wind,
            perception.as_ref(),
            vehicle,
            repeatable,
        )?;
        spec.fleet = drones
            .map(|d| {
                fleet.drones = d;
                fleet.validate().map(|()| fleet)
            })
            .transpose()
            .map_err(Failure::from)?;
        Ok(spec)
    }

    /// The configuration argument (`None`, a path to a mission TOML file, or a dict of its
    /// sections) and the overrides, read and checked as far as they can be without the rest.
    pub(crate) fn new(
        config: Option<&Bound<'_, PyAny>>,
        flowers: Option<usize>,
        seed: Option<u64>,
        wind: Option<f64>,
        perception: Option<&Bound<'_, PyAny>>,
        vehicle: Option<String>,
        repeatable: bool,
    ) -> Result<Self, Failure> {
        let (text, table, origin) = match config {
            None => (None, None, "the configuration".to_string()),
            Some(c) if c.is_none() => (None, None, "the configuration".to_string()),
            Some(c) if c.is_instance_of::<PyDict>() => {
                let plain = plain(c).map_err(|e| Failure::invalid(format!("config: {e}")))?;
                let table = pythonize::depythonize::<toml::Table>(&plain).map_err(|e| {
                    Failure::invalid(format!(
                        "the configuration dict: {e} (values are numbers, strings, booleans, \
                         lists or dicts of sections, as in a mission file)"
                    ))
                })?;
                (None, Some(table), "the configuration dict".to_string())
            }
            Some(c) => {
                let path: PathBuf = c.extract().map_err(|_| {
                    Failure::invalid(format!(
                        "config must be None, a path to a mission TOML file or a dict of its \
                         sections, got {}",
                        type_name(c)
                    ))
                })?;
                let text = std::fs::read_to_string(&path).map_err(|e| {
                    Failure::new(
                        Kind::Io,
                        format!("cannot read the configuration {}: {e}", path.display()),
                    )
                })?;
                (Some(text), None, path.display().to_string())
            }
        };
        let perception = perception
            .filter(|p| !p.is_none())
            .map(|p| {
                pythonize::depythonize::<aps_autopilot::Perception>(p)
                    .map_err(|e| Failure::invalid(format!("perception: {e}")))
            })
            .transpose()?;
        Ok(Self {
            config: text,
            table,
            origin,
            flowers,
            seed,
            wind,
            perception,
            vehicle,
            repeatable,
            fleet: None,
        })
    }

    /// The configuration, checked, with the overrides laid over it exactly as `aps mission`
    /// lays its options over its file ([`aps_sim::config::Overrides`]).
    pub(crate) fn config(self) -> Result<aps_sim::config::MissionConfig, Failure> {
        let mut cfg = match (self.table, &self.config) {
            (Some(table), _) => aps_sim::config::MissionConfig::from_table(table, &self.origin)?,
            (None, Some(text)) => aps_sim::config::MissionConfig::parse(text, &self.origin)?,
            (None, None) => aps_sim::config::MissionConfig::default(),
        };
        aps_sim::config::Overrides {
            flowers: self.flowers,
            seed: self.seed,
            wind: self.wind,
            perception: self.perception,
            vehicle: self.vehicle,
            repeatable: self.repeatable,
            ..aps_sim::config::Overrides::default()
        }
        .apply(&mut cfg)?;
        Ok(cfg)
    }
}

/// `v` with numpy scalars and arrays as Python numbers and lists, and tuples as lists (what
/// serde reads as a TOML file's values).
fn plain<'py>(v: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let py = v.py();
    if let Ok(d) = v.cast::<PyDict>() {
        let out = PyDict::new(py);
        for (k, x) in d.iter() {
            out.set_item(k, plain(&x)?)?;
        }
        return Ok(out.into_any());
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let out = PyList::empty(py);
        for x in v.try_iter()? {
            out.append(plain(&x?)?)?;
        }
        return Ok(out.into_any());
    }
    if !v.is_instance_of::<PyString>() && v.hasattr("tolist")? {
        // A numpy scalar or array: its Python numbers (or nested lists of them).
        return plain(&v.call_method0("tolist")?);
    }
    Ok(v.clone())
}

/// A value's Python type name, for messages.
pub(crate) fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type()
        .name()
        .map_or_else(|_| "an unknown type".into(), |n| n.to_string())
}

/// A shape as numpy prints it: `(3,)`, `(2, 4)`.
fn shape_text(s: &[usize]) -> String {
    match s {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            s.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// An array-like as float64 values with its shape, or why it is not one.
fn numbers(v: &Bound<'_, PyAny>, what: &str) -> Result<(Vec<usize>, Vec<f64>), Failure> {
    let a: PyArrayLikeDyn<'_, f64, AllowTypeChange> = v.extract().map_err(|e| {
        Failure::invalid(format!(
            "{what} must be numbers (a sequence or a numpy array), got {}: {e}",
            type_name(v)
        ))
    })?;
    Ok((a.shape().to_vec(), a.as_array().iter().copied().collect()))
}

/// `N` finite numbers: an array-like of shape `(N,)`.
pub(crate) fn vector<const N: usize>(
    v: &Bound<'_, PyAny>,
    what: &str,
) -> Result<[f64; N], Failure> {
    let (shape, values) = numbers(v, what)?;
    let x: [f64; N] = values
        .try_into()
        .ok()
        .filter(|_| shape == [N])
        .ok_or_else(|| {
            Failure::invalid(format!(
                "{what} must have shape ({N},), got {}",
                shape_text(&shape)
            ))
        })?;
    finite(x, what)
}

/// Four motor forces (N), finite: an array-like of shape `(4,)`.
pub(crate) fn motors(v: &Bound<'_, PyAny>) -> Result<nalgebra::Vector4<f64>, Failure> {
    vector::<4>(v, "motors").map(nalgebra::Vector4::from)
}

/// [`motors`] if given (`None`: not given).
pub(crate) fn optional_motors(
    v: Option<&Bound<'_, PyAny>>,
) -> Result<Option<nalgebra::Vector4<f64>>, Failure> {
    v.filter(|m| !m.is_none()).map(motors).transpose()
}

fn finite<const N: usize>(x: [f64; N], what: &str) -> Result<[f64; N], Failure> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(x)
    } else {
        Err(Failure::invalid(format!(
            "{what} must be finite numbers, got {x:?}"
        )))
    }
}

/// A state `(12,)` (x, y, z, φ, θ, ψ, vx, vy, vz, p, q, r), finite; with `or_point`, a point
/// `(3,)` too, to stop at (zero velocity, level, no rates).
pub(crate) fn state(v: &Bound<'_, PyAny>, what: &str, or_point: bool) -> Result<State, Failure> {
    let (shape, values) = numbers(v, what)?;
    let mut x = [0.0; 12];
    match shape[..] {
        [12] => x.copy_from_slice(&values),
        [3] if or_point => x[..3].copy_from_slice(&values),
        _ => {
            return Err(Failure::invalid(format!(
                "{what} must have shape {}, got {}",
                if or_point { "(3,) or (12,)" } else { "(12,)" },
                shape_text(&shape)
            )));
        }
    }
    Ok(State::from_column_slice(&finite(x, what)?))
}

/// Rows of `W` numbers: an array-like of shape `(K, W)` (an empty sequence: no rows).
pub(crate) fn rows_of<const W: usize>(
    v: &Bound<'_, PyAny>,
    what: &str,
) -> Result<Vec<[f64; W]>, Failure> {
    let (shape, values) = numbers(v, what)?;
    match shape[..] {
        [0] => Ok(Vec::new()),
        [_, w] if w == W => Ok(values
            .chunks_exact(W)
            .map(|c| std::array::from_fn(|i| c[i]))
            .collect()),
        _ => Err(Failure::invalid(format!(
            "{what} must have shape (K, {W}), got {}",
            shape_text(&shape)
        ))),
    }
}

/// Points: an array-like of shape `(N, 2)` or `(N, 3)` (z = 0 for 2 columns; an empty
/// sequence: none).
pub(crate) fn points(v: &Bound<'_, PyAny>, what: &str) -> Result<Vec<Point3<f64>>, Failure> {
    let (shape, values) = numbers(v, what)?;
    match shape[..] {
        [0] => Ok(Vec::new()),
        [_, w @ (2 | 3)] => Ok(values
            .chunks_exact(w)
            .map(|c| Point3::new(c[0], c[1], if w == 3 { c[2] } else { 0.0 }))
            .collect()),
        _ => Err(Failure::invalid(format!(
            "{what} must have shape (N, 2) or (N, 3), got {}",
            shape_text(&shape)
        ))),
    }
}
