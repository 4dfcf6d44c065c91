//! Missions stepped from Python: `aps.Mission` (the autopilot flying in the judged world, one
//! period at a time, optionally with the user's motor commands; `aps.MissionResult` when
//! flown to its end) and `aps.Autopilot` (the onboard side alone, for a loop of the user's
//! around `aps.World`; `aps.TickResult` per tick).

use std::sync::Mutex;

use nalgebra::{Point3, Vector4};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use aps_core::camera::{CameraFrame, Detection};
use aps_core::clock::MonotonicClock;
use aps_sim::mission::{Event, MissionEnd, MissionObserver, MissionSummary, Sample};

use crate::args::{self, Config, Kwargs, Overrides, rows_of};
use crate::{Failure, Kind, Spec, guarded, mission_parts};

/// The observer of a Python mission: every sample (at the configuration's log rate) and every
/// judged event, kept for the arrays and the event list; a fleet's with the drone of each.
#[derive(Default)]
pub(crate) struct Collect {
    pub(crate) samples: Vec<Sample>,
    pub(crate) events: Vec<(f64, Event)>,
    /// The drone being told of (a fleet's).
    drone: u32,
    /// The drone of each sample and of each event (a fleet's; empty for one drone).
    sample_drones: Vec<u32>,
    event_drones: Vec<u32>,
    fleet: bool,
}

impl MissionObserver for Collect {
    fn drone(&mut self, vehicle: usize) {
        self.fleet = true;
        self.drone = u32::try_from(vehicle).unwrap_or(u32::MAX);
    }
    fn sample(&mut self, s: &Sample) {
        self.samples.push(*s);
        if self.fleet {
            self.sample_drones.push(self.drone);
        }
    }
    fn event(&mut self, time: f64, e: &Event) {
        self.events.push((time, e.clone()));
        if self.fleet {
            self.event_drones.push(self.drone);
        }
    }
}

/// What a Python mission flies: one drone, or a fleet (`drones=K`).
enum Flown {
    One(Box<aps_sim::mission::Mission>),
    Fleet(Box<aps_sim::fleet::FleetMission>),
}

/// A finished mission's summary: one drone's, or a fleet's (serialised as it is).
#[derive(Clone, serde::Serialize)]
#[serde(untagged)]
pub(crate) enum Summary {
    One(Box<MissionSummary>),
    Fleet(Box<aps_sim::summary::FleetSummary>),
}

impl Summary {
    /// Mission time (s): a fleet's makespan.
    fn time(&self) -> f64 {
        match self {
            Summary::One(s) => s.mission_time,
            Summary::Fleet(s) => s.makespan,
        }
    }
}

impl Flown {
    fn world(&self) -> &aps_sim::world::World {
        match self {
            Flown::One(m) => m.world(),
            Flown::Fleet(m) => m.world(),
        }
    }
}

struct Flying {
    /// `None` once the mission has ended (its summary is then in `summary`).
    mission: Option<Flown>,
    summary: Option<Summary>,
    log: Collect,
    clock: MonotonicClock,
    /// Wall time spent stepping (s).
    wall: f64,
}

impl Flying {
    fn flying(&mut self) -> Result<&mut Flown, Failure> {
        self.mission.as_mut().ok_or_else(|| {
            Failure::new(
                Kind::Mission,
                "the mission has ended: read its summary, or make a new Mission to fly again",
            )
        })
    }

    /// Steps up to `steps` periods (the `motors`, if given, replacing the autopilot's: one
    /// drone only); returns the end once the mission ended (and finishes it).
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
            if let (Flown::Fleet(_), Some(_)) = (&m, motors) {
                self.log = log;
                return Err(Failure::invalid(
                    "motors= drives one drone: a fleet's drones fly on their autopilots (step() without motors)",
                ));
            }
            let mut outcome = Ok(());
            for _ in 0..steps {
                let r = match (&mut *m, &motors) {
                    (Flown::One(m), Some(f)) => m.step_with_motors(&clock, false, &mut log, f),
                    (Flown::One(m), None) => m.step(&clock, false, &mut log),
                    (Flown::Fleet(m), _) => m.step(&clock, false, &mut log),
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
            self.summary = Some(match m {
                Flown::One(m) => {
                    let wall = m.timed(self.wall);
                    Summary::One(Box::new(m.finish(e.clone(), wall, &mut self.log)))
                }
                Flown::Fleet(m) => {
                    let wall = m.timed(self.wall);
                    Summary::Fleet(Box::new(m.finish(e.clone(), wall, &mut self.log)))
                }
            });
        }
        Ok(end)
    }
}

