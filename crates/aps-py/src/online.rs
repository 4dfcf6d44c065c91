//! The planner and the controller that run in flight, as Python classes: `aps.RecedingHorizon`
//! (the receding-horizon path planner) and `aps.Mpc` (the shrinking-horizon flight MPC of one
//! hop).

use std::sync::Mutex;

use nalgebra::Point3;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use aps_control::mpc::{FlightMpc, MpcAction, MpcSettings};
use aps_control::qfcp::{Approach, Bounds, QfcpSettings};
use aps_core::clock::MonotonicClock;
use aps_core::flowers::Flower;
use aps_plan::horizon::{HorizonSettings, Next as HorizonNext};
use aps_plan::{Method, PlanSettings};

use crate::args::{self, Config, Kwargs, Overrides, vector};
use crate::{Failure, guarded, locked, time_limit_of};

/// What the receding-horizon planner says to do next (what :meth:`RecedingHorizon.next`
/// returns).
#[pyclass(module = "aps", frozen)]
pub(crate) struct Next {
    /// ``"waypoint"`` (fly to waypoint ``id`` at ``target``), ``"transit"`` (nothing in the
    /// horizon: fly along the row to ``target``) or ``"done"`` (every known waypoint is
    /// visited and the drone is at the row's end).
    #[pyo3(get)]
    kind: &'static str,
    /// The waypoint's id (``None`` unless ``kind == "waypoint"``).
    #[pyo3(get)]
    id: Option<u32>,
    /// ``(3,)`` where to fly (``None`` when done).
    #[pyo3(get)]
    target: Option<Py<PyArray1<f64>>>,
    /// Whether this call replanned.
    #[pyo3(get)]
    replanned: bool,
}

#[pymethods]
impl Next {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let target = match &self.target {
            Some(t) => t.bind(py).repr()?.to_string(),
            None => "None".into(),
        };
        let id = self.id.map_or_else(|| "None".into(), |i| i.to_string());
        let replanned = if self.replanned { "True" } else { "False" };
        Ok(format!(
            "Next(kind='{}', id={id}, target={target}, replanned={replanned})",
            self.kind
        ))
    }
}

/// The receding-horizon path planner the autopilot flies by (the paper's path-planning
/// MPC): it keeps the known waypoints, and at each replan plans an open path from the drone
/// over the unvisited ones no further than ``distance_horizon`` ahead along the row (+x),
/// with ``method``. It replans at the start, when the map changed (:meth:`add`,
/// :meth:`remove`, :meth:`mark_visited`) and at least every ``time_horizon`` seconds.
///
/// >>> import aps, numpy as np
/// >>> h = aps.RecedingHorizon(row_end=10.0, method="exact")
/// >>> h.add(np.array([[6.0, 1.0, 0.2], [2.0, 1.0, 0.2], [4.0, 1.0, 0.2]]))
/// >>> n = h.next([0.0, 1.0, 0.2], time=0.0)
/// >>> n.kind, n.id, h.plan().tolist()
/// ('waypoint', 1, [1, 2, 0])
#[pyclass(module = "aps", frozen)]
pub(crate) struct RecedingHorizon {
    inner: Mutex<Planner>,
    clock: MonotonicClock,
}

struct Planner {
    horizon: aps_plan::horizon::RecedingHorizon,
    /// The id after the largest given so far (the default ids of [`RecedingHorizon::add`]).
    next_id: u32,
}

/// Waypoint ids: non-negative integers of 32 bits.
fn ids_of(v: &Bound<'_, PyAny>, n: Option<usize>) -> Result<Vec<u32>, Failure> {
    let bad = || {
        Failure::invalid(match n {
            Some(n) => format!("ids must be {n} non-negative integers (one per point), got {v}"),
            None => format!("ids must be non-negative integers, got {v}"),
        })
    };
    let ids: Vec<u32> = v.extract().map_err(|_| bad())?;
    if n.is_some_and(|n| n != ids.len()) {
        return Err(bad());
    }
    Ok(ids)
}

