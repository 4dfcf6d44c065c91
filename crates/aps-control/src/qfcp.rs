//! The quadrotor flight-control problem (QFCP) as convex programs (formulation §3.2–3.6).
//!
//! 1. **Problem 4** (3-DoF SOCP): states [p, v], the thrust vector u_P = u1·d(φ, θ, ψ) as the
//!    control; trapezoidal dynamics p̈ = u_P/m − g e_z; boundary states and controls; the cone
//!    ‖u_P‖ ≤ u1_max and u_P,z ≥ 0; objective Σ w_k ‖u_P,k‖² (w the trapezoidal weights).
//! 2. Attitude recovery for the yaw ψ*: u1* = ‖u_P‖, φ* = asin((u5 sin ψ* − u6 cos ψ*)/u1*),
//!    θ* = atan2(u5 cos ψ* + u6 sin ψ*, u7).
//! 3. **Problem 5** (6-DoF QP, Approach 2, default) or **Problem 2** (Approach 1): the full
//!    12-state trapezoidal dynamics linearised about (X*, U*), boundary states and controls,
//!    control bounds, trust regions |[φ, θ, ψ] − [φ*, θ*, ψ*]| ≤ δX and |u1 − u1*| ≤ δU.
//!    When the trust region makes the set empty it is widened (doubled) and the solve repeated,
//!    so that every N ≥ 6 solves; the δX used is reported.
//! 4. Optional refinement: relinearise about the last solution until it stops changing.
//! 5. Validation: the controls re-simulated through the nonlinear model (RK4).
#![allow(non_snake_case)] // P, q, A, b keep the solver's notation.
#![allow(clippy::needless_range_loop)] // node loops index several arrays by k

use clarabel::solver::SolverStatus;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use aps_core::clock::{Clock, MonotonicClock};
use aps_core::model::{QuadModel, State, VEL};
use aps_core::trajectory::Trajectory;
use aps_core::vehicle::VehicleParams;

use crate::ControlError;
use crate::problem::thrust_limit;
use crate::workspace::{Outcome, QfcpWorkspace};

pub use crate::problem::{
    Approach, Bounds, DeviationForm, QfcpSettings, YawSchedule, recover_attitude,
    trapezoid_weights, trust_thrust_for,
};

/// How a QFCP solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QfcpStatus {
    /// A trajectory satisfying every constraint was found.
    Solved,
    /// The problem has no solution (too few nodes, or a hop the bounds cannot fly).
    Infeasible,
    /// The solver stopped without a usable answer (iteration limit, numerical trouble).
    SolverFailure,
}

/// One convex solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageReport {
    /// Clarabel's status, as text.
    pub solver_status: String,
    /// Interior-point iterations (0 when `direct`).
    pub iterations: u32,
    /// Settled directly, with no interior-point run ([`QfcpSettings::relaxation_first`]): by
    /// the equality relaxation's KKT solve, or by the active-set solve from it.
    pub direct: bool,
    /// The inequality rows (bounds, trust regions) the direct solve held as equalities: 0 when
    /// none is active at the optimum.
    pub held_rows: usize,
    /// Time including data updates (s).
    pub seconds: f64,
}

/// Re-simulation of the controls through the nonlinear model (formulation §3.6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// ‖p_sim(t_f) − p_f‖ (m).
    pub final_position_error: f64,
    /// ‖v_sim(t_f) − v_f‖ (m/s).
    pub final_velocity_error: f64,
    /// Largest ‖p_sim(t_k) − p_plan(t_k)‖ (m).
    pub max_deviation: f64,
}

/// One refinement pass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefineReport {
    /// J after the pass (N²·s).
    pub objective: f64,
    /// Largest state change from the previous pass.
    pub change: f64,
    /// Its re-simulation.
    pub validation: Validation,
}

