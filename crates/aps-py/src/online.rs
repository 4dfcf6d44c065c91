//! The planner and the controller that run in flight, as Python classes: `aps.RecedingHorizon`
//! (the receding-horizon path planner) and `aps.Mpc` (the shrinking-horizon flight MPC of one
//! hop).

use std::sync::Mutex;

use nalgebra::Point3;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use aps_control::mpc::{FlightMpc, MpcAction, MpcSettings};
use aps_control::qfcp::{Approach, Bounds, QfcpSettings};
use aps_core::clock::MonotonicClock;
use aps_core::flowers::Flower;
use aps_core::model::State;
use aps_plan::horizon::{HorizonSettings, Next};
use aps_plan::{Method, PlanSettings};

use crate::{Failure, guarded, locked, points_of, time_limit_of};

fn position_of(p: &[f64], what: &str) -> Result<Point3<f64>, Failure> {
    match *p {
        [x, y, z] if p.iter().all(|v| v.is_finite()) => Ok(Point3::new(x, y, z)),
        _ => Err(Failure::invalid(format!(
            "{what} must be 3 finite coordinates (x, y, z in m), got {p:?}"
        ))),
    }
}

/// What to do next: kind, waypoint id (or -1), target, whether it replanned.
type Decision<'py> = (String, i64, Option<Bound<'py, PyArray1<f64>>>, bool);

/// The receding-horizon planner (see `aps.RecedingHorizon`).
#[pyclass(module = "aps._aps")]
pub(crate) struct RecedingHorizon {
    inner: Mutex<aps_plan::horizon::RecedingHorizon>,
    clock: MonotonicClock,
}

#[pymethods]
impl RecedingHorizon {
    #[new]
    #[pyo3(signature = (row_end, distance_horizon, time_horizon, method, seed, time_limit))]
    fn new(
        py: Python<'_>,
        row_end: f64,
        distance_horizon: f64,
        time_horizon: f64,
        method: String,
        seed: u64,
        time_limit: Option<f64>,
    ) -> PyResult<Self> {
        guarded(py, move || {
            let method = Method::from_name(&method)?;
            method.check_available()?;
            let settings = HorizonSettings {
                distance_horizon,
                time_horizon,
                method,
                plan: PlanSettings {
                    seed,
                    time_limit: time_limit_of(time_limit)?,
                },
                row_end,
            };
            let inner = aps_plan::horizon::RecedingHorizon::new(settings, &[])?;
            Ok(Self {
                inner: Mutex::new(inner),
                clock: MonotonicClock::new(),
            })
        })
    }

    /// Adds (or moves) waypoints: `(N, 3)` positions with ids `(N,)`.
    fn add(
        &self,
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        ids: Vec<u32>,
    ) -> PyResult<()> {
        let pts = points_of(&points, "points").map_err(|e| e.into_py(py))?;
        if pts.len() != ids.len() {
            return Err(Failure::invalid(format!(
                "ids must give one id per point: {} points, {} ids",
                pts.len(),
                ids.len()
            ))
            .into_py(py));
        }
        let flowers: Vec<Flower> = pts
            .iter()
            .zip(&ids)
            .map(|(p, &id)| Flower { id, position: *p })
            .collect();
        locked(py, &self.inner, move |h| Ok(h.add(&flowers)?))
    }

    /// Removes waypoints by id (unknown ids are ignored).
    fn remove(&self, py: Python<'_>, ids: Vec<u32>) -> PyResult<()> {
        locked(py, &self.inner, move |h| {
            h.remove(&ids);
            Ok(())
        })
    }

    /// Marks a waypoint visited; false for an unknown id.
    fn mark_visited(&self, py: Python<'_>, id: u32) -> PyResult<bool> {
        locked(py, &self.inner, move |h| Ok(h.mark_visited(id)))
    }

