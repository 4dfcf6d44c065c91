//! The quadrotor flight-control problem (QFCP) as convex programs (SPEC 3.2–3.6).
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

use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SecondOrderConeT, SolverStatus, SupportedConeT, ZeroConeT,
};
use nalgebra::{Matrix4, Vector3};
use serde::{Deserialize, Serialize};

use aps_core::clock::{Clock, MonotonicClock};
use aps_core::model::{ATT, Control, QuadModel, State, VEL};
use aps_core::trajectory::Trajectory;
use aps_core::vehicle::VehicleParams;

use crate::ControlError;
use crate::sparse::Triplets;

/// Which 6-DoF objective is minimised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Approach {
    /// Approach 1 (Problem 2): Σ w_k u1,k².
    One,
    /// Approach 2 (Problem 5, default): stay close to the 3-DoF solution.
    #[default]
    Two,
}

/// The form of the Approach 2 objective.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum DeviationForm {
    /// W1‖[φ, θ, ψ] − [φ*, θ*, ψ*]‖² + W2 (u1 − u1*)² (default).
    #[default]
    Attitude,
    /// W1‖X − X*‖² + W2‖U − U*‖² over the full state and control.
    FullState,
}

/// Control bounds of the 6-DoF problem.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum Bounds {
    /// The paper's: u1 ∈ [−10, 40] N, u2..u4 ∈ [−20, 20].
    #[default]
    Paper,
    /// What the motors can realise: 0 ≤ M⁻¹U ≤ F_max (linear in U).
    Motor,
}

/// Settings of a QFCP solve. Defaults are the paper's reference set-up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QfcpSettings {
    /// Number of nodes N (≥ 4 for Problem 4, ≥ 6 for the 6-DoF problem). Default 10.
    pub nodes: usize,
    /// Duration t_f − t_0 (s). Default 2.
    pub duration: f64,
    /// 6-DoF objective. Default [`Approach::Two`].
    pub approach: Approach,
    /// Form of the Approach 2 objective. Default [`DeviationForm::Attitude`].
    pub form: DeviationForm,
    /// Control bounds. Default [`Bounds::Paper`].
    pub bounds: Bounds,
    /// W1, the attitude (or state) deviation weight. Default 1.
    pub w1: f64,
    /// W2, the thrust (or control) deviation weight. Default 1.
    pub w2: f64,
    /// Penalty on u2..u4, which removes node-to-node oscillation of the attitude correction.
    /// Default 1e-4.
    pub regularisation: f64,
    /// Angle trust region δX (rad). Default 0.1.
    pub trust_angle: f64,
    /// Thrust trust region δU (N). Default 1.
    pub trust_thrust: f64,
    /// Times the trust region may be doubled when the 6-DoF set is empty. Default 5.
    pub trust_retries: usize,
    /// Yaw ψ* held by the attitude recovery (rad). Default 0.
    pub yaw: f64,
    /// Relinearisation passes after the first 6-DoF solve (0 = the paper's method). Default 0.
    pub refine_iterations: usize,
    /// Refinement stops when no state changes by more than this. Default 1e-6.
    pub refine_tolerance: f64,
    /// RK4 steps per node interval in the validation. Default 50.
    pub resim_substeps: usize,
}

impl Default for QfcpSettings {
    fn default() -> Self {
        Self {
            nodes: 10,
            duration: 2.0,
            approach: Approach::Two,
            form: DeviationForm::Attitude,
            bounds: Bounds::Paper,
            w1: 1.0,
            w2: 1.0,
            regularisation: 1e-4,
            trust_angle: 0.1,
            trust_thrust: 1.0,
            trust_retries: 5,
            yaw: 0.0,
            refine_iterations: 0,
            refine_tolerance: 1e-6,
            resim_substeps: 50,
        }
    }
}

fn bad(setting: &'static str, message: String) -> ControlError {
    ControlError::Setting { setting, message }
}

