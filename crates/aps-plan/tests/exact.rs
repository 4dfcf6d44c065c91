//! Every `Optimal` of the exact solver checked by independent methods (issue 9: "Held–Karp
//! proofs that hold"; issue 24: checks at larger N whose verdict does not depend on the
//! machine's speed): brute force up to 10 waypoints, the MTZ program on microlp up to 14 (a
//! node budget, not a time limit), dynamic programming over subsets from 13 to 16 over four
//! seeds and on rows of 20, and up to 60 a property test that the solver proves its optimum within a node budget
//! and no path any other planner finds is shorter. Fixed and free
//! end, symmetric and asymmetric costs, points and matrices; with the heuristic's first path and
//! with a deliberately bad first path (so that the search, not the heuristic, must find the
//! optimum). Every bound is checked to be a real lower bound.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::time::Duration;

use nalgebra::Point3;
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use aps_core::clock::MonotonicClock;
use aps_plan::exact::{ExactSettings, HeldKarp, Mtz, MtzSettings, brute_force};
use aps_plan::prelude::*;

/// Relative tolerance of the exact solver's proofs.
const REL: f64 = 1e-9;

/// Search nodes the exact solver may take in the property test (up to 60 waypoints it proves
/// its optimum in a few hundred at most).
const EXACT_NODE_BUDGET: u64 = 50_000;

/// Branch-and-bound nodes MTZ on microlp may take in the cross-check.
const MTZ_NODE_BUDGET: u64 = 200_000;

/// An instance family: Euclidean points in the paper's 100 m × 10 m row, or a random matrix.
#[derive(Debug, Clone, Copy)]
enum Kind {
    Row,
    Symmetric,
    Asymmetric,
}

/// Solves `p` from both first paths and checks each answer certified at `optimum` (to 10⁻⁹);
/// returns how many it checked.
fn assert_both_starts_reach(p: &PathProblem, optimum: f64, what: &str) -> usize {
    let results = both_starts(p);
    for r in &results {
        assert_certified(r, what);
        assert!(
            (r.length - optimum).abs() <= 1e-9 * optimum,
            "{what}: exact {} vs the optimum {optimum}",
            r.length
        );
    }
    results.len()
}

/// Every kind of instance of `n` points at cost `scale`, free and fixed end, seeds 0–2, with a
/// name and the brute-force optimum.
fn small_cases(n: usize, scale: f64) -> Vec<(String, PathProblem, PathResult)> {
    let mut out = Vec::new();
    for kind in [Kind::Row, Kind::Symmetric, Kind::Asymmetric] {
        for fixed in [false, true] {
            for seed in 0..3 {
                let p = instance(kind, n, fixed, seed, scale);
                let best = brute_force(&p).unwrap();
                out.push((format!("{kind:?} fixed={fixed} seed={seed}"), p, best));
            }
        }
    }
    out
}

fn instance(kind: Kind, n: usize, fixed: bool, seed: u64, scale: f64) -> PathProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let k = n + 1 + usize::from(fixed);
    let end = fixed.then_some(k - 1);
    match kind {
        Kind::Row => {
            let pts: Vec<Point3<f64>> = (0..k)
                .map(|_| {
                    Point3::new(
                        scale * rng.random_range(0.0..100.0),
                        scale * rng.random_range(0.0..10.0),
                        0.0,
                    )
                })
                .collect();
            let last = if fixed { k - 1 } else { k };
            PathProblem::from_points(pts[0], &pts[1..last], end.map(|e| pts[e])).unwrap()
        }
        Kind::Symmetric | Kind::Asymmetric => {
            let raw: Vec<Vec<f64>> = (0..k)
                .map(|_| {
                    (0..k)
                        .map(|_| scale * rng.random_range(1.0..50.0))
                        .collect()
                })
                .collect();
            let sym = matches!(kind, Kind::Symmetric);
            let m: Vec<Vec<f64>> = (0..k)
                .map(|i| {
                    (0..k)
                        .map(|j| match (i == j, sym) {
                            (true, _) => 0.0,
                            (false, true) => raw[i.min(j)][i.max(j)],
                            (false, false) => raw[i][j],
                        })
                        .collect()
                })
                .collect();
            let p = PathProblem::from_cost_matrix(&m, 0, end).unwrap();
            assert_eq!(p.is_symmetric(), matches!(kind, Kind::Symmetric));
            p
        }
    }
}