#[pymethods]
impl RecedingHorizon {
    #[new]
    #[pyo3(signature = (row_end=100.0, distance_horizon=20.0, time_horizon=60.0, method="ga", seed=0, time_limit=None))]
    fn new(
        py: Python<'_>,
        row_end: f64,
        distance_horizon: f64,
        time_horizon: f64,
        method: &str,
        seed: u64,
        time_limit: Option<f64>,
    ) -> PyResult<Self> {
        let method = method.to_string();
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
                    effort: None,
                },
                row_end,
            };
            let horizon = aps_plan::horizon::RecedingHorizon::new(settings, &[])?;
            Ok(Self {
                inner: Mutex::new(Planner {
                    horizon,
                    next_id: 0,
                }),
                clock: MonotonicClock::new(),
            })
        })
    }

    /// Adds waypoints ``(N, 3)`` (or moves known ones) with ``ids`` ``(N,)``; default ids
    /// count on from the last one given (0, 1, 2, … for a first call).
    #[pyo3(signature = (points, ids=None))]
    fn add(
        &self,
        py: Python<'_>,
        points: &Bound<'_, PyAny>,
        ids: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let pts = crate::args::points(points, "points")?;
        let ids = ids
            .filter(|i| !i.is_none())
            .map(|i| ids_of(i, Some(pts.len())))
            .transpose()?;
        locked(py, &self.inner, move |h| {
            let ids = ids.unwrap_or_else(|| (h.next_id..).take(pts.len()).collect());
            let flowers: Vec<Flower> = pts
                .iter()
                .zip(&ids)
                .map(|(p, &id)| Flower { id, position: *p })
                .collect();
            h.horizon.add(&flowers)?;
            if let Some(&most) = ids.iter().max() {
                h.next_id = h.next_id.max(most.saturating_add(1));
            }
            Ok(())
        })
    }

    /// Removes waypoints by id (e.g. false positives); unknown ids are ignored.
    fn remove(&self, py: Python<'_>, ids: &Bound<'_, PyAny>) -> PyResult<()> {
        let ids = ids_of(ids, None)?;
        locked(py, &self.inner, move |h| {
            h.horizon.remove(&ids);
            Ok(())
        })
    }

    /// Marks waypoint ``id`` visited; ``False`` if it is unknown.
    fn mark_visited(&self, py: Python<'_>, id: u32) -> PyResult<bool> {
        locked(py, &self.inner, move |h| Ok(h.horizon.mark_visited(id)))
    }

    /// Replans if due, then says what to do next from ``position`` ``(3,)`` at mission
    /// time ``time`` (s).
    fn next(&self, py: Python<'_>, position: &Bound<'_, PyAny>, time: f64) -> PyResult<Next> {
        let [x, y, z] = vector::<3>(position, "position")?;
        if !time.is_finite() {
            return Err(Failure::invalid(format!("time must be finite, got {time}")).into());
        }
        let clock = self.clock;
        let (next, replanned) = locked(py, &self.inner, move |h| {
            Ok(h.horizon.decide(Point3::new(x, y, z), time, &clock)?)
        })?;
        let at = |p: Point3<f64>| Some(vec![p.x, p.y, p.z].into_pyarray(py).unbind());
        let (kind, id, target) = match next {
            HorizonNext::Waypoint { id, position } => ("waypoint", Some(id), at(position)),
            HorizonNext::Transit(p) => ("transit", None, at(p)),
            HorizonNext::Done => ("done", None, None),
        };
        Ok(Next {
            kind,
            id,
            target,
            replanned,
        })
    }

    /// The current plan: waypoint ids ``(K,)`` int64 in visiting order.
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let ids = locked(py, &self.inner, |h| {
            Ok(h.horizon
                .plan()
                .iter()
                .map(|&i| i64::from(i))
                .collect::<Vec<i64>>())
        })?;
        Ok(ids.into_pyarray(py))
    }

    /// (known, visited) waypoints.
    #[getter]
    fn counts(&self, py: Python<'_>) -> PyResult<(usize, usize)> {
        locked(py, &self.inner, |h| Ok(h.horizon.counts()))
    }

    /// The planner's work: ``replans``, ``solve_seconds`` (total), ``max_solve_seconds``
    /// and ``max_window`` (the most waypoints planned at once).
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = locked(py, &self.inner, |h| Ok(h.horizon.stats()))?;
        let d = PyDict::new(py);
        d.set_item("replans", s.replans)?;
        d.set_item("solve_seconds", s.solve_seconds)?;
        d.set_item("max_solve_seconds", s.max_solve_seconds)?;
        d.set_item("max_window", s.max_window)?;
        Ok(d)
    }
}