impl QfcpSettings {
    /// Checks every setting (node counts below the feasible minimum are a status, not an error).
    pub fn validate(&self) -> Result<(), ControlError> {
        if self.nodes < 2 || self.nodes > 100_000 {
            return Err(bad(
                "nodes",
                format!("must be from 2 to 100000, got {}", self.nodes),
            ));
        }
        if !(self.duration.is_finite() && self.duration > 0.0 && self.duration < 1e5) {
            return Err(bad(
                "duration",
                format!("must be a positive time in seconds, got {}", self.duration),
            ));
        }
        for (name, v) in [
            ("w1", self.w1),
            ("w2", self.w2),
            ("regularisation", self.regularisation),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(
                    "weights",
                    format!("{name} must be finite and ≥ 0, got {v}"),
                ));
            }
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.trust_angle) || !positive(self.trust_thrust) {
            return Err(bad(
                "trust region",
                format!(
                    "δX and δU must be positive, got {} and {}",
                    self.trust_angle, self.trust_thrust
                ),
            ));
        }
        if !self.yaw.is_finite() {
            return Err(bad("yaw", format!("must be finite, got {}", self.yaw)));
        }
        if !(self.refine_tolerance.is_finite() && self.refine_tolerance > 0.0) {
            return Err(bad(
                "refine_tolerance",
                format!("must be positive, got {}", self.refine_tolerance),
            ));
        }
        if self.resim_substeps == 0 {
            return Err(bad("resim_substeps", "must be at least 1".into()));
        }
        Ok(())
    }
}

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
    /// Interior-point iterations.
    pub iterations: u32,
    /// Time including set-up (s).
    pub seconds: f64,
    /// The stage's own objective value.
    pub objective: f64,
}

/// Re-simulation of the controls through the nonlinear model (SPEC 3.6).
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

/// Trapezoidal weights w = dt·[½, 1, …, 1, ½].
pub fn trapezoid_weights(n: usize, dt: f64) -> Vec<f64> {
    (0..n)
        .map(|k| if k == 0 || k + 1 == n { 0.5 * dt } else { dt })
        .collect()
}

pub(crate) fn solver_settings() -> DefaultSettings<f64> {
    let mut s = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .unwrap_or_default();
    s.verbose = false;
    s.presolve_enable = false;
    s.input_sparse_dropzeros = false;
    s.max_iter = 200;
    s
}