/// The worst first path we can cheaply build: the identity order, reversed when that is longer.
fn bad_order(p: &PathProblem) -> Vec<usize> {
    let id: Vec<usize> = (0..p.len()).collect();
    let rev: Vec<usize> = id.iter().rev().copied().collect();
    if p.length(&rev) > p.length(&id) {
        rev
    } else {
        id
    }
}

/// Asserts that `r` states a certificate consistently: optimal, its bound at most its length
/// and within the tolerance of it. (This checks the solver's statement, not its truth: the
/// truth is the comparison with an independent method that every caller makes.)
fn assert_certified(r: &PathResult, what: &str) {
    assert_eq!(r.status, Status::Optimal, "{what}");
    let lb = r.lower_bound.expect("an optimal result carries its bound");
    assert!(
        lb <= r.length + 1e-12 * r.length.max(1.0),
        "{what}: bound above length"
    );
    assert!(
        lb >= r.length - REL * r.length.max(1.0) - 1e-12,
        "{what}: `optimal` with bound {lb} below length {}",
        r.length
    );
}

fn exact() -> HeldKarp {
    HeldKarp::new(ExactSettings::default()).unwrap()
}

/// Every first incumbent: the heuristic's, and the bad one as given and polished.
fn both_starts(p: &PathProblem) -> [PathResult; 3] {
    let hk = exact();
    let raw = HeldKarp::new(ExactSettings {
        polish_start: false,
        ..ExactSettings::default()
    })
    .unwrap();
    [
        hk.solve(p).unwrap(),
        hk.solve_from(p, &bad_order(p), &MonotonicClock::new())
            .unwrap(),
        raw.solve_from(p, &bad_order(p), &MonotonicClock::new())
            .unwrap(),
    ]
}

#[test]
fn exact_matches_brute_force_up_to_ten_fixed_and_free_end() {
    for n in 4..=10 {
        let seeds = if n <= 8 { 0..4 } else { 0..2 };
        for seed in seeds {
            for kind in [Kind::Row, Kind::Symmetric, Kind::Asymmetric] {
                for fixed in [false, true] {
                    let p = instance(kind, n, fixed, seed, 1.0);
                    let best = brute_force(&p).unwrap();
                    for (k, r) in both_starts(&p).iter().enumerate() {
                        let what = format!("{kind:?} n={n} fixed={fixed} seed={seed} start={k}");
                        assert_certified(r, &what);
                        assert!(p.is_valid_order(&r.order), "{what}");
                        assert!(
                            (r.length - best.length).abs() <= 1e-9 * best.length,
                            "{what}: exact {} vs brute force {}",
                            r.length,
                            best.length
                        );
                    }
                }
            }
        }
    }
}

