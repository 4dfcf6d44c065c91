//! `aps.World`: the simulated world of a mission, stepped from Python with motor forces.

use std::sync::Mutex;

use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::args::{Config, Kwargs, Overrides};
use crate::mission::rows;
use crate::{Failure, Kind};

/// The simulated world of a mission, to step with your own controller.
///
/// The vehicle's rigid-body physics (rapier), its motors, wind and gusts, the ground, the
/// camera's detector and the state-estimate noise of the mission described by ``config``
/// and the overrides (as :func:`run_mission`). Each :meth:`step` applies four motor forces
/// for one pilot period (:attr:`period`, 5 ms by default).
///
/// >>> import aps
/// >>> w = aps.World(flowers=3, seed=1)
/// >>> x = w.truth()           # (12,): position, roll/pitch/yaw, velocity, angle rates
/// >>> w.step([1.4, 1.4, 1.4, 1.4])
/// >>> round(w.time, 3)
/// 0.005
#[pyclass(module = "aps", frozen)]
pub(crate) struct World {
    inner: Mutex<aps_sim::world::World>,
    /// One step's duration (s): the pilot period.
    #[pyo3(get)]
    period: f64,
    /// Largest force of one motor (N).
    #[pyo3(get)]
    f_max: f64,
    /// The take-off point (m).
    #[pyo3(get)]
    start: (f64, f64, f64),
}

#[pymethods]
impl World {
    #[new]
    #[pyo3(signature = (config=None, **overrides))]
    fn new(py: Python<'_>, config: Config, overrides: Option<Kwargs>) -> PyResult<Self> {
        Overrides::Stepped.build(py, config, overrides, |(_, vehicle, map, settings)| {
            let period = settings.autopilot.pilot.tracker.period();
            let (world, area, _) = aps_sim::mission::world_of(&vehicle, &map, &settings, period)?;
            Ok(World {
                inner: Mutex::new(world),
                period,
                f_max: vehicle.f_max,
                start: (area.start.x, area.start.y, area.start.z),
            })
        })
    }

    /// Mission time (s).
    #[getter]
    fn time(&self, py: Python<'_>) -> PyResult<f64> {
        crate::locked(py, &self.inner, |w| Ok(w.time()))
    }

    /// Why the vehicle crashed (ground impact, tilt, non-finite state), or ``None``.
    #[getter]
    fn crashed(&self, py: Python<'_>) -> PyResult<Option<String>> {
        crate::locked(py, &self.inner, |w| {
            Ok(w.crash(0).map(|c| format!("{c:?}")))
        })
    }

    /// Distance flown (m).
    #[getter]
    fn path_length(&self, py: Python<'_>) -> PyResult<f64> {
        crate::locked(py, &self.inner, |w| Ok(w.path_length(0)))
    }

    /// The energy so far: (∫u1² dt of the thrust produced, N²·s — the summary's
    /// ``energy_thrust_squared``; the motors' ∫Σf dt, N·s).
    #[getter]
    fn energy(&self, py: Python<'_>) -> PyResult<(f64, f64)> {
        crate::locked(py, &self.inner, |w| Ok(w.energy(0)))
    }

    /// The true state ``(12,)`` float64.
    fn truth<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = crate::locked(py, &self.inner, |w| Ok(w.truth(0)))?;
        Ok(x.as_slice().to_vec().into_pyarray(py))
    }

    /// The state estimate ``(12,)``: the truth plus the mission's estimate noise (each call
    /// draws from the noise).
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = crate::locked(py, &self.inner, |w| Ok(w.estimate(0)))?;
        Ok(x.as_slice().to_vec().into_pyarray(py))
    }

    /// The last step's camera frame as ``(K, 4)`` rows (id, offset x, y, z from the camera,
    /// m), or ``None`` when the camera took no frame then.
    fn detections<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let flat = crate::locked(py, &self.inner, |w| {
            Ok(w.frame(0).map(|d| {
                d.iter()
                    .flat_map(|d| [d.id as f64, d.offset.x, d.offset.y, d.offset.z])
                    .collect::<Vec<f64>>()
            }))
        })?;
        flat.map(|v| rows(py, v.len() / 4, 4, v)).transpose()
    }

    /// The motor forces produced now ``(4,)`` (N; they lag the commands).
    fn motor_forces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let f = crate::locked(py, &self.inner, |w| Ok(w.motor_forces(0)))?;
        Ok(f.as_slice().to_vec().into_pyarray(py))
    }

    /// Lets the vehicle come to rest with the motors off for ``seconds`` (after landing).
    #[pyo3(signature = (seconds=0.5))]
    fn rest(&self, py: Python<'_>, seconds: f64) -> PyResult<()> {
        if !(seconds.is_finite() && (0.0..=60.0).contains(&seconds)) {
            return Err(
                Failure::invalid(format!("seconds must be from 0 to 60, got {seconds}")).into(),
            );
        }
        crate::locked(py, &self.inner, move |w| {
            w.rest(seconds)
                .map_err(|e| Failure::new(Kind::Mission, e.to_string()))
        })
    }

    /// Applies four motor forces (N) for one period; the motors clamp them to [0, F_max].
    ///
    /// Raises:
    ///     InvalidInputError: not four finite numbers.
    ///     MissionError: the simulation failed.
    fn step(&self, py: Python<'_>, motors: &Bound<'_, PyAny>) -> PyResult<()> {
        let m = crate::args::motors(motors)?;
        crate::locked(py, &self.inner, move |w| {
            w.step(&[m])
                .map_err(|e| Failure::new(Kind::Mission, e.to_string()))
        })
    }
}
