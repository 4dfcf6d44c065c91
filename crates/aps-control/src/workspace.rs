//! The allocation-free QFCP pipeline for one node count.
//!
//! [`QfcpWorkspace`] builds both Clarabel solvers once, with a sparsity pattern that does not
//! depend on the numbers (structural zeros are kept), and re-solves by overwriting P, q, A and b
//! in place (`update_*`): the caller owns the state; the workspace owns only scratch memory. This
//! is what the flight MPC runs onboard.
//!
//! Both problems' boundary nodes are pinned (the boundary states and hover controls), so they
//! are constants in the right-hand side rather than variables. Each problem is first solved
//! without its inequality rows (bounds, thrust cone, trust regions): that equality relaxation
//! is one linear (KKT) solve, and when its optimum satisfies every dropped row it is the
//! problem's optimum, since the dropped rows' multipliers are then zero and the optimality
//! conditions of the whole problem hold. Otherwise, when only linear rows are violated, a dual
//! active-set method continues on the same factorisation, and its solution (or infeasibility
//! certificate) is taken only once checked; what it cannot settle goes to the interior-point
//! solve ([`QfcpSettings::relaxation_first`]; formulation §3.5a). On the reference hop this is
//! one KKT solve instead of 5-7 interior-point iterations per problem, with the same J to 10
//! digits.
#![allow(non_snake_case)] // P, q, A, b keep the solver's notation.
#![allow(clippy::needless_range_loop)] // node loops index several arrays by k

use clarabel::solver::{
    DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};
use nalgebra::{Matrix4, SMatrix, Vector3, Vector4};

use aps_core::clock::Clock;
use aps_core::model::{ATT, Control, QuadModel, RATE, State, VEL};
use aps_core::vehicle::{VehicleParams, VehicleSpec};

use crate::ControlError;
use crate::kkt::{Active, EqualityQp};
use crate::problem::{
    Approach, Bounds, DeviationForm, QfcpSettings, recover_attitude, solver_settings, thrust_limit,
};
use crate::sparse::Triplets;

/// How a workspace solve ended (no allocation: reasons are variants, not text).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Both problems solved.
    Solved,
    /// Fewer than 4 nodes: the boundary conditions cannot all hold.
    TooFewNodes,
    /// 4 or 5 nodes: Problem 4 may solve, the 6-DoF problem cannot.
    TooFewNodesFor6Dof,
    /// The vehicle's weight exceeds the thrust limit.
    CannotHover,
    /// Problem 4 is infeasible.
    Infeasible4,
    /// The 6-DoF problem is infeasible even with the widest trust region tried.
    Infeasible6,
    /// Problem 4's solver stopped with this status.
    Failure4(SolverStatus),
    /// The 6-DoF solver stopped with this status.
    Failure6(SolverStatus),
}

/// Work figures of one solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolveFigures {
    /// Problem 4 status, iterations and time (s).
    pub p4: Option<(SolverStatus, u32, f64)>,
    /// 6-DoF status, iterations and time (s) of the last attempt.
    pub p6: Option<(SolverStatus, u32, f64)>,
    /// The angle trust region of the last 6-DoF attempt (rad).
    pub trust_angle: f64,
    /// 6-DoF attempts (1 + trust-region widenings + refinements).
    pub attempts: u32,
    /// Whether Problem 4 was settled directly (its equality relaxation, or the active-set solve
    /// from it), with no interior-point run.
    pub p4_relaxed: bool,
    /// Whether the last 6-DoF attempt was settled directly.
    pub p6_relaxed: bool,
    /// The inequality rows (bounds, trust regions) held as equalities by those direct solves
    /// (0: none active).
    pub p4_held: usize,
    /// See `p4_held`.
    pub p6_held: usize,
}

fn ok(status: SolverStatus) -> bool {
    matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

pub(crate) fn infeasible(status: SolverStatus) -> bool {
    matches!(
        status,
        SolverStatus::PrimalInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostDualInfeasible
    )
}

/// The dynamics linearised about (X*, U*) (formulation §3.5): Ẋ ≈ F·X + G·U + c with
/// F = A + ∂f_NL/∂X, G = B_L + ∂f_NL/∂U and c = g* + f_NL(X*, U*) − ∂f_NL/∂X·X* − ∂f_NL/∂U·U*.
pub fn linearisation(
    model: &QuadModel,
    x_ref: &State,
    u_ref: &Control,
) -> (SMatrix<f64, 12, 12>, SMatrix<f64, 12, 4>, State) {
    let jx = model.df_NL_dX(x_ref, u_ref);
    let ju = model.df_NL_dU(x_ref);
    (
        model.A() + jx,
        model.B_L() + ju,
        model.g_star() + model.f_NL(x_ref, u_ref) - jx * x_ref - ju * u_ref,
    )
}

/// One convex problem with a fixed pattern: its solver and the buffers to refill it.
///
/// It also holds the problem's *equality relaxation* (the same objective and equality rows, the
/// inequality rows dropped), whose optimum is one KKT solve. When that optimum satisfies every
/// dropped row, it is the problem's optimum — the dropped rows' multipliers are zero and the
/// problem's optimality conditions hold — and the interior-point solve is skipped. When it
/// violates linear rows only, the active-set solve from it usually settles the problem (see
/// [`Convex::direct`]). On the reference hop and the MPC's re-solves no bound or trust region
/// is active at the optimum; in the default mission about half of the 6-DoF solves have one
/// active, and all but the infeasible ones are settled directly.
struct Convex {
    /// The whole problem's solver: built up front, or at its first need (see
    /// [`QfcpWorkspace::new_on_demand`]).
    solver: Option<DefaultSolver<f64>>,
    relaxed: EqualityQp,
    /// Equality rows (the first rows of A).
    n_eq: usize,
    /// The inequality cones, in row order after the equalities.
    cones: Vec<SupportedConeT<f64>>,
    tolerance: f64,
    relaxation_first: bool,
    p: Triplets,
    p_map: Vec<usize>,
    p_nz: Vec<f64>,
    q: Vec<f64>,
    a: Triplets,
    a_map: Vec<usize>,
    a_nz: Vec<f64>,
    b: Vec<f64>,
    /// The inequality slacks b − A·x of a relaxed solution (scratch).
    slack: Vec<f64>,
    /// The solution of the last solve, whichever solver gave it.
    x: Vec<f64>,
    iterations: u32,
    /// Whether the last solve was settled by the relaxation.
    relaxed_hit: bool,
    /// The inequality rows held as equalities by the last direct solve (0: none was needed).
    active_rows: usize,
    /// For each row of A, whether it is a linear inequality (the rows the active set handles).
    linear: Vec<bool>,
}

/// What the inequality rows say about a candidate solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Check {
    /// Every row holds (to the tolerance).
    Feasible,
    /// Some linear rows are violated, every cone row holds.
    Linear,
    /// A second-order-cone row is violated, or the numbers are not finite: no active set.
    Conic,
}

