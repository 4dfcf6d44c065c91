//! Missions stepped from Python: `aps.Mission` (the autopilot flying in the judged world, one
//! period at a time, optionally with the user's motor commands) and `aps.Autopilot` (the
//! onboard side alone, for a loop of the user's around `aps.World`).

use std::sync::Mutex;

use nalgebra::{Point3, Vector4};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;

use aps_core::camera::{CameraFrame, Detection};
use aps_core::clock::MonotonicClock;
use aps_core::model::State;
use aps_sim::mission::{Event, MissionEnd, MissionObserver, MissionSummary, Sample};

use crate::{Failure, Kind, Spec, guarded, mission_parts};

/// The observer of a Python mission: every sample (at the configuration's log rate) and every
/// judged event, kept for the arrays and the event list.
#[derive(Default)]
struct Collect {
    samples: Vec<Sample>,
    events: Vec<(f64, Event)>,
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

fn end_json(e: &MissionEnd) -> Result<String, Failure> {
    Ok(serde_json::to_string(e)?)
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

fn motors_of(motors: &[f64]) -> Result<Vector4<f64>, Failure> {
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

fn rows<'py>(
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
    /// forces in N) in their place; returns the end (JSON) once the mission ended.
    #[pyo3(signature = (steps, motors=None))]
    fn advance(
        &self,
        py: Python<'_>,
        steps: usize,
        motors: Option<Vec<f64>>,
    ) -> PyResult<Option<String>> {
        let motors = motors
            .as_deref()
            .map(motors_of)
            .transpose()
            .map_err(|e| e.into_py(py))?;
        self.with(py, move |m| {
            m.advance(steps, motors)?.as_ref().map(end_json).transpose()
        })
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
        let x = self.with(py, |m| Ok(m.flying()?.world().truth()))?;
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

    /// The summary (JSON), once the mission has ended.
    fn summary_json(&self, py: Python<'_>) -> PyResult<Option<String>> {
        self.with(py, |m| {
            m.summary
                .as_ref()
                .map(|s| serde_json::to_string(s).map_err(Failure::from))
                .transpose()
        })
    }

    /// The judged events so far (JSON list of `{"time": …, "kind": …, …}`).
    fn events_json(&self, py: Python<'_>) -> PyResult<String> {
        self.with(py, |m| {
            let list: Vec<serde_json::Value> = m
                .log
                .events
                .iter()
                .map(|(t, e)| {
                    let mut v = serde_json::to_value(e)?;
                    if let Some(o) = v.as_object_mut() {
                        o.insert("time".into(), (*t).into());
                    }
                    Ok(v)
                })
                .collect::<Result<_, serde_json::Error>>()?;
            Ok(serde_json::to_string(&list)?)
        })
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
    inner: Mutex<aps_autopilot::Autopilot>,
    clock: MonotonicClock,
}

/// What one `Autopilot.tick` answered (see `aps.TickResult`).
#[pyclass(module = "aps._aps", frozen)]
pub(crate) struct TickResult {
    /// `(4,)` motor thrust commands (N) until the next tick.
    #[pyo3(get)]
    motors: Py<PyArray1<f64>>,
    /// `(4,)` the controls behind them [u1 thrust N, u2..u4 torques N·m].
    #[pyo3(get)]
    control: Py<PyArray1<f64>>,
    /// `(12,)` the state being tracked.
    #[pyo3(get)]
    reference: Py<PyArray1<f64>>,
    /// The motors are off and the mission is over.
    #[pyo3(get)]
    done: bool,
    /// What the autopilot did in the tick: dicts with `kind` (`take_off`, `detected`,
    /// `plan_changed`, `hop_started`, `flower_done`, …).
    #[pyo3(get)]
    events: Py<PyAny>,
    /// When the tick re-solved the flight MPC, what it did (`"Solved"`, …), else `None`.
    #[pyo3(get)]
    mpc_action: Option<String>,
    /// The wall time of that control step (s), else `None`.
    #[pyo3(get)]
    solve_seconds: Option<f64>,
    /// The two above, as the step records them.
    solve: Option<(aps_control::mpc::MpcAction, f64)>,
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
            let cfg = spec.config_forcing_repeatable()?;
            let (params, map, settings) = mission_parts(&cfg)?;
            let vehicle = aps_core::vehicle::Vehicle::new(params)?;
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
            let frame = found.as_deref().map(|detections| CameraFrame {
                camera: Point3::new(x[0], x[1], x[2]),
                detections,
            });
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

    /// The progress as a checkpoint (JSON), for `aps node autopilot --resume`.
    fn checkpoint_json(&self, py: Python<'_>) -> PyResult<String> {
        self.with(py, |a| Ok(serde_json::to_string(&a.checkpoint())?))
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

/// A Python answerer of the world's ticks: a callable `answer(time, estimate, detections)`
/// that returns four motor forces, or a `TickResult` (motors, reference, done, events).
struct PyAnswer<'a> {
    f: &'a Py<PyAny>,
    /// A Python exception raised by the callable, handed back as it is.
    raised: &'a mut Option<PyErr>,
}

impl aps_sim::step::Answer for PyAnswer<'_> {
    type Error = Failure;

    fn answer(
        &mut self,
        sensed: &aps_sim::mission::Sensed,
        frame: Option<&CameraFrame<'_>>,
        _clock: &dyn aps_core::clock::Clock,
        tick: &mut aps_autopilot::Tick,
    ) -> Result<aps_sim::step::Answered, Failure> {
        let r = Python::attach(|py| -> PyResult<()> {
            let x = sensed.estimate.as_slice().to_vec().into_pyarray(py);
            let d = match frame {
                Some(f) => {
                    let v: Vec<f64> = f
                        .detections
                        .iter()
                        .flat_map(|d| [d.id as f64, d.offset.x, d.offset.y, d.offset.z])
                        .collect();
                    let n = v.len() / 4;
                    Some(
                        Array2::from_shape_vec((n, 4), v)
                            .map_err(|e| Failure::new(Kind::Internal, e.to_string()).into_py(py))?,
                    )
                }
                None => None,
            };
            let d = d.map(|a| a.into_pyarray(py));
            let out = self.f.bind(py).call1((sensed.time, x, d))?;
            tick.clear();
            tick.solve = None;
            tick.done = false;
            if let Ok(t) = out.cast::<TickResult>() {
                let t = t.get();
                let v = |a: &Py<PyArray1<f64>>| -> PyResult<Vec<f64>> {
                    Ok(a.bind(py).readonly().as_slice()?.to_vec())
                };
                tick.motors = motors_of(&v(&t.motors)?).map_err(|e| e.into_py(py))?;
                tick.control = aps_core::model::Control::from_column_slice(&v(&t.control)?);
                tick.reference = State::from_column_slice(&v(&t.reference)?);
                tick.done = t.done;
                tick.solve = t.solve;
                let events: Vec<aps_autopilot::Event> = pythonize::depythonize(t.events.bind(py))
                    .map_err(|e| {
                    Failure::invalid(format!("the tick's events: {e}")).into_py(py)
                })?;
                for e in events {
                    tick.push_event(e);
                }
            } else {
                let m: Vec<f64> = out.extract().map_err(|_| {
                    Failure::invalid(format!(
                        "an answer returns four motor forces (N) or a TickResult, got {}",
                        out.get_type()
                    ))
                    .into_py(py)
                })?;
                tick.motors = motors_of(&m).map_err(|e| e.into_py(py))?;
                tick.reference = sensed.estimate;
            }
            Ok(())
        });
        match r {
            Ok(()) => Ok(aps_sim::step::Answered::default()),
            Err(e) => {
                *self.raised = Some(e);
                Err(Failure::new(Kind::Internal, "the answer raised"))
            }
        }
    }
}

/// The world side of a mission judged by its referee (see `aps.Referee`): stepped by
/// `step(answer)`, the one mission step with `answer` answering the ticks.
struct Judging {
    sim: Option<aps_sim::mission::SimSide>,
    summary: Option<MissionSummary>,
    log: Collect,
    tick: aps_autopilot::Tick,
    clock: MonotonicClock,
}

/// The judge of a mission and the world it judges (see `aps.Referee`).
#[pyclass(module = "aps._aps", frozen)]
pub(crate) struct Referee {
    inner: Mutex<Judging>,
    flowers: Vec<[f64; 4]>,
    field: (f64, f64, f64, f64),
    ceiling: f64,
    standoff: f64,
    reach_tolerance: f64,
    dwell: f64,
}

impl Referee {
    fn with<T: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Judging) -> Result<T, Failure> + Send,
    ) -> PyResult<T> {
        crate::locked(py, &self.inner, f)
    }
}

impl Judging {
    /// Steps up to `steps` periods with `answer`; returns the end once the mission ended (and
    /// finishes it).
    fn run<A: aps_sim::step::Answer>(
        &mut self,
        answer: A,
        steps: usize,
        motors: Option<Vector4<f64>>,
    ) -> Result<Option<MissionEnd>, A::Error>
    where
        A::Error: From<Failure>,
    {
        let Some(sim) = self.sim.as_mut() else {
            return Err(Failure::new(
                Kind::Mission,
                "the mission has ended: read its summary, or make a new Referee to fly again",
            )
            .into());
        };
        let clock = self.clock;
        let mut drones = [aps_sim::step::Drone::new(
            answer,
            std::mem::take(&mut self.tick),
        )];
        let mut end = Ok(None);
        for _ in 0..steps {
            if let Some(m) = motors {
                drones[0].override_motors(m);
            }
            match aps_sim::step::step(sim, &mut drones, &clock, false, &mut self.log) {
                Ok(None) => {}
                other => {
                    end = other;
                    break;
                }
            }
        }
        let [d] = drones;
        self.tick = d.into_parts().1;
        if let Ok(Some(e)) = &end
            && let Some(sim) = self.sim.take()
        {
            self.summary = Some(sim.finish(e.clone(), 0.0, &mut self.log));
        }
        end
    }
}

#[pymethods]
impl Referee {
    #[new]
    fn new(py: Python<'_>, spec: Spec) -> PyResult<Self> {
        guarded(py, move || {
            let cfg = spec.config_forcing_repeatable()?;
            let (params, map, settings) = mission_parts(&cfg)?;
            let vehicle = aps_core::vehicle::Vehicle::new(params)?;
            let period = settings.autopilot.pilot.tracker.period();
            let (mut sim, _, _) =
                aps_sim::mission::SimSide::new(&vehicle, &map, &settings, period)?;
            let mut log = Collect::default();
            sim.start(&mut log);
            let r = sim.referee();
            let f = *r.field();
            let a = &settings.autopilot;
            Ok(Referee {
                flowers: map
                    .flowers()
                    .iter()
                    .map(|f| [f64::from(f.id), f.position.x, f.position.y, f.position.z])
                    .collect(),
                field: (f.x_min, f.x_max, f.y_min, f.y_max),
                ceiling: r.ceiling(),
                standoff: a.standoff,
                reach_tolerance: a.reach_tolerance,
                dwell: a.dwell,
                inner: Mutex::new(Judging {
                    sim: Some(sim),
                    summary: None,
                    log,
                    tick: aps_autopilot::Tick::with_capacity(64, 64),
                    clock: MonotonicClock::new(),
                }),
            })
        })
    }

    /// Steps up to `steps` periods, `answer` answering each tick: an `aps.Autopilot` (stepped
    /// natively), or a callable `answer(time, estimate, detections) -> motors (4,) |
    /// TickResult`; `motors` (4 forces, N) replace the answer's commands. Returns the end (a
    /// dict) once the mission ended.
    #[pyo3(signature = (answer, steps=1, motors=None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        answer: &Bound<'py, PyAny>,
        steps: usize,
        motors: Option<Vec<f64>>,
    ) -> PyResult<Option<Bound<'py, PyAny>>> {
        let motors = motors
            .as_deref()
            .map(motors_of)
            .transpose()
            .map_err(|e| e.into_py(py))?;
        let end = if let Ok(a) = answer.cast::<Autopilot>() {
            let a = a.get();
            guarded(py, || {
                let mut j = self
                    .inner
                    .lock()
                    .map_err(|_| Failure::new(Kind::Internal, "the referee was poisoned"))?;
                let mut ap = a
                    .inner
                    .lock()
                    .map_err(|_| Failure::new(Kind::Internal, "the autopilot was poisoned"))?;
                j.run(Failing(&mut ap), steps, motors)
            })?
        } else if answer.is_callable() {
            let f = answer.clone().unbind();
            let mut raised = None;
            let r = guarded(py, || {
                let mut j = self
                    .inner
                    .lock()
                    .map_err(|_| Failure::new(Kind::Internal, "the referee was poisoned"))?;
                j.run(
                    PyAnswer {
                        f: &f,
                        raised: &mut raised,
                    },
                    steps,
                    motors,
                )
            });
            if let Some(e) = raised {
                return Err(e);
            }
            r?
        } else {
            return Err(Failure::invalid(format!(
                "answer must be an aps.Autopilot or a callable (time, estimate, detections), got {}",
                answer.get_type()
            ))
            .into_py(py));
        };
        end.map(|e| crate::env::to_python(py, &e)).transpose()
    }