    /// Replans if due and says what to do next from `position` at mission time `time`:
    /// (kind, id or -1, target (3,) or None, replanned).
    fn next<'py>(&self, py: Python<'py>, position: Vec<f64>, time: f64) -> PyResult<Decision<'py>> {
        let clock = self.clock;
        let (kind, id, target, replanned) = locked(py, &self.inner, move |h| {
            let p = position_of(&position, "position")?;
            if !time.is_finite() {
                return Err(Failure::invalid(format!("time must be finite, got {time}")));
            }
            let (next, replanned) = h.decide(p, time, &clock)?;
            Ok(match next {
                Next::Waypoint { id, position } => (
                    "waypoint",
                    i64::from(id),
                    Some(vec![position.x, position.y, position.z]),
                    replanned,
                ),
                Next::Transit(p) => ("transit", -1, Some(vec![p.x, p.y, p.z]), replanned),
                Next::Done => ("done", -1, None, replanned),
            })
        })?;
        Ok((
            kind.to_string(),
            id,
            target.map(|t| t.into_pyarray(py)),
            replanned,
        ))
    }

    /// The current plan: waypoint ids in visiting order.
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let ids = locked(py, &self.inner, |h| {
            Ok(h.plan().iter().map(|&i| i64::from(i)).collect::<Vec<i64>>())
        })?;
        Ok(ids.into_pyarray(py))
    }

    /// (known, visited) counts.
    fn counts(&self, py: Python<'_>) -> PyResult<(usize, usize)> {
        locked(py, &self.inner, |h| Ok(h.counts()))
    }

    /// (replans, total solve s, largest solve s, largest window).
    fn stats(&self, py: Python<'_>) -> PyResult<(u64, f64, f64, usize)> {
        locked(py, &self.inner, |h| {
            let s = h.stats();
            Ok((
                s.replans,
                s.solve_seconds,
                s.max_solve_seconds,
                s.max_window,
            ))
        })
    }
}

struct MpcState {
    mpc: FlightMpc,
    /// The last node re-solved at in this hop (`None`: none yet).
    solved: Option<usize>,
    buf: Vec<(f64, aps_core::model::Control)>,
}

/// The shrinking-horizon flight MPC of one hop (see `aps.Mpc`).
#[pyclass(module = "aps._aps")]
pub(crate) struct Mpc {
    inner: Mutex<MpcState>,
    clock: MonotonicClock,
    dt: f64,
    steps_per_solve: usize,
    nodes: usize,
}

/// One step's answer: control `(4,)`, reference `(12,)`, what the solve did (if it re-solved).
type MpcStep<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Option<String>,
);

fn action_name(a: MpcAction) -> &'static str {
    match a {
        MpcAction::Solved => "solved",
        MpcAction::KeptPlan => "kept_plan",
        MpcAction::SolveFailedKeptPlan => "solve_failed_kept_plan",
        MpcAction::Hover => "hover",
        MpcAction::NonFiniteDiscarded => "non_finite_discarded",
    }
}

fn state_of(x: &[f64], what: &str) -> Result<State, Failure> {
    if x.len() != 12 || x.iter().any(|v| !v.is_finite()) {
        return Err(Failure::invalid(format!(
            "{what} must be 12 finite numbers (x, y, z, φ, θ, ψ, vx, vy, vz, p, q, r), got {} values",
            x.len()
        )));
    }
    Ok(State::from_column_slice(x))
}

#[pymethods]
impl Mpc {
    #[new]
    #[pyo3(signature = (vehicle, nodes, duration, steps_per_solve, approach, motor_bounds))]
    fn new(
        py: Python<'_>,
        vehicle: String,
        nodes: usize,
        duration: f64,
        steps_per_solve: usize,
        approach: u8,
        motor_bounds: bool,
    ) -> PyResult<Self> {
        guarded(py, move || {
            let approach = match approach {
                1 => Approach::One,
                2 => Approach::Two,
                k => {
                    return Err(Failure::invalid(format!(
                        "approach must be 1 or 2, got {k}"
                    )));
                }
            };
            let (params, _) = aps_core::vehicle::VehicleParams::load(&vehicle)?;
            let settings = MpcSettings {
                qfcp: QfcpSettings {
                    nodes,
                    duration,
                    approach,
                    bounds: if motor_bounds {
                        Bounds::Motor
                    } else {
                        Bounds::Paper
                    },
                    refine_iterations: 0,
                    ..QfcpSettings::paper()
                },
                steps_per_solve,
                ..MpcSettings::default()
            };
            let dt = settings.dt();
            let mpc = FlightMpc::new(&params, settings)?;
            Ok(Self {
                inner: Mutex::new(MpcState {
                    mpc,
                    solved: None,
                    buf: Vec::with_capacity(nodes.max(6) + 2),
                }),
                clock: MonotonicClock::new(),
                dt,
                steps_per_solve,
                nodes,
            })
        })
    }

    /// Starts a hop to `target` (12,) (from the state given to the first `step`).
    fn start_hop(&self, py: Python<'_>, target: Vec<f64>) -> PyResult<()> {
        let target = state_of(&target, "target").map_err(|e| e.into_py(py))?;
        locked(py, &self.inner, move |s| {
            s.mpc.start_hop(target);
            s.solved = None;
            Ok(())
        })
    }