impl Convex {
    fn build(
        p: Triplets,
        q: Vec<f64>,
        a: Triplets,
        b: Vec<f64>,
        cones: &[SupportedConeT<f64>],
        settings: &QfcpSettings,
        on_demand: bool,
    ) -> Result<Self, ControlError> {
        let (tolerance, relaxation_first) = (settings.tolerance, settings.relaxation_first);
        // Without the relaxation, an on-demand solver would be built at the first solve anyway.
        let on_demand = on_demand && relaxation_first;
        let n_eq = match cones.first() {
            Some(ZeroConeT(n)) => *n,
            _ => 0,
        };
        let (pm, p_map) = p.to_csc();
        let (am, a_map) = a.to_csc();
        let err = |e| ControlError::Solver(format!("{e:?}"));
        let solver = if on_demand {
            None
        } else {
            Some(
                DefaultSolver::new(&pm, &q, &am, &b, cones, solver_settings(tolerance))
                    .map_err(err)?,
            )
        };
        let relaxed = EqualityQp::new(&p, &a, n_eq)?;
        let rows = b.len();
        let mut linear = vec![false; rows];
        let mut r = 0;
        for cone in cones {
            let len = match cone {
                ZeroConeT(len) | SecondOrderConeT(len) | NonnegativeConeT(len) => *len,
                _ => 0,
            };
            if matches!(cone, NonnegativeConeT(_)) {
                linear[r..(r + len).min(rows)]
                    .iter_mut()
                    .for_each(|l| *l = true);
            }
            r += len;
        }
        Ok(Self {
            solver,
            relaxed,
            n_eq,
            cones: cones.iter().skip(1).cloned().collect(),
            tolerance,
            relaxation_first,
            p_nz: pm.nzval.clone(),
            p,
            p_map,
            x: vec![0.0; q.len()],
            q,
            a_nz: am.nzval.clone(),
            a,
            a_map,
            b,
            slack: vec![0.0; rows],
            iterations: 0,
            relaxed_hit: false,
            active_rows: 0,
            linear,
        })
    }

    /// Pushes the current triplet values, q and b into the solvers and solves: first the
    /// equality relaxation (unless `reuse_relaxed`: its data are unchanged since the last
    /// solve, only inequality rows moved), then, when its optimum violates a dropped row, the
    /// whole problem.
    fn solve(
        &mut self,
        update_matrices: bool,
        reuse_relaxed: bool,
    ) -> Result<SolverStatus, ControlError> {
        let err = |e: clarabel::solver::DataUpdateError| {
            ControlError::Solver(format!("data update: {e:?}"))
        };
        if update_matrices {
            self.p.refill(&self.p_map, &mut self.p_nz);
        }
        if self.relaxation_first && !reuse_relaxed {
            if update_matrices {
                self.relaxed.refill(&self.p, &self.a)?;
            }
            self.relaxed.solve(&self.p, &self.a, &self.q, &self.b)?;
        }
        if self.relaxation_first
            && self.relaxed.ok
            && let Some(status) = self.direct()?
        {
            // A direct solve: no interior-point iteration.
            self.iterations = 0;
            self.relaxed_hit = true;
            return Ok(status);
        }
        self.relaxed_hit = false;
        let solver = match self.solver.as_mut() {
            Some(solver) => {
                if update_matrices {
                    self.a.refill(&self.a_map, &mut self.a_nz);
                    solver.update_P(&self.p_nz).map_err(err)?;
                    solver.update_A(&self.a_nz).map_err(err)?;
                }
                solver.update_q(&self.q).map_err(err)?;
                solver.update_b(&self.b).map_err(err)?;
                solver
            }
            None => {
                // First need of an on-demand solver: built from the current data (allocates).
                let (pm, _) = self.p.to_csc();
                let (am, _) = self.a.to_csc();
                let mut cones = Vec::with_capacity(self.cones.len() + 1);
                cones.push(ZeroConeT(self.n_eq));
                cones.extend(self.cones.iter().cloned());
                let solver = DefaultSolver::new(
                    &pm,
                    &self.q,
                    &am,
                    &self.b,
                    &cones,
                    solver_settings(self.tolerance),
                )
                .map_err(|e| ControlError::Solver(format!("{e:?}")))?;
                self.solver.insert(solver)
            }
        };
        solver.solve();
        self.x.copy_from_slice(&solver.solution.x);
        self.iterations = solver.solution.iterations;
        Ok(solver.solution.status)
    }

