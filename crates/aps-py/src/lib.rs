//! # aps-py — Python bindings for APS
//!
//! The private native module `aps._aps` under the pip-installable `aps` Python package
//! (`python/aps`): numpy in and out, the GIL released around every solve and mission, every
//! Rust error mapped in one place (`Failure`) to the package's exception tree
//! (`aps.ApsError` and its subclasses, defined in `aps/_errors.py`), and no panic reaching
//! Python (one becomes `aps.InternalError`). The classes are exposed as they are (module
//! `aps`: their doc comments are the Python docstrings and doctests, `args` checks what they
//! take); the Python layer keeps re-exports, the functions' keyword defaults, campaigns,
//! `read_log` and the Gymnasium env. Keep the logic in the Rust crates and the bindings thin.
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

mod args;
mod env;
mod failure;
mod fleet;
mod logs;
mod mission;
mod online;
mod referee;
mod vision;
mod world;

pub(crate) use args::Spec;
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

/// The `ga` effort named `name`; an error for any other method.
fn effort_of(name: &str, method: Method) -> Result<aps_plan::Effort, Failure> {
    if method != Method::Ga {
        return Err(Failure::invalid(format!(
            "effort sets how hard the ga method searches; leave it out with method {:?}",
            method.name()
        )));
    }
    match name {
        "thorough" => Ok(aps_plan::Effort::Thorough),
        "quick" => Ok(aps_plan::Effort::Quick),
        other => Err(Failure::invalid(format!(
            "effort must be \"thorough\" or \"quick\", got {other:?}"
        ))),
    }
}

/// Plans the visiting order of `points` (see `aps.plan`).
#[pyfunction]
#[pyo3(signature = (points, start, end, method, seed, time_limit, effort))]
#[allow(clippy::too_many_arguments)]
fn plan<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    start: Option<Vec<f64>>,
    end: Option<Vec<f64>>,
    method: &str,
    seed: u64,
    time_limit: Option<f64>,
    effort: Option<String>,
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
        let effort = effort
            .as_deref()
            .map(|e| effort_of(e, method))
            .transpose()?;
        let end = end.as_deref().map(|e| point_of(e, "end", z)).transpose()?;
        // Without a start, the first point is the start and the order begins with it.
        let (start, rest, offset) = start_and_rest(&pts, start.as_deref(), z)?;
        let ids: Vec<u32> = (0..rest.len() as u32).map(|i| i + offset).collect();
        let problem = PathProblem::from_points(start, rest, end)?.with_ids(ids)?;
        let r = aps_plan::solve(
            &problem,
            method,
            &PlanSettings {
                seed,
                time_limit,
                effort,
            },
        )?;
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

/// A mission's configuration, checked vehicle, flower map and settings.
pub(crate) type Parts = (
    aps_sim::config::MissionConfig,
    aps_core::vehicle::Vehicle,
    FlowerMap,
    aps_sim::mission::MissionSettings,
);

/// The parts of a mission stepped from Python (its `spec` made repeatable: no wall-clock
/// timings): its configuration, checked vehicle, flower map and settings.
pub(crate) fn stepped_parts(spec: Spec) -> Result<Parts, Failure> {
    let cfg = spec.config()?;
    let (params, map, settings) = mission_parts(&cfg)?;
    let vehicle = aps_core::vehicle::Vehicle::new(params)?;
    Ok((cfg, vehicle, map, settings))
}

