//! Missions stepped from Python: `aps.Mission` (the autopilot flying in the judged world, one
//! period at a time, optionally with the user's motor commands) and `aps.Autopilot` (the
//! onboard side alone, for a loop of the user's around `aps.World`).

use std::sync::Mutex;

use nalgebra::{Point3, Vector4};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;

use aps_core::camera::{CameraFrame, Detection};
use aps_core::clock::MonotonicClock;
use aps_core::model::State;
use aps_sim::mission::{Event, MissionEnd, MissionObserver, MissionSummary, Sample};

use crate::{Failure, Kind, Spec, guarded, mission_parts};

/// The observer of a Python mission: every sample (at the configuration's log rate) and every
/// judged event, kept for the arrays and the event list.
#[derive(Default)]
pub(crate) struct Collect {
    pub(crate) samples: Vec<Sample>,
    pub(crate) events: Vec<(f64, Event)>,
}

impl MissionObserver for Collect {
    fn sample(&mut self, s: &Sample) {
        self.samples.push(*s);
    }
    fn event(&mut self, time: f64, e: &Event) {
        self.events.push((time, e.clone()));
    }
}

struct Flying {
    /// `None` once the mission has ended (its summary is then in `summary`).
    mission: Option<aps_sim::mission::Mission>,
    summary: Option<MissionSummary>,
    log: Collect,
    clock: MonotonicClock,
    /// Wall time spent stepping (s).
    wall: f64,
    period: f64,
}

impl Flying {
    fn flying(&mut self) -> Result<&mut aps_sim::mission::Mission, Failure> {
        self.mission.as_mut().ok_or_else(|| {
            Failure::new(
                Kind::Mission,
                "the mission has ended: read its summary, or make a new Mission to fly again",
            )
        })
    }

    /// Steps up to `steps` periods (the `motors`, if given, replacing the autopilot's);
    /// returns the end once the mission ended (and finishes it).
    fn advance(
        &mut self,
        steps: usize,
        motors: Option<Vector4<f64>>,
    ) -> Result<Option<MissionEnd>, Failure> {
        use aps_core::clock::Clock;
        let t0 = self.clock.now();
        let mut end = None;
        {
            let clock = self.clock;
            let mut log = std::mem::take(&mut self.log);
            let m = match self.flying() {
                Ok(m) => m,
                Err(e) => {
                    self.log = log;
                    return Err(e);
                }
            };
            let mut outcome = Ok(());
            for _ in 0..steps {
                let r = match &motors {
                    Some(f) => m.step_with_motors(&clock, false, &mut log, f),
                    None => m.step(&clock, false, &mut log),
                };
                match r {
                    Ok(Some(e)) => {
                        end = Some(e);
                        break;
                    }
                    Ok(None) => {}
                    Err(e) => {
                        outcome = Err(e);
                        break;
                    }
                }
            }
            self.log = log;
            outcome?;
        }
        self.wall += (self.clock.now() - t0).as_secs_f64();
        if let Some(e) = &end
            && let Some(m) = self.mission.take()
        {
            let wall = m.timed(self.wall);
            self.summary = Some(m.finish(e.clone(), wall, &mut self.log));
        }
        Ok(end)
    }
}

/// Judged events as Python dicts `{"time": …, "kind": …, …}`.
pub(crate) fn events_list<'py>(
    py: Python<'py>,
    list: &[(f64, Event)],
) -> PyResult<Bound<'py, PyAny>> {
    let out = pyo3::types::PyList::empty(py);
    for (t, e) in list {
        let d = crate::env::to_python(py, e)?;
        d.set_item("time", *t)?;
        out.append(d)?;
    }
    Ok(out.into_any())
}

/// A mission flown in this process, one pilot period at a time (see `aps.Mission`).
#[pyclass(module = "aps._aps")]
pub(crate) struct Mission {
    inner: Mutex<Flying>,
}

impl Mission {
    fn with<T: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Flying) -> Result<T, Failure> + Send,
    ) -> PyResult<T> {
        crate::locked(py, &self.inner, f)
    }
}