    /// Tries to settle the problem without the interior-point solver: the equality relaxation's
    /// optimum if it satisfies every inequality row, else the active-set solve from it (when no
    /// cone row is violated). A solution (into `self.x`) is taken only with its optimality
    /// conditions checked: every row holds, and every row held as an equality has a multiplier
    /// of the right sign (the others have zero), so the KKT conditions of the whole problem
    /// hold; an infeasibility only with its certificate checked. `None`: not settled.
    fn direct(&mut self) -> Result<Option<SolverStatus>, ControlError> {
        self.active_rows = 0;
        match self.check(false) {
            Check::Feasible => {
                self.x.copy_from_slice(self.relaxed.x());
                return Ok(Some(SolverStatus::Solved));
            }
            Check::Conic => return Ok(None),
            Check::Linear => {}
        }
        let outcome = self.relaxed.solve_inequalities(
            &self.p,
            &self.a,
            &self.q,
            &self.b,
            &self.linear,
            self.tolerance,
        )?;
        match outcome {
            Active::Solved => {}
            Active::Infeasible => return Ok(Some(SolverStatus::PrimalInfeasible)),
            Active::GaveUp => return Ok(None),
        }
        // The certificate: stationarity and the equalities (held rows included) hold to the
        // refinement's residual (checked by the solve), every row holds at the refined
        // solution, and every held row's multiplier has the right sign (the others are zero).
        let verdict = self.check(true);
        let (held, w) = self.relaxed.active_rows();
        let floor = -self.tolerance * (1.0 + w.iter().fold(0.0f64, |s, v| s.max(v.abs())));
        if verdict != Check::Feasible || w.iter().any(|&v| v < floor) {
            return Ok(None);
        }
        self.x.copy_from_slice(self.relaxed.active_x());
        self.active_rows = held.len();
        Ok(Some(SolverStatus::Solved))
    }

    /// Checks the inequality rows at the relaxation's optimum, or (`active`) at the active-set
    /// solution; the slacks b − A·x are left in `slack`.
    fn check(&mut self, active: bool) -> Check {
        let x = if active {
            self.relaxed.active_x()
        } else {
            self.relaxed.x()
        };
        let (a, n_eq, b, slack) = (&self.a, self.n_eq, &self.b, &mut self.slack);
        let (cones, tolerance) = (&self.cones, self.tolerance);
        slack.copy_from_slice(b);
        if x.iter().any(|v| !v.is_finite()) {
            return Check::Conic;
        }
        a.subtract_product(x, n_eq, slack);
        let tol = |r: usize| tolerance * (1.0 + b[r].abs());
        let mut r = n_eq;
        let mut linear = false;
        for cone in cones {
            match cone {
                NonnegativeConeT(len) => {
                    linear |= (r..r + len).any(|i| slack[i] < -tol(i));
                    r += len;
                }
                SecondOrderConeT(len) => {
                    let head = slack[r];
                    let tail: f64 = slack[r + 1..r + len].iter().map(|v| v * v).sum();
                    if head < tail.sqrt() - tol(r) {
                        return Check::Conic;
                    }
                    r += len;
                }
                // The QFCP has no other cones; any other is left to the full solve.
                _ => return Check::Conic,
            }
        }
        if linear {
            Check::Linear
        } else {
            Check::Feasible
        }
    }
}

/// Rows of a problem whose two boundary nodes are pinned: a term on a free node's variable is
/// an entry of A (columns `width`·(k − 1) + i), a term on a pinned node's moves to b with
/// the node's known value.
struct Rows<'a> {
    a: Option<&'a mut Triplets>,
    b: &'a mut [f64],
    n: usize,
    width: usize,
    /// Values of the variables of nodes 0 and N − 1.
    ends: [[f64; 16]; 2],
}

impl Rows<'_> {
    #[inline]
    fn term(&mut self, r: usize, k: usize, i: usize, c: f64) {
        if k == 0 || k == self.n - 1 {
            self.b[r] -= c * self.ends[usize::from(k != 0)][i];
        } else if let Some(a) = self.a.as_deref_mut() {
            a.push(r, self.width * (k - 1) + i, c);
        }
    }
}

/// The allocation-free QFCP for one node count.
pub struct QfcpWorkspace {
    n: usize,
    dt: f64,
    s: QfcpSettings,
    model: QuadModel,
    mixer_inv: Matrix4<f64>,
    f_max: f64,
    u_max: f64,
    /// Least thrust of each motor in the 6-DoF problem (N; [`QfcpSettings::motor_floor`]).
    f_min: Vector4<f64>,
    /// Least vertical thrust in the 3-DoF problem (N).
    uz_min: f64,
    w: Vec<f64>,
    p4: Option<Convex>,
    p6: Option<Convex>,
    tp: Vec<Vector3<f64>>,
    tv: Vec<Vector3<f64>>,
    tu: Vec<Vector3<f64>>,
    xs: Vec<State>,
    us: Vec<Control>,
    states: Vec<State>,
    controls: Vec<Control>,
    lin: Vec<(SMatrix<f64, 12, 12>, SMatrix<f64, 12, 4>, State)>,
    /// δU in use (N): the setting, or derived from the weight.
    trust_thrust: f64,
    /// Roll and pitch angular acceleration the plan's bounds allow at hover (rad/s²).
    authority: [f64; 2],
}

/// The share of the torque authority the fitted reference may call on
/// ([`QfcpSettings::fit_reference`]); the rest is left to the feedback and the wind. With the
/// whole authority the 2 kg frame of `data/vehicles/` crashed in a 100-flower mission (seed
/// 0, 61 flowers); with half, every vehicle there pollinates 98–100.
pub const REACH_SHARE: f64 = 0.5;