    /// The judged events so far: dicts `{"time": …, "kind": …, …}`.
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let list = self.with(py, |j| Ok(j.log.events.clone()))?;
        let out = pyo3::types::PyList::empty(py);
        for (t, e) in &list {
            let d = crate::env::to_python(py, e)?;
            d.set_item("time", *t)?;
            out.append(d)?;
        }
        Ok(out.into_any())
    }

    /// The summary (a dict, as `summary.json`): the final one once the mission ended, else the
    /// summary so far (ended "interrupted").
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let s = self.with(py, |j| {
            Ok(match (&j.summary, &j.sim) {
                (Some(s), _) => s.clone(),
                (None, Some(sim)) => sim.summary(MissionEnd::Interrupted),
                (None, None) => return Err(Failure::new(Kind::Internal, "no summary")),
            })
        })?;
        crate::env::to_python(py, &s)
    }

    /// Whether the mission has ended.
    #[getter]
    fn done(&self, py: Python<'_>) -> PyResult<bool> {
        self.with(py, |j| Ok(j.sim.is_none()))
    }

    /// Mission time (s).
    #[getter]
    fn time(&self, py: Python<'_>) -> PyResult<f64> {
        self.with(py, |j| {
            Ok(match (&j.sim, &j.summary) {
                (Some(sim), _) => sim.world().time(),
                (None, Some(s)) => s.mission_time,
                (None, None) => 0.0,
            })
        })
    }

    /// The true state `(12,)` now.
    fn truth<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = self.with(py, |j| {
            j.sim
                .as_ref()
                .map(|s| s.world().truth())
                .ok_or_else(|| Failure::new(Kind::Mission, "the mission has ended"))
        })?;
        Ok(x.as_slice().to_vec().into_pyarray(py))
    }

    /// The true flowers, `(N, 4)` rows (id, x, y, z).
    fn flowers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v: Vec<f64> = self.flowers.iter().flatten().copied().collect();
        rows(py, v.len() / 4, 4, v)
    }

    /// The field (x_min, x_max, y_min, y_max) in m.
    #[getter]
    fn field(&self) -> (f64, f64, f64, f64) {
        self.field
    }

    /// The survey altitude (m): the referee ends a flight 20 m above it.
    #[getter]
    fn ceiling(&self) -> f64 {
        self.ceiling
    }

    /// Height of a flower's pose above the flower (m).
    #[getter]
    fn standoff(&self) -> f64 {
        self.standoff
    }

    /// Largest distance from a flower's pose that still pollinates (m).
    #[getter]
    fn reach_tolerance(&self) -> f64 {
        self.reach_tolerance
    }

    /// How long the vehicle dwells at a flower (s).
    #[getter]
    fn dwell(&self) -> f64 {
        self.dwell
    }
}

/// The native autopilot as an answerer whose errors are the bindings' failures.
struct Failing<'a>(&'a mut aps_autopilot::Autopilot);

impl aps_sim::step::Answer for Failing<'_> {
    type Error = Failure;

    fn answer(
        &mut self,
        sensed: &aps_sim::mission::Sensed,
        frame: Option<&CameraFrame<'_>>,
        clock: &dyn aps_core::clock::Clock,
        tick: &mut aps_autopilot::Tick,
    ) -> Result<aps_sim::step::Answered, Failure> {
        Ok(self.0.answer(sensed, frame, clock, tick)?)
    }
}
