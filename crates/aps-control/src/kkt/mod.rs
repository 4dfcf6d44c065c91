//! The equality-constrained QP min ½·xᵀPx + qᵀx subject to A·x = b, solved directly: one LDLᵀ
//! factorisation of its KKT matrix (Clarabel's QDLDL, in a banded node-by-node order) and iterative
//! refinement. This is the *equality relaxation* of a QFCP problem (formulation §3.5a); a
//! direct solve replaces an interior-point run on it, whose set-up (equilibration, a second
//! factorisation for the initial point) cost more than the solve.
//!
//! The same factorisation also solves the QP with its linear inequality rows, by a dual
//! active-set method ([`EqualityQp::solve_inequalities`]): the rows held as equalities are
//! eliminated through their Schur complement S = E·K⁻¹·Eᵀ, a small dense matrix, so the
//! sparse factorisation is neither grown nor redone.

use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};

use crate::ControlError;
use crate::sparse::Triplets;

/// Static regularisation of the KKT matrix: +ε on the primal diagonal, −ε on the dual one
/// (quasi-definite, so LDLᵀ exists in any order); iterative refinement against the
/// unregularised matrix removes its effect on the answer.
const EPS: f64 = 1e-9;

/// Refinement steps at most, and the relative residual at which they stop.
const REFINE_STEPS: usize = 4;
const REFINE_TOL: f64 = 1e-13;

/// Clarabel's default infeasibility tolerances (`eps_primal_inf`), applied to the active set's
/// certificates of infeasibility.
const INFEASIBLE_TOL: f64 = 1e-8;

/// The relative KKT residual an active-set solution must reach to be taken (Clarabel's own
/// feasibility and gap tolerances are 1e-8).
const RESIDUAL_TOL: f64 = 1e-10;

/// The most inequality rows [`EqualityQp::solve_inequalities`] holds as equalities (its dense
/// Schur complement is `MAX_ACTIVE`² numbers); a larger active set is left to the
/// interior-point solver.
pub(crate) const MAX_ACTIVE: usize = 64;

/// The most active-set steps (a row added or dropped) of [`EqualityQp::solve_inequalities`].
pub(crate) const MAX_STEPS: usize = 4 * MAX_ACTIVE;

/// One equality-constrained QP with a fixed pattern, refilled and refactored in place.
pub(crate) struct EqualityQp {
    n: usize,
    m: usize,
    ldl: QDLDLFactorisation<f64>,
    /// For each triplet of P, then each triplet of A, the KKT nonzero it adds to
    /// (`usize::MAX`: a row of A below the equality rows).
    p_map: Vec<usize>,
    a_map: Vec<usize>,
    /// The KKT nonzeros of the static regularisation, with their signs.
    reg: Vec<(usize, f64)>,
    kkt: Vec<f64>,
    all: Vec<usize>,
    /// Right-hand side, solution [x; y] and residual (scratch).
    rhs: Vec<f64>,
    z: Vec<f64>,
    r: Vec<f64>,
    /// Whether the factorisation holds numbers (construction is symbolic only: the first
    /// solve refactors with the values then given).
    factored: bool,
    /// Whether the last solve gave finite numbers.
    pub ok: bool,
    /// The triplets of A's rows below the equalities, grouped by row: row m + i has
    /// `ineq_idx[ineq_ptr[i]..ineq_ptr[i + 1]]`.
    ineq_ptr: Vec<usize>,
    ineq_idx: Vec<usize>,
    /// The active set: its k held rows, their multipliers, membership by row, their Schur
    /// complement and its Cholesky factor (row-major, stride [`MAX_ACTIVE`]), the solution
    /// [x; y], and scratch.
    k: usize,
    active: Vec<usize>,
    u: Vec<f64>,
    held: Vec<bool>,
    s_raw: Vec<f64>,
    lfac: Vec<f64>,
    za: Vec<f64>,
    dz: Vec<f64>,
    col: Vec<f64>,
    s_col: Vec<f64>,
    w: Vec<f64>,
    ra: Vec<f64>,
    t: Vec<f64>,
}

impl std::fmt::Debug for EqualityQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EqualityQp")
            .field("n", &self.n)
            .field("m", &self.m)
            .finish_non_exhaustive()
    }
}