/// The optimum by dynamic programming over subsets (Bellman–Held–Karp, O(n² 2ⁿ)): an exact
/// method that shares nothing with the branch and bound it checks, practical to n ≈ 18.
fn subset_dp(p: &PathProblem) -> f64 {
    let n = p.len();
    let full = (1usize << n) - 1;
    // best[mask * n + j]: the shortest S → … → waypoint j over exactly the waypoints in mask.
    let mut best = vec![f64::INFINITY; (full + 1) * n];
    for j in 0..n {
        best[(1 << j) * n + j] = p.cost(0, j + 1);
    }
    for mask in 1..=full {
        for j in 0..n {
            let here = best[mask * n + j];
            if mask & (1 << j) == 0 || !here.is_finite() {
                continue;
            }
            for k in 0..n {
                if mask & (1 << k) == 0 {
                    let next = mask | (1 << k);
                    let v = here + p.cost(j + 1, k + 1);
                    if v < best[next * n + k] {
                        best[next * n + k] = v;
                    }
                }
            }
        }
    }
    (0..n)
        .map(|j| best[full * n + j] + p.cost(j + 1, p.nodes() - 1))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn exact_matches_dynamic_programming_from_thirteen_to_sixteen_over_many_seeds() {
    // Above brute force's reach and without MTZ's wall-clock dependence: every instance is
    // solved by both methods, whatever the machine's speed, and every proof must equal the DP.
    let mut checked = 0;
    for n in 13..=16 {
        for seed in 0..4 {
            for kind in [Kind::Row, Kind::Symmetric, Kind::Asymmetric] {
                for fixed in [false, true] {
                    let p = instance(kind, n, fixed, 100 + seed, 1.0);
                    let dp = subset_dp(&p);
                    let what = format!("{kind:?} n={n} fixed={fixed} seed={}", 100 + seed);
                    checked += assert_both_starts_reach(&p, dp, &what);
                }
            }
        }
    }
    assert_eq!(checked, 4 * 4 * 3 * 2 * 3);
}

#[test]
fn exact_matches_dynamic_programming_on_rows_of_twenty() {
    // The paper's row at n = 20 (the DP: 2²⁰ × 20 states, 168 MB, about a second each).
    for seed in [200, 201] {
        for fixed in [false, true] {
            let p = instance(Kind::Row, 20, fixed, seed, 1.0);
            let dp = subset_dp(&p);
            let what = format!("Row n=20 fixed={fixed} seed={seed}");
            assert_both_starts_reach(&p, dp, &what);
        }
    }
}

#[test]
fn exact_matches_mtz_on_microlp_from_eleven_to_fourteen() {
    // A node budget, not a time limit: the verdict is the same on any machine (microlp is
    // deterministic). The budget is 3× what these instances need (the most, 61 123 nodes,
    // measured 2026-12-19); running out of it fails the test.
    let mtz = Mtz::new(MtzSettings {
        time_limit: None,
        node_limit: Some(MTZ_NODE_BUDGET),
        ..MtzSettings::default()
    })
    .unwrap();
    let mut most_nodes = 0;
    for (n, seed) in [(11, 1), (12, 2), (14, 3)] {
        for kind in [Kind::Row, Kind::Symmetric, Kind::Asymmetric] {
            for fixed in [false, true] {
                let p = instance(kind, n, fixed, seed, 1.0);
                let m = mtz.solve(&p).unwrap();
                let what = format!("{kind:?} n={n} fixed={fixed} seed={seed}");
                assert_eq!(
                    m.status,
                    Status::Optimal,
                    "MTZ did not prove {what} within {MTZ_NODE_BUDGET} nodes"
                );
                most_nodes = most_nodes.max(m.stats.nodes);
                for r in both_starts(&p) {
                    assert_certified(&r, &what);
                    assert!(
                        (r.length - m.length).abs() <= 1e-6 * m.length,
                        "{what}: exact {} vs MTZ {}",
                        r.length,
                        m.length
                    );
                }
            }
        }
    }
    eprintln!("MTZ: at most {most_nodes} nodes of the budget {MTZ_NODE_BUDGET}");
}

#[test]
fn r9_fixed_end_row_is_not_proven_from_a_longer_path() {
    // The reported case: the paper's row with its fixed end at (100, 5). The closing edge
    // S–E used to carry d(S, E) = 100 m in the bound, so any path within 100 m of the optimum
    // was "proven". From a bad first path the search must still find the true optimum, which
    // brute force knows at this size.
    for seed in 0..6 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let pts: Vec<Point3<f64>> = (0..10)
            .map(|_| {
                Point3::new(
                    rng.random_range(0.0..100.0),
                    rng.random_range(0.0..10.0),
                    0.2,
                )
            })
            .collect();
        let p = PathProblem::from_points(
            Point3::new(0.0, 5.0, 0.2),
            &pts,
            Some(Point3::new(100.0, 5.0, 0.2)),
        )
        .unwrap();
        let best = brute_force(&p).unwrap();
        // As in the report, start from a path slightly longer than the optimum: the optimum
        // with the adjacent swap that lengthens it least.
        let near = (0..best.order.len() - 1)
            .map(|i| {
                let mut o = best.order.clone();
                o.swap(i, i + 1);
                o
            })
            .filter(|o| p.length(o) > best.length + 1e-6)
            .min_by(|a, b| p.length(a).total_cmp(&p.length(b)))
            .unwrap();
        for (start, polish_start) in [
            (&near, false),
            (&near, true),
            (&bad_order(&p), false),
            (&bad_order(&p), true),
        ] {
            let r = HeldKarp::new(ExactSettings {
                polish_start,
                ..ExactSettings::default()
            })
            .unwrap()
            .solve_from(&p, start, &MonotonicClock::new())
            .unwrap();
            assert_certified(&r, &format!("seed {seed}"));
            assert!(
                (r.length - best.length).abs() < 1e-9,
                "seed {seed}: `optimal` {} but brute force finds {}",
                r.length,
                best.length
            );
        }
    }
}

#[test]
fn r9_large_costs_keep_forced_edges_in_the_tree() {
    // Costs of 10¹³–10¹⁵ used to beat the fixed −10¹² offset that kept forced edges in the
    // 1-tree; the bound must hold at any scale.
    for (what, p, best) in small_cases(8, 1e13) {
        for r in both_starts(&p) {
            assert_certified(&r, &what);
            assert!(
                (r.length - best.length).abs() <= 1e-9 * best.length,
                "{what}"
            );
        }
    }
}