/// Judged events as Python dicts `{"time": …, "kind": …, …}`.
pub(crate) fn events_list<'py>(
    py: Python<'py>,
    list: &[(f64, Event)],
) -> PyResult<Bound<'py, PyAny>> {
    drone_events_list(py, list, &[])
}

/// Judged events as Python dicts, each with the `drone` it is of (a fleet's: `drones` holds
/// one per event; empty: no `drone` key).
fn drone_events_list<'py>(
    py: Python<'py>,
    list: &[(f64, Event)],
    drones: &[u32],
) -> PyResult<Bound<'py, PyAny>> {
    let out = pyo3::types::PyList::empty(py);
    for (k, (t, e)) in list.iter().enumerate() {
        let d = crate::env::to_python(py, e)?;
        d.set_item("time", *t)?;
        if let Some(i) = drones.get(k) {
            d.set_item("drone", *i)?;
        }
        out.append(d)?;
    }
    Ok(out.into_any())
}

/// A mission flown in this process: the autopilot (planner, flight MPC, tracker, detection
/// map) flying in the simulated world, judged by the referee — what ``aps mission`` runs, to
/// run whole or one pilot period at a time.
///
/// ``config`` and the overrides are :func:`run_mission`'s. :meth:`run` flies to the end;
/// :meth:`step` flies one period, optionally with your own motor commands in place of the
/// autopilot's (the autopilot still ticks: its plan, hops and events go on and are judged).
///
/// >>> import aps
/// >>> m = aps.Mission(flowers=3, seed=1, repeatable=True)
/// >>> r = m.run()
/// >>> r.summary["end"]["kind"], r.summary["pollinated"]
/// ('completed', 3)
/// >>> r.steps["state"].shape[1]
/// 12
/// >>> r.summary == aps.run_mission(flowers=3, seed=1, repeatable=True)
/// True
///
/// With ``drones=K`` (and a fleet's other settings, see :func:`run_mission`) it flies a fleet:
/// the summary is the fleet's, :meth:`truth` is ``(K, 12)``, and the steps and events carry
/// the ``drone`` each is of.
///
/// >>> f = aps.Mission(config={"field": {"flowers": 6}}, perception=False, drones=2,
/// ...                 repeatable=True)
/// >>> f.truth().shape
/// (2, 12)
/// >>> r = f.run()
/// >>> r.summary["pollinated"], sorted(set(r.steps["drone"].tolist()))
/// (6, [0, 1])
#[pyclass(module = "aps", frozen)]
pub(crate) struct Mission {
    inner: Mutex<Flying>,
    /// One step's duration (s): the pilot period.
    #[pyo3(get)]
    period: f64,
}

/// A flown mission (what :meth:`Mission.run` returns).
///
/// Attributes:
///     summary: the summary (``summary.json``: ``end``, ``pollinated``, ``path_length``, …).
///     steps: the flight at the log rate (``log.rate_hz``, 50 Hz by default), as float64
///         arrays: ``time`` ``(T,)`` s; ``state`` ``(T, 12)`` the true state (position,
///         roll/pitch/yaw, velocity, angle rates); ``reference`` ``(T, 12)`` the state the
///         controller tracked; ``control`` ``(T, 4)`` [u1 total thrust N, u2..u4 torques N·m];
///         ``motor_forces`` ``(T, 4)`` N; ``wind`` ``(T, 3)`` m/s (:data:`STEP_ARRAYS`).
///     events: the judged mission events in order, each a dict with ``time`` and ``kind``
///         (``take_off``, ``survey``, ``detected``, ``pollinated`` with the flower and the
///         error, ``missed``, ``duplicate``, ``landed``, …).
#[pyclass(module = "aps", frozen)]
pub(crate) struct MissionResult {
    /// The summary (as ``summary.json``).
    #[pyo3(get)]
    summary: Py<PyAny>,
    /// The flight's arrays by name (see the class).
    #[pyo3(get)]
    steps: Py<PyAny>,
    /// The judged events in order.
    #[pyo3(get)]
    events: Py<PyAny>,
}