/// The roll and pitch angular accelerations (rad/s²) a plan for `vehicle` under `settings`'
/// bounds can command at hover (see [`QfcpWorkspace::torque_authority`]).
pub fn plan_torque_authority(
    vehicle: &impl VehicleSpec,
    settings: &QfcpSettings,
) -> Result<[f64; 2], ControlError> {
    let vehicle = vehicle.checked()?;
    let mixer = *vehicle.mixer();
    let vehicle: &VehicleParams = &vehicle;
    let model = QuadModel::from_vehicle(vehicle);
    let (f_min, _) = plan_floors(&model, &mixer, settings);
    Ok(torque_authority(
        &model,
        &mixer,
        vehicle.f_max,
        &f_min,
        settings.bounds,
    ))
}

/// The least thrust (N) a plan for `vehicle` under `settings` gives any motor: the smallest of
/// the motor floors with [`Bounds::Motor`], `None` with [`Bounds::Paper`].
pub fn plan_motor_floor(
    vehicle: &impl VehicleSpec,
    settings: &QfcpSettings,
) -> Result<Option<f64>, ControlError> {
    let vehicle = vehicle.checked()?;
    let mixer = *vehicle.mixer();
    let model = QuadModel::from_vehicle(&vehicle);
    let (f_min, _) = plan_floors(&model, &mixer, settings);
    Ok((settings.bounds == Bounds::Motor).then(|| f_min.min()))
}

/// Each motor's thrust at hover (N), from the inverse mixer.
fn hover_forces(model: &QuadModel, mixer: &aps_core::vehicle::Mixer) -> Vector4<f64> {
    mixer.forces_from_controls(&Control::new(model.mass * model.gravity, 0.0, 0.0, 0.0))
}

/// The least motor thrusts of the 6-DoF plan and the least vertical thrust of Problem 4.
fn plan_floors(
    model: &QuadModel,
    mixer: &aps_core::vehicle::Mixer,
    settings: &QfcpSettings,
) -> (Vector4<f64>, f64) {
    match settings.bounds {
        Bounds::Motor => (
            hover_forces(model, mixer).map(|h| settings.motor_floor * h.max(0.0)),
            settings.motor_floor * model.mass * model.gravity,
        ),
        Bounds::Paper => (Vector4::zeros(), 0.0),
    }
}

/// Roll and pitch angular accelerations (rad/s²) available at hover within the plan's bounds,
/// total thrust unchanged: with motor bounds each motor moves by up to the smaller of its
/// margins to F_max and to its floor, and u2 (u3) gains Σ|M₂ᵢ|·δᵢ (Σ|M₃ᵢ|·δᵢ) of the mixer
/// rows; with the paper's bounds |u2|, |u3| ≤ 20 N. φ̈ = l·u2/Ix, θ̈ = l·u3/Iy.
fn torque_authority(
    model: &QuadModel,
    mixer: &aps_core::vehicle::Mixer,
    f_max: f64,
    f_min: &Vector4<f64>,
    bounds: Bounds,
) -> [f64; 2] {
    let (u2, u3) = match bounds {
        Bounds::Paper => (20.0, 20.0),
        Bounds::Motor => {
            let hover = hover_forces(model, mixer);
            let m = mixer.matrix();
            let (mut u2, mut u3) = (0.0, 0.0);
            for i in 0..4 {
                let d = (f_max - hover[i]).min(hover[i] - f_min[i]).max(0.0);
                u2 += m[(1, i)].abs() * d;
                u3 += m[(2, i)].abs() * d;
            }
            (u2, u3)
        }
    };
    let l = model.arm_length;
    [l * u2 / model.ix, l * u3 / model.iy]
}

impl std::fmt::Debug for QfcpWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("QfcpWorkspace")
            .field("nodes", &self.n)
            .field("dt", &self.dt)
            .finish_non_exhaustive()
    }
}

impl QfcpWorkspace {
    /// Builds the solvers for `settings.nodes` nodes over `settings.duration`: every solver a
    /// solve may need, so that solving allocates nothing (the onboard path).
    pub fn new(vehicle: &impl VehicleSpec, settings: &QfcpSettings) -> Result<Self, ControlError> {
        Self::build(vehicle, settings, false)
    }

    /// Like [`Self::new`], but each problem's interior-point solver is built only when its
    /// equality relaxation does not settle it (see the module docs), so a one-off solve whose
    /// bounds are all inactive builds half the solvers. Solving may then allocate: not for a
    /// control loop.
    pub fn new_on_demand(
        vehicle: &impl VehicleSpec,
        settings: &QfcpSettings,
    ) -> Result<Self, ControlError> {
        Self::build(vehicle, settings, true)
    }

