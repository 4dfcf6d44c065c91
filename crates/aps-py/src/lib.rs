//! # aps-py — Python bindings for APS
//!
//! The private native module `aps._aps` under the pip-installable `aps` Python package
//! (`python/aps`): numpy in and out, the GIL released around every solve and mission, every
//! Rust error mapped in one place (`Failure`) to the package's exception tree
//! (`aps.ApsError` and its subclasses, defined in `aps/_errors.py`), and no panic reaching
//! Python (one becomes `aps.InternalError`). The Python layer re-exports, validates shapes and
//! documents; keep the logic in the Rust crates and the bindings thin.
//!
//! It is not a default workspace member: plain `cargo build` and `cargo test` need no Python.
#![warn(missing_docs)]
// pyo3's macros expand to code clippy flags in user crates.
#![allow(clippy::useless_conversion)]

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

use nalgebra::Point3;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use aps::core::flowers::{FieldBounds, Flower, FlowerMap};
use aps::core::vehicle::VehicleParams;
use aps::plan::{Method, PathProblem, PlanError, PlanSettings};

/// Which exception of the package's tree an error becomes.
#[derive(Debug, Clone, Copy)]
enum Kind {
    /// Bad input: values, shapes, settings, files' contents (`aps.InvalidInputError`, also a
    /// `ValueError`).
    Invalid,
    /// A file could not be read or written (`aps.ApsIOError`, also an `OSError`).
    Io,
    /// A solver failed (`aps.SolverError`).
    Solver,
    /// A mission failed in flight (`aps.MissionError`).
    Mission,
    /// A bug: a Rust panic (`aps.InternalError`).
    Internal,
}

impl Kind {
    fn class(self) -> &'static str {
        match self {
            Kind::Invalid => "InvalidInputError",
            Kind::Io => "ApsIOError",
            Kind::Solver => "SolverError",
            Kind::Mission => "MissionError",
            Kind::Internal => "InternalError",
        }
    }
}

/// An error on its way to Python: which exception, and the Rust message intact.
#[derive(Debug)]
struct Failure {
    kind: Kind,
    message: String,
}

impl Failure {
    fn new(kind: Kind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }

    fn invalid(message: impl Into<String>) -> Self {
        Self::new(Kind::Invalid, message)
    }

    /// The Python exception (a class of `aps._errors`).
    fn into_py(self, py: Python<'_>) -> PyErr {
        match py
            .import("aps._errors")
            .and_then(|m| m.getattr(self.kind.class()))
        {
            Ok(class) => PyErr::from_type(
                class
                    .cast_into()
                    .unwrap_or_else(|e| e.into_inner().get_type()),
                self.message,
            ),
            Err(e) => e,
        }
    }
}

impl From<PlanError> for Failure {
    fn from(e: PlanError) -> Self {
        let kind = match e {
            PlanError::Backend(_) => Kind::Solver,
            _ => Kind::Invalid,
        };
        Self::new(kind, e.to_string())
    }
}

impl From<aps::core::MapError> for Failure {
    fn from(e: aps::core::MapError) -> Self {
        let kind = match &e {
            aps::core::MapError::Io { .. } => Kind::Io,
            _ => Kind::Invalid,
        };
        Self::new(kind, e.to_string())
    }
}

impl From<aps::core::VehicleError> for Failure {
    fn from(e: aps::core::VehicleError) -> Self {
        Self::invalid(e.to_string())
    }
}

impl From<aps::config::ConfigError> for Failure {
    fn from(e: aps::config::ConfigError) -> Self {
        let kind = match &e {
            aps::config::ConfigError::Read { .. } => Kind::Io,
            _ => Kind::Invalid,
        };
        Self::new(kind, e.to_string())
    }
}

impl From<aps::sim::mission::MissionError> for Failure {
    fn from(e: aps::sim::mission::MissionError) -> Self {
        use aps::sim::mission::MissionError as M;
        let kind = match &e {
            M::CannotLift { .. } | M::Setting { .. } | M::Map(_) => Kind::Invalid,
            _ => Kind::Mission,
        };
        Self::new(kind, e.to_string())
    }
}

impl From<serde_json::Error> for Failure {
    fn from(e: serde_json::Error) -> Self {
        Self::new(Kind::Internal, format!("encoding a result failed: {e}"))
    }
}

/// Runs `f` with the GIL released, a panic turned into a [`Failure`], the failure into the
/// package's exception.
fn guarded<T: Send>(py: Python<'_>, f: impl FnOnce() -> Result<T, Failure> + Send) -> PyResult<T> {
    let out = py.detach(|| catch_unwind(AssertUnwindSafe(f)));
    match out {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(e.into_py(py)),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".into());
            Err(Failure::new(
                Kind::Internal,
                format!("internal error (please report it): {what}"),
            )
            .into_py(py))
        }
    }
}

