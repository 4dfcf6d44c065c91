use super::EqualityQp;
use crate::sparse::Triplets;
use nalgebra::{DMatrix, DVector};

/// Uniform numbers in [−0.5, 0.5) from a linear congruential generator started at `state`.
pub(super) fn uniform(mut state: u64) -> impl FnMut() -> f64 {
    move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

/// An n × n objective that weighs only every other variable (singular, as the QFCP leaves
/// positions free), diagonally dominant among the weighted ones: positive semidefinite.
pub(super) fn every_other(n: usize, next: &mut impl FnMut() -> f64) -> Triplets {
    let mut p = Triplets::new(n, n);
    for j in (0..n).step_by(2) {
        p.push(j, j, 1.0 + next());
        if j + 2 < n {
            p.push(j, j + 2, 0.1 * next());
        }
    }
    p
}

#[test]
fn matches_a_dense_kkt_solve_with_a_singular_objective() {
    // A banded problem like the QFCP's: P weighs only every other variable (singular, as the
    // QFCP leaves positions free), A couples neighbouring variables; the KKT matrix is
    // nonsingular because A fixes what P leaves free (null spaces of dimension 6 and 5 in
    // 12 meet only at 0).
    let (n, m) = (12, 7);
    let mut next = uniform(5);
    let p = every_other(n, &mut next);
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
