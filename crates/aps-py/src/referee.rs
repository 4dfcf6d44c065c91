//! `aps.Referee`: the world side of a mission judged by its referee, stepped from Python by the
//! one mission step ([`aps_sim::step::step`]) with an answerer: the native autopilot, or a
//! Python callable ([`PyAnswer`], the Python stand-in of [`aps_sim::step::Answer`]).

use std::sync::Mutex;

use nalgebra::Vector4;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;

use aps_core::camera::CameraFrame;
use aps_core::clock::MonotonicClock;
use aps_core::model::State;
use aps_sim::mission::{MissionEnd, MissionSummary};

use crate::args::{self, Config, Kwargs, Overrides};
use crate::mission::{Autopilot, Collect, TickResult, motors_of, rows};
use crate::{Failure, Kind, guarded};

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

/// The judge of a mission and the world it judges, stepped with an answerer of yours: each
/// :meth:`step` is the mission's one step (the same as :class:`Mission`'s and ``aps mission``'s,
/// written once in Rust) — the world senses, ``answer`` answers the tick, the referee judges
/// the answer on the truth (pollinated when the vehicle settled and stayed within the reach
/// tolerance of the true flower's pose through the dwell; missed, duplicate or false positive
/// otherwise; a crash, leaving the field, the time limit), the world steps. Built from the same
/// ``config`` and overrides as the :class:`Autopilot` it judges.
///
/// ``answer`` is an :class:`Autopilot` (stepped natively, as :class:`Mission` steps it) or a
/// callable ``answer(time, estimate, detections)`` of yours that returns four motor forces
/// (N) or a :class:`TickResult` (e.g. an :class:`Autopilot`'s, changed): a controller, a
/// sensor model or a fault of your own in the loop.
///
/// >>> import aps
/// >>> r = aps.Referee(flowers=2, seed=1)
/// >>> a = aps.Autopilot(flowers=2, seed=1)
/// >>> a.command("start")
/// >>> end = None
/// >>> while end is None:
/// ...     end = r.step(a, steps=1000)
/// >>> end, r.summary()["pollinated"]
/// ({'kind': 'completed'}, 2)
#[pyclass(module = "aps", frozen)]
pub(crate) struct Referee {
    inner: Mutex<Judging>,
    flowers: Vec<[f64; 4]>,
    /// The field: (x_min, x_max, y_min, y_max) in m.
    #[pyo3(get)]
    field: (f64, f64, f64, f64),
    /// The survey altitude (m); a flight more than 20 m above it has left the field.
    #[pyo3(get)]
    ceiling: f64,
    /// Height of a flower's pose above the flower (m).
    #[pyo3(get)]
    standoff: f64,
    /// Largest distance from a flower's pose that still pollinates (m).
    #[pyo3(get)]
    reach_tolerance: f64,
    /// How long the vehicle dwells at a flower (s).
    #[pyo3(get)]
    dwell: f64,
}

impl Judging {
    /// Steps up to `steps` periods with `answer`; returns the end once the mission ended (and
    /// finishes it).
    fn run<A: aps_sim::step::Answer>(
        &mut self,
        answer: A,
        steps: usize,
        motors: Option<Vector4<f64>>,
    ) -> Result<Option<MissionEnd>, Failure>
    where
        Failure: From<A::Error>,
    {
        let Some(sim) = self.sim.as_mut() else {
            return Err(Failure::new(
                Kind::Mission,
                "the mission has ended: read its summary, or make a new Referee to fly again",
            ));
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
                    end = other.map_err(Failure::from);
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
    #[pyo3(signature = (config=None, **overrides))]
    fn new(py: Python<'_>, config: Config, overrides: Option<Kwargs>) -> PyResult<Self> {
        Overrides::Stepped.build(py, config, overrides, |(_, vehicle, map, settings)| {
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

    /// Up to ``steps`` pilot periods, ``answer`` answering each tick (``motors``, four
    /// forces in N, in place of its commands); returns how the mission ended (``{"kind":
    /// "completed"}``, ``{"kind": "crashed", "reason": …}``, …) once it has, else ``None``.
    ///
    /// Raises:
    ///     MissionError: the mission has ended.
    ///     InvalidInputError: an answer that is neither motors nor a :class:`TickResult`.
    #[pyo3(signature = (answer, steps=1, motors=None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        answer: &Bound<'py, PyAny>,
        steps: usize,
        motors: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Option<Bound<'py, PyAny>>> {
        let motors = args::optional_motors(motors)?;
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
                j.run(&mut *ap, steps, motors)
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

    /// The judged events so far (``{"time": …, "kind": "pollinated", …}``).
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let list = crate::locked(py, &self.inner, |j| Ok(j.log.events.clone()))?;
        crate::mission::events_list(py, &list)
    }

    /// The summary (as ``summary.json``): the final one once the mission has ended, else the
    /// summary so far (ended ``interrupted``).
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let s = crate::locked(py, &self.inner, |j| {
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
        crate::locked(py, &self.inner, |j| Ok(j.sim.is_none()))
    }

    /// Mission time (s).
    #[getter]
    fn time(&self, py: Python<'_>) -> PyResult<f64> {
        crate::locked(py, &self.inner, |j| {
            Ok(match (&j.sim, &j.summary) {
                (Some(sim), _) => sim.world().time(),
                (None, Some(s)) => s.mission_time,
                (None, None) => 0.0,
            })
        })
    }

    /// The true state ``(12,)`` now — the judge's knowledge, not the autopilot's.
    fn truth<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = crate::locked(py, &self.inner, |j| {
            j.sim
                .as_ref()
                .map(|s| s.world().truth(0))
                .ok_or_else(|| Failure::new(Kind::Mission, "the mission has ended"))
        })?;
        Ok(x.as_slice().to_vec().into_pyarray(py))
    }

    /// The true flowers ``(N, 4)`` (id, x, y, z) — the judge's knowledge, not the
    /// autopilot's.
    fn flowers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v: Vec<f64> = self.flowers.iter().flatten().copied().collect();
        rows(py, v.len() / 4, 4, v)
    }
}