/// The rows of an `(N, 2)` or `(N, 3)` float64 array as points (z = 0 for 2 columns).
fn points_of(a: &PyReadonlyArray2<'_, f64>, what: &str) -> Result<Vec<Point3<f64>>, Failure> {
    let shape = a.shape();
    if shape[1] != 2 && shape[1] != 3 {
        return Err(Failure::invalid(format!(
            "{what} must have shape (N, 2) or (N, 3), got ({}, {})",
            shape[0], shape[1]
        )));
    }
    let v = a.as_array();
    Ok(v.rows()
        .into_iter()
        .map(|r| Point3::new(r[0], r[1], if r.len() == 3 { r[2] } else { 0.0 }))
        .collect())
}

/// A start or end of 2 or 3 coordinates; a 2-coordinate one is at height `z`.
fn point_of(p: &[f64], what: &str, z: f64) -> Result<Point3<f64>, Failure> {
    match *p {
        [x, y] => Ok(Point3::new(x, y, z)),
        [x, y, z] => Ok(Point3::new(x, y, z)),
        _ => Err(Failure::invalid(format!(
            "{what} must have 2 or 3 coordinates, got {}",
            p.len()
        ))),
    }
}

/// The result of [`plan`] before the Python layer wraps it.
type Planned<'py> = (
    Bound<'py, PyArray1<i64>>,
    f64,
    &'static str,
    Option<f64>,
    f64,
    u64,
    u64,
);

/// Plans the visiting order of `points` (see `aps.plan`).
#[pyfunction]
#[pyo3(signature = (points, start, end, method, seed, time_limit))]
fn plan<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    start: Option<Vec<f64>>,
    end: Option<Vec<f64>>,
    method: &str,
    seed: u64,
    time_limit: Option<f64>,
) -> PyResult<Planned<'py>> {
    let pts = points_of(&points, "points").map_err(|e| e.into_py(py))?;
    // (x, y) ends over 3-D points are at the flowers' default height, as in `aps plan`; over
    // 2-D points everything is in the plane.
    let z = if points.shape()[1] == 3 {
        aps::core::flowers::DEFAULT_FLOWER_HEIGHT
    } else {
        0.0
    };
    let method = method.to_string();
    let (order, r) = guarded(py, move || {
        let method = Method::from_name(&method)?;
        method.check_available()?;
        let time_limit = match time_limit {
            None => None,
            Some(t) if t.is_finite() && t > 0.0 && t <= aps::core::clock::MAX_SECONDS => {
                Some(std::time::Duration::from_secs_f64(t))
            }
            Some(t) => {
                return Err(Failure::invalid(format!(
                    "time_limit must be a positive number of seconds up to {:e}, got {t}",
                    aps::core::clock::MAX_SECONDS
                )));
            }
        };
        let end = end.as_deref().map(|e| point_of(e, "end", z)).transpose()?;
        // Without a start, the first point is the start and the order begins with it.
        let (start, rest, offset) = match start {
            Some(s) => (point_of(&s, "start", z)?, &pts[..], 0u32),
            None => {
                let Some(first) = pts.first() else {
                    return Err(Failure::invalid(
                        "points is empty and no start is given: nothing to plan",
                    ));
                };
                (*first, &pts[1..], 1u32)
            }
        };
        let ids: Vec<u32> = (0..rest.len() as u32).map(|i| i + offset).collect();
        let problem = PathProblem::from_points(start, rest, end)?.with_ids(ids)?;
        let r = aps::plan::solve(&problem, method, &PlanSettings { seed, time_limit })?;
        let mut order: Vec<i64> = Vec::with_capacity(r.ids.len() + 1);
        if offset == 1 {
            order.push(0);
        }
        order.extend(r.ids.iter().map(|&i| i64::from(i)));
        Ok((order, r))
    })?;
    Ok((
        order.into_pyarray(py),
        r.length,
        r.status.as_str(),
        r.lower_bound,
        r.stats.seconds,
        r.stats.iterations,
        r.stats.nodes,
    ))
}

fn to_array<'py>(py: Python<'py>, pts: &[Point3<f64>]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = pts.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let a = Array2::from_shape_vec((pts.len(), 3), flat)
        .map_err(|e| Failure::new(Kind::Internal, e.to_string()).into_py(py))?;
    Ok(a.into_pyarray(py))
}

/// A generated flower map as an `(N, 3)` array (see `aps.generate_map`).
#[pyfunction]
#[pyo3(signature = (n, seed, length, width, height, beds))]
fn generate_map<'py>(
    py: Python<'py>,
    n: usize,
    seed: u64,
    length: f64,
    width: f64,
    height: f64,
    beds: Option<usize>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let map = guarded(py, move || {
        let bounds = FieldBounds::new(length, width);
        bounds.validate()?;
        Ok(aps::config::generate_map(n, bounds, height, beds, seed)?)
    })?;
    to_array(py, &map.positions())
}

/// Ids `(N,)` and positions `(N, 3)`.
type IdsAndPoints<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray2<f64>>);

