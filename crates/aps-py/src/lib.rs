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

use std::path::PathBuf;

use nalgebra::Point3;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use aps_core::flowers::{FieldBounds, Flower, FlowerMap};
use aps_core::vehicle::VehicleParams;
use aps_plan::{Method, PathProblem, PlanSettings};

mod env;
mod failure;
mod fleet;
mod logs;
mod mission;
mod online;
mod referee;
mod vision;

pub(crate) use failure::{Failure, Kind, guarded, locked};

/// The rows of an `(N, 2)` or `(N, 3)` float64 array as points (z = 0 for 2 columns).
pub(crate) fn points_of(
    a: &PyReadonlyArray2<'_, f64>,
    what: &str,
) -> Result<Vec<Point3<f64>>, Failure> {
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
pub(crate) fn point_of(p: &[f64], what: &str, z: f64) -> Result<Point3<f64>, Failure> {
    match *p {
        [x, y] => Ok(Point3::new(x, y, z)),
        [x, y, z] => Ok(Point3::new(x, y, z)),
        _ => Err(Failure::invalid(format!(
            "{what} must have 2 or 3 coordinates, got {}",
            p.len()
        ))),
    }
}

/// A start point, the points to plan from it, and the offset of their indices among the
/// points given.
pub(crate) type StartAndRest<'a> = (Point3<f64>, &'a [Point3<f64>], u32);

/// The start and the points to plan: `start` if given (with the points' offset 0), else the
/// first point (and the rest, offset 1).
pub(crate) fn start_and_rest<'a>(
    pts: &'a [Point3<f64>],
    start: Option<&[f64]>,
    z: f64,
) -> Result<StartAndRest<'a>, Failure> {
    match start {
        Some(s) => Ok((point_of(s, "start", z)?, pts, 0)),
        None => match pts.split_first() {
            Some((first, rest)) => Ok((*first, rest, 1)),
            None => Err(Failure::invalid(
                "points is empty and no start is given: nothing to plan",
            )),
        },
    }
}

/// The result of [`plan`] before the Python layer wraps it.
/// A planned visiting order (see `aps.PlanResult`).
#[pyclass(module = "aps._aps", frozen)]
pub(crate) struct PlanResult {
    /// `(K,)` indices into the planned points in visiting order (with no start given, the
    /// first point is the start and `order[0] == 0`).
    #[pyo3(get)]
    order: Py<PyArray1<i64>>,
    /// The path's length (m), from the start to the end (or the last point).
    #[pyo3(get)]
    length: f64,
    /// `"optimal"` (proven), `"feasible"`, `"time_limit"` or `"node_limit"`.
    #[pyo3(get)]
    status: &'static str,
    /// The proven lower bound on the length (exact methods), else `None`.
    #[pyo3(get)]
    lower_bound: Option<f64>,
    /// The solver's wall time (s).
    #[pyo3(get)]
    seconds: f64,
    /// The solver's iterations (generations, subgradient steps).
    #[pyo3(get)]
    iterations: u64,
    /// Branch-and-bound nodes (exact methods).
    #[pyo3(get)]
    nodes: u64,
}

#[pymethods]
impl PlanResult {
    fn __repr__(&self) -> String {
        format!(
            "PlanResult(length={}, status={:?}, lower_bound={:?}, seconds={}, nodes={})",
            self.length, self.status, self.lower_bound, self.seconds, self.nodes
        )
    }
}