impl EqualityQp {
    /// The QP with objective P (upper-triangular triplets), q and the first `m` rows of A.
    pub(crate) fn new(p: &Triplets, a: &Triplets, m: usize) -> Result<Self, ControlError> {
        let n = p.cols;
        let mut kkt = Triplets::new(n + m, n + m);
        for &(r, c, v) in p.entries() {
            kkt.push(r.min(c), r.max(c), v);
        }
        for &(r, c, v) in a.entries() {
            if r < m {
                kkt.push(c, n + r, v);
            }
        }
        for i in 0..n + m {
            kkt.push(i, i, if i < n { EPS } else { -EPS });
        }
        let (csc, map) = kkt.to_csc();
        let np = p.entries().len();
        let p_map = map[..np].to_vec();
        let mut a_map = vec![usize::MAX; a.entries().len()];
        let mut k = np;
        for (slot, &(r, _, _)) in a_map.iter_mut().zip(a.entries()) {
            if r < m {
                *slot = map[k];
                k += 1;
            }
        }
        let reg = (0..n + m)
            .map(|i| (map[k + i], if i < n { EPS } else { -EPS }))
            .collect();
        let signs: Vec<i8> = (0..n + m).map(|i| if i < n { 1 } else { -1 }).collect();
        // Symbolic only: the numbers come with the first solve (a 6-DoF problem is refilled
        // before every solve anyway; its numeric factorisation here was a quarter of a one-off
        // 400-node solve).
        // Elimination order: the variables in their own order (node by node), each equality row
        // right after the last variable it touches. For these node-by-node problems that is a
        // banded order, found in O(nnz), where AMD's search cost a fifth of a one-off solve.
        let mut last = vec![0usize; m];
        for &(r, c, _) in a.entries() {
            if r < m {
                last[r] = last[r].max(c);
            }
        }
        let mut order: Vec<(usize, usize, usize)> = (0..n).map(|j| (j, 0, j)).collect();
        order.extend((0..m).map(|r| (last[r], 1, n + r)));
        order.sort_unstable();
        let perm: Vec<usize> = order.into_iter().map(|(_, _, i)| i).collect();
        let settings = QDLDLSettingsBuilder::default()
            .Dsigns(signs)
            .perm(perm)
            .logical(true)
            .build()
            .map_err(|e| ControlError::Solver(format!("LDL settings: {e}")))?;
        let rows = a.rows.max(m);
        let mut ineq_ptr = vec![0usize; rows - m + 1];
        for &(r, _, _) in a.entries() {
            if r >= m {
                ineq_ptr[r - m + 1] += 1;
            }
        }
        for i in 0..rows - m {
            ineq_ptr[i + 1] += ineq_ptr[i];
        }
        let mut fill = ineq_ptr.clone();
        let mut ineq_idx = vec![0usize; ineq_ptr[rows - m]];
        for (e, &(r, _, _)) in a.entries().iter().enumerate() {
            if r >= m {
                ineq_idx[fill[r - m]] = e;
                fill[r - m] += 1;
            }
        }
        let kkt_nz = csc.nzval.clone();
        let ldl = QDLDLFactorisation::new(&csc, Some(settings))
            .map_err(|e| ControlError::Solver(format!("KKT factorisation: {e:?}")))?;
        let nnz = kkt_nz.len();
        Ok(Self {
            n,
            m,
            ldl,
            p_map,
            a_map,
            reg,
            kkt: kkt_nz,
            all: (0..nnz).collect(),
            rhs: vec![0.0; n + m],
            z: vec![0.0; n + m],
            r: vec![0.0; n + m],
            factored: false,
            ok: false,
            ineq_ptr,
            ineq_idx,
            k: 0,
            active: vec![0; MAX_ACTIVE],
            u: vec![0.0; MAX_ACTIVE],
            held: vec![false; rows],
            s_raw: vec![0.0; MAX_ACTIVE * MAX_ACTIVE],
            lfac: vec![0.0; MAX_ACTIVE * MAX_ACTIVE],
            za: vec![0.0; n + m],
            dz: vec![0.0; n + m],
            col: vec![0.0; MAX_ACTIVE],
            s_col: vec![0.0; MAX_ACTIVE],
            w: vec![0.0; MAX_ACTIVE],
            ra: vec![0.0; n + m],
            t: vec![0.0; n + m],
        })
    }

