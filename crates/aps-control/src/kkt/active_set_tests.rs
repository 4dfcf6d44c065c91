use super::tests::{every_other, uniform};
use super::{Active, EqualityQp};
use crate::sparse::Triplets;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};

/// A random banded QP like the QFCP's: P weighs every other variable (singular), the
/// equalities couple neighbours and fix what P leaves free (as in the test above), every
/// variable has a box |x_j| ≤ `bound` (two rows each), and two general rows cap sums of
/// neighbours.
fn problem(seed: u64, bound: f64) -> (Triplets, Vec<f64>, Triplets, Vec<f64>, usize) {
    let (n, m) = (12, 7);
    let mut next = uniform(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1);
    let p = every_other(n, &mut next);
    let rows = m + 2 * n + 2;
    let mut a = Triplets::new(rows, n);
    let mut b = vec![0.0; rows];
    for (r, br) in b.iter_mut().enumerate().take(m) {
        for c in r..(r + 6).min(n) {
            a.push(r, c, next());
        }
        *br = 0.3 * next();
    }
    for j in 0..n {
        let r = m + 2 * j;
        a.push(r, j, 1.0);
        a.push(r + 1, j, -1.0);
        (b[r], b[r + 1]) = (bound, bound);
    }
    for (i, r) in [m + 2 * n, m + 2 * n + 1].into_iter().enumerate() {
        for c in 3 * i..3 * i + 3 {
            a.push(r, c, 1.0);
        }
        b[r] = 0.5 * bound;
    }
    let q: Vec<f64> = (0..n).map(|_| 4.0 * next()).collect();
    (p, q, a, b, m)
}

fn clarabel(
    p: &Triplets,
    q: &[f64],
    a: &Triplets,
    b: &[f64],
    m: usize,
) -> (SolverStatus, Vec<f64>) {
    let (pm, _) = p.to_csc();
    let (am, _) = a.to_csc();
    let cones = [ZeroConeT(m), NonnegativeConeT(b.len() - m)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .unwrap();
    let mut solver = DefaultSolver::new(&pm, q, &am, b, &cones, settings).unwrap();
    solver.solve();
    (solver.solution.status, solver.solution.x.clone())
}

#[test]
fn the_active_set_gives_clarabels_optimum_and_proves_only_true_infeasibility() {
    // Boxes from loose to so tight that the equalities cannot be met: every solution the
    // active set gives must be Clarabel's, every infeasibility it certifies must be one
    // Clarabel finds, and it must settle most of both kinds itself.
    let (mut solved, mut infeasible, mut left) = (0, 0, 0);
    for seed in 0..400u64 {
        let bound = [0.05, 0.15, 0.3, 0.6, 2.0][seed as usize % 5];
        let (p, q, a, b, m) = problem(seed, bound);
        let linear: Vec<bool> = (0..b.len()).map(|r| r >= m).collect();
        let mut qp = EqualityQp::new(&p, &a, m).unwrap();
        qp.solve(&p, &a, &q, &b).unwrap();
        let outcome = qp
            .solve_inequalities(&p, &a, &q, &b, &linear, 1e-8)
            .unwrap();
        let (status, x) = clarabel(&p, &q, &a, &b, m);
        match outcome {
            Active::Solved => {
                assert_eq!(status, SolverStatus::Solved, "seed {seed}");
                for (j, (&g, &c)) in qp.active_x().iter().zip(&x).enumerate() {
                    assert!((g - c).abs() < 1e-6, "seed {seed}: x[{j}] {g} vs {c}");
                }
                let (held, w) = qp.active_rows();
                assert!(held.iter().all(|&r| r >= m));
                assert!(
                    w.iter().all(|&v| v > -1e-9),
                    "seed {seed}: multipliers {w:?}"
                );
                solved += 1;
            }
            Active::Infeasible => {
                assert_eq!(status, SolverStatus::PrimalInfeasible, "seed {seed}");
                infeasible += 1;
            }
            Active::GaveUp => left += 1,
        }
    }
    eprintln!("solved {solved}, infeasible {infeasible}, left to the interior point {left}");
    assert!(
        solved >= 150 && infeasible >= 40,
        "{solved} {infeasible} {left}"
    );
    assert!(
        left <= 20,
        "{left} of 400 left to the interior-point solver"
    );
}