/// Flies a whole mission in the simulator and returns its summary (``summary.json``).
///
/// Args:
///     config: ``None`` (the default mission), a path to a mission TOML file, or a dict of
///         the same sections (``{"field": {"flowers": 20}, "seed": 3}``); every key left out
///         takes the default (``aps mission --print-config``).
///     flowers, seed, wind, perception, vehicle: the same overrides as ``aps mission``'s
///         options (``wind`` in m/s across the row; gusts scale with it; ``perception`` as
///         the file spells it: ``False``/``"off"``, ``True``/``"detections"`` or
///         ``"images"``, the onboard detector on rendered camera frames, about real time).
///     repeatable: record no wall-clock times, so that two runs give equal summaries.
///     drones: fly a fleet of this many drones (``aps mission --drones K``): the field in
///         strips, a pad each, one physics scene; with ``separation`` and ``margin`` (m, the
///         deconfliction rule), ``pad_spacing`` (m) and ``lose=(drone, t)`` (that drone's
///         autopilot stops answering at t s; the others take its part over).
///
/// Returns:
///     The summary: ``end``, ``pollinated``, ``path_length``, ``mission_time``, energy, …;
///     equal to ``aps mission``'s ``summary.json`` for the same configuration and seed. A
///     fleet's: ``drones`` (each drone's summary), ``drone_times``, ``makespan``,
///     ``pollinated`` (distinct flowers), ``duplicates``, ``collisions``,
///     ``separation_violations``, ``closest_approach``.
///
/// Raises:
///     InvalidInputError: a bad configuration or override (a fleet's setting without
///         ``drones``, a lost drone the fleet has not got, …).
///     ApsIOError: the configuration file cannot be read.
///
/// >>> import aps
/// >>> s = aps.run_mission(config={"field": {"flowers": 6}}, perception=False, drones=2,
/// ...                     repeatable=True)
/// >>> len(s["drones"]), s["pollinated"], s["duplicates"], s["collisions"]
/// (2, 6, 0, 0)
#[pyfunction]
#[pyo3(signature = (config=None, **overrides))]
fn run_mission<'py>(
    py: Python<'py>,
    config: args::Config<'_, 'py>,
    overrides: Option<args::Kwargs<'_, 'py>>,
) -> PyResult<Bound<'py, PyAny>> {
    let spec = Spec::given(config, overrides, args::Overrides::Mission)?;
    let fleet = spec.fleet;
    let summary = guarded(py, move || {
        let cfg = spec.config()?;
        let (params, map, settings) = mission_parts(&cfg)?;
        let clock = aps_core::clock::MonotonicClock::new();
        let mut none = aps_sim::mission::NoObserver;
        Ok(match fleet {
            None => mission::Summary::One(Box::new(aps_sim::mission::fly_mission(
                &params, &map, &settings, &clock, None, &mut none,
            )?)),
            Some(f) => mission::Summary::Fleet(Box::new(aps_sim::fleet::fly_fleet(
                &params, &map, &settings, &f, &clock, None, &mut none,
            )?)),
        })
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
    m.add_class::<world::World>()?;
    m.add_class::<PlanResult>()?;
    m.add_class::<fleet::FleetResult>()?;
    m.add_class::<HopResult>()?;
    m.add_class::<env::Envs>()?;
    m.add_class::<env::EnvSteps>()?;
    m.add_class::<env::EnvStep>()?;
    m.add_class::<mission::Mission>()?;
    m.add_class::<mission::Autopilot>()?;
    m.add_class::<mission::TickResult>()?;
    m.add_class::<mission::MissionResult>()?;
    m.add_class::<referee::Referee>()?;
    m.add_class::<online::RecedingHorizon>()?;
    m.add_class::<online::Mpc>()?;
    m.add_class::<online::Pilot>()?;
    m.add_class::<online::PilotStep>()?;
    m.add_class::<online::Next>()?;
    m.add_class::<online::MpcStep>()?;
    m.add_function(wrap_pyfunction!(logs::read_log_raw, m)?)?;
    m.add_function(wrap_pyfunction!(vision::read_ortho, m)?)?;
    m.add_function(wrap_pyfunction!(vision::detect_flowers, m)?)?;
    m.add_function(wrap_pyfunction!(vision::render_ortho, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add(
        "STEP_ARRAYS",
        pyo3::types::PyTuple::new(m.py(), mission::STEP_ARRAYS)?,
    )?;
    Ok(())
}