    /// Refactors with the current values of P and A (the same patterns as at construction).
    pub(crate) fn refill(&mut self, p: &Triplets, a: &Triplets) -> Result<(), ControlError> {
        self.kkt.iter_mut().for_each(|v| *v = 0.0);
        for (&i, &(_, _, v)) in self.p_map.iter().zip(p.entries()) {
            self.kkt[i] += v;
        }
        for (&i, &(_, _, v)) in self.a_map.iter().zip(a.entries()) {
            if let Some(z) = self.kkt.get_mut(i) {
                *z += v;
            }
        }
        for &(i, s) in &self.reg {
            self.kkt[i] += s;
        }
        self.ldl.update_values(&self.all, &self.kkt);
        self.factored = false;
        self.ldl
            .refactor()
            .map_err(|e| ControlError::Solver(format!("KKT refactorisation: {e:?}")))?;
        self.factored = true;
        Ok(())
    }

    /// Solves for q and b (the first `m` rows of A's right-hand side): the optimum is then in
    /// [`Self::x`] and [`Self::ok`] tells whether it is finite. `p` and `a` must hold the
    /// values last given to [`Self::refill`] (the first solve refills with them itself).
    pub(crate) fn solve(
        &mut self,
        p: &Triplets,
        a: &Triplets,
        q: &[f64],
        b: &[f64],
    ) -> Result<(), ControlError> {
        if !self.factored {
            self.refill(p, a)?;
        }
        let (n, m) = (self.n, self.m);
        for (t, &v) in self.rhs[..n].iter_mut().zip(q) {
            *t = -v;
        }
        self.rhs[n..].copy_from_slice(&b[..m]);
        self.z.copy_from_slice(&self.rhs);
        self.ldl.solve(&mut self.z);
        // Refined against the unregularised K = [P Aᵀ; A 0]: the active-set refinement with no
        // row held.
        let rows = Rows {
            ptr: &self.ineq_ptr,
            idx: &self.ineq_idx,
            entries: a.entries(),
            m,
        };
        let mut solver = Schur {
            ldl: &mut self.ldl,
            lfac: &self.lfac,
            t: &mut self.t,
            rows: &rows,
            active: &[],
        };
        solver.refine(
            p,
            a,
            (&self.rhs, &[]),
            (&mut self.z, &mut []),
            (&mut self.r, &mut []),
        );
        self.ok = self.z.iter().all(|v| v.is_finite());
        Ok(())
    }

    /// The primal part of the last solution.
    pub(crate) fn x(&self) -> &[f64] {
        &self.z[..self.n]
    }