    fn build(
        vehicle: &impl VehicleSpec,
        settings: &QfcpSettings,
        on_demand: bool,
    ) -> Result<Self, ControlError> {
        settings.validate()?;
        let vehicle = vehicle.checked()?;
        let mixer = *vehicle.mixer();
        let vehicle: &VehicleParams = &vehicle;
        let n = settings.nodes;
        let dt = settings.duration / (n - 1) as f64;
        let model = QuadModel::from_vehicle(vehicle);
        let (f_min, uz_min) = plan_floors(&model, &mixer, settings);
        let authority = torque_authority(&model, &mixer, vehicle.f_max, &f_min, settings.bounds);
        let mut ws = Self {
            n,
            dt,
            s: settings.clone(),
            model,
            mixer_inv: *mixer.inverse(),
            f_max: vehicle.f_max,
            u_max: thrust_limit(vehicle, settings.bounds),
            f_min,
            uz_min,
            w: crate::problem::trapezoid_weights(n, dt),
            p4: None,
            p6: None,
            tp: vec![Vector3::zeros(); n],
            tv: vec![Vector3::zeros(); n],
            tu: vec![Vector3::zeros(); n],
            xs: vec![State::zeros(); n],
            us: vec![model.hover_control(); n],
            states: vec![State::zeros(); n],
            controls: vec![Control::zeros(); n],
            lin: vec![(SMatrix::zeros(), SMatrix::zeros(), State::zeros()); n],
            trust_thrust: settings
                .trust_thrust
                .unwrap_or_else(|| crate::problem::trust_thrust_for(model.mass)),
            authority,
        };
        let zero = State::zeros();
        if n >= 4 {
            let (p, q, a, b, cones) = ws.problem4_data(&zero, &zero);
            ws.p4 = Some(Convex::build(p, q, a, b, &cones, settings, on_demand)?);
        }
        if n >= 6 {
            let nv = 16 * (n - 2);
            let mut p = Triplets::new(nv, nv);
            let mut q = vec![0.0; nv];
            let rows = 12 * (n - 1) + nv;
            let mut a = Triplets::new(rows, nv);
            let mut b = vec![0.0; rows];
            ws.linearise();
            ws.problem6_data(
                &mut p,
                &mut q,
                &mut a,
                &mut b,
                &zero,
                &zero,
                ws.s.trust_angle,
                ws.trust_thrust,
            );
            let cones = [ZeroConeT(12 * (n - 1)), NonnegativeConeT(nv)];
            ws.p6 = Some(Convex::build(p, q, a, b, &cones, settings, on_demand)?);
        }
        Ok(ws)
    }

    /// Node count.
    pub fn nodes(&self) -> usize {
        self.n
    }

    /// Node step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// States of the last solution.
    pub fn states(&self) -> &[State] {
        &self.states
    }

    /// Controls of the last solution.
    pub fn controls(&self) -> &[Control] {
        &self.controls
    }

    /// Problem 4's thrust vectors of the last solve.
    #[allow(clippy::type_complexity)]
    pub fn thrust_vectors(&self) -> (&[Vector3<f64>], &[Vector3<f64>], &[Vector3<f64>]) {
        (&self.tp, &self.tv, &self.tu)
    }