/// A solver time limit given in seconds, checked.
pub(crate) fn time_limit_of(t: Option<f64>) -> Result<Option<std::time::Duration>, Failure> {
    match t {
        None => Ok(None),
        Some(t) if t.is_finite() && t > 0.0 && t <= aps_core::clock::MAX_SECONDS => {
            Ok(Some(std::time::Duration::from_secs_f64(t)))
        }
        Some(t) => Err(Failure::invalid(format!(
            "time_limit must be a positive number of seconds up to {:e}, got {t}",
            aps_core::clock::MAX_SECONDS
        ))),
    }
}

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
) -> PyResult<PlanResult> {
    let pts = points_of(&points, "points").map_err(|e| e.into_py(py))?;
    // (x, y) ends over 3-D points are at the flowers' default height, as in `aps plan`; over
    // 2-D points everything is in the plane.
    let z = if points.shape()[1] == 3 {
        aps_core::flowers::DEFAULT_FLOWER_HEIGHT
    } else {
        0.0
    };
    let method = method.to_string();
    let (order, r) = guarded(py, move || {
        let method = Method::from_name(&method)?;
        method.check_available()?;
        let time_limit = time_limit_of(time_limit)?;
        let end = end.as_deref().map(|e| point_of(e, "end", z)).transpose()?;
        // Without a start, the first point is the start and the order begins with it.
        let (start, rest, offset) = start_and_rest(&pts, start.as_deref(), z)?;
        let ids: Vec<u32> = (0..rest.len() as u32).map(|i| i + offset).collect();
        let problem = PathProblem::from_points(start, rest, end)?.with_ids(ids)?;
        let r = aps_plan::solve(&problem, method, &PlanSettings { seed, time_limit })?;
        let mut order: Vec<i64> = Vec::with_capacity(r.ids.len() + 1);
        if offset == 1 {
            order.push(0);
        }
        order.extend(r.ids.iter().map(|&i| i64::from(i)));
        Ok((order, r))
    })?;
    Ok(PlanResult {
        order: order.into_pyarray(py).unbind(),
        length: r.length,
        status: r.status.as_str(),
        lower_bound: r.lower_bound,
        seconds: r.stats.seconds,
        iterations: r.stats.iterations,
        nodes: r.stats.nodes,
    })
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
        Ok(aps_sim::config::generate_map(
            n, bounds, height, beds, seed,
        )?)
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

/// A vehicle's parameters, derived figures and loading notes, a dict (see `aps.vehicle`).
#[pyfunction]
fn vehicle<'py>(py: Python<'py>, spec: String) -> PyResult<Bound<'py, PyAny>> {
    let v = guarded(py, move || {
        let (params, notes) = VehicleParams::load(&spec)?;
        let derived = params.derived()?;
        let control = aps_control::pilot::PilotSettings::default()
            .control_figures(&aps_core::vehicle::Vehicle::new(params.clone())?)?;
        Ok(serde_json::json!({
            "params": params,
            "derived": derived,
            "control": control,
            "notes": notes,
        }))
    })?;
    env::to_python(py, &v)
}

/// A mission as the Python layer describes it (one dict): the TOML text of its configuration
/// (`None`: the defaults), where that came from, and `aps mission`'s overrides.
#[derive(FromPyObject)]
pub(crate) struct Spec {
    #[pyo3(item)]
    config: Option<String>,
    /// The configuration as a dict of sections (instead of `config`'s text).
    /// (A dict that is not one is reported when the configuration is read, as an
    /// `InvalidInputError`, not as the extraction's `TypeError`.)
    #[pyo3(item, from_py_with = table_of)]
    table: Option<Result<toml::Table, String>>,
    #[pyo3(item)]
    origin: String,
    #[pyo3(item)]
    flowers: Option<usize>,
    #[pyo3(item)]
    seed: Option<u64>,
    #[pyo3(item)]
    wind: Option<f64>,
    /// `False`/`"off"`, `True`/`"detections"` or `"images"` (a bad one is reported when the
    /// configuration is read, as an `InvalidInputError`).
    #[pyo3(item, from_py_with = perception_of)]
    perception: Option<Result<aps_autopilot::Perception, String>>,
    #[pyo3(item)]
    vehicle: Option<String>,
    #[pyo3(item)]
    repeatable: bool,
}