struct MpcState {
    mpc: FlightMpc,
    /// The last node re-solved at in this hop (`None`: none yet).
    solved: Option<usize>,
    buf: Vec<(f64, aps_core::model::Control)>,
}

/// The shrinking-horizon flight MPC of one hop: the QFCP over the whole hop (``nodes``
/// over ``duration`` s), re-solved from the measured state every ``steps_per_solve`` node
/// steps over the nodes that remain. Every solver it needs is built here; a re-solve only
/// changes numbers.
///
/// >>> import aps
/// >>> mpc = aps.Mpc()                       # the paper's vehicle, N = 11 over 2 s
/// >>> mpc.start_hop([0.3, 0.4, 1.5])
/// >>> s = mpc.step(0.0, [0.0, 0.0, 1.0] + [0.0] * 9)
/// >>> s.action, s.control.shape, s.reference.shape
/// ('solved', (4,), (12,))
/// >>> mpc.step(0.2, [0.0, 0.0, 1.0] + [0.0] * 9).action is None    # next re-solve at 0.4 s
/// True
#[pyclass(module = "aps", frozen)]
pub(crate) struct Mpc {
    inner: Mutex<MpcState>,
    clock: MonotonicClock,
    /// The node step (s).
    #[pyo3(get)]
    dt: f64,
    /// Node steps between re-solves.
    #[pyo3(get)]
    steps_per_solve: usize,
    /// The nodes of the whole hop.
    #[pyo3(get)]
    nodes: usize,
}

/// What one :meth:`Mpc.step` answered.
#[pyclass(module = "aps", frozen)]
pub(crate) struct MpcStep {
    /// ``(4,)`` the plan's control at ``t`` [u1 thrust N, u2..u4 torques N·m].
    #[pyo3(get)]
    control: Py<PyArray1<f64>>,
    /// ``(12,)`` the plan's state at ``t`` (for a tracking layer).
    #[pyo3(get)]
    reference: Py<PyArray1<f64>>,
    /// What the re-solve did (``"solved"``, ``"solve_failed_kept_plan"``, ``"hover"``,
    /// ``"non_finite_discarded"``), or ``None`` when this step did not re-solve.
    #[pyo3(get)]
    action: Option<&'static str>,
}

#[pymethods]
impl MpcStep {
    fn __repr__(&self, py: Python<'_>) -> String {
        let action = self
            .action
            .map_or_else(|| "None".into(), |a| format!("'{a}'"));
        format!(
            "MpcStep(control={}, action={action})",
            self.control.bind(py)
        )
    }
}

fn action_name(a: MpcAction) -> &'static str {
    match a {
        MpcAction::Solved => "solved",
        MpcAction::KeptPlan => "kept_plan",
        MpcAction::SolveFailedKeptPlan => "solve_failed_kept_plan",
        MpcAction::Hover => "hover",
        MpcAction::NonFiniteDiscarded => "non_finite_discarded",
    }
}

