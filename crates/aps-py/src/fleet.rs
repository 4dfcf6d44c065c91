//! `aps.plan_fleet`: the fleet planner ([`aps_plan::fleet`]) over numpy points.

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyList;

use aps_plan::PlanSettings;
use aps_plan::fleet::{FleetProblem, plan_fleet as plan};

use crate::failure::{Failure, guarded};
use crate::{point_of, points_of, start_and_rest, time_limit_of};

/// The fleet's routes (see `aps.FleetResult`).
#[pyclass(module = "aps._aps", frozen)]
pub(crate) struct FleetResult {
    /// Per drone, its sorties in the order flown, each `(M,)` int64 indices into the planned
    /// points in visiting order (a drone that does not fly has none).
    #[pyo3(get)]
    sorties: Py<PyList>,
    /// `(K,)` each drone's time (s): its sorties and a swap between each two.
    #[pyo3(get)]
    times: Py<PyArray1<f64>>,
    /// The longest drone's time (s).
    #[pyo3(get)]
    makespan: f64,
    /// A proven lower bound on the least makespan (s).
    #[pyo3(get)]
    lower_bound: f64,
    /// (makespan − bound) / bound.
    #[pyo3(get)]
    gap: f64,
    /// The planner's wall time (s).
    #[pyo3(get)]
    seconds: f64,
}

#[pymethods]
impl FleetResult {
    fn __repr__(&self) -> String {
        format!(
            "FleetResult(makespan={:.1}, lower_bound={:.1}, gap={:.4}, seconds={:.3})",
            self.makespan, self.lower_bound, self.gap, self.seconds
        )
    }
}

/// Shares `points` among `drones` drones from `start` (see `aps.plan_fleet`).
#[pyfunction]
#[pyo3(signature = (points, start, end, drones, speed, hover, endurance, swap, seed, time_limit))]
#[allow(clippy::too_many_arguments)] // the Python signature, validated in one place
pub(crate) fn plan_fleet<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    start: Option<Vec<f64>>,
    end: Option<Vec<f64>>,
    drones: i64,
    speed: f64,
    hover: f64,
    endurance: Option<f64>,
    swap: f64,
    seed: u64,
    time_limit: Option<f64>,
) -> PyResult<FleetResult> {
    let pts = points_of(&points, "points").map_err(|e| e.into_py(py))?;
    // (x, y) ends over 3-D points are at the flowers' default height, as in `aps plan`.
    let z = if points.shape()[1] == 3 {
        aps_core::flowers::DEFAULT_FLOWER_HEIGHT
    } else {
        0.0
    };
    let t0 = std::time::Instant::now();
    let (routes, r) = guarded(py, move || {
        let time_limit = time_limit_of(time_limit)?;
        let end = end.as_deref().map(|e| point_of(e, "end", z)).transpose()?;
        // Without a start, the first point is the launch point and no drone visits it.
        let (start, rest, offset) = start_and_rest(&pts, start.as_deref(), z)?;
        let offset = i64::from(offset);
        let drones = usize::try_from(drones)
            .ok()
            .filter(|k| (1..=64).contains(k))
            .ok_or_else(|| {
                Failure::invalid(format!(
                    "invalid setting `drones`: must be 1 to 64, got {drones}"
                ))
            })?;
        let problem = FleetProblem::new(start, rest, end, drones, speed, hover)?;
        let problem = match endurance {
            Some(e) => problem.with_batteries(e, swap)?,
            None if swap != 0.0 => {
                return Err(Failure::invalid(
                    "swap is the time of a battery swap between sorties: give an endurance too",
                ));
            }
            None => problem,
        };
        let r = plan(
            &problem,
            &PlanSettings {
                seed,
                time_limit,
                effort: None,
            },
        )?;
        let routes: Vec<Vec<Vec<i64>>> = r
            .sorties
            .iter()
            .map(|d| {
                d.iter()
                    .map(|s| s.iter().map(|&i| i as i64 + offset).collect())
                    .collect()
            })
            .collect();
        Ok((routes, r))
    })?;
    let seconds = t0.elapsed().as_secs_f64();
    let sorties = PyList::empty(py);
    for d in routes {
        let list = PyList::empty(py);
        for s in d {
            list.append(s.into_pyarray(py))?;
        }
        sorties.append(list)?;
    }
    Ok(FleetResult {
        sorties: sorties.unbind(),
        times: r.times.clone().into_pyarray(py).unbind(),
        makespan: r.makespan,
        lower_bound: r.lower_bound,
        gap: r.gap(),
        seconds,
    })
}