    /// Solves the whole QP min ½·xᵀPx + qᵀx subject to the equalities and A_r·x ≤ b_r for the
    /// rows r with `linear[r]` (the other rows of A are not looked at), from the equality
    /// relaxation's optimum (the last [`Self::solve`]), by the dual active-set method of
    /// Goldfarb and Idnani: the most violated row is added to the active set, rows whose
    /// multiplier would turn negative on the way are dropped, and every step keeps the
    /// optimality conditions of the rows held. Each step is two triangular solves with the
    /// factorisation; the held rows enter through their Schur complement.
    ///
    /// On [`Active::Solved`] the solution, refined on the final active set, is in
    /// [`Self::active_x`] and the held rows and their multipliers in [`Self::active_rows`];
    /// the caller checks them (the method works on the regularised matrix, and stops at
    /// [`MAX_ACTIVE`] rows or [`MAX_STEPS`] steps).
    pub(crate) fn solve_inequalities(
        &mut self,
        p: &Triplets,
        a: &Triplets,
        q: &[f64],
        b: &[f64],
        linear: &[bool],
        tolerance: f64,
    ) -> Result<Active, ControlError> {
        if !self.factored {
            self.refill(p, a)?;
        }
        let (n, m) = (self.n, self.m);
        // The row index, held aside for the steps (put back below; taking it allocates nothing).
        let (ptr, idx) = (
            std::mem::take(&mut self.ineq_ptr),
            std::mem::take(&mut self.ineq_idx),
        );
        let rows = Rows {
            ptr: &ptr,
            idx: &idx,
            entries: a.entries(),
            m,
        };
        let last = b.len().min(m + ptr.len() - 1).min(linear.len());
        self.za.copy_from_slice(&self.z);
        self.held.iter_mut().for_each(|h| *h = false);
        self.k = 0;
        let tol = |r: usize| tolerance * (1.0 + b[r].abs());
        let mut steps = 0;
        let mut polished = false;
        let outcome = 'outer: loop {
            // The most violated row, relative to its norm.
            let x = &self.za[..n];
            let mut pick = None;
            let mut worst = 0.0;
            for r in m..last {
                if !linear[r] || self.held[r] {
                    continue;
                }
                let v = rows.dot(r, x) - b[r];
                if v > tol(r) {
                    let scaled = v / rows.norm(r).max(f64::MIN_POSITIVE);
                    if scaled > worst {
                        (worst, pick) = (scaled, Some((r, v)));
                    }
                }
            }
            let Some((row, mut violation)) = pick else {
                // Every row holds at the running point: refine it on the held rows (the steps
                // work on the regularised matrix), and go on if the refined point misses a row.
                if polished {
                    break Active::Solved;
                }
                if !self.polish(p, a, q, b, &rows) {
                    break Active::GaveUp;
                }
                polished = true;
                continue;
            };
            polished = false;
            let mut multiplier = 0.0;
            loop {
                steps += 1;
                if steps > MAX_STEPS {
                    break 'outer Active::GaveUp;
                }
                let k = self.k;
                // Direction: K·dz + Eᵀ·w = [−a_row; 0], E·dz − ε·w = 0 (E: the held rows).
                self.t.iter_mut().for_each(|v| *v = 0.0);
                rows.add(row, -1.0, &mut self.t);
                self.ldl.solve(&mut self.t);
                let own = -rows.dot(row, &self.t);
                for j in 0..k {
                    self.col[j] = rows.dot(self.active[j], &self.t);
                }
                self.w[..k].copy_from_slice(&self.col[..k]);
                cholesky_solve(&self.lfac, MAX_ACTIVE, k, &mut self.w[..k]);
                self.dz.copy_from_slice(&self.t);
                self.t.iter_mut().for_each(|v| *v = 0.0);
                for j in 0..k {
                    rows.add(self.active[j], self.w[j], &mut self.t);
                }
                self.ldl.solve(&mut self.t);
                for (d, t) in self.dz.iter_mut().zip(&self.t) {
                    *d -= t;
                }
                // The row's value falls at `rate` per unit of its multiplier; 0 when it depends
                // on the held rows.
                let rate = -rows.dot(row, &self.dz);
                let full = if rate > DEPENDENT * own.abs() {
                    violation / rate
                } else {
                    f64::INFINITY
                };
                let (mut partial, mut drop) = (f64::INFINITY, None);
                for j in 0..k {
                    if self.w[j] < 0.0 {
                        let s = self.u[j] / -self.w[j];
                        if s < partial {
                            (partial, drop) = (s, Some(j));
                        }
                    }
                }
                if !full.is_finite() && drop.is_none() {
                    // No multiplier can move: the held rows and the equalities rule the row out.
                    // Taken only with its Farkas certificate checked.
                    break 'outer if self.infeasibility_certified(p, a, b, row, &rows) {
                        Active::Infeasible
                    } else {
                        Active::GaveUp
                    };
                }
                let step = full.min(partial);
                for (z, d) in self.za.iter_mut().zip(&self.dz) {
                    *z += step * d;
                }
                for j in 0..k {
                    self.u[j] += step * self.w[j];
                }
                multiplier += step;
                violation -= step * rate;
                if full <= partial {
                    if k == MAX_ACTIVE {
                        break 'outer Active::GaveUp;
                    }
                    for j in 0..k {
                        self.s_raw[j * MAX_ACTIVE + k] = -self.col[j];
                        self.s_raw[k * MAX_ACTIVE + j] = -self.col[j];
                    }
                    self.s_raw[k * MAX_ACTIVE + k] = own + EPS;
                    (self.active[k], self.u[k]) = (row, multiplier);
                    self.held[row] = true;
                    self.k += 1;
                    if !factor_schur(&self.s_raw, &mut self.lfac, self.k) {
                        break 'outer Active::GaveUp;
                    }
                    continue 'outer;
                }
                // Drop the held row whose multiplier reached 0, and go on with the same row.
                let Some(j) = drop else {
                    break 'outer Active::GaveUp;
                };
                self.held[self.active[j]] = false;
                for i in j..k - 1 {
                    self.active[i] = self.active[i + 1];
                    self.u[i] = self.u[i + 1];
                }
                for r in 0..k {
                    for c in j..k - 1 {
                        self.s_raw[r * MAX_ACTIVE + c] = self.s_raw[r * MAX_ACTIVE + c + 1];
                    }
                }
                for r in j..k - 1 {
                    for c in 0..k - 1 {
                        self.s_raw[r * MAX_ACTIVE + c] = self.s_raw[(r + 1) * MAX_ACTIVE + c];
                    }
                }
                self.k -= 1;
                if !factor_schur(&self.s_raw, &mut self.lfac, self.k) {
                    break 'outer Active::GaveUp;
                }
            }
        };
        (self.ineq_ptr, self.ineq_idx) = (ptr, idx);
        if outcome != Active::Solved {
            return Ok(outcome);
        }
        let finite = self
            .za
            .iter()
            .chain(&self.u[..self.k])
            .all(|v| v.is_finite());
        Ok(if finite {
            Active::Solved
        } else {
            Active::GaveUp
        })
    }

    /// Whether the last direction (`dz`'s multiplier part μ, the held rows' `w`) with
    /// multiplier 1 on the violated `row` proves the constraints infeasible, by the test
    /// Clarabel applies to its own certificates: z = (μ, w, 1) with w ≥ 0 has bᵀz < −τ and
    /// ‖Aᵀz‖∞ < −τ·bᵀz·max(1, ‖z‖∞), τ = [`INFEASIBLE_TOL`]. Then no x satisfies the
    /// equalities, the held rows and `row`: for such x, 0 ≈ zᵀA·x ≤ bᵀz < 0. The residual
    /// Aᵀz is computed from the rows themselves, not taken from the solve.
    fn infeasibility_certified(
        &mut self,
        p: &Triplets,
        a: &Triplets,
        b: &[f64],
        row: usize,
        rows: &Rows<'_>,
    ) -> bool {
        let (n, m, k) = (self.n, self.m, self.k);
        // Refine the direction against the unregularised system first: its primal part then
        // vanishes when the row depends on the held rows and the equalities.
        self.rhs.iter_mut().for_each(|v| *v = 0.0);
        rows.add(row, -1.0, &mut self.rhs);
        self.col[..k].iter_mut().for_each(|v| *v = 0.0);
        let mut solver = Schur {
            ldl: &mut self.ldl,
            lfac: &self.lfac,
            t: &mut self.t,
            rows,
            active: &self.active[..k],
        };
        solver.refine(
            p,
            a,
            (&self.rhs, &self.col[..k]),
            (&mut self.dz, &mut self.w[..k]),
            (&mut self.ra, &mut self.s_col[..k]),
        );
        let mu = &self.dz[n..];
        let w = &self.w[..k];
        if w.iter().any(|&v| v.is_nan() || v < 0.0) {
            return false;
        }
        let r = &mut self.ra[..n];
        r.iter_mut().for_each(|v| *v = 0.0);
        rows.add(row, 1.0, r);
        for (&held, &wj) in self.active[..k].iter().zip(w) {
            rows.add(held, wj, r);
        }
        for &(i, c, v) in a.entries() {
            if i < m {
                r[c] += v * mu[i];
            }
        }
        let gap = b[row]
            + self.active[..k]
                .iter()
                .zip(w)
                .map(|(&held, &wj)| wj * b[held])
                .sum::<f64>()
            + b[..m].iter().zip(mu).map(|(bi, mi)| bi * mi).sum::<f64>();
        let size = mu.iter().chain(w).fold(1.0f64, |s, v| s.max(v.abs()));
        let residual = r.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        gap.is_finite()
            && residual.is_finite()
            && gap < -INFEASIBLE_TOL
            && residual < -INFEASIBLE_TOL * gap * size
    }

    /// Solves the KKT system with the held rows as equalities afresh and refines it against the
    /// unregularised matrix: [x; y] into `za`, the held rows' multipliers into `u`. Returns
    /// whether the residual came within [`RESIDUAL_TOL`] (it does not when the held rows are
    /// nearly dependent).
    fn polish(
        &mut self,
        p: &Triplets,
        a: &Triplets,
        q: &[f64],
        b: &[f64],
        rows: &Rows<'_>,
    ) -> bool {
        let (n, m, k) = (self.n, self.m, self.k);
        let active = &self.active[..k];
        for (t, &v) in self.rhs[..n].iter_mut().zip(q) {
            *t = -v;
        }
        self.rhs[n..].copy_from_slice(&b[..m]);
        self.za.copy_from_slice(&self.rhs);
        for ((w, c), &r) in self.u.iter_mut().zip(self.col.iter_mut()).zip(active) {
            (*w, *c) = (b[r], b[r]);
        }
        let mut solver = Schur {
            ldl: &mut self.ldl,
            lfac: &self.lfac,
            t: &mut self.t,
            rows,
            active,
        };
        solver.solve(&mut self.za, &mut self.u[..k]);
        let residual = solver.refine(
            p,
            a,
            (&self.rhs, &self.col[..k]),
            (&mut self.za, &mut self.u[..k]),
            (&mut self.ra, &mut self.w[..k]),
        );
        residual <= RESIDUAL_TOL
    }

    /// The primal part of the last [`Self::solve_inequalities`] solution.
    pub(crate) fn active_x(&self) -> &[f64] {
        &self.za[..self.n]
    }

    /// The rows held as equalities by the last [`Self::solve_inequalities`] and their
    /// multipliers (for A_r·x ≤ b_r; nonnegative at an optimum).
    pub(crate) fn active_rows(&self) -> (&[usize], &[f64]) {
        (&self.active[..self.k], &self.u[..self.k])
    }
}