impl Spec {
    /// The configuration, checked, with the overrides laid over it exactly as `aps mission`
    /// lays its options over its file ([`aps_sim::config::Overrides`]).
    pub(crate) fn config(mut self) -> Result<aps_sim::config::MissionConfig, Failure> {
        let mut cfg = match (self.table.take(), &self.config) {
            (Some(Ok(table)), _) => {
                aps_sim::config::MissionConfig::from_table(table, &self.origin)?
            }
            (Some(Err(message)), _) => return Err(Failure::invalid(message)),
            (None, Some(text)) => aps_sim::config::MissionConfig::parse(text, &self.origin)?,
            (None, None) => aps_sim::config::MissionConfig::default(),
        };
        let perception = self
            .perception
            .take()
            .transpose()
            .map_err(Failure::invalid)?;
        aps_sim::config::Overrides {
            flowers: self.flowers,
            seed: self.seed,
            wind: self.wind,
            perception,
            vehicle: self.vehicle,
            repeatable: self.repeatable,
            ..aps_sim::config::Overrides::default()
        }
        .apply(&mut cfg)?;
        Ok(cfg)
    }

    /// [`Self::config`] with no wall-clock timings (the parts stepped from Python).
    pub(crate) fn config_forcing_repeatable(
        self,
    ) -> Result<aps_sim::config::MissionConfig, Failure> {
        Self {
            repeatable: true,
            ..self
        }
        .config()
    }
}

/// A configuration dict (`None`: none) as a TOML table, through serde: numbers, strings,
/// booleans, lists and dicts, as a TOML file has them.
fn table_of(obj: &Bound<'_, PyAny>) -> PyResult<Option<Result<toml::Table, String>>> {
    if obj.is_none() {
        return Ok(None);
    }
    Ok(Some(pythonize::depythonize::<toml::Table>(obj).map_err(
        |e| {
            format!(
                "the configuration dict: {e} (values are numbers, strings, booleans, lists or \
             dicts of sections, as in a mission file)"
            )
        },
    )))
}

/// The `perception` override (`None`: none), with the spellings of the file.
fn perception_of(
    obj: &Bound<'_, PyAny>,
) -> PyResult<Option<Result<aps_autopilot::Perception, String>>> {
    if obj.is_none() {
        return Ok(None);
    }
    Ok(Some(
        pythonize::depythonize::<aps_autopilot::Perception>(obj)
            .map_err(|e| format!("perception: {e}")),
    ))
}

/// A configuration's vehicle, flower map and mission settings, checked as `aps mission` checks
/// them before take-off.
pub(crate) fn mission_parts(
    cfg: &aps_sim::config::MissionConfig,
) -> Result<(VehicleParams, FlowerMap, aps_sim::mission::MissionSettings), Failure> {
    let (params, _notes) = VehicleParams::load(&cfg.vehicle.spec)?;
    let (map, field) = cfg.flower_map()?;
    aps_sim::mission::check_map_in_field(&map, &field)?;
    let settings = cfg.settings(field)?;
    Ok((params, map, settings))
}

/// The parts of a mission stepped from Python (no wall-clock timings: repeatable): its
/// configuration, checked vehicle, flower map and settings.
pub(crate) fn stepped_parts(
    spec: Spec,
) -> Result<
    (
        aps_sim::config::MissionConfig,
        aps_core::vehicle::Vehicle,
        FlowerMap,
        aps_sim::mission::MissionSettings,
    ),
    Failure,
> {
    let cfg = spec.config_forcing_repeatable()?;
    let (params, map, settings) = mission_parts(&cfg)?;
    let vehicle = aps_core::vehicle::Vehicle::new(params)?;
    Ok((cfg, vehicle, map, settings))
}