fn ok(status: SolverStatus) -> bool {
    matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

fn infeasible(status: SolverStatus) -> bool {
    matches!(
        status,
        SolverStatus::PrimalInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostDualInfeasible
    )
}

/// Solves a convex problem; returns (status, x, report).
fn run_clarabel(
    P: &Triplets,
    q: &[f64],
    A: &Triplets,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    clock: &dyn Clock,
) -> Result<(SolverStatus, Vec<f64>, StageReport), ControlError> {
    let t0 = clock.now();
    let (Pm, _) = P.to_csc();
    let (Am, _) = A.to_csc();
    let mut solver = DefaultSolver::new(&Pm, q, &Am, b, cones, solver_settings())
        .map_err(|e| ControlError::Solver(format!("{e:?}")))?;
    solver.solve();
    let sol = &solver.solution;
    let report = StageReport {
        solver_status: format!("{:?}", sol.status),
        iterations: sol.iterations,
        seconds: (clock.now() - t0).as_secs_f64(),
        objective: sol.obj_val,
    };
    Ok((sol.status, sol.x.clone(), report))
}

/// The Problem 4 result: positions, velocities and thrust vectors per node.
#[derive(Debug, Clone, PartialEq)]
pub struct ThreeDof {
    /// Positions (m).
    pub p: Vec<Vector3<f64>>,
    /// Velocities (m/s).
    pub v: Vec<Vector3<f64>>,
    /// Thrust vectors u_P = u1·d (N).
    pub u: Vec<Vector3<f64>>,
}

/// Largest thrust magnitude of the 3-DoF cone under the chosen bounds.
fn thrust_limit(vehicle: &VehicleParams, bounds: Bounds) -> f64 {
    match bounds {
        Bounds::Paper => 40.0,
        Bounds::Motor => 4.0 * vehicle.f_max,
    }
}

/// Assembles and solves Problem 4 over `n` nodes spaced `dt` with the cone ‖u_P‖ ≤ `u_max`.
/// Returns Clarabel's status, the solution when it solved, and the stage report.
pub fn problem4(
    model: &QuadModel,
    x0: &State,
    xf: &State,
    n: usize,
    dt: f64,
    u_max: f64,
    clock: &dyn Clock,
) -> Result<(SolverStatus, Option<ThreeDof>, StageReport), ControlError> {
    let nv = 9 * n;
    let w = trapezoid_weights(n, dt);
    let m = model.mass;
    let g = model.gravity;
    let mut P = Triplets::new(nv, nv);
    for k in 0..n {
        for i in 0..3 {
            P.push(9 * k + 6 + i, 9 * k + 6 + i, 2.0 * w[k]);
        }
    }
    let q = vec![0.0; nv];
    let n_eq = 6 * (n - 1) + 18;
    let rows = n_eq + n + 4 * n;
    let mut A = Triplets::new(rows, nv);
    let mut b = vec![0.0; rows];
    let mut r = 0;
    for k in 0..n - 1 {
        let (a, c) = (9 * k, 9 * (k + 1));
        for i in 0..3 {
            // p_{k+1} − p_k − dt/2 (v_k + v_{k+1}) = 0
            A.push(r, c + i, 1.0);
            A.push(r, a + i, -1.0);
            A.push(r, a + 3 + i, -0.5 * dt);
            A.push(r, c + 3 + i, -0.5 * dt);
            r += 1;
        }
        for i in 0..3 {
            // v_{k+1} − v_k − dt/(2m)(u_k + u_{k+1}) = −dt·g (z only)
            A.push(r, c + 3 + i, 1.0);
            A.push(r, a + 3 + i, -1.0);
            A.push(r, a + 6 + i, -0.5 * dt / m);
            A.push(r, c + 6 + i, -0.5 * dt / m);
            b[r] = if i == 2 { -dt * g } else { 0.0 };
            r += 1;
        }
    }
    let hover = [0.0, 0.0, m * g];
    for (k, x) in [(0, x0), (n - 1, xf)] {
        for i in 0..3 {
            A.push(r, 9 * k + i, 1.0);
            b[r] = x[i];
            r += 1;
            A.push(r, 9 * k + 3 + i, 1.0);
            b[r] = x[VEL + i];
            r += 1;
            A.push(r, 9 * k + 6 + i, 1.0);
            b[r] = hover[i];
            r += 1;
        }
    }
    debug_assert_eq!(r, n_eq);
    for k in 0..n {
        // u_z ≥ 0: s = 0 − (−u_z)
        A.push(r, 9 * k + 8, -1.0);
        r += 1;
    }
    for k in 0..n {
        // (u_max, u) ∈ SOC
        b[r] = u_max;
        A.push(r, 9 * k + 6, 0.0);
        r += 1;
        for i in 0..3 {
            A.push(r, 9 * k + 6 + i, -1.0);
            r += 1;
        }
    }
    let mut cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(n_eq), NonnegativeConeT(n)];
    cones.extend((0..n).map(|_| SecondOrderConeT(4)));
    let (status, x, report) = run_clarabel(&P, &q, &A, &b, &cones, clock)?;
    if !ok(status) {
        return Ok((status, None, report));
    }
    let get = |k: usize, o: usize| Vector3::new(x[9 * k + o], x[9 * k + o + 1], x[9 * k + o + 2]);
    Ok((
        status,
        Some(ThreeDof {
            p: (0..n).map(|k| get(k, 0)).collect(),
            v: (0..n).map(|k| get(k, 3)).collect(),
            u: (0..n).map(|k| get(k, 6)).collect(),
        }),
        report,
    ))
}

/// Attitude and thrust recovered from a thrust vector for yaw ψ*.
pub fn recover_attitude(u: &Vector3<f64>, yaw: f64) -> (f64, f64, f64) {
    let u1 = u.norm();
    if u1 < 1e-12 {
        return (0.0, 0.0, 0.0);
    }
    let (s, c) = yaw.sin_cos();
    let phi = ((u.x * s - u.y * c) / u1).clamp(-1.0, 1.0).asin();
    let theta = (u.x * c + u.y * s).atan2(u.z);
    (u1, phi, theta)
}