#[pymethods]
impl MissionResult {
    fn __repr__(&self, py: Python<'_>) -> String {
        let end = self
            .summary
            .bind(py)
            .get_item("end")
            .map_or_else(|_| "?".into(), |e| e.to_string());
        format!(
            "MissionResult(end={end}, events={})",
            self.events.bind(py).len().unwrap_or(0)
        )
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

/// The names of a mission's per-sample arrays, in order ([`Sample`]'s fields).
pub(crate) const STEP_ARRAYS: [&str; 6] = [
    "time",
    "state",
    "reference",
    "control",
    "motor_forces",
    "wind",
];

/// The samples as a dict of arrays by [`STEP_ARRAYS`]' names.
fn steps_dict<'py>(py: Python<'py>, s: &[Sample], drones: &[u32]) -> PyResult<Bound<'py, PyDict>> {
    type Column = fn(&Sample) -> &[f64];
    let columns: [(usize, Column); 5] = [
        (12, |s| s.state.as_slice()),
        (12, |s| s.reference.as_slice()),
        (4, |s| s.control.as_slice()),
        (4, |s| s.motor_forces.as_slice()),
        (3, |s| s.wind.as_slice()),
    ];
    let d = PyDict::new(py);
    let time: Vec<f64> = s.iter().map(|s| s.time).collect();
    d.set_item(STEP_ARRAYS[0], time.into_pyarray(py))?;
    for (name, (width, column)) in STEP_ARRAYS[1..].iter().zip(columns) {
        let flat: Vec<f64> = s.iter().flat_map(|x| column(x).to_vec()).collect();
        d.set_item(name, rows(py, s.len(), width, flat)?)?;
    }
    if !drones.is_empty() {
        d.set_item("drone", drones.to_vec().into_pyarray(py))?;
    }
    if s.iter().any(|x| x.soc.is_some()) {
        // The battery's state of charge (with `autopilot.battery.capacity_wh` set).
        let soc: Vec<f64> = s.iter().map(|x| x.soc.unwrap_or(f64::NAN)).collect();
        d.set_item("soc", soc.into_pyarray(py))?;
    }
    Ok(d)
}