    /// Problem 4 data: constant P and A; b holds the boundary states. The two boundary nodes
    /// are pinned (position, velocity, hover thrust), so they are not variables: their terms
    /// are in b. The variables are (p, v, u) of the free nodes 1..N−2.
    #[allow(clippy::type_complexity)]
    fn problem4_data(
        &self,
        x0: &State,
        xf: &State,
    ) -> (
        Triplets,
        Vec<f64>,
        Triplets,
        Vec<f64>,
        Vec<SupportedConeT<f64>>,
    ) {
        let n = self.n;
        let nf = n - 2;
        let nv = 9 * nf;
        let mut P = Triplets::new(nv, nv);
        for k in 1..n - 1 {
            for i in 0..3 {
                let v = 9 * (k - 1) + 6 + i;
                P.push(v, v, 2.0 * self.w[k]);
            }
        }
        let n_eq = 6 * (n - 1);
        let rows = n_eq + nf + 4 * nf;
        let mut A = Triplets::new(rows, nv);
        let mut b = vec![0.0; rows];
        self.problem4_rows(Some(&mut A), &mut b, x0, xf);
        let mut cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(n_eq), NonnegativeConeT(nf)];
        cones.extend((0..nf).map(|_| SecondOrderConeT(4)));
        (P, vec![0.0; nv], A, b, cones)
    }

    /// Problem 4's rows: A's entries (when given; constant) and b (from the boundary states).
    fn problem4_rows(&self, A: Option<&mut Triplets>, b: &mut [f64], x0: &State, xf: &State) {
        let n = self.n;
        let dt = self.dt;
        let m = self.model.mass;
        let g = self.model.gravity;
        let mut ends = [[0.0; 16]; 2];
        for (e, x) in ends.iter_mut().zip([x0, xf]) {
            for i in 0..3 {
                e[i] = x[i];
                e[3 + i] = x[VEL + i];
            }
            e[8] = m * g;
        }
        let mut rows = Rows {
            a: A,
            b,
            n,
            width: 9,
            ends,
        };
        let mut r = 0;
        for k in 0..n - 1 {
            for i in 0..3 {
                rows.b[r] = 0.0;
                rows.term(r, k + 1, i, 1.0);
                rows.term(r, k, i, -1.0);
                rows.term(r, k, 3 + i, -0.5 * dt);
                rows.term(r, k + 1, 3 + i, -0.5 * dt);
                r += 1;
            }
            for i in 0..3 {
                rows.b[r] = if i == 2 { -dt * g } else { 0.0 };
                rows.term(r, k + 1, 3 + i, 1.0);
                rows.term(r, k, 3 + i, -1.0);
                rows.term(r, k, 6 + i, -0.5 * dt / m);
                rows.term(r, k + 1, 6 + i, -0.5 * dt / m);
                r += 1;
            }
        }
        for k in 1..n - 1 {
            rows.b[r] = -self.uz_min;
            rows.term(r, k, 8, -1.0);
            r += 1;
        }
        for k in 1..n - 1 {
            rows.b[r] = self.u_max;
            rows.term(r, k, 6, 0.0);
            r += 1;
            for i in 0..3 {
                rows.b[r] = 0.0;
                rows.term(r, k, 6 + i, -1.0);
                r += 1;
            }
        }
    }

    /// Linearisation data at the reference (xs, us).
    fn linearise(&mut self) {
        let a_mat = self.model.A();
        let b_l = self.model.B_L();
        let g_star = self.model.g_star();
        for k in 0..self.n {
            let (x, u) = (&self.xs[k], &self.us[k]);
            let jx = self.model.df_NL_dX(x, u);
            let ju = self.model.df_NL_dU(x);
            self.lin[k] = (
                a_mat + jx,
                b_l + ju,
                g_star + self.model.f_NL(x, u) - jx * x - ju * u,
            );
        }
    }

    /// 6-DoF data with a fixed pattern (every structurally nonzero entry is pushed, whatever its
    /// value, so re-linearising only changes numbers). The boundary nodes are pinned (states and
    /// hover controls) and enter b; the variables are (X, U) of the free nodes 1..N−2.
    #[allow(clippy::too_many_arguments)]
    fn problem6_data(
        &self,
        P: &mut Triplets,
        q: &mut [f64],
        A: &mut Triplets,
        b: &mut [f64],
        x0: &State,
        xf: &State,
        dx: f64,
        du: f64,
    ) {
        let n = self.n;
        let dt = self.dt;
        let s = &self.s;
        let (xs, us, w) = (&self.xs, &self.us, &self.w);
        let xi = |k: usize, i: usize| 16 * (k - 1) + i;
        let ui = |k: usize, i: usize| 16 * (k - 1) + 12 + i;
        P.clear();
        q.iter_mut().for_each(|v| *v = 0.0);
        for k in 1..n - 1 {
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
        A.clear();
        let hover = self.model.hover_control();
        let mut ends = [[0.0; 16]; 2];
        for (e, x) in ends.iter_mut().zip([x0, xf]) {
            e[..12].copy_from_slice(x.as_slice());
            e[12..].copy_from_slice(hover.as_slice());
        }
        let mut rows = Rows {
            a: Some(A),
            b,
            n,
            width: 16,
            ends,
        };
        let mut r = 0;
        // Structural pattern of F = A + ∂f_NL/∂X and G = B_L + ∂f_NL/∂U.
        let f_nz = |i: usize, j: usize| {
            (i < 6 && j == i + 6) || ((VEL..VEL + 3).contains(&i) && (ATT..ATT + 3).contains(&j))
        };
        let g_nz = |i: usize, j: usize| {
            ((VEL..VEL + 3).contains(&i) && j == 0) || (i >= RATE && j == i - RATE + 1)
        };
        for k in 0..n - 1 {
            let (fa, ga, ca) = &self.lin[k];
            let (fb, gb, cb) = &self.lin[k + 1];
            for i in 0..12 {
                rows.b[r] = 0.5 * dt * (ca[i] + cb[i]);
                for j in 0..12 {
                    if i == j || f_nz(i, j) {
                        let id = if i == j { 1.0 } else { 0.0 };
                        rows.term(r, k, j, -id - 0.5 * dt * fa[(i, j)]);
                        rows.term(r, k + 1, j, id - 0.5 * dt * fb[(i, j)]);
                    }
                }
                for j in 0..4 {
                    if g_nz(i, j) {
                        rows.term(r, k, 12 + j, -0.5 * dt * ga[(i, j)]);
                        rows.term(r, k + 1, 12 + j, -0.5 * dt * gb[(i, j)]);
                    }
                }
                r += 1;
            }
        }
        for k in 1..n - 1 {
            match s.bounds {
                Bounds::Paper => {
                    let (lo, hi) = ([-10.0, -20.0, -20.0, -20.0], [40.0, 20.0, 20.0, 20.0]);
                    for i in 0..4 {
                        rows.b[r] = hi[i];
                        rows.term(r, k, 12 + i, 1.0);
                        rows.b[r + 1] = -lo[i];
                        rows.term(r + 1, k, 12 + i, -1.0);
                        r += 2;
                    }
                }
                Bounds::Motor => {
                    for i in 0..4 {
                        rows.b[r] = self.f_max;
                        rows.b[r + 1] = -self.f_min[i];
                        for j in 0..4 {
                            rows.term(r, k, 12 + j, self.mixer_inv[(i, j)]);
                            rows.term(r + 1, k, 12 + j, -self.mixer_inv[(i, j)]);
                        }
                        r += 2;
                    }
                }
            }
        }
        for k in 1..n - 1 {
            for i in 0..3 {
                rows.b[r] = xs[k][ATT + i] + dx;
                rows.term(r, k, ATT + i, 1.0);
                rows.b[r + 1] = dx - xs[k][ATT + i];
                rows.term(r + 1, k, ATT + i, -1.0);
                r += 2;
            }
            rows.b[r] = us[k][0] + du;
            rows.term(r, k, 12, 1.0);
            rows.b[r + 1] = du - us[k][0];
            rows.term(r + 1, k, 12, -1.0);
            r += 2;
        }
    }

    /// The reference (X*, U*) from the Problem 4 solution in tp/tv/tu.
    fn reference_from_3dof(&mut self, yaw0: f64, yawf: f64) {
        let n = self.n;
        for k in 0..n {
            let yaw = self.s.yaw.at(k, n, yaw0, yawf);
            let (u1, phi, theta) = recover_attitude(&self.tu[k], yaw);
            let x = &mut self.xs[k];
            x.fixed_rows_mut::<3>(0).copy_from(&self.tp[k]);
            x.fixed_rows_mut::<3>(VEL).copy_from(&self.tv[k]);
            x[ATT] = phi;
            x[ATT + 1] = theta;
            x[ATT + 2] = yaw;
            self.us[k] = Control::new(u1, 0.0, 0.0, 0.0);
        }
        for k in 0..n {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            for i in 0..3 {
                self.xs[k][RATE + i] =
                    (self.xs[b][ATT + i] - self.xs[a][ATT + i]) / ((b - a) as f64 * self.dt);
            }
        }
    }

    /// Linearises the boundary nodes about the boundary states themselves: the 6-DoF problem
    /// pins them, so a reference attitude there other than theirs (Problem 4 sees no attitude: a
    /// measured mid-flight state tilted more than the trust region from its hover reference)
    /// made the trust region empty and cost a widening re-solve.
    fn pin_reference_ends(&mut self, x0: &State, xf: &State) {
        let n = self.n;
        for (k, x) in [(0, x0), (n - 1, xf)] {
            self.xs[k]
                .fixed_rows_mut::<3>(ATT)
                .copy_from(&x.fixed_rows::<3>(ATT));
            self.xs[k]
                .fixed_rows_mut::<3>(RATE)
                .copy_from(&x.fixed_rows::<3>(RATE));
        }
    }

    /// Moves the interior nodes' reference roll and pitch into the set the vehicle can reach
    /// from both pinned ends ([`QfcpSettings::fit_reference`]). From the start, at time t, the
    /// attitude is within R(t) of its drift φ₀ + ω₀·t, where R is the turn under full torque
    /// authority α with the torque ramping up from the pinned hover torque over the first
    /// interval: R(t) = α·(t²/2 − t·dt/2 + dt²/6) for t ≥ dt; likewise backwards from the end.
    /// A reference outside the intersection is clamped into it (to its middle when the two do
    /// not meet), and the interior reference rates are then differenced again. A reference
    /// already inside is left exactly as it was.
    fn fit_reference_to_reach(&mut self, x0: &State, xf: &State) {
        let (n, dt) = (self.n, self.dt);
        let reach = |t: f64, a: f64| {
            if t >= dt {
                a * (0.5 * t * t - 0.5 * t * dt + dt * dt / 6.0)
            } else {
                a * t.max(0.0).powi(3) / (6.0 * dt)
            }
        };
        let end = (n - 1) as f64 * dt;
        let mut moved = false;
        for k in 1..n - 1 {
            let (t, s) = (k as f64 * dt, end - k as f64 * dt);
            for (i, &full) in self.authority.iter().enumerate() {
                let a = REACH_SHARE * full;
                let (c0, r0) = (x0[ATT + i] + x0[RATE + i] * t, reach(t, a));
                let (cf, rf) = (xf[ATT + i] - xf[RATE + i] * s, reach(s, a));
                let (lo, hi) = ((c0 - r0).max(cf - rf), (c0 + r0).min(cf + rf));
                let v = self.xs[k][ATT + i];
                let fitted = if lo <= hi {
                    v.clamp(lo, hi)
                } else {
                    0.5 * (lo + hi)
                };
                if fitted != v && fitted.is_finite() {
                    self.xs[k][ATT + i] = fitted;
                    moved = true;
                }
            }
        }
        if moved {
            for k in 1..n - 1 {
                for i in 0..2 {
                    self.xs[k][RATE + i] =
                        (self.xs[k + 1][ATT + i] - self.xs[k - 1][ATT + i]) / (2.0 * dt);
                }
            }
        }
    }

    /// The thrust trust region δU in use (N): the setting, or [`crate::problem::trust_thrust_for`].
    pub fn trust_thrust(&self) -> f64 {
        self.trust_thrust
    }

    /// The roll and pitch angular accelerations (rad/s²) the plan's bounds allow at hover: the
    /// torque authority the reference fit ([`QfcpSettings::fit_reference`]) uses.
    pub fn torque_authority(&self) -> [f64; 2] {
        self.authority
    }

    /// The 6-DoF solve with trust regions (dx, du) about (xs, us). `reuse_relaxed`: only the
    /// trust region changed since the last call (its equality relaxation is still solved).
    #[allow(clippy::too_many_arguments)]
    fn solve6(
        &mut self,
        x0: &State,
        xf: &State,
        dx: f64,
        du: f64,
        reuse_relaxed: bool,
        clock: &dyn Clock,
    ) -> Result<(SolverStatus, u32, f64), ControlError> {
        let t = clock.now();
        if !reuse_relaxed {
            // A retry with a wider trust region keeps the reference: the same linearisation.
            self.linearise();
        }
        let mut c = self
            .p6
            .take()
            .ok_or_else(|| ControlError::Solver("no 6-DoF solver for this node count".into()))?;
        self.problem6_data(&mut c.p, &mut c.q, &mut c.a, &mut c.b, x0, xf, dx, du);
        let st = c.solve(true, reuse_relaxed);
        let it = c.iterations;
        if let Ok(status) = st
            && ok(status)
        {
            let x = &c.x;
            let n = self.n;
            for k in 1..n - 1 {
                for i in 0..12 {
                    self.states[k][i] = x[16 * (k - 1) + i];
                }
                for i in 0..4 {
                    self.controls[k][i] = x[16 * (k - 1) + 12 + i];
                }
            }
            let hover = self.model.hover_control();
            (self.states[0], self.states[n - 1]) = (*x0, *xf);
            (self.controls[0], self.controls[n - 1]) = (hover, hover);
        }
        self.p6 = Some(c);
        Ok((st?, it, (clock.now() - t).as_secs_f64()))
    }

    /// Solves Problem 4 alone (its thrust vectors are then in [`Self::thrust_vectors`]); returns
    /// Clarabel's status, iterations and the time (s).
    pub fn solve_problem4(
        &mut self,
        x0: &State,
        xf: &State,
        clock: &dyn Clock,
    ) -> Result<(SolverStatus, u32, f64), ControlError> {
        let t = clock.now();
        let mut c4 = self
            .p4
            .take()
            .ok_or_else(|| ControlError::Solver("Problem 4 needs at least 4 nodes".into()))?;
        self.problem4_rows(None, &mut c4.b, x0, xf);
        let st4 = c4.solve(false, false);
        let it4 = c4.iterations;
        if let Ok(status) = st4
            && ok(status)
        {
            let x = &c4.x;
            let n = self.n;
            for k in 1..n - 1 {
                let v = 9 * (k - 1);
                self.tp[k] = Vector3::new(x[v], x[v + 1], x[v + 2]);
                self.tv[k] = Vector3::new(x[v + 3], x[v + 4], x[v + 5]);
                self.tu[k] = Vector3::new(x[v + 6], x[v + 7], x[v + 8]);
            }
            let hover = Vector3::new(0.0, 0.0, self.model.mass * self.model.gravity);
            for (k, x) in [(0, x0), (n - 1, xf)] {
                self.tp[k] = x.fixed_rows::<3>(0).into_owned();
                self.tv[k] = x.fixed_rows::<3>(VEL).into_owned();
                self.tu[k] = hover;
            }
        }
        self.p4 = Some(c4);
        Ok((st4?, it4, (clock.now() - t).as_secs_f64()))
    }

    /// Solves from `x0` to `xf`; the solution is in [`Self::states`] and [`Self::controls`].
    /// Allocates nothing (beyond what Clarabel may allocate inside its solve).
    pub fn solve(
        &mut self,
        x0: &State,
        xf: &State,
        clock: &dyn Clock,
    ) -> Result<(Outcome, SolveFigures), ControlError> {
        let mut fig = SolveFigures {
            trust_angle: self.s.trust_angle,
            ..SolveFigures::default()
        };
        if self.n < 4 {
            return Ok((Outcome::TooFewNodes, fig));
        }
        if self.model.mass * self.model.gravity >= self.u_max {
            return Ok((Outcome::CannotHover, fig));
        }
        let (st4, it4, sec4) = self.solve_problem4(x0, xf, clock)?;
        fig.p4 = Some((st4, it4, sec4));
        fig.p4_relaxed = self.p4.as_ref().is_some_and(|c| c.relaxed_hit);
        fig.p4_held = self.p4.as_ref().map_or(0, |c| c.active_rows);
        if !ok(st4) {
            return Ok((
                if infeasible(st4) {
                    Outcome::Infeasible4
                } else {
                    Outcome::Failure4(st4)
                },
                fig,
            ));
        }
        if self.n < 6 {
            return Ok((Outcome::TooFewNodesFor6Dof, fig));
        }
        self.reference_from_3dof(x0[ATT + 2], xf[ATT + 2]);
        self.pin_reference_ends(x0, xf);
        if self.s.fit_reference {
            self.fit_reference_to_reach(x0, xf);
        }
        let (mut dx, mut du) = (self.s.trust_angle, self.trust_thrust);
        let retries = self.s.trust_retries;
        let widest = f64::powi(2.0, i32::try_from(retries).unwrap_or(i32::MAX));
        for attempt in 0..=retries {
            let r = self.solve6(x0, xf, dx, du, attempt > 0, clock)?;
            fig.p6 = Some(r);
            fig.p6_relaxed = self.p6.as_ref().is_some_and(|c| c.relaxed_hit);
            fig.p6_held = self.p6.as_ref().map_or(0, |c| c.active_rows);
            fig.trust_angle = dx;
            fig.attempts += 1;
            if ok(r.0) {
                return Ok((Outcome::Solved, fig));
            }
            if !infeasible(r.0) {
                return Ok((Outcome::Failure6(r.0), fig));
            }
            // The feasible set only grows with the trust region: after a second empty one,
            // probe the widest; if it is empty too, no doubling can help (the boundary states
            // and bounds themselves are incompatible, typically a short end-of-hop re-plan),
            // and the remaining attempts are skipped with the same outcome.
            if attempt == 1 && retries > 2 {
                let (px, pu) = (self.s.trust_angle * widest, self.trust_thrust * widest);
                let p = self.solve6(x0, xf, px, pu, true, clock)?;
                fig.attempts += 1;
                if infeasible(p.0) {
                    fig.p6 = Some(p);
                    fig.trust_angle = px;
                    return Ok((Outcome::Infeasible6, fig));
                }
            }
            if attempt < retries {
                dx *= 2.0;
                du *= 2.0;
            }
        }
        Ok((Outcome::Infeasible6, fig))
    }

    /// One refinement pass: relinearise about the current solution and re-solve. Returns the
    /// largest state change, or `None` if the pass did not solve (the old solution is kept).
    pub fn refine(
        &mut self,
        x0: &State,
        xf: &State,
        dx: f64,
        du: f64,
        clock: &dyn Clock,
    ) -> Result<Option<f64>, ControlError> {
        let (old_x, old_u) = (self.xs.clone(), self.us.clone());
        let (prev_s, prev_c) = (self.states.clone(), self.controls.clone());
        self.xs.copy_from_slice(&prev_s);
        self.us.copy_from_slice(&prev_c);
        let (st, _, _) = self.solve6(x0, xf, dx, du, false, clock)?;
        if !ok(st) {
            self.xs = old_x;
            self.us = old_u;
            self.states = prev_s;
            self.controls = prev_c;
            return Ok(None);
        }
        let change = self
            .states
            .iter()
            .zip(&prev_s)
            .map(|(a, b)| (a - b).amax())
            .fold(0.0, f64::max);
        Ok(Some(change))
    }
}
