//! The equality-constrained QP min ½·xᵀPx + qᵀx subject to A·x = b, solved directly: one LDLᵀ
//! factorisation of its KKT matrix (Clarabel's QDLDL, in a banded node-by-node order) and iterative
//! refinement. This is the *equality relaxation* of a QFCP problem (formulation §3.5a); a
//! direct solve replaces an interior-point run on it, whose set-up (equilibration, a second
//! factorisation for the initial point) cost more than the solve.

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
        let scale = 1.0 + self.rhs.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        for _ in 0..REFINE_STEPS {
            // r = rhs − K·z with the unregularised K = [P Aᵀ; A 0].
            self.r.copy_from_slice(&self.rhs);
            let (x, y) = self.z.split_at(n);
            for &(i, j, v) in p.entries() {
                self.r[i] -= v * x[j];
                if i != j {
                    self.r[j] -= v * x[i];
                }
            }
            for &(row, c, v) in a.entries() {
                if row < m {
                    self.r[c] -= v * y[row];
                    self.r[n + row] -= v * x[c];
                }
            }
            if self.r.iter().fold(0.0f64, |s, v| s.max(v.abs())) <= REFINE_TOL * scale {
                break;
            }
            self.ldl.solve(&mut self.r);
            for (z, d) in self.z.iter_mut().zip(&self.r) {
                *z += d;
            }
        }
        self.ok = self.z.iter().all(|v| v.is_finite());
        Ok(())
    }

    /// The primal part of the last solution.
    pub(crate) fn x(&self) -> &[f64] {
        &self.z[..self.n]
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::EqualityQp;
    use crate::sparse::Triplets;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn matches_a_dense_kkt_solve_with_a_singular_objective() {
        // A banded problem like the QFCP's: P weighs only every other variable (singular, as the
        // QFCP leaves positions free), A couples neighbouring variables; the KKT matrix is
        // nonsingular because A fixes what P leaves free (null spaces of dimension 6 and 5 in
        // 12 meet only at 0).
        let (n, m) = (12, 7);
        let mut seed = 5u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut p = Triplets::new(n, n);
        for j in (0..n).step_by(2) {
            // Diagonally dominant among the weighted variables: P is positive semidefinite.
            p.push(j, j, 1.0 + next());
            if j + 2 < n {
                p.push(j, j + 2, 0.1 * next());
            }
        }
        let mut a = Triplets::new(m + 2, n);
        for r in 0..m {
            for c in r..(r + 6).min(n) {
                a.push(r, c, next());
            }
        }
        // Rows below the equalities (inequalities of the full problem) are ignored.
        a.push(m, 0, 100.0);
        a.push(m + 1, 3, -7.0);
        let q: Vec<f64> = (0..n).map(|_| next()).collect();
        let b: Vec<f64> = (0..m + 2).map(|_| next()).collect();
        let mut qp = EqualityQp::new(&p, &a, m).unwrap();
        qp.solve(&p, &a, &q, &b).unwrap();
        assert!(qp.ok);
        let mut k = DMatrix::<f64>::zeros(n + m, n + m);
        for &(i, j, v) in p.entries() {
            k[(i, j)] += v;
            if i != j {
                k[(j, i)] += v;
            }
        }
        for &(r, c, v) in a.entries() {
            if r < m {
                k[(n + r, c)] += v;
                k[(c, n + r)] += v;
            }
        }
        let rhs = DVector::from_iterator(n + m, q.iter().map(|v| -v).chain(b[..m].iter().copied()));
        let exact = k.clone().lu().solve(&rhs).unwrap();
        for (j, &x) in qp.x().iter().enumerate() {
            assert!((x - exact[j]).abs() < 1e-10, "x[{j}] = {x} vs {}", exact[j]);
        }
        // New values in the same pattern: refill, solve again, still exact.
        let mut p2 = Triplets::new(n, n);
        for &(i, j, v) in p.entries() {
            p2.push(i, j, 2.0 * v);
        }
        qp.refill(&p2, &a).unwrap();
        qp.solve(&p2, &a, &q, &b).unwrap();
        let mut k2 = k;
        for &(i, j, v) in p.entries() {
            k2[(i, j)] += v;
            if i != j {
                k2[(j, i)] += v;
            }
        }
        let exact2 = k2.lu().solve(&rhs).unwrap();
        for (j, &x) in qp.x().iter().enumerate() {
            assert!((x - exact2[j]).abs() < 1e-10, "refilled x[{j}]");
        }
    }
}