/// How [`EqualityQp::solve_inequalities`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Active {
    /// Every linear row holds: the solution is to be checked.
    Solved,
    /// A violated row that the held rows and the equalities rule out, with its Farkas
    /// certificate checked: the problem has no solution.
    Infeasible,
    /// Too many rows or steps, or numbers that are not finite.
    GaveUp,
}

/// The inequality rows of A, by row.
struct Rows<'a> {
    ptr: &'a [usize],
    idx: &'a [usize],
    entries: &'a [(usize, usize, f64)],
    m: usize,
}

impl Rows<'_> {
    fn of(&self, row: usize) -> impl Iterator<Item = &(usize, usize, f64)> {
        let i = row - self.m;
        self.idx[self.ptr[i]..self.ptr[i + 1]]
            .iter()
            .map(|&e| &self.entries[e])
    }

    /// v[x part] += s · A_row.
    fn add(&self, row: usize, s: f64, v: &mut [f64]) {
        for &(_, c, val) in self.of(row) {
            v[c] += s * val;
        }
    }

    /// The 2-norm of A_row.
    fn norm(&self, row: usize) -> f64 {
        self.of(row).map(|&(_, _, v)| v * v).sum::<f64>().sqrt()
    }

    /// A_row · x (x: the primal part, or a longer vector starting with it).
    fn dot(&self, row: usize, x: &[f64]) -> f64 {
        self.of(row).map(|&(_, c, val)| val * x[c]).sum()
    }
}