#[pymethods]
impl Mission {
    #[new]
    #[pyo3(signature = (config=None, **overrides))]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        overrides: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let spec = Spec::given(config, overrides, Overrides::Mission)?;
        let fleet = spec.fleet;
        guarded(py, move || {
            let cfg = spec.config()?;
            let (params, map, settings) = mission_parts(&cfg)?;
            let mut log = Collect::default();
            let mission = match fleet {
                None => {
                    let mut m = aps_sim::mission::Mission::new(&params, &map, &settings)?;
                    m.start(&mut log)?;
                    Flown::One(Box::new(m))
                }
                Some(f) => {
                    let mut m = aps_sim::fleet::FleetMission::new(&params, &map, &settings, &f)?;
                    m.start(&mut log)?;
                    Flown::Fleet(Box::new(m))
                }
            };
            let period = settings.autopilot.pilot.tracker.period();
            Ok(Mission {
                inner: Mutex::new(Flying {
                    mission: Some(mission),
                    summary: None,
                    log,
                    clock: MonotonicClock::new(),
                    wall: 0.0,
                }),
                period,
            })
        })
    }

    /// Flies one pilot period, with the autopilot's motor commands or ``motors`` (4 forces
    /// in N; the motors clamp them to [0, F_max]) in their place.
    ///
    /// Returns:
    ///     ``None`` while flying; the end (``{"kind": "completed"}``, ``{"kind": "crashed",
    ///     "reason": …}``, …) on the step the mission ends.
    ///
    /// Raises:
    ///     InvalidInputError: ``motors`` is not four finite numbers.
    ///     MissionError: the mission has already ended, or the simulation failed.
    #[pyo3(signature = (motors=None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        motors: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Option<Bound<'py, PyAny>>> {
        let motors = args::optional_motors(motors)?;
        let end = crate::locked(py, &self.inner, move |m| m.advance(1, motors))?;
        end.map(|e| crate::env::to_python(py, &e)).transpose()
    }

    /// Flies the mission to its end (from where it is) and returns the result.
    ///
    /// Args:
    ///     progress: print the mission time to stderr as it goes; default: when stderr is a
    ///         terminal.
    #[pyo3(signature = (progress=None))]
    fn run(&self, py: Python<'_>, progress: Option<bool>) -> PyResult<MissionResult> {
        let stderr = py.import("sys")?.getattr("stderr")?;
        let progress = progress.unwrap_or_else(|| {
            stderr
                .call_method0("isatty")
                .and_then(|t| t.extract::<bool>())
                .unwrap_or(false)
        });
        let show = |line: String| -> PyResult<()> {
            stderr.call_method1("write", (line,))?;
            stderr.call_method0("flush")?;
            Ok(())
        };
        // Chunks of 2 s of mission time: Ctrl-C is seen between them.
        let chunk = ((2.0 / self.period).round() as usize).max(1);
        let mut shown = std::time::Instant::now();
        while !self.done(py)? {
            crate::locked(py, &self.inner, move |m| m.advance(chunk, None))?;
            py.check_signals()?;
            if progress && shown.elapsed().as_secs_f64() > 0.5 {
                shown = std::time::Instant::now();
                show(format!("\rmission: t = {:7.1} s", self.time(py)?))?;
            }
        }
        if progress {
            show(format!("\rmission: t = {:7.1} s, done\n", self.time(py)?))?;
        }
        Ok(MissionResult {
            summary: self.summary(py)?.map_or_else(|| py.None(), Bound::unbind),
            steps: self.steps(py)?.into_any().unbind(),
            events: self.events(py)?.unbind(),
        })
    }

    /// Mission time (s).
    #[getter]
    fn time(&self, py: Python<'_>) -> PyResult<f64> {
        crate::locked(py, &self.inner, |m| {
            Ok(match &m.mission {
                Some(x) => x.world().time(),
                None => m.summary.as_ref().map_or(0.0, Summary::time),
            })
        })
    }

    /// Whether the mission has ended (:attr:`summary` is then set).
    #[getter]
    fn done(&self, py: Python<'_>) -> PyResult<bool> {
        crate::locked(py, &self.inner, |m| Ok(m.mission.is_none()))
    }

    /// The summary once the mission has ended (a dict, as ``summary.json``), else ``None``.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let s = crate::locked(py, &self.inner, |m| Ok(m.summary.clone()))?;
        s.map(|s| crate::env::to_python(py, &s)).transpose()
    }

    /// The true state ``(12,)`` now (while flying); a fleet's ``(K, 12)``, or drone
    /// ``drone``'s ``(12,)``.
    #[pyo3(signature = (drone=None))]
    fn truth<'py>(&self, py: Python<'py>, drone: Option<usize>) -> PyResult<Bound<'py, PyAny>> {
        let (k, v) = crate::locked(py, &self.inner, |m| {
            let f = m.flying()?;
            let w = f.world();
            let fleet = matches!(f, Flown::Fleet(_));
            let drones = drone_index(drone, w.vehicles())?;
            let v: Vec<f64> = drones
                .clone()
                .flat_map(|i| w.truth(i).as_slice().to_vec())
                .collect();
            Ok(((fleet && drone.is_none()).then_some(drones.len()), v))
        })?;
        match k {
            Some(k) => Ok(rows(py, k, 12, v)?.into_any()),
            None => Ok(v.into_pyarray(py).into_any()),
        }
    }

    /// The autopilot's plan ahead ``(K, 3)`` (while flying); a fleet's drone ``drone``'s
    /// (default 0; empty while the world's failsafe flies a lost drone).
    #[pyo3(signature = (drone=None))]
    fn plan<'py>(
        &self,
        py: Python<'py>,
        drone: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v = crate::locked(py, &self.inner, |m| {
            let f = m.flying()?;
            let n = f.world().vehicles();
            let i = drone_index(drone, n)?.start;
            Ok(match f {
                Flown::One(m) => flat_points(m.autopilot().plan()),
                Flown::Fleet(m) => m.drones()[i]
                    .answerer()
                    .autopilot()
                    .map_or_else(Vec::new, |a| flat_points(a.plan())),
            })
        })?;
        rows(py, v.len() / 3, 3, v)
    }

    /// The judged events so far (see :class:`MissionResult`).
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (list, drones) = crate::locked(py, &self.inner, |m| {
            Ok((m.log.events.clone(), m.log.event_drones.clone()))
        })?;
        drone_events_list(py, &list, &drones)
    }

    /// The samples so far (see :class:`MissionResult`).
    fn steps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (samples, drones) = crate::locked(py, &self.inner, |m| {
            Ok((m.log.samples.clone(), m.log.sample_drones.clone()))
        })?;
        steps_dict(py, &samples, &drones)
    }
}

