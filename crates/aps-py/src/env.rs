//! The Gymnasium core stepped from Python (`aps.gym`): `Envs`, one or many
//! [`aps_sim::env::Env`]s stepped in one native call, with their results as numpy arrays in a
//! frozen `EnvSteps`.

use std::sync::Mutex;

use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;

use aps_core::clock::MonotonicClock;
use aps_sim::env::{ActionMode, Env, EnvSettings};

use crate::{Failure, Spec, guarded};

/// One step of every environment of an `Envs` (see `aps.gym`).
#[pyclass(module = "aps._aps", frozen)]
pub(crate) struct EnvSteps {
    /// `(n, D)` observations after the step (after a reset where one was done).
    #[pyo3(get)]
    obs: Py<PyArray2<f64>>,
    /// `(n,)` rewards.
    #[pyo3(get)]
    reward: Py<PyArray1<f64>>,
    /// `(n,)` the episode is over.
    #[pyo3(get)]
    terminated: Py<PyArray1<bool>>,
    /// `(n,)` the episode was cut at `max_time`.
    #[pyo3(get)]
    truncated: Py<PyArray1<bool>>,
    /// `(n,)` flowers pollinated in the episode so far.
    #[pyo3(get)]
    pollinated: Py<PyArray1<i64>>,
    /// `(n,)` mission time (s).
    #[pyo3(get)]
    time: Py<PyArray1<f64>>,
    /// `(n,)` the mission ended (a crash, leaving the field, its time limit): `Envs.end(i)`.
    #[pyo3(get)]
    ended: Py<PyArray1<bool>>,
    /// `(n,)` this step was a reset (its action ignored: the episode had ended at the last).
    #[pyo3(get)]
    reset: Py<PyArray1<bool>>,
}

/// One step of one environment (`Envs.step_one`): its observation and scalars.
#[pyclass(module = "aps._aps", frozen)]
pub(crate) struct EnvStep {
    /// `(D,)` the observation after the step.
    #[pyo3(get)]
    obs: Py<PyArray1<f64>>,
    /// The reward.
    #[pyo3(get)]
    reward: f64,
    /// The episode is over.
    #[pyo3(get)]
    terminated: bool,
    /// The episode was cut at `max_time`.
    #[pyo3(get)]
    truncated: bool,
    /// Flowers pollinated in the episode so far.
    #[pyo3(get)]
    pollinated: usize,
    /// Mission time (s).
    #[pyo3(get)]
    time: f64,
    /// The mission ended (a crash, leaving the field, its time limit): `Envs.end(i)`.
    #[pyo3(get)]
    ended: bool,
}

/// One step's results, before they become numpy arrays.
struct Batch {
    obs: Vec<f64>,
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    pollinated: Vec<i64>,
    time: Vec<f64>,
    ended: Vec<bool>,
    reset: Vec<bool>,
}

struct Inner {
    envs: Vec<Env>,
    /// Each environment's seed of its first episode; the next are drawn on from it.
    seeds: Vec<u64>,
    episodes: Vec<u64>,
    /// Ended at the last step: reset at the next (autoreset).
    pending: Vec<bool>,
    clock: MonotonicClock,
}

impl Inner {
    fn reset(&mut self, i: usize, seed: Option<u64>) -> Result<(), Failure> {
        let seed = match seed {
            Some(s) => {
                self.seeds[i] = s;
                self.episodes[i] = 0;
                s
            }
            None => {
                self.episodes[i] += 1;
                // The next episodes of env i: seeds no other env of the batch draws.
                self.seeds[i].wrapping_add(self.episodes[i] * self.envs.len() as u64)
            }
        };
        self.pending[i] = false;
        Ok(self.envs[i].reset(seed)?)
    }

    fn observe(&mut self) -> Result<Vec<f64>, Failure> {
        let d = self.envs.first().map_or(0, |e| e.observation_len());
        let mut obs = vec![0.0; self.envs.len() * d];
        for (e, row) in self.envs.iter_mut().zip(obs.chunks_exact_mut(d.max(1))) {
            e.observe(row)?;
        }
        Ok(obs)
    }
}

/// Pollination environments over one mission's configuration (see `aps.gym`).
#[pyclass(module = "aps._aps")]
pub(crate) struct Envs {
    inner: Mutex<Inner>,
    action_len: usize,
    observation_len: usize,
    low: Vec<f64>,
    high: Vec<f64>,
}