/// The result of a QFCP solve.
#[derive(Debug, Clone, PartialEq)]
pub struct QfcpSolution {
    /// How it ended.
    pub status: QfcpStatus,
    /// Why, when it did not solve.
    pub reason: Option<String>,
    /// The trajectory (with `Solved`).
    pub trajectory: Option<Trajectory>,
    /// J = ∫ u1² dt by the trapezoidal rule (N²·s), of the returned trajectory.
    pub objective: f64,
    /// Problem 4.
    pub problem4: Option<StageReport>,
    /// The 6-DoF problem (last successful attempt).
    pub problem6: Option<StageReport>,
    /// The angle trust region the 6-DoF problem was solved with (rad).
    pub trust_angle_used: f64,
    /// Refinement passes.
    pub refinements: Vec<RefineReport>,
    /// Validation of the returned trajectory.
    pub validation: Option<Validation>,
    /// Total time (s).
    pub seconds: f64,
}

/// Checks a boundary state.
fn check_state(x: &State, what: &'static str) -> Result<(), ControlError> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ControlError::Input(format!(
            "the {what} state has a non-finite entry"
        )))
    }
}

/// The shortest RK4 step of the validation (s): finer steps change no reported figure (on the
/// reference hop at N = 400, 0.1 ms and 1 ms steps agree to 4e-11 m), so a fine node step
/// takes fewer than `resim_substeps` steps per interval.
pub const MIN_RESIM_STEP: f64 = 1e-3;

fn validation(model: &QuadModel, traj: &Trajectory, xf: &State, substeps: usize) -> Validation {
    let dt = match traj.times() {
        [a, b, ..] => b - a,
        _ => 0.0,
    };
    let fine = (dt / MIN_RESIM_STEP).ceil();
    let substeps = if fine.is_finite() && fine >= 1.0 {
        substeps.min(fine as usize)
    } else {
        substeps
    }
    .max(1);
    let r = model.resimulate(traj, substeps);
    Validation {
        final_position_error: (r.final_state.fixed_rows::<3>(0) - xf.fixed_rows::<3>(0)).norm(),
        final_velocity_error: (r.final_state.fixed_rows::<3>(VEL) - xf.fixed_rows::<3>(VEL)).norm(),
        max_deviation: r.max_position_deviation,
    }
}

/// Solves the QFCP from `x0` to `xf` with the system clock.
pub fn solve(
    vehicle: &VehicleParams,
    x0: &State,
    xf: &State,
    settings: &QfcpSettings,
) -> Result<QfcpSolution, ControlError> {
    solve_with(vehicle, x0, xf, settings, &MonotonicClock::new())
}