/// The block solve of [K Eᵀ; E −εI] through K's factorisation and the Schur complement's
/// Cholesky factor.
struct Schur<'a, 'b> {
    ldl: &'a mut QDLDLFactorisation<f64>,
    lfac: &'a [f64],
    t: &'a mut [f64],
    rows: &'a Rows<'b>,
    active: &'a [usize],
}

impl Schur<'_, '_> {
    /// Iterative refinement of (z, w) against the unregularised system [P Aᵀ Eᵀ; A 0 0; E 0 0]
    /// with right-hand side `rhs` (top, held rows), up to [`REFINE_STEPS`] corrections;
    /// `scratch` holds the residual. Returns the final residual relative to the right-hand side.
    fn refine(
        &mut self,
        p: &Triplets,
        a: &Triplets,
        rhs: (&[f64], &[f64]),
        sol: (&mut [f64], &mut [f64]),
        scratch: (&mut [f64], &mut [f64]),
    ) -> f64 {
        let ((top, held), (z, w), (ra, rw)) = (rhs, sol, scratch);
        let n = p.cols;
        let scale = 1.0 + top.iter().chain(held).fold(0.0f64, |s, v| s.max(v.abs()));
        let mut worst = f64::INFINITY;
        for step in 0..=REFINE_STEPS {
            ra.copy_from_slice(top);
            let (x, y) = z.split_at(n);
            for &(i, j, v) in p.entries() {
                ra[i] -= v * x[j];
                if i != j {
                    ra[j] -= v * x[i];
                }
            }
            for &(row, c, v) in a.entries() {
                if row < self.rows.m {
                    ra[c] -= v * y[row];
                    ra[n + row] -= v * x[c];
                }
            }
            for (j, &r) in self.active.iter().enumerate() {
                self.rows.add(r, -w[j], ra);
                rw[j] = held[j] - self.rows.dot(r, x);
            }
            worst = ra
                .iter()
                .chain(rw.iter())
                .fold(0.0f64, |s, v| s.max(v.abs()))
                / scale;
            if worst <= REFINE_TOL || step == REFINE_STEPS {
                break;
            }
            self.solve(ra, rw);
            for (zi, d) in z.iter_mut().zip(ra.iter()) {
                *zi += d;
            }
            for (wi, d) in w.iter_mut().zip(rw.iter()) {
                *wi += d;
            }
        }
        worst
    }