#[pymethods]
impl Envs {
    #[new]
    #[pyo3(signature = (config, *, flowers, wind, vehicle, action, max_detections, energy_weight, max_time, n))]
    #[allow(clippy::too_many_arguments)] // the Python signature: keyword arguments
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        flowers: Option<usize>,
        wind: Option<f64>,
        vehicle: Option<String>,
        action: String,
        max_detections: usize,
        energy_weight: f64,
        max_time: f64,
        n: usize,
    ) -> PyResult<Self> {
        let spec = Spec::new(config, flowers, None, wind, None, vehicle, true)?;
        guarded(py, move || {
            let action = match action.as_str() {
                "hop" => ActionMode::Hop,
                "motors" => ActionMode::Motors,
                other => {
                    return Err(Failure::invalid(format!(
                        "action must be 'hop' or 'motors', got {other:?}"
                    )));
                }
            };
            if n == 0 {
                return Err(Failure::invalid(
                    "the number of environments must be at least 1",
                ));
            }
            let (cfg, vehicle, _, settings) = crate::stepped_parts(spec)?;
            let env_settings = EnvSettings {
                action,
                max_detections,
                energy_weight,
                max_time,
            };
            let envs = (0..n)
                .map(|_| Env::from_config(&vehicle, &cfg, env_settings))
                .collect::<Result<Vec<_>, _>>()?;
            let (low, high) = envs[0].action_bounds();
            Ok(Envs {
                action_len: envs[0].action_len(),
                observation_len: envs[0].observation_len(),
                low,
                high,
                inner: Mutex::new(Inner {
                    seeds: vec![settings.seed; n],
                    episodes: vec![0; n],
                    pending: vec![false; n],
                    envs,
                    clock: MonotonicClock::new(),
                }),
            })
        })
    }

    /// How many environments.
    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        crate::locked(py, &self.inner, |i| Ok(i.envs.len()))
    }

    /// The bounds of an action: `(low, high)`, each `(A,)`.
    fn action_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        (
            self.low.clone().into_pyarray(py),
            self.high.clone().into_pyarray(py),
        )
    }

    /// The length of an observation.
    #[getter]
    fn observation_len(&self) -> usize {
        self.observation_len
    }

    /// Resets every environment, env `i` with `seeds[i]`; returns the observations `(n, D)`.
    fn reset<'py>(&self, py: Python<'py>, seeds: Vec<u64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let d = self.observation_len;
        let obs = crate::locked(py, &self.inner, move |inner| {
            if seeds.len() != inner.envs.len() {
                return Err(Failure::invalid(format!(
                    "one seed per environment: {} environments, {} seeds",
                    inner.envs.len(),
                    seeds.len()
                )));
            }
            for (i, s) in seeds.into_iter().enumerate() {
                inner.reset(i, Some(s))?;
            }
            inner.observe()
        })?;
        rows(py, d, obs)
    }

    /// One action per environment (`actions` `(n, A)`); with `autoreset`, an environment whose
    /// episode ended at the last step is reset instead (its action ignored, its reward 0), as
    /// Gymnasium's vector environments do (autoreset "next step"). Without it, stepping an
    /// ended episode is an error.
    fn step(
        &self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f64>,
        autoreset: bool,
    ) -> PyResult<EnvSteps> {
        let a = actions.as_array();
        let (n, len) = a.dim();
        if len != self.action_len {
            return Err(Failure::invalid(format!(
                "an action is {} numbers, got {len}",
                self.action_len
            ))
            .into_py(py));
        }
        let flat: Vec<f64> = a.iter().copied().collect();
        // Every action checked before any world steps (a batch is stepped whole or not at all).
        if let Some(bad) = flat.iter().position(|v| !v.is_finite()) {
            return Err(Failure::invalid(format!(
                "the actions must be finite numbers: world {}'s is {:?}",
                bad / len.max(1),
                &flat[(bad / len.max(1)) * len..(bad / len.max(1) + 1) * len]
            ))
            .into_py(py));
        }
        let d = self.observation_len;
        let out = crate::locked(py, &self.inner, move |inner| {
            if n != inner.envs.len() {
                return Err(Failure::invalid(format!(
                    "one action per environment: {} environments, {n} actions",
                    inner.envs.len()
                )));
            }
            let mut reward = vec![0.0; n];
            let mut terminated = vec![false; n];
            let mut truncated = vec![false; n];
            let mut reset = vec![false; n];
            for i in 0..n {
                if autoreset && inner.pending[i] {
                    inner.reset(i, None)?;
                    reset[i] = true;
                    continue;
                }
                let clock = inner.clock;
                let s = inner.envs[i].step(&flat[i * len..(i + 1) * len], &clock)?;
                reward[i] = s.reward;
                terminated[i] = s.terminated;
                truncated[i] = s.truncated;
                inner.pending[i] = s.terminated || s.truncated;
            }
            Ok(Batch {
                obs: inner.observe()?,
                reward,
                terminated,
                truncated,
                pollinated: inner.envs.iter().map(|e| e.pollinated() as i64).collect(),
                time: inner.envs.iter().map(Env::time).collect(),
                ended: inner.envs.iter().map(|e| e.end().is_some()).collect(),
                reset,
            })
        })?;
        let v = |x: Vec<f64>| Array1::from(x).into_pyarray(py).unbind();
        let b = |x: Vec<bool>| Array1::from(x).into_pyarray(py).unbind();
        Ok(EnvSteps {
            obs: rows(py, d, out.obs)?.unbind(),
            reward: v(out.reward),
            terminated: b(out.terminated),
            truncated: b(out.truncated),
            pollinated: Array1::from(out.pollinated).into_pyarray(py).unbind(),
            time: v(out.time),
            ended: b(out.ended),
            reset: b(out.reset),
        })
    }

    /// One action for env `i` alone (the single environment's step: scalars, no batch).
    fn step_one(&self, py: Python<'_>, i: usize, action: Vec<f64>) -> PyResult<EnvStep> {
        let (obs, s, pollinated, time, ended) = crate::locked(py, &self.inner, move |inner| {
            let clock = inner.clock;
            let e = inner.envs.get_mut(i).ok_or_else(|| out_of_range(i))?;
            let s = e.step(&action, &clock)?;
            let mut obs = vec![0.0; e.observation_len()];
            e.observe(&mut obs)?;
            Ok((obs, s, e.pollinated(), e.time(), e.end().is_some()))
        })?;
        Ok(EnvStep {
            obs: obs.into_pyarray(py).unbind(),
            reward: s.reward,
            terminated: s.terminated,
            truncated: s.truncated,
            pollinated,
            time,
            ended,
        })
    }

    /// How env `i`'s mission ended (a dict, as in the summary), if it did.
    fn end<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Option<Bound<'py, PyAny>>> {
        let end = crate::locked(py, &self.inner, move |inner| {
            Ok(inner
                .envs
                .get(i)
                .ok_or_else(|| out_of_range(i))?
                .end()
                .cloned())
        })?;
        end.map(|e| to_python(py, &e)).transpose()
    }

    /// Env `i`'s referee summary of the episode so far (a dict, as `summary.json`).
    fn summary<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyAny>> {
        let s = crate::locked(py, &self.inner, move |inner| {
            Ok(inner.envs.get(i).ok_or_else(|| out_of_range(i))?.summary())
        })?;
        to_python(py, &s)
    }

    /// Env `i`'s ∫u1² dt (N²·s) and ∫ΣFᵢ dt (N·s) in the episode.
    fn energy(&self, py: Python<'_>, i: usize) -> PyResult<(f64, f64)> {
        crate::locked(py, &self.inner, move |inner| {
            Ok(inner.envs.get(i).ok_or_else(|| out_of_range(i))?.energy())
        })
    }
}

fn out_of_range(i: usize) -> Failure {
    Failure::invalid(format!("no environment {i}"))
}

/// `v` as Python values through serde (dicts, lists, numbers, strings; `None` for null), the
/// same shapes as the JSON files' (a position is a list, as in `summary.json`).
pub(crate) fn to_python<'py>(
    py: Python<'py>,
    v: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let value = serde_json::to_value(v).map_err(|e| Failure::from(e).into_py(py))?;
    pythonize::pythonize(py, &value).map_err(|e| {
        Failure::new(crate::Kind::Internal, format!("encoding a result: {e}")).into_py(py)
    })
}

fn rows(py: Python<'_>, d: usize, v: Vec<f64>) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let n = v.len().checked_div(d).unwrap_or(0);
    Array2::from_shape_vec((n, d), v)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| Failure::new(crate::Kind::Internal, e.to_string()).into_py(py))
}