/// Solves the QFCP from `x0` (at t = 0) to `xf` (at t = duration) with an injected clock.
pub fn solve_with(
    vehicle: &VehicleParams,
    x0: &State,
    xf: &State,
    s: &QfcpSettings,
    clock: &dyn Clock,
) -> Result<QfcpSolution, ControlError> {
    let t0 = clock.now();
    s.validate()?;
    check_state(x0, "initial")?;
    check_state(xf, "final")?;
    let mut ws = QfcpWorkspace::new_on_demand(vehicle, s)?;
    let (outcome, fig) = ws.solve(x0, xf, clock)?;
    let model = QuadModel::from_vehicle(vehicle);
    let n = s.nodes;
    let stage = |f: Option<(SolverStatus, u32, f64)>, direct: bool, held_rows: usize| {
        f.map(|(st, it, sec)| StageReport {
            solver_status: format!("{st:?}"),
            iterations: it,
            direct,
            held_rows,
            seconds: sec,
        })
    };
    let mut sol = QfcpSolution {
        status: QfcpStatus::Infeasible,
        reason: None,
        trajectory: None,
        objective: f64::NAN,
        problem4: stage(fig.p4, fig.p4_relaxed, fig.p4_held),
        problem6: stage(fig.p6, fig.p6_relaxed, fig.p6_held),
        trust_angle_used: fig.trust_angle,
        refinements: Vec::new(),
        validation: None,
        seconds: 0.0,
    };
    let u_max = thrust_limit(vehicle, s.bounds);
    let reason = match outcome {
        Outcome::Solved => None,
        Outcome::TooFewNodes => Some(format!(
            "{n} nodes cannot meet both boundary states and both boundary controls; use at least 6 nodes"
        )),
        Outcome::TooFewNodesFor6Dof => Some(format!(
            "{n} nodes solve the 3-DoF problem but the 6-DoF problem needs at least 6 (the pinned boundary controls leave no room to tilt)"
        )),
        Outcome::CannotHover => Some(format!(
            "the vehicle cannot hover within the thrust limit: weight {:.3} N ≥ {u_max:.3} N",
            model.mass * model.gravity
        )),
        Outcome::Infeasible4 => Some(format!(
            "Problem 4 (3-DoF) is infeasible with {n} nodes over {} s: the hop needs more than {u_max:.1} N of thrust; lengthen the duration or add nodes",
            s.duration
        )),
        Outcome::Infeasible6 => Some(format!(
            "the linearised 6-DoF problem is infeasible even with the angle trust region widened to {:.3} rad",
            fig.trust_angle
        )),
        Outcome::Failure4(st) => {
            sol.status = QfcpStatus::SolverFailure;
            Some(format!("Problem 4 solver stopped with {st:?}"))
        }
        Outcome::Failure6(st) => {
            sol.status = QfcpStatus::SolverFailure;
            Some(format!("6-DoF solver stopped with {st:?}"))
        }
    };
    if let Some(r) = reason {
        sol.reason = Some(r);
        sol.seconds = (clock.now() - t0).as_secs_f64();
        return Ok(sol);
    }
    let times: Vec<f64> = (0..n).map(|k| k as f64 * ws.dt()).collect();
    let traj_of = |ws: &QfcpWorkspace| {
        Trajectory::new(times.clone(), ws.states().to_vec(), ws.controls().to_vec()).map_err(|e| {
            ControlError::Solver(format!("the solver returned an invalid trajectory: {e}"))
        })
    };
    let du = ws.trust_thrust() * fig.trust_angle / s.trust_angle;
    for _ in 0..s.refine_iterations {
        match ws.refine(x0, xf, fig.trust_angle, du, clock)? {
            Some(change) => {
                let traj = traj_of(&ws)?;
                sol.refinements.push(RefineReport {
                    objective: traj.thrust_energy(),
                    change,
                    validation: validation(&model, &traj, xf, s.resim_substeps),
                });
                if change < s.refine_tolerance {
                    break;
                }
            }
            None => {
                sol.reason = Some(
                    "refinement stopped: a relinearised solve did not converge; the last good solution is kept".into(),
                );
                break;
            }
        }
    }
    let traj = traj_of(&ws)?;
    sol.objective = traj.thrust_energy();
    sol.validation = Some(validation(&model, &traj, xf, s.resim_substeps));
    sol.trajectory = Some(traj);
    sol.status = QfcpStatus::Solved;
    sol.seconds = (clock.now() - t0).as_secs_f64();
    Ok(sol)
}

/// A rest-to-rest state at position `p` (zero attitude, rates and velocity).
pub fn rest_state(p: [f64; 3]) -> State {
    let mut x = State::zeros();
    x[0] = p[0];
    x[1] = p[1];
    x[2] = p[2];
    x
}

/// A closed-form lower bound on J = ∫u1² dt for a rest-to-rest hop of displacement `d` in time
/// `T`: with a = p̈ + g e_z the thrust per unit mass, u1 = m‖a‖ and, by Jensen's inequality and
/// Cauchy–Schwarz, ∫‖a‖² ≥ ‖∫a‖²/T = g²T (the horizontal acceleration integrates to zero) plus
/// the minimum-energy cost of moving d in T with zero end velocities, 12‖d‖²/T³. So
/// J ≥ m²(g²T + 12‖d‖²/T³).
pub fn rest_to_rest_lower_bound(mass: f64, gravity: f64, d: Vector3<f64>, duration: f64) -> f64 {
    mass * mass * (gravity * gravity * duration + 12.0 * d.norm_squared() / duration.powi(3))
}