/// The drones `drone` names among `n` (all of them for `None`), or why it names none.
fn drone_index(drone: Option<usize>, n: usize) -> Result<std::ops::Range<usize>, Failure> {
    match drone {
        None => Ok(0..n),
        Some(i) if i < n => Ok(i..i + 1),
        Some(i) => Err(Failure::invalid(format!(
            "there is no drone {i}: the mission flies {n} (0 to {})",
            n - 1
        ))),
    }
}

/// Points as flat `x, y, z` values.
fn flat_points(p: &[Point3<f64>]) -> Vec<f64> {
    p.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

/// The onboard autopilot alone — detection map, receding-horizon planner, flight MPC and
/// tracker — for a loop of your own, e.g. around :class:`World` with a disturbance or a
/// sensor model of yours. Built from the same ``config`` and overrides as :class:`World`,
/// so that the two describe one mission.
///
/// >>> import aps
/// >>> w = aps.World(flowers=2, seed=1)
/// >>> a = aps.Autopilot(flowers=2, seed=1)
/// >>> a.command("start")
/// >>> for _ in range(400):                  # 2 s
/// ...     out = a.tick(w.time, w.estimate(), w.detections())
/// ...     w.step(out.motors)
/// >>> bool(w.truth()[2] > 0.5)              # climbing to its survey height
/// True
#[pyclass(module = "aps", frozen)]
pub(crate) struct Autopilot {
    pub(crate) inner: Mutex<aps_autopilot::Autopilot>,
    clock: MonotonicClock,
}

/// What one :meth:`Autopilot.tick` answered.
#[pyclass(module = "aps", frozen)]
pub(crate) struct TickResult {
    /// ``(4,)`` motor thrust commands (N) until the next tick.
    #[pyo3(get)]
    pub(crate) motors: Py<PyArray1<f64>>,
    /// ``(4,)`` the controls behind them [u1 thrust N, u2..u4 torques N·m].
    #[pyo3(get)]
    pub(crate) control: Py<PyArray1<f64>>,
    /// ``(12,)`` the state being tracked.
    #[pyo3(get)]
    pub(crate) reference: Py<PyArray1<f64>>,
    /// The motors are off and the mission is over.
    #[pyo3(get)]
    pub(crate) done: bool,
    /// What the autopilot did in the tick: dicts with ``kind`` (``take_off``, ``detected``,
    /// ``plan_changed``, ``hop_started``, ``flower_done``, …).
    #[pyo3(get)]
    pub(crate) events: Py<PyAny>,
    /// When the tick re-solved the flight MPC, what it did (``"Solved"``,
    /// ``"SolveFailedKeptPlan"``, …), else ``None``.
    #[pyo3(get)]
    pub(crate) mpc_action: Option<String>,
    /// The wall time of that control step (s), else ``None``.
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
            if self.done { "True" } else { "False" },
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

/// A frame's detections: rows (id, offset x, y, z from the camera, m).
fn detections_of(rows: &[[f64; 4]]) -> Result<Vec<Detection>, Failure> {
    rows.iter()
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
    #[pyo3(signature = (config=None, **overrides))]
    fn new(py: Python<'_>, config: Config, overrides: Option<Kwargs>) -> PyResult<Self> {
        Overrides::Stepped.build(py, config, overrides, |(_, vehicle, map, settings)| {
            let autopilot = aps_sim::mission::autopilot_of(&vehicle, &map, &settings)?;
            Ok(Autopilot {
                inner: Mutex::new(autopilot),
                clock: MonotonicClock::new(),
            })
        })
    }

    /// An operator's command: ``"start"`` (take off, or resume), ``"pause"``,
    /// ``"return_home"``, ``"land"``.
    ///
    /// Raises:
    ///     InvalidInputError: an unknown command.
    ///     MissionError: the command makes no sense now (e.g. ``pause`` before take-off).
    fn command(&self, py: Python<'_>, command: &str) -> PyResult<()> {
        use aps_autopilot::Command;
        let c = match command {
            "start" => Command::Start,
            "pause" => Command::Pause,
            "return_home" => Command::ReturnHome,
            "land" => Command::Land,
            other => {
                return Err(Failure::invalid(format!(
                    "unknown command `{other}`: use start, pause, return_home or land"
                ))
                .into());
            }
        };
        crate::locked(py, &self.inner, move |a| {
            a.command(c)
                .map_err(|e| Failure::new(Kind::Mission, e.to_string()))
        })
    }

    /// One tick at mission time ``time`` (s) on the state ``estimate`` ``(12,)`` and, if
    /// the camera took a frame now, its ``detections`` ``(K, 4)`` (id, offset x, y, z from
    /// the camera, m; :meth:`World.detections`).
    #[pyo3(signature = (time, estimate, detections=None))]
    fn tick(
        &self,
        py: Python<'_>,
        time: f64,
        estimate: &Bound<'_, PyAny>,
        detections: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<TickResult> {
        if !time.is_finite() {
            return Err(Failure::invalid(format!("time must be finite, got {time}")).into());
        }
        let x = args::state(estimate, "estimate", false)?;
        let found = match detections.filter(|d| !d.is_none()) {
            Some(d) => Some(detections_of(&rows_of::<4>(d, "detections")?)?),
            None => None,
        };
        let clock = self.clock;
        let out = crate::locked(py, &self.inner, move |a| {
            let frame = found.as_deref().map(|detections| {
                CameraFrame::of_detections(Point3::new(x[0], x[1], x[2]), detections)
            });
            let mut out = a.new_tick();
            a.tick(time, &x, frame.as_ref(), &clock, &mut out)
                .map_err(|e| Failure::new(Kind::Mission, e.to_string()))?;
            Ok(out)
        })?;
        TickResult::of(py, &out)
    }

    /// The plan ahead ``(K, 3)``: the poses still to visit, in order.
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v = crate::locked(py, &self.inner, |a| Ok(flat_points(a.plan())))?;
        rows(py, v.len() / 3, 3, v)
    }

    /// The flower candidates confirmed so far, ``(K, 4)`` rows (id, x, y, z).
    fn candidates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v = crate::locked(py, &self.inner, |a| {
            Ok(a.map()
                .confirmed()
                .flat_map(|(id, p)| [f64::from(id), p.x, p.y, p.z])
                .collect::<Vec<f64>>())
        })?;
        rows(py, v.len() / 4, 4, v)
    }

    /// The progress as a checkpoint (what ``aps node autopilot --checkpoint`` writes).
    fn checkpoint<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = crate::locked(py, &self.inner, |a| Ok(a.checkpoint()))?;
        crate::env::to_python(py, &c)
    }
}