#[pymethods]
impl Mpc {
    #[new]
    #[pyo3(signature = (vehicle="paper", nodes=11, duration=2.0, steps_per_solve=2, approach=2, motor_bounds=false))]
    fn new(
        py: Python<'_>,
        vehicle: &str,
        nodes: usize,
        duration: f64,
        steps_per_solve: usize,
        approach: u8,
        motor_bounds: bool,
    ) -> PyResult<Self> {
        let vehicle = vehicle.to_string();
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

    /// Starts a hop to ``target``: ``(3,)`` a position to stop at, or a full ``(12,)``
    /// state (from the state given to the first :meth:`step`).
    fn start_hop(&self, py: Python<'_>, target: &Bound<'_, PyAny>) -> PyResult<()> {
        let target = args::state(target, "target", true)?;
        locked(py, &self.inner, move |s| {
            s.mpc.start_hop(target);
            s.solved = None;
            Ok(())
        })
    }

    /// At hop time ``t`` (s since :meth:`start_hop`) with the measured ``state`` ``(12,)``:
    /// re-solves if ``t`` reached the next re-solve node, and returns the plan at ``t``.
    fn step(&self, py: Python<'_>, t: f64, state: &Bound<'_, PyAny>) -> PyResult<MpcStep> {
        let x = args::state(state, "state", false)?;
        if !(t.is_finite() && t >= 0.0) {
            return Err(Failure::invalid(format!(
                "t must be the time since the hop started (s, ≥ 0), got {t}"
            ))
            .into());
        }
        let (dt, m, clock) = (self.dt, self.steps_per_solve, self.clock);
        let (u, r, action) = locked(py, &self.inner, move |s| {
            // The re-solve node at or before t; solved once each.
            let k = ((t / dt + 1e-9).floor() as usize) / m * m;
            let mut action = None;
            if s.solved.is_none_or(|j| k > j) {
                let MpcState { mpc, buf, .. } = s;
                let a = mpc.controls_into(k, &x, buf, &clock)?;
                s.solved = Some(k);
                if a != MpcAction::KeptPlan {
                    action = Some(action_name(a));
                }
            }
            let (reference, control) = s.mpc.reference(t);
            Ok((
                control.as_slice().to_vec(),
                reference.as_slice().to_vec(),
                action,
            ))
        })?;
        Ok(MpcStep {
            control: u.into_pyarray(py).unbind(),
            reference: r.into_pyarray(py).unbind(),
            action,
        })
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

/// Flies hops the way the autopilot does — the flight MPC plans each hop, the tracker
/// follows the plan — for a vehicle of the mission ``config`` (its ``[autopilot.pilot]``
/// settings). A hop's time starts at :meth:`start_hop`; call :meth:`control` every
/// :attr:`period` with the measured state; after the hop's end it holds the target.
///
/// >>> import aps
/// >>> w, p = aps.World(flowers=1), aps.Pilot()
/// >>> x = w.truth()
/// >>> duration = p.start_hop(x, [x[0], x[1], 1.5])
/// >>> for k in range(int((duration + 1.0) / p.period)):
/// ...     w.step(p.control(k * p.period, w.estimate()).motors)
/// >>> bool(abs(w.truth()[2] - 1.5) < 0.1)
/// True
#[pyclass(module = "aps", frozen)]
pub(crate) struct Pilot {
    inner: Mutex<Flyer>,
    clock: MonotonicClock,
    /// The control period (s).
    #[pyo3(get)]
    period: f64,
}

/// What one :meth:`Pilot.control` answered.
#[pyclass(module = "aps", frozen)]
pub(crate) struct PilotStep {
    /// ``(4,)`` the motor forces (N, within [0, F_max]).
    #[pyo3(get)]
    motors: Py<PyArray1<f64>>,
    /// ``(4,)`` the controls behind them [u1 thrust N, u2..u4 torques N·m].
    #[pyo3(get)]
    control: Py<PyArray1<f64>>,
    /// ``(12,)`` the state being tracked.
    #[pyo3(get)]
    reference: Py<PyArray1<f64>>,
}

#[pymethods]
impl PilotStep {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!("PilotStep(motors={})", self.motors.bind(py))
    }
}

#[pymethods]
impl Pilot {
    #[new]
    #[pyo3(signature = (config=None, **overrides))]
    fn new(py: Python<'_>, config: Config, overrides: Option<Kwargs>) -> PyResult<Self> {
        Overrides::Vehicle.build(py, config, overrides, |(_, vehicle, _, settings)| {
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

    /// Starts a hop from the measured ``state`` ``(12,)`` to ``target`` (``(3,)`` a point
    /// to stop at, or a ``(12,)`` state); returns the hop's duration (s).
    fn start_hop(
        &self,
        py: Python<'_>,
        state: &Bound<'_, PyAny>,
        target: &Bound<'_, PyAny>,
    ) -> PyResult<f64> {
        let x = args::state(state, "state", false)?;
        let t = args::state(target, "target", true)?;
        locked(py, &self.inner, move |f| Ok(f.pilot.start_hop(&x, &t)?))
    }

    /// At hop time ``t`` (s) with the measured ``state`` ``(12,)``: the motor forces, the
    /// controls and the reference (a :class:`PilotStep`).
    fn control(&self, py: Python<'_>, t: f64, state: &Bound<'_, PyAny>) -> PyResult<PilotStep> {
        let x = args::state(state, "state", false)?;
        let clock = self.clock;
        let (m, u, r) = locked(py, &self.inner, move |f| {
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
        let arr = |v: Vec<f64>| v.into_pyarray(py).unbind();
        Ok(PilotStep {
            motors: arr(m),
            control: arr(u),
            reference: arr(r),
        })
    }
}
