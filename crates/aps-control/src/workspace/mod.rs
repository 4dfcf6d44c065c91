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

mod authority;
mod build;
mod convex;
mod reference;

pub use authority::{REACH_SHARE, plan_motor_floor, plan_torque_authority};
use authority::{plan_floors, torque_authority};
pub(crate) use convex::infeasible;
use convex::{Convex, Rows, ok};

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