/// Runs a mission in this process and returns its summary, a dict (see `aps.run_mission`).
#[pyfunction]
fn run_mission<'py>(py: Python<'py>, spec: Spec) -> PyResult<Bound<'py, PyAny>> {
    let summary = guarded(py, move || {
        let cfg = spec.config()?;
        let (params, map, settings) = mission_parts(&cfg)?;
        let summary = aps_sim::mission::fly_mission(
            &params,
            &map,
            &settings,
            &aps_core::clock::MonotonicClock::new(),
            None,
            &mut aps_sim::mission::NoObserver,
        )?;
        Ok(summary)
    })?;
    env::to_python(py, &summary)
}

/// One hop's trajectory and figures before the Python layer wraps them.
/// One hop's solved flight-control problem (see `aps.HopResult`).
#[pyclass(module = "aps._aps", frozen)]
pub(crate) struct HopResult {
    /// `(N,)` node times (s), from 0 to the hop's duration.
    #[pyo3(get)]
    times: Py<PyArray1<f64>>,
    /// `(N, 12)` states at the nodes: position (m), roll/pitch/yaw (rad), velocity (m/s),
    /// Euler-angle rates (rad/s).
    #[pyo3(get)]
    states: Py<PyArray2<f64>>,
    /// `(N, 4)` controls at the nodes: u1 (N), u2, u3 (N), u4 (N·m).
    #[pyo3(get)]
    controls: Py<PyArray2<f64>>,
    /// J = ∫ u1² dt (N²·s), the paper's energy.
    #[pyo3(get)]
    objective: f64,
    /// The solve's wall time (s).
    #[pyo3(get)]
    seconds: f64,
    /// The controls re-simulated through the nonlinear model: final position error (m),
    /// final velocity error (m/s), largest deviation (m); `None` if not run.
    #[pyo3(get)]
    resim_errors: Option<(f64, f64, f64)>,
}

#[pymethods]
impl HopResult {
    fn __repr__(&self) -> String {
        format!(
            "HopResult(objective={}, seconds={}, resim_errors={:?})",
            self.objective, self.seconds, self.resim_errors
        )
    }
}

/// Solves one hop's flight-control problem from rest at `start` to rest at `goal` (see
/// `aps.solve_hop`).
#[pyfunction]
#[pyo3(signature = (start, goal, duration, nodes, approach, vehicle, motor_bounds, refine))]
#[allow(clippy::too_many_arguments)]
fn solve_hop<'py>(
    py: Python<'py>,
    start: Vec<f64>,
    goal: Vec<f64>,
    duration: f64,
    nodes: usize,
    approach: u8,
    vehicle: String,
    motor_bounds: bool,
    refine: bool,
) -> PyResult<HopResult> {
    use aps_control::qfcp::{Approach, Bounds, QfcpSettings, QfcpStatus, rest_state};
    let (sol, times, states, controls) = guarded(py, move || {
        let p = |v: &[f64], what: &str| match *v {
            [x, y, z] => Ok([x, y, z]),
            _ => Err(Failure::invalid(format!(
                "{what} must be (x, y, z), got {} coordinates",
                v.len()
            ))),
        };
        let (a, b) = (p(&start, "start")?, p(&goal, "goal")?);
        let approach = match approach {
            1 => Approach::One,
            2 => Approach::Two,
            k => {
                return Err(Failure::invalid(format!(
                    "approach must be 1 or 2, got {k}"
                )));
            }
        };
        let (params, _) = VehicleParams::load(&vehicle)?;
        let settings = QfcpSettings {
            nodes,
            duration,
            approach,
            bounds: if motor_bounds {
                Bounds::Motor
            } else {
                Bounds::Paper
            },
            refine_iterations: if refine { 20 } else { 0 },
            ..QfcpSettings::paper()
        };
        let sol = aps_control::solve(&params, &rest_state(a), &rest_state(b), &settings)?;
        match sol.status {
            QfcpStatus::Solved => {}
            QfcpStatus::Infeasible => {
                return Err(Failure::new(
                    Kind::Infeasible,
                    format!(
                        "the hop has no solution: {}",
                        sol.reason.as_deref().unwrap_or("infeasible")
                    ),
                ));
            }
            QfcpStatus::SolverFailure => {
                return Err(Failure::new(
                    Kind::Solver,
                    format!(
                        "the solver failed: {}",
                        sol.reason.as_deref().unwrap_or("no reason given")
                    ),
                ));
            }
        }
        let Some(t) = &sol.trajectory else {
            return Err(Failure::new(
                Kind::Internal,
                "a solved hop without a trajectory",
            ));
        };
        let times = t.times().to_vec();
        let states: Vec<f64> = t.states().iter().flat_map(|x| x.iter().copied()).collect();
        let controls: Vec<f64> = t
            .controls()
            .iter()
            .flat_map(|u| u.iter().copied())
            .collect();
        Ok((sol, times, states, controls))
    })?;
    let n = times.len();
    let internal =
        |e: numpy::ndarray::ShapeError| Failure::new(Kind::Internal, e.to_string()).into_py(py);
    let states = Array2::from_shape_vec((n, 12), states).map_err(internal)?;
    let controls = Array2::from_shape_vec((n, 4), controls).map_err(internal)?;
    Ok(HopResult {
        times: times.into_pyarray(py).unbind(),
        states: states.into_pyarray(py).unbind(),
        controls: controls.into_pyarray(py).unbind(),
        objective: sol.objective,
        seconds: sol.seconds,
        resim_errors: sol.validation.map(|v| {
            (
                v.final_position_error,
                v.final_velocity_error,
                v.max_deviation,
            )
        }),
    })
}