pub(crate) fn motors_of(motors: &[f64]) -> Result<Vector4<f64>, Failure> {
    match *motors {
        [a, b, c, d] if motors.iter().all(|f| f.is_finite()) => Ok(Vector4::new(a, b, c, d)),
        [_, _, _, _] => Err(Failure::invalid(format!(
            "motor forces must be finite numbers (N), got {motors:?}"
        ))),
        _ => Err(Failure::invalid(format!(
            "motors must be 4 forces (N), got {}",
            motors.len()
        ))),
    }
}

pub(crate) fn rows<'py>(
    py: Python<'py>,
    n: usize,
    width: usize,
    v: Vec<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Array2::from_shape_vec((n, width), v)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| Failure::new(Kind::Internal, e.to_string()).into_py(py))
}

/// The per-sample arrays of a mission: time, state, reference, control, motor forces, wind.
type Samples<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

#[pymethods]
impl Mission {
    #[new]
    fn new(py: Python<'_>, spec: Spec) -> PyResult<Self> {
        guarded(py, move || {
            let cfg = spec.config()?;
            let (params, map, settings) = mission_parts(&cfg)?;
            let mut log = Collect::default();
            let mut mission = aps_sim::mission::Mission::new(&params, &map, &settings)?;
            mission.start(&mut log)?;
            Ok(Mission {
                inner: Mutex::new(Flying {
                    mission: Some(mission),
                    summary: None,
                    log,
                    clock: MonotonicClock::new(),
                    wall: 0.0,
                    period: settings.autopilot.pilot.tracker.period(),
                }),
            })
        })
    }

    /// Steps up to `steps` periods with the autopilot's motor commands, or with `motors` (4
    /// forces in N) in their place; returns the end (a dict) once the mission ended.
    #[pyo3(signature = (steps, motors=None))]
    fn advance<'py>(
        &self,
        py: Python<'py>,
        steps: usize,
        motors: Option<Vec<f64>>,
    ) -> PyResult<Option<Bound<'py, PyAny>>> {
        let motors = motors
            .as_deref()
            .map(motors_of)
            .transpose()
            .map_err(|e| e.into_py(py))?;
        let end = self.with(py, move |m| m.advance(steps, motors))?;
        end.map(|e| crate::env::to_python(py, &e)).transpose()
    }

    /// Mission time (s).
    #[getter]
    fn time(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |m| {
            Ok(match &m.mission {
                Some(x) => x.world().time(),
                None => m.summary.as_ref().map_or(0.0, |s| s.mission_time),
            })
        })
    }

    /// One step's duration (s).
    #[getter]
    fn period(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |m| Ok(m.period))
    }

    /// Whether the mission has ended.
    #[getter]
    fn done(&self, py: Python<'_>) -> PyResult<bool> {
        self.with(py, |m| Ok(m.mission.is_none()))
    }

    /// The true state `(12,)` now.
    fn truth<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.with(py, |m| Ok(m.flying()?.world().truth(0)))?;
        Ok(x.as_slice().to_vec().into_pyarray(py))
    }

    /// The autopilot's current plan: the points ahead, `(K, 3)`.
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v = self.with(py, |m| {
            Ok(m.flying()?
                .autopilot()
                .plan()
                .iter()
                .flat_map(|p| [p.x, p.y, p.z])
                .collect::<Vec<f64>>())
        })?;
        rows(py, v.len() / 3, 3, v)
    }

    /// The summary (a dict, as `summary.json`), once the mission has ended.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let s = self.with(py, |m| Ok(m.summary.clone()))?;
        s.map(|s| crate::env::to_python(py, &s)).transpose()
    }

    /// The judged events so far: dicts `{"time": …, "kind": …, …}`.
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let list = self.with(py, |m| Ok(m.log.events.clone()))?;
        events_list(py, &list)
    }

    /// The samples so far (at the log rate): time `(T,)`, state `(T, 12)`, reference
    /// `(T, 12)`, control `(T, 4)`, motor forces `(T, 4)`, wind `(T, 3)`.
    fn samples<'py>(&self, py: Python<'py>) -> PyResult<Samples<'py>> {
        let (t, x, r, u, f, w) = self.with(py, |m| {
            let s = &m.log.samples;
            let flat = |g: &dyn Fn(&Sample) -> Vec<f64>| s.iter().flat_map(g).collect::<Vec<f64>>();
            Ok((
                s.iter().map(|s| s.time).collect::<Vec<f64>>(),
                flat(&|s| s.state.as_slice().to_vec()),
                flat(&|s| s.reference.as_slice().to_vec()),
                flat(&|s| s.control.as_slice().to_vec()),
                flat(&|s| s.motor_forces.as_slice().to_vec()),
                flat(&|s| s.wind.as_slice().to_vec()),
            ))
        })?;
        let n = t.len();
        Ok((
            t.into_pyarray(py),
            rows(py, n, 12, x)?,
            rows(py, n, 12, r)?,
            rows(py, n, 4, u)?,
            rows(py, n, 4, f)?,
            rows(py, n, 3, w)?,
        ))
    }
}