/// The reference (X*, U*) of the 6-DoF problem from a 3-DoF solution.
pub(crate) fn reference(t: &ThreeDof, yaw: f64, dt: f64) -> (Vec<State>, Vec<Control>) {
    let n = t.p.len();
    let mut xs = vec![State::zeros(); n];
    let mut us = vec![Control::zeros(); n];
    for k in 0..n {
        let (u1, phi, theta) = recover_attitude(&t.u[k], yaw);
        xs[k].fixed_rows_mut::<3>(0).copy_from(&t.p[k]);
        xs[k].fixed_rows_mut::<3>(VEL).copy_from(&t.v[k]);
        xs[k][ATT] = phi;
        xs[k][ATT + 1] = theta;
        xs[k][ATT + 2] = yaw;
        us[k][0] = u1;
    }
    // Body rates by central differences of the attitude (used by the full-state form only).
    for k in 0..n {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        if b > a {
            for i in 0..3 {
                xs[k][9 + i] = (xs[b][ATT + i] - xs[a][ATT + i]) / ((b - a) as f64 * dt);
            }
        }
    }
    (xs, us)
}

/// Outcome of one 6-DoF solve: Clarabel's status, the states and controls, the report.
type SixDof = (
    SolverStatus,
    Option<(Vec<State>, Vec<Control>)>,
    StageReport,
);