/// The simulated world of a mission, stepped from Python (see `aps.World`): the vehicle's
/// physics, wind, ground, detector and estimate noise, driven by motor forces.
#[pyclass(module = "aps._aps")]
pub(crate) struct World {
    inner: std::sync::Mutex<aps_sim::world::World>,
    /// One step's duration (s): the pilot period.
    #[pyo3(get)]
    period: f64,
    /// Largest force of one motor (N).
    #[pyo3(get)]
    f_max: f64,
    /// The take-off point (m).
    #[pyo3(get)]
    start: [f64; 3],
}

impl World {
    fn with<T: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut aps_sim::world::World) -> Result<T, Failure> + Send,
    ) -> PyResult<T> {
        locked(py, &self.inner, f)
    }
}

fn vec_array<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    v.to_vec().into_pyarray(py)
}

#[pymethods]
impl World {
    #[new]
    fn new(py: Python<'_>, spec: Spec) -> PyResult<Self> {
        guarded(py, move || {
            let (_, vehicle, map, settings) = crate::stepped_parts(spec)?;
            let period = settings.autopilot.pilot.tracker.period();
            let (world, area, _) = aps_sim::mission::world_of(&vehicle, &map, &settings, period)?;
            Ok(World {
                inner: std::sync::Mutex::new(world),
                period,
                f_max: vehicle.f_max,
                start: [area.start.x, area.start.y, area.start.z],
            })
        })
    }