    /// The node step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }

    /// The nodes of the whole hop.
    #[getter]
    fn nodes(&self) -> usize {
        self.nodes
    }

    /// Intervals between re-solves.
    #[getter]
    fn steps_per_solve(&self) -> usize {
        self.steps_per_solve
    }

    /// At hop time `t` with the measured `state` (12,): re-solves when `t` reached the next
    /// re-solve node, and returns the plan's control and reference at `t`.
    fn step<'py>(&self, py: Python<'py>, t: f64, state: Vec<f64>) -> PyResult<MpcStep<'py>> {
        let (dt, m, clock) = (self.dt, self.steps_per_solve, self.clock);
        let (u, x, action) = locked(py, &self.inner, move |s| {
            let x = state_of(&state, "state")?;
            if !(t.is_finite() && t >= 0.0) {
                return Err(Failure::invalid(format!(
                    "t must be the time since the hop started (s, ≥ 0), got {t}"
                )));
            }
            // The re-solve node at or before t; solved once each.
            let k = ((t / dt + 1e-9).floor() as usize) / m * m;
            let mut action = None;
            if s.solved.is_none_or(|j| k > j) {
                let MpcState { mpc, buf, .. } = s;
                let a = mpc.controls_into(k, &x, buf, &clock)?;
                s.solved = Some(k);
                if a != MpcAction::KeptPlan {
                    action = Some(action_name(a).to_string());
                }
            }
            let (reference, control) = s.mpc.reference(t);
            Ok((
                control.as_slice().to_vec(),
                reference.as_slice().to_vec(),
                action,
            ))
        })?;
        Ok((u.into_pyarray(py), x.into_pyarray(py), action))
    }

    /// The wall time of every solve of the current hop (s).
    fn solve_times(&self, py: Python<'_>) -> PyResult<Vec<f64>> {
        locked(py, &self.inner, |s| Ok(s.mpc.solve_times().to_vec()))
    }
}

struct Flyer {
    pilot: aps_control::pilot::Pilot,
    mixer: aps_core::vehicle::Mixer,
    f_max: f64,
}

/// Flies hops with the flight MPC and the tracker (see `aps.Pilot`).
#[pyclass(module = "aps._aps")]
pub(crate) struct Pilot {
    inner: Mutex<Flyer>,
    clock: MonotonicClock,
    period: f64,
}

/// One control step: motors `(4,)`, controls `(4,)`, reference `(12,)`.
type PilotStep<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

#[pymethods]
impl Pilot {
    #[new]
    fn new(py: Python<'_>, spec: crate::Spec) -> PyResult<Self> {
        guarded(py, move || {
            let (_, vehicle, _, settings) = crate::stepped_parts(spec)?;
            let pilot = aps_control::pilot::Pilot::new(&vehicle, settings.autopilot.pilot.clone())?;
            let period = pilot.period();
            Ok(Self {
                inner: Mutex::new(Flyer {
                    pilot,
                    mixer: *vehicle.mixer(),
                    f_max: vehicle.f_max,
                }),
                clock: MonotonicClock::new(),
                period,
            })
        })
    }

    /// The control period (s).
    #[getter]
    fn period(&self) -> f64 {
        self.period
    }

    /// Starts a hop from the measured `state` (12,) to `target` (12,); returns its duration (s).
    fn start_hop(&self, py: Python<'_>, state: Vec<f64>, target: Vec<f64>) -> PyResult<f64> {
        locked(py, &self.inner, move |f| {
            let x = state_of(&state, "state")?;
            let t = state_of(&target, "target")?;
            Ok(f.pilot.start_hop(&x, &t)?)
        })
    }

    /// The motor forces, controls and reference at hop time `t` for the measured `state`.
    fn control<'py>(&self, py: Python<'py>, t: f64, state: Vec<f64>) -> PyResult<PilotStep<'py>> {
        let clock = self.clock;
        let (m, u, r) = locked(py, &self.inner, move |f| {
            let x = state_of(&state, "state")?;
            let out = f.pilot.control(t, &x, &clock)?;
            let f_max = f.f_max;
            let motors = f
                .mixer
                .forces_from_controls(&out.control)
                .map(|v| v.clamp(0.0, f_max));
            Ok((
                motors.as_slice().to_vec(),
                out.control.as_slice().to_vec(),
                out.reference.as_slice().to_vec(),
            ))
        })?;
        Ok((m.into_pyarray(py), u.into_pyarray(py), r.into_pyarray(py)))
    }
}