/// Assembles and solves the linearised 6-DoF problem about (xs, us) with trust region `dx`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn problem6(
    model: &QuadModel,
    mixer_inv: &Matrix4<f64>,
    f_max: f64,
    x0: &State,
    xf: &State,
    xs: &[State],
    us: &[Control],
    dt: f64,
    s: &QfcpSettings,
    dx: f64,
    du: f64,
    clock: &dyn Clock,
) -> Result<SixDof, ControlError> {
    let n = xs.len();
    let nv = 16 * n;
    let w = trapezoid_weights(n, dt);
    let xi = |k: usize, i: usize| 16 * k + i;
    let ui = |k: usize, i: usize| 16 * k + 12 + i;
    let mut P = Triplets::new(nv, nv);
    let mut q = vec![0.0; nv];
    for k in 0..n {
        match (s.approach, s.form) {
            (Approach::One, _) => {
                P.push(ui(k, 0), ui(k, 0), 2.0 * w[k]);
                for i in 1..4 {
                    P.push(ui(k, i), ui(k, i), 2.0 * w[k] * s.regularisation);
                }
            }
            (Approach::Two, DeviationForm::Attitude) => {
                for i in 0..3 {
                    P.push(xi(k, ATT + i), xi(k, ATT + i), 2.0 * w[k] * s.w1);
                    q[xi(k, ATT + i)] = -2.0 * w[k] * s.w1 * xs[k][ATT + i];
                }
                P.push(ui(k, 0), ui(k, 0), 2.0 * w[k] * s.w2);
                q[ui(k, 0)] = -2.0 * w[k] * s.w2 * us[k][0];
                for i in 1..4 {
                    P.push(ui(k, i), ui(k, i), 2.0 * w[k] * s.regularisation);
                }
            }
            (Approach::Two, DeviationForm::FullState) => {
                for i in 0..12 {
                    P.push(xi(k, i), xi(k, i), 2.0 * w[k] * s.w1);
                    q[xi(k, i)] = -2.0 * w[k] * s.w1 * xs[k][i];
                }
                for i in 0..4 {
                    let extra = if i == 0 { 0.0 } else { s.regularisation };
                    P.push(ui(k, i), ui(k, i), 2.0 * w[k] * (s.w2 + extra));
                    q[ui(k, i)] = -2.0 * w[k] * s.w2 * us[k][i];
                }
            }
        }
    }
    let n_eq = 12 * (n - 1) + 32;
    let n_box = 8 * n;
    let n_trust = 8 * n;
    let rows = n_eq + n_box + n_trust;
    let mut A = Triplets::new(rows, nv);
    let mut b = vec![0.0; rows];
    let a_mat = model.A();
    let b_l = model.B_L();
    let g_star = model.g_star();
    // Linearised dynamics per node: Ẋ ≈ F X + G U + c.
    let lin: Vec<_> = (0..n)
        .map(|k| {
            let jx = model.df_NL_dX(&xs[k], &us[k]);
            let ju = model.df_NL_dU(&xs[k]);
            let f = a_mat + jx;
            let g = b_l + ju;
            let c = g_star + model.f_NL(&xs[k], &us[k]) - jx * xs[k] - ju * us[k];
            (f, g, c)
        })
        .collect();
    let mut r = 0;
    for k in 0..n - 1 {
        let (fa, ga, ca) = &lin[k];
        let (fb, gb, cb) = &lin[k + 1];
        for i in 0..12 {
            // X_{k+1} − X_k − dt/2 (F_k X_k + G_k U_k + F_{k+1} X_{k+1} + G_{k+1} U_{k+1}) = dt/2 (c_k + c_{k+1})
            for j in 0..12 {
                let id = if i == j { 1.0 } else { 0.0 };
                let va = -id - 0.5 * dt * fa[(i, j)];
                let vb = id - 0.5 * dt * fb[(i, j)];
                if va != 0.0 {
                    A.push(r, xi(k, j), va);
                }
                if vb != 0.0 {
                    A.push(r, xi(k + 1, j), vb);
                }
            }
            for j in 0..4 {
                if ga[(i, j)] != 0.0 || gb[(i, j)] != 0.0 {
                    A.push(r, ui(k, j), -0.5 * dt * ga[(i, j)]);
                    A.push(r, ui(k + 1, j), -0.5 * dt * gb[(i, j)]);
                }
            }
            b[r] = 0.5 * dt * (ca[i] + cb[i]);
            r += 1;
        }
    }
    let hover = model.hover_control();
    for (k, x) in [(0, x0), (n - 1, xf)] {
        for i in 0..12 {
            A.push(r, xi(k, i), 1.0);
            b[r] = x[i];
            r += 1;
        }
        for i in 0..4 {
            A.push(r, ui(k, i), 1.0);
            b[r] = hover[i];
            r += 1;
        }
    }
    debug_assert_eq!(r, n_eq);
    for k in 0..n {
        match s.bounds {
            Bounds::Paper => {
                let (lo, hi) = ([-10.0, -20.0, -20.0, -20.0], [40.0, 20.0, 20.0, 20.0]);
                for i in 0..4 {
                    A.push(r, ui(k, i), 1.0);
                    b[r] = hi[i];
                    r += 1;
                    A.push(r, ui(k, i), -1.0);
                    b[r] = -lo[i];
                    r += 1;
                }
            }
            Bounds::Motor => {
                for i in 0..4 {
                    for j in 0..4 {
                        A.push(r, ui(k, j), mixer_inv[(i, j)]);
                        A.push(r + 1, ui(k, j), -mixer_inv[(i, j)]);
                    }
                    b[r] = f_max;
                    b[r + 1] = 0.0;
                    r += 2;
                }
            }
        }
    }
    for k in 0..n {
        for i in 0..3 {
            A.push(r, xi(k, ATT + i), 1.0);
            b[r] = xs[k][ATT + i] + dx;
            A.push(r + 1, xi(k, ATT + i), -1.0);
            b[r + 1] = dx - xs[k][ATT + i];
            r += 2;
        }
        A.push(r, ui(k, 0), 1.0);
        b[r] = us[k][0] + du;
        A.push(r + 1, ui(k, 0), -1.0);
        b[r + 1] = du - us[k][0];
        r += 2;
    }
    debug_assert_eq!(r, rows);
    let cones = [ZeroConeT(n_eq), NonnegativeConeT(n_box + n_trust)];
    let (status, x, report) = run_clarabel(&P, &q, &A, &b, &cones, clock)?;
    if !ok(status) {
        return Ok((status, None, report));
    }
    let states = (0..n)
        .map(|k| State::from_iterator(x[16 * k..16 * k + 12].iter().copied()))
        .collect();
    let controls = (0..n)
        .map(|k| Control::from_iterator(x[16 * k + 12..16 * k + 16].iter().copied()))
        .collect();
    Ok((status, Some((states, controls)), report))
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

fn validation(model: &QuadModel, traj: &Trajectory, xf: &State, substeps: usize) -> Validation {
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
    s.validate()?;
    check_state(x0, "initial")?;
    check_state(xf, "final")?;
    let mixer = vehicle.validate()?;
    let t0 = clock.now();
    let model = QuadModel::from_vehicle(vehicle);
    let n = s.nodes;
    let dt = s.duration / (n - 1) as f64;
    let mut sol = QfcpSolution {
        status: QfcpStatus::Infeasible,
        reason: None,
        trajectory: None,
        objective: f64::NAN,
        problem4: None,
        problem6: None,
        trust_angle_used: s.trust_angle,
        refinements: Vec::new(),
        validation: None,
        seconds: 0.0,
    };
    let finish = |mut sol: QfcpSolution| {
        sol.seconds = (clock.now() - t0).as_secs_f64();
        Ok(sol)
    };
    if n < 4 {
        sol.reason = Some(format!(
            "{n} nodes cannot meet both boundary states and both boundary controls; use at least 6 nodes"
        ));
        return finish(sol);
    }
    let u_max = thrust_limit(vehicle, s.bounds);
    if model.mass * model.gravity >= u_max {
        sol.reason = Some(format!(
            "the vehicle cannot hover within the thrust limit: weight {:.3} N ≥ {u_max:.3} N",
            model.mass * model.gravity
        ));
        return finish(sol);
    }
    let (st4, three, rep4) = problem4(&model, x0, xf, n, dt, u_max, clock)?;
    sol.problem4 = Some(rep4);
    let Some(three) = three else {
        if infeasible(st4) {
            sol.reason = Some(format!(
                "Problem 4 (3-DoF) is infeasible with {n} nodes over {} s: the hop needs more than {u_max:.1} N of thrust, or too few nodes; lengthen the duration or add nodes",
                s.duration
            ));
        } else {
            sol.status = QfcpStatus::SolverFailure;
            sol.reason = Some(format!("Problem 4 solver stopped with {st4:?}"));
        }
        return finish(sol);
    };
    if n < 6 {
        sol.reason = Some(format!(
            "{n} nodes solve the 3-DoF problem but the 6-DoF problem needs at least 6 (the pinned boundary controls leave no room to tilt)"
        ));
        return finish(sol);
    }
    let (mut xs, mut us) = reference(&three, s.yaw, dt);
    let mut dx = s.trust_angle;
    let mut du = s.trust_thrust;
    let mut result = None;
    let mut last_status = SolverStatus::Unsolved;
    for _attempt in 0..=s.trust_retries {
        let (st, out, rep) = problem6(
            &model,
            mixer.inverse(),
            vehicle.f_max,
            x0,
            xf,
            &xs,
            &us,
            dt,
            s,
            dx,
            du,
            clock,
        )?;
        sol.problem6 = Some(rep);
        last_status = st;
        if let Some(out) = out {
            result = Some(out);
            break;
        }
        if !infeasible(st) {
            break;
        }
        dx *= 2.0;
        du *= 2.0;
    }
    sol.trust_angle_used = dx;
    let Some((mut states, mut controls)) = result else {
        if infeasible(last_status) {
            sol.reason = Some(format!(
                "the linearised 6-DoF problem is infeasible even with the angle trust region widened to {dx:.3} rad"
            ));
        } else {
            sol.status = QfcpStatus::SolverFailure;
            sol.reason = Some(format!("6-DoF solver stopped with {last_status:?}"));
        }
        return finish(sol);
    };
    let times: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
    let traj_of = |st: &[State], co: &[Control]| {
        Trajectory::new(times.clone(), st.to_vec(), co.to_vec())
            .map_err(|e| ControlError::Solver(e.to_string()))
    };
    // Optional refinement about the last solution.
    for _ in 0..s.refine_iterations {
        xs = states.clone();
        us = controls.clone();
        let (st, out, rep) = problem6(
            &model,
            mixer.inverse(),
            vehicle.f_max,
            x0,
            xf,
            &xs,
            &us,
            dt,
            s,
            dx,
            du,
            clock,
        )?;
        let Some((ns, nc)) = out else {
            sol.reason = Some(format!("refinement stopped: its solve ended with {st:?}"));
            break;
        };
        sol.problem6 = Some(rep);
        let change = ns
            .iter()
            .zip(&states)
            .map(|(a, b)| (a - b).amax())
            .fold(0.0, f64::max);
        states = ns;
        controls = nc;
        let traj = traj_of(&states, &controls)?;
        sol.refinements.push(RefineReport {
            objective: traj.thrust_energy(),
            change,
            validation: validation(&model, &traj, xf, s.resim_substeps),
        });
        if change < s.refine_tolerance {
            break;
        }
    }
    let traj = traj_of(&states, &controls)?;
    sol.objective = traj.thrust_energy();
    sol.validation = Some(validation(&model, &traj, xf, s.resim_substeps));
    sol.trajectory = Some(traj);
    sol.status = QfcpStatus::Solved;
    finish(sol)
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