#[test]
fn limited_searches_report_real_bounds() {
    // A search cut short must return a bound no higher than the true optimum, and a status
    // that is not `Optimal` unless the proof was complete.
    for (case, p, best) in small_cases(10, 1.0) {
        for node_limit in [1, 2, 5] {
            let r = HeldKarp::new(ExactSettings {
                node_limit: Some(node_limit),
                root_iterations: 5,
                node_iterations: 2,
                polish_start: false,
                ..ExactSettings::default()
            })
            .unwrap()
            .solve_from(&p, &bad_order(&p), &MonotonicClock::new())
            .unwrap();
            let what = format!("{case} limit={node_limit}");
            assert!(p.is_valid_order(&r.order), "{what}");
            if let Some(lb) = r.lower_bound {
                assert!(lb <= best.length * (1.0 + 1e-12), "{what}: bound {lb}");
            }
            match r.status {
                Status::Optimal => assert!((r.length - best.length).abs() < 1e-9),
                Status::NodeLimit => {}
                s => panic!("{what}: status {s:?}"),
            }
        }
    }
}

#[test]
fn cut_branching_matches_brute_force_from_a_weak_root() {
    // A root with a short ascent and no blossoms leaves a gap, so the search branches, on cuts
    // wherever the 1-trees cross a prefix set about 3 times: every proof must still be brute
    // force's optimum, and cut branches must have happened on every instance family.
    // (From the bad order as it is: polished, the rows are proven without a cut branch.)
    let hk = HeldKarp::new(ExactSettings {
        root_iterations: 5,
        node_iterations: 3,
        blossom_rounds: 0,
        polish_start: false,
        ..ExactSettings::default()
    })
    .unwrap();
    for kind in [Kind::Row, Kind::Symmetric, Kind::Asymmetric] {
        let mut cuts = 0;
        for n in 8..=10 {
            for fixed in [false, true] {
                for seed in 0..3 {
                    let p = instance(kind, n, fixed, seed, 1.0);
                    let best = brute_force(&p).unwrap();
                    let r = hk
                        .solve_from(&p, &bad_order(&p), &MonotonicClock::new())
                        .unwrap();
                    let what = format!("{kind:?} n={n} fixed={fixed} seed={seed}");
                    assert_certified(&r, &what);
                    assert!(
                        (r.length - best.length).abs() <= 1e-9 * best.length,
                        "{what}: exact {} vs brute force {}",
                        r.length,
                        best.length
                    );
                    cuts += r.stats.cuts;
                }
            }
        }
        assert!(cuts > 0, "{kind:?}: no cut branch was taken");
    }
}

#[test]
fn cut_branching_and_edge_branching_prove_the_same_optimum() {
    // Rows of 30–50 waypoints and random matrices of 25, fixed and free end: the solver with
    // and without cut branching must prove the same length (two searches that share the bound
    // but split the space differently).
    let solver = |cut_branching| {
        HeldKarp::new(ExactSettings {
            time_limit: Some(Duration::from_secs(30)),
            cut_branching,
            ..ExactSettings::default()
        })
        .unwrap()
    };
    let (on, off) = (solver(true), solver(false));
    let mut cuts = 0;
    for (kind, n) in [
        (Kind::Row, 30),
        (Kind::Row, 50),
        (Kind::Symmetric, 25),
        (Kind::Asymmetric, 25),
    ] {
        for fixed in [false, true] {
            for seed in 0..2 {
                let p = instance(kind, n, fixed, seed, 1.0);
                let what = format!("{kind:?} n={n} fixed={fixed} seed={seed}");
                let a = on.solve(&p).unwrap();
                let b = off.solve(&p).unwrap();
                assert_certified(&a, &format!("{what} with cut branching"));
                assert_certified(&b, &format!("{what} without"));
                assert!(
                    (a.length - b.length).abs() <= 1e-9 * b.length,
                    "{what}: {} with cut branching, {} without",
                    a.length,
                    b.length
                );
                assert_eq!(b.stats.cuts, 0);
                cuts += a.stats.cuts;
            }
        }
    }
    assert!(cuts > 0, "no instance needed a cut branch");
}