/// The onboard autopilot alone (see `aps.Autopilot`): fed state estimates and camera frames,
/// it answers motor commands.
#[pyclass(module = "aps._aps", frozen)]
pub(crate) struct Autopilot {
    pub(crate) inner: Mutex<aps_autopilot::Autopilot>,
    clock: MonotonicClock,
}

/// What one `Autopilot.tick` answered (see `aps.TickResult`).
#[pyclass(module = "aps._aps", frozen)]
pub(crate) struct TickResult {
    /// `(4,)` motor thrust commands (N) until the next tick.
    #[pyo3(get)]
    pub(crate) motors: Py<PyArray1<f64>>,
    /// `(4,)` the controls behind them [u1 thrust N, u2..u4 torques N·m].
    #[pyo3(get)]
    pub(crate) control: Py<PyArray1<f64>>,
    /// `(12,)` the state being tracked.
    #[pyo3(get)]
    pub(crate) reference: Py<PyArray1<f64>>,
    /// The motors are off and the mission is over.
    #[pyo3(get)]
    pub(crate) done: bool,
    /// What the autopilot did in the tick: dicts with `kind` (`take_off`, `detected`,
    /// `plan_changed`, `hop_started`, `flower_done`, …).
    #[pyo3(get)]
    pub(crate) events: Py<PyAny>,
    /// When the tick re-solved the flight MPC, what it did (`"Solved"`, …), else `None`.
    #[pyo3(get)]
    pub(crate) mpc_action: Option<String>,
    /// The wall time of that control step (s), else `None`.
    #[pyo3(get)]
    pub(crate) solve_seconds: Option<f64>,
    /// The two above, as the step records them.
    pub(crate) solve: Option<(aps_control::mpc::MpcAction, f64)>,
}

#[pymethods]
impl TickResult {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "TickResult(motors={}, done={}, events={})",
            self.motors.bind(py),
            self.done,
            self.events.bind(py)
        )
    }
}

impl TickResult {
    fn of(py: Python<'_>, t: &aps_autopilot::Tick) -> PyResult<Self> {
        let arr = |v: &[f64]| v.to_vec().into_pyarray(py).unbind();
        Ok(Self {
            motors: arr(t.motors.as_slice()),
            control: arr(t.control.as_slice()),
            reference: arr(t.reference.as_slice()),
            done: t.done,
            events: crate::env::to_python(py, &t.events())?.unbind(),
            mpc_action: t.solve.map(|(a, _)| format!("{a:?}")),
            solve_seconds: t.solve.map(|(_, s)| s),
            solve: t.solve,
        })
    }
}

/// A frame's detections from Python: `(K, 4)` rows (id, offset x, y, z from the camera, m),
/// flat.
fn detections_of(d: &[f64]) -> Result<Vec<Detection>, Failure> {
    if !d.len().is_multiple_of(4) {
        return Err(Failure::invalid(format!(
            "detections must be (K, 4) rows, got {} values",
            d.len()
        )));
    }
    d.chunks_exact(4)
        .map(|c| {
            if c.iter().any(|v| !v.is_finite()) || c[0] < 0.0 {
                return Err(Failure::invalid(
                    "detections must be finite rows (id ≥ 0, offset x, y, z)",
                ));
            }
            Ok(Detection {
                id: c[0] as u64,
                offset: nalgebra::Vector3::new(c[1], c[2], c[3]),
            })
        })
        .collect()
}