    /// Mission time (s).
    #[getter]
    fn time(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |w| Ok(w.time()))
    }

    /// The true state `(12,)`.
    fn truth<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.with(py, |w| Ok(w.truth(0)))?;
        Ok(vec_array(py, x.as_slice()))
    }

    /// The state estimate `(12,)` (the truth plus the configured noise; draws from the noise).
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.with(py, |w| Ok(w.estimate(0)))?;
        Ok(vec_array(py, x.as_slice()))
    }

    /// The camera frame taken at the last step, as `(K, 4)` rows (detection id, offset x, y,
    /// z from the camera in m), or `None` when no frame was taken.
    fn detections<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let rows = self.with(py, |w| {
            Ok(w.frame(0).map(|d| {
                d.iter()
                    .flat_map(|d| [d.id as f64, d.offset.x, d.offset.y, d.offset.z])
                    .collect::<Vec<f64>>()
            }))
        })?;
        rows.map(|r| {
            let n = r.len() / 4;
            Array2::from_shape_vec((n, 4), r)
                .map(|a| a.into_pyarray(py))
                .map_err(|e| Failure::new(Kind::Internal, e.to_string()).into_py(py))
        })
        .transpose()
    }

    /// Applies motor forces `(4,)` (N, clamped by the motors to [0, F_max]) for one period.
    fn step(&self, py: Python<'_>, motors: Vec<f64>) -> PyResult<()> {
        let [a, b, c, d] = motors[..] else {
            return Err(Failure::invalid(format!(
                "motors must be 4 forces (N), got {}",
                motors.len()
            ))
            .into_py(py));
        };
        if motors.iter().any(|f| !f.is_finite()) {
            return Err(Failure::invalid("motor forces must be finite").into_py(py));
        }
        self.with(py, move |w| {
            w.step(&[nalgebra::Vector4::new(a, b, c, d)])
                .map_err(|e| Failure::new(Kind::Mission, e.to_string()))
        })
    }

    /// Lets the vehicle come to rest with the motors off for `seconds` (after landing).
    fn rest(&self, py: Python<'_>, seconds: f64) -> PyResult<()> {
        if !(seconds.is_finite() && (0.0..=60.0).contains(&seconds)) {
            return Err(
                Failure::invalid(format!("seconds must be from 0 to 60, got {seconds}"))
                    .into_py(py),
            );
        }
        self.with(py, move |w| {
            w.rest(seconds)
                .map_err(|e| Failure::new(Kind::Mission, e.to_string()))
        })
    }

    /// Why the vehicle crashed, or `None`.
    #[getter]
    fn crashed(&self, py: Python<'_>) -> PyResult<Option<String>> {
        self.with(py, |w| Ok(w.crash(0).map(|c| format!("{c:?}"))))
    }

    /// The motor forces produced now `(4,)` (N; they lag the commands).
    fn motor_forces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let f = self.with(py, |w| Ok(w.motor_forces(0)))?;
        Ok(vec_array(py, f.as_slice()))
    }

    /// The energy so far: (∫u1² dt in N²·s, the motors' ∫Σf dt in N·s).
    #[getter]
    fn energy(&self, py: Python<'_>) -> PyResult<(f64, f64)> {
        self.with(py, |w| Ok(w.energy(0)))
    }

    /// Distance flown (m).
    #[getter]
    fn path_length(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |w| Ok(w.path_length(0)))
    }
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
    m.add_function(wrap_pyfunction!(fleet::plan_fleet, m)?)?;
    m.add_function(wrap_pyfunction!(generate_map, m)?)?;
    m.add_function(wrap_pyfunction!(load_map, m)?)?;
    m.add_function(wrap_pyfunction!(save_map, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle, m)?)?;
    m.add_function(wrap_pyfunction!(run_mission, m)?)?;
    m.add_function(wrap_pyfunction!(solve_hop, m)?)?;
    m.add_class::<World>()?;
    m.add_class::<PlanResult>()?;
    m.add_class::<fleet::FleetResult>()?;
    m.add_class::<HopResult>()?;
    m.add_class::<env::Envs>()?;
    m.add_class::<env::EnvSteps>()?;
    m.add_class::<env::EnvStep>()?;
    m.add_class::<mission::Mission>()?;
    m.add_class::<mission::Autopilot>()?;
    m.add_class::<mission::TickResult>()?;
    m.add_class::<referee::Referee>()?;
    m.add_class::<online::RecedingHorizon>()?;
    m.add_class::<online::Mpc>()?;
    m.add_class::<online::Pilot>()?;
    m.add_function(wrap_pyfunction!(logs::read_log_raw, m)?)?;
    m.add_function(wrap_pyfunction!(vision::read_ortho, m)?)?;
    m.add_function(wrap_pyfunction!(vision::detect_flowers, m)?)?;
    m.add_function(wrap_pyfunction!(vision::render_ortho, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