#[test]
fn solve_from_rejects_an_order_that_is_not_a_permutation() {
    let p = instance(Kind::Row, 5, false, 1, 1.0);
    for bad in [vec![0, 1, 2, 3], vec![0, 1, 2, 3, 3], vec![0, 1, 2, 3, 5]] {
        let e = exact()
            .solve_from(&p, &bad, &MonotonicClock::new())
            .unwrap_err();
        assert!(e.to_string().contains("exactly once"), "{e}");
    }
}

/// 2-opt by segment reversal with full re-evaluation (so it is right for asymmetric costs
/// too), from a random start: an independent heuristic, sharing no code with the planners.
fn two_opt_from_random(p: &PathProblem, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut order: Vec<usize> = (0..p.len()).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    let mut best = p.length(&order);
    let mut improved = true;
    while improved {
        improved = false;
        for i in 0..order.len() {
            for j in i + 1..order.len() {
                order[i..=j].reverse();
                let l = p.length(&order);
                if l < best - 1e-12 {
                    best = l;
                    improved = true;
                } else {
                    order[i..=j].reverse();
                }
            }
        }
    }
    best
}

proptest! {
    // A fixed seed: the same 40 cases on every run and machine (a fresh seed per run once failed
    // a CI run on a case no earlier run had met; that case is now a test of its own, above).
    #![proptest_config(ProptestConfig {
        cases: 40,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed_0024),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// No path from any planner is shorter than one `exact` calls optimal, N from 4 to 60; and
    /// at these sizes the solver must prove its optimum within a node budget (not a time
    /// limit: the same verdict on any machine).
    #[test]
    fn no_planner_beats_an_optimal_path(
        n in 4usize..=60,
        kind in prop_oneof![Just(Kind::Row), Just(Kind::Symmetric), Just(Kind::Asymmetric)],
        fixed in any::<bool>(),
        seed in 0u64..1_000_000,
        bad_start in any::<bool>(),
    ) {
        let p = instance(kind, n, fixed, seed, 1.0);
        let hk = HeldKarp::new(ExactSettings {
            time_limit: None,
            node_limit: Some(EXACT_NODE_BUDGET),
            ..ExactSettings::default()
        })
        .unwrap();
        let r = if bad_start {
            hk.solve_from(&p, &bad_order(&p), &MonotonicClock::new()).unwrap()
        } else {
            hk.solve(&p).unwrap()
        };
        prop_assert!(p.is_valid_order(&r.order));
        let lb = r.lower_bound.unwrap_or(f64::NEG_INFINITY);
        let mut rivals = Vec::new();
        for s in 0..3 {
            let settings = PlanSettings { seed: seed ^ s, time_limit: None, effort: None };
            rivals.push(("ga", solve(&p, Method::Ga, &settings).unwrap().length));
            rivals.push(("paper-ga", solve(&p, Method::PaperGa, &settings).unwrap().length));
            rivals.push(("2-opt", two_opt_from_random(&p, seed ^ (s + 7))));
        }
        for (name, len) in rivals {
            // The bound holds whatever the status; the optimum holds when claimed.
            prop_assert!(lb <= len * (1.0 + 1e-12), "{name} {len} below bound {lb}");
            if r.status == Status::Optimal {
                prop_assert!(
                    len >= r.length * (1.0 - REL),
                    "{name} found {len}, shorter than the `optimal` {}", r.length
                );
            }
        }
        prop_assert_eq!(r.status, Status::Optimal, "not proven within {} nodes", EXACT_NODE_BUDGET);
        prop_assert!(lb >= r.length * (1.0 - REL));
    }
}

/// The counterexample a fresh-clone CI run's `no_planner_beats_an_optimal_path` found: a row of
/// 57 flowers solved from its reversed order (8× the optimum) hit the node budget without
/// improving on it (38 s); the given order is now polished by 2-opt and Or-opt first (0.14 s).
#[test]
fn a_row_of_57_from_a_reversed_order_is_proven_within_the_node_budget() {
    let p = instance(Kind::Row, 57, false, 214_039, 1.0);
    let hk = HeldKarp::new(ExactSettings {
        time_limit: None,
        node_limit: Some(EXACT_NODE_BUDGET),
        ..ExactSettings::default()
    })
    .unwrap();
    let bad = bad_order(&p);
    let r = hk.solve_from(&p, &bad, &MonotonicClock::new()).unwrap();
    assert_eq!(r.status, Status::Optimal);
    let plain = hk.solve(&p).unwrap();
    assert_eq!(plain.status, Status::Optimal);
    assert!((r.length - plain.length).abs() <= REL * plain.length);
    assert!(r.length < p.length(&bad) / 4.0);
}