#[pymethods]
impl Autopilot {
    #[new]
    fn new(py: Python<'_>, spec: Spec) -> PyResult<Self> {
        guarded(py, move || {
            let (_, vehicle, map, settings) = crate::stepped_parts(spec)?;
            let autopilot = aps_sim::mission::autopilot_of(&vehicle, &map, &settings)?;
            Ok(Autopilot {
                inner: Mutex::new(autopilot),
                clock: MonotonicClock::new(),
            })
        })
    }

    /// Gives the autopilot an operator's command: `start`, `pause`, `return_home`, `land`.
    fn command(&self, py: Python<'_>, command: String) -> PyResult<()> {
        use aps_autopilot::Command;
        let c = match command.as_str() {
            "start" => Command::Start,
            "pause" => Command::Pause,
            "return_home" => Command::ReturnHome,
            "land" => Command::Land,
            other => {
                return Err(Failure::invalid(format!(
                    "unknown command `{other}`: use start, pause, return_home or land"
                ))
                .into_py(py));
            }
        };
        self.with(py, move |a| {
            a.command(c)
                .map_err(|e| Failure::new(Kind::Mission, e.to_string()))
        })
    }

    /// One tick at mission time `time` on the state estimate `(12,)` and, if the camera took a
    /// frame, its detections as `(K, 4)` rows (id, offset x, y, z from the camera, m), flat.
    #[pyo3(signature = (time, estimate, detections=None))]
    fn tick(
        &self,
        py: Python<'_>,
        time: f64,
        estimate: Vec<f64>,
        detections: Option<Vec<f64>>,
    ) -> PyResult<TickResult> {
        let clock = self.clock;
        let out = self.with(py, move |a| {
            if !time.is_finite() {
                return Err(Failure::invalid(format!("time must be finite, got {time}")));
            }
            if estimate.len() != 12 || estimate.iter().any(|v| !v.is_finite()) {
                return Err(Failure::invalid(format!(
                    "the estimate must be 12 finite numbers (x, y, z, φ, θ, ψ, vx, vy, vz, p, q, r), got {} values",
                    estimate.len()
                )));
            }
            let x = State::from_column_slice(&estimate);
            let found = detections.as_deref().map(detections_of).transpose()?;
            let frame = found.as_deref().map(|detections| CameraFrame::of_detections(Point3::new(x[0], x[1], x[2]), detections));
            let mut out = a.new_tick();
            a.tick(time, &x, frame.as_ref(), &clock, &mut out)
                .map_err(|e| Failure::new(Kind::Mission, e.to_string()))?;
            Ok(out)
        })?;
        TickResult::of(py, &out)
    }

    /// The current plan: the points ahead, `(K, 3)`.
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v = self.with(py, |a| {
            Ok(a.plan()
                .iter()
                .flat_map(|p| [p.x, p.y, p.z])
                .collect::<Vec<f64>>())
        })?;
        rows(py, v.len() / 3, 3, v)
    }

    /// The candidates confirmed so far, `(K, 4)` rows (id, x, y, z).
    fn candidates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v = self.with(py, |a| {
            Ok(a.map()
                .confirmed()
                .flat_map(|(id, p)| [f64::from(id), p.x, p.y, p.z])
                .collect::<Vec<f64>>())
        })?;
        rows(py, v.len() / 4, 4, v)
    }

    /// The progress as a checkpoint (a dict, as `aps node autopilot --checkpoint` writes it).
    fn checkpoint<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = self.with(py, |a| Ok(a.checkpoint()))?;
        crate::env::to_python(py, &c)
    }
}

impl Autopilot {
    fn with<T: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut aps_autopilot::Autopilot) -> Result<T, Failure> + Send,
    ) -> PyResult<T> {
        crate::locked(py, &self.inner, f)
    }
}
