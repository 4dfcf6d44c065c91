//! One convex problem of fixed pattern: its Clarabel solver, its equality relaxation (one KKT
//! solve) and the dual active-set continuation, and the checks that decide which answer stands.

use super::*;

pub(super) fn ok(status: SolverStatus) -> bool {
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
pub(super) struct Convex {
    /// The whole problem's solver: built up front, or at its first need (see
    /// [`QfcpWorkspace::new_on_demand`]).
    pub(super) solver: Option<DefaultSolver<f64>>,
    pub(super) relaxed: EqualityQp,
    /// Equality rows (the first rows of A).
    pub(super) n_eq: usize,
    /// The inequality cones, in row order after the equalities.
    pub(super) cones: Vec<SupportedConeT<f64>>,
    pub(super) tolerance: f64,
    pub(super) relaxation_first: bool,
    pub(super) p: Triplets,
    pub(super) p_map: Vec<usize>,
    pub(super) p_nz: Vec<f64>,
    pub(super) q: Vec<f64>,
    pub(super) a: Triplets,
    pub(super) a_map: Vec<usize>,
    pub(super) a_nz: Vec<f64>,
    pub(super) b: Vec<f64>,
    /// The inequality slacks b − A·x of a relaxed solution (scratch).
    pub(super) slack: Vec<f64>,
    /// The solution of the last solve, whichever solver gave it.
    pub(super) x: Vec<f64>,
    pub(super) iterations: u32,
    /// Whether the last solve was settled by the relaxation.
    pub(super) relaxed_hit: bool,
    /// The inequality rows held as equalities by the last direct solve (0: none was needed).
    pub(super) active_rows: usize,
    /// For each row of A, whether it is a linear inequality (the rows the active set handles).
    pub(super) linear: Vec<bool>,
}

/// What the inequality rows say about a candidate solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Check {
    /// Every row holds (to the tolerance).
    Feasible,
    /// Some linear rows are violated, every cone row holds.
    Linear,
    /// A second-order-cone row is violated, or the numbers are not finite: no active set.
    Conic,
}

impl Convex {
    pub(super) fn build(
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
    pub(super) fn solve(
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
    pub(super) fn direct(&mut self) -> Result<Option<SolverStatus>, ControlError> {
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
    pub(super) fn check(&mut self, active: bool) -> Check {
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
pub(super) struct Rows<'a> {
    pub(super) a: Option<&'a mut Triplets>,
    pub(super) b: &'a mut [f64],
    pub(super) n: usize,
    pub(super) width: usize,
    /// Values of the variables of nodes 0 and N − 1.
    pub(super) ends: [[f64; 16]; 2],
}

impl Rows<'_> {
    #[inline]
    pub(super) fn term(&mut self, r: usize, k: usize, i: usize, c: f64) {
        if k == 0 || k == self.n - 1 {
            self.b[r] -= c * self.ends[usize::from(k != 0)][i];
        } else if let Some(a) = self.a.as_deref_mut() {
            a.push(r, self.width * (k - 1) + i, c);
        }
    }
}