/// A map file's flowers: ids `(N,)` int64 and positions `(N, 3)` (see `aps.load_map`).
#[pyfunction]
fn load_map<'py>(py: Python<'py>, path: PathBuf) -> PyResult<IdsAndPoints<'py>> {
    let map = guarded(py, move || Ok(FlowerMap::read(&path)?))?;
    let ids: Vec<i64> = map.flowers().iter().map(|f| i64::from(f.id)).collect();
    Ok((ids.into_pyarray(py), to_array(py, &map.positions())?))
}

/// Writes flowers to a map file, CSV or GeoJSON by its extension (see `aps.save_map`).
#[pyfunction]
#[pyo3(signature = (path, points, ids))]
fn save_map(
    py: Python<'_>,
    path: PathBuf,
    points: PyReadonlyArray2<'_, f64>,
    ids: Option<Vec<u32>>,
) -> PyResult<()> {
    let pts = points_of(&points, "points").map_err(|e| e.into_py(py))?;
    guarded(py, move || {
        let ids = ids.unwrap_or_else(|| (0..pts.len() as u32).collect());
        if ids.len() != pts.len() {
            return Err(Failure::invalid(format!(
                "got {} ids for {} points",
                ids.len(),
                pts.len()
            )));
        }
        let flowers = ids
            .iter()
            .zip(&pts)
            .map(|(&id, &position)| Flower { id, position })
            .collect();
        FlowerMap::new(flowers)?.write(&path, None)?;
        Ok(())
    })
}

/// A vehicle's parameters, derived figures and loading notes, as JSON (see `aps.vehicle`).
#[pyfunction]
fn vehicle_json(py: Python<'_>, spec: String) -> PyResult<String> {
    guarded(py, move || {
        let (params, notes) = VehicleParams::load(&spec)?;
        let derived = params.derived()?;
        Ok(serde_json::to_string(&serde_json::json!({
            "params": params,
            "derived": derived,
            "notes": notes,
        }))?)
    })
}

/// Runs a mission in this process and returns its summary as JSON (see `aps.run_mission`).
#[pyfunction]
#[pyo3(signature = (config, origin, flowers, seed, wind, perception, vehicle, repeatable))]
#[allow(clippy::too_many_arguments)]
fn run_mission_json(
    py: Python<'_>,
    config: Option<String>,
    origin: String,
    flowers: Option<usize>,
    seed: Option<u64>,
    wind: Option<f64>,
    perception: Option<bool>,
    vehicle: Option<String>,
    repeatable: bool,
) -> PyResult<String> {
    guarded(py, move || {
        let mut cfg = match config {
            Some(text) => aps::config::MissionConfig::parse(&text, &origin)?,
            None => aps::config::MissionConfig::default(),
        };
        // The same overrides as `aps mission`'s options.
        if let Some(n) = flowers {
            if cfg.field.map.is_some() {
                return Err(Failure::invalid(
                    "flowers sets the generator's count; it cannot be used with a map file",
                ));
            }
            cfg.field.flowers = n;
        }
        if let Some(s) = seed {
            cfg.seed = s;
        }
        if let Some(w) = wind {
            if !w.is_finite() {
                return Err(Failure::invalid(format!(
                    "wind must be a finite speed in m/s, got {w}"
                )));
            }
            cfg.mission.sim.wind.steady = nalgebra::Vector3::new(0.0, w, 0.0);
            cfg.mission.sim.wind.gust_std = 0.3 * w.abs();
        }
        if let Some(p) = perception {
            cfg.mission.autopilot.perception = p;
        }
        if let Some(v) = vehicle {
            cfg.vehicle.spec = v;
        }
        if repeatable {
            cfg.log.timings = false;
        }
        let (params, _notes) = VehicleParams::load(&cfg.vehicle.spec)?;
        let (map, field) = cfg.flower_map()?;
        aps::sim::mission::check_map_in_field(&map, &field)?;
        let settings = cfg.settings(field)?;
        let summary = aps::sim::mission::fly_mission(
            &params,
            &map,
            &settings,
            &aps::core::clock::MonotonicClock::new(),
            None,
            &mut aps::sim::mission::NoObserver,
        )?;
        Ok(serde_json::to_string(&summary)?)
    })
}

/// A deliberate panic, for the tests of the panic mapping (`aps.InternalError`).
#[pyfunction]
fn _panic_for_tests(py: Python<'_>) -> PyResult<()> {
    guarded(py, || -> Result<(), Failure> {
        #[allow(clippy::panic)]
        {
            panic!("a deliberate panic")
        }
    })
}

/// The native module.
#[pymodule]
fn _aps(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    m.add_function(wrap_pyfunction!(generate_map, m)?)?;
    m.add_function(wrap_pyfunction!(load_map, m)?)?;
    m.add_function(wrap_pyfunction!(save_map, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle_json, m)?)?;
    m.add_function(wrap_pyfunction!(run_mission_json, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