    /// In place: (top, w) holds the right-hand side on entry and the solution on return.
    fn solve(&mut self, top: &mut [f64], w: &mut [f64]) {
        let k = w.len();
        // top ← K⁻¹·top; then (S)·w = E·top − w; then top −= K⁻¹·Eᵀ·w.
        self.ldl.solve(top);
        for (wi, &r) in w.iter_mut().zip(self.active) {
            *wi = self.rows.dot(r, top) - *wi;
        }
        if k == 0 {
            return;
        }
        cholesky_solve(self.lfac, MAX_ACTIVE, k, w);
        self.t.iter_mut().for_each(|v| *v = 0.0);
        for (&wi, &r) in w.iter().zip(self.active) {
            self.rows.add(r, wi, self.t);
        }
        self.ldl.solve(self.t);
        for (z, d) in top.iter_mut().zip(self.t.iter()) {
            *z -= d;
        }
    }
}

/// A row whose value falls by less than this share of what it would without the held rows, per
/// unit of its multiplier, is taken as depending on the held rows and the equalities and is not
/// added. This trades speed only, never correctness: a solution is taken only with its KKT
/// conditions checked, an infeasibility only with its certificate, anything else goes to the
/// interior-point solver. In the default mission, 1e-8 (the order of ε) left 55 infeasible
/// 6-DoF attempts to it, 1e-5 37, and 1e-4 also sent it 2 feasible ones.
const DEPENDENT: f64 = 1e-5;

/// In-place Cholesky factorisation of the leading k × k block of the row-major matrix `s` with
/// row stride `stride` (its lower triangle becomes L, s = L·Lᵀ); `false` when the block is not
/// positive definite. The active set's Schur complement is small (at most [`MAX_ACTIVE`] rows)
/// and dense, and is factored in its own buffer so that the solve allocates nothing.
fn cholesky(s: &mut [f64], stride: usize, k: usize) -> bool {
    for j in 0..k {
        let d = s[j * stride + j] - (0..j).map(|l| s[j * stride + l].powi(2)).sum::<f64>();
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        s[j * stride + j] = d;
        for i in j + 1..k {
            let v = s[i * stride + j]
                - (0..j)
                    .map(|l| s[i * stride + l] * s[j * stride + l])
                    .sum::<f64>();
            s[i * stride + j] = v / d;
        }
    }
    true
}

/// Factors the k held rows' Schur complement `s_raw` into `lfac` (both stride [`MAX_ACTIVE`]).
fn factor_schur(s_raw: &[f64], lfac: &mut [f64], k: usize) -> bool {
    for r in 0..k {
        let at = r * MAX_ACTIVE;
        lfac[at..at + k].copy_from_slice(&s_raw[at..at + k]);
    }
    cholesky(lfac, MAX_ACTIVE, k)
}

/// Solves L·Lᵀ·x = b in place with the factor [`cholesky`] left in `s`.
fn cholesky_solve(s: &[f64], stride: usize, k: usize, b: &mut [f64]) {
    for i in 0..k {
        let v = b[i] - (0..i).map(|l| s[i * stride + l] * b[l]).sum::<f64>();
        b[i] = v / s[i * stride + i];
    }
    for i in (0..k).rev() {
        let v = b[i] - (i + 1..k).map(|l| s[l * stride + i] * b[l]).sum::<f64>();
        b[i] = v / s[i * stride + i];
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod active_set_tests;
