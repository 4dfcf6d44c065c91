//! Behaviour of the planners: optimality against brute force, agreement of the exact solvers,
//! valid permutations, reproducibility, and rejection of bad input.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::time::Duration;

use nalgebra::Point3;
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use aps_plan::exact::{ExactSettings, HeldKarp, Mtz, MtzSettings, brute_force};
use aps_plan::ga::{Memetic, MemeticSettings, PaperGa, PaperGaSettings};
use aps_plan::prelude::*;

fn random_points(n: usize, seed: u64) -> Vec<Point3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            Point3::new(
                rng.random_range(0.0..100.0),
                rng.random_range(0.0..10.0),
                0.0,
            )
        })
        .collect()
}

fn random_matrix(k: usize, symmetric: bool, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let m: Vec<Vec<f64>> = (0..k)
        .map(|_| (0..k).map(|_| rng.random_range(1.0..50.0)).collect())
        .collect();
    if symmetric {
        (0..k)
            .map(|i| {
                (0..k)
                    .map(|j| if i == j { 0.0 } else { m[i.min(j)][i.max(j)] })
                    .collect()
            })
            .collect()
    } else {
        m
    }
}

fn instances(n: usize, seed: u64) -> Vec<(String, PathProblem)> {
    let pts = random_points(n + 2, seed);
    let mut v = vec![
        (
            format!("points free n={n} s={seed}"),
            PathProblem::from_points(pts[0], &pts[1..=n], None).unwrap(),
        ),
        (
            format!("points fixed n={n} s={seed}"),
            PathProblem::from_points(pts[0], &pts[1..=n], Some(pts[n + 1])).unwrap(),
        ),
    ];
    for sym in [true, false] {
        let m = random_matrix(n + 2, sym, seed + 100);
        v.push((
            format!("matrix sym={sym} free n={n} s={seed}"),
            PathProblem::from_cost_matrix(
                &m[..n + 1]
                    .iter()
                    .map(|r| r[..n + 1].to_vec())
                    .collect::<Vec<_>>(),
                0,
                None,
            )
            .unwrap(),
        ));
        v.push((
            format!("matrix sym={sym} fixed n={n} s={seed}"),
            PathProblem::from_cost_matrix(&m, 0, Some(n + 1)).unwrap(),
        ));
    }
    v
}

#[test]
fn known_four_waypoint_optimum() {
    // Start at the origin; waypoints at the corners of a unit square; end at (2, 0).
    let p = PathProblem::from_points_2d(
        [0.0, 0.0],
        &[[1.0, 1.0], [0.0, 1.0], [1.0, 0.0], [2.0, 1.0]],
        Some([2.0, 0.0]),
    )
    .unwrap();
    let best = brute_force(&p).unwrap();
    for m in [Method::Exact, Method::Mtz, Method::Ga, Method::PaperGa] {
        let r = solve(&p, m, &PlanSettings::default()).unwrap();
        assert!(
            (r.length - best.length).abs() < 1e-9,
            "{m:?}: {} vs {}",
            r.length,
            best.length
        );
    }
    // By hand: S(0,0) → (0,1) → (1,1) → (1,0) → (2,1) → E(2,0) costs 1 + 1 + 1 + √2 + 1, while
    // e.g. S → (1,0) → (1,1) → (0,1) → (2,1) → E costs 6.
    assert!(
        (best.length - (4.0 + 2f64.sqrt())).abs() < 1e-12,
        "{}",
        best.length
    );
}

#[test]
fn trivial_sizes_are_answers_not_errors() {
    let p0 = PathProblem::from_points_2d([0.0, 0.0], &[], Some([3.0, 4.0])).unwrap();
    let p1 = PathProblem::from_points_2d([0.0, 0.0], &[[1.0, 0.0]], None).unwrap();
    let p2 = PathProblem::from_points_2d([0.0, 0.0], &[[2.0, 0.0], [1.0, 0.0]], None).unwrap();
    for m in [Method::PaperGa, Method::Ga, Method::Mtz, Method::Exact] {
        let r = solve(&p0, m, &PlanSettings::default()).unwrap();
        assert_eq!(
            (r.order.clone(), r.length, r.status),
            (vec![], 5.0, Status::Optimal)
        );
        let r = solve(&p1, m, &PlanSettings::default()).unwrap();
        assert_eq!((r.order.clone(), r.length), (vec![0], 1.0));
        let r = solve(&p2, m, &PlanSettings::default()).unwrap();
        assert_eq!((r.order.clone(), r.length), (vec![1, 0], 2.0));
    }
}

#[test]
fn brute_force_agrees_with_both_exact_solvers_up_to_nine() {
    let exact = HeldKarp::new(ExactSettings::default()).unwrap();
    let mtz = Mtz::new(MtzSettings::default()).unwrap();
    for n in 3..=9 {
        for seed in 0..2 {
            for (name, p) in instances(n, seed) {
                let best = brute_force(&p).unwrap();
                let r = exact.solve(&p).unwrap();
                assert_eq!(r.status, Status::Optimal, "{name}");
                assert!(
                    (r.length - best.length).abs() < 1e-9,
                    "exact {name}: {} vs {}",
                    r.length,
                    best.length
                );
                assert!(r.lower_bound.unwrap() <= r.length + 1e-9);
                let r = mtz.solve(&p).unwrap();
                assert_eq!(r.status, Status::Optimal, "{name}");
                assert!(
                    (r.length - best.length).abs() < 1e-6,
                    "mtz {name}: {} vs {}",
                    r.length,
                    best.length
                );
            }
        }
    }
}

#[test]
fn mtz_and_exact_agree_where_mtz_finishes() {
    let exact = HeldKarp::new(ExactSettings::default()).unwrap();
    let mtz = Mtz::new(MtzSettings {
        time_limit: Some(Duration::from_secs(20)),
        ..MtzSettings::default()
    })
    .unwrap();
    for (n, seed) in [(12, 1), (12, 2), (14, 3)] {
        let pts = random_points(n + 1, seed);
        let p = PathProblem::from_points(pts[0], &pts[1..], None).unwrap();
        let a = exact.solve(&p).unwrap();
        let b = mtz.solve(&p).unwrap();
        assert_eq!(a.status, Status::Optimal);
        if b.status == Status::Optimal {
            assert!(
                (a.length - b.length).abs() < 1e-6,
                "n={n}: {} vs {}",
                a.length,
                b.length
            );
        } else {
            // MTZ ran out of time: its path can be no better than the proven optimum.
            assert!(b.length >= a.length - 1e-9);
        }
    }
}

#[test]
fn exact_proves_larger_instances_and_its_bound_is_consistent() {
    let exact = HeldKarp::new(ExactSettings::default()).unwrap();
    for seed in 0..3 {
        let pts = random_points(41, seed);
        let p = PathProblem::from_points(pts[0], &pts[1..], None).unwrap();
        let r = exact.solve(&p).unwrap();
        assert_eq!(r.status, Status::Optimal);
        assert!((r.lower_bound.unwrap() - r.length).abs() < 1e-9);
        // The heuristic can only be as good or worse.
        let g = solve(
            &p,
            Method::Ga,
            &PlanSettings {
                seed,
                time_limit: None,
                effort: None,
            },
        )
        .unwrap();
        assert!(g.length >= r.length - 1e-9);
    }
}

#[test]
fn exact_reports_limits_with_a_path_and_a_bound() {
    let pts = random_points(61, 9);
    let p = PathProblem::from_points(pts[0], &pts[1..], None).unwrap();
    let r = HeldKarp::new(ExactSettings {
        node_limit: Some(1),
        root_iterations: 1,
        ..ExactSettings::default()
    })
    .unwrap()
    .solve(&p)
    .unwrap();
    assert!(matches!(r.status, Status::NodeLimit | Status::Optimal));
    assert!(p.is_valid_order(&r.order));
    let lb = r.lower_bound.unwrap();
    assert!(lb <= r.length + 1e-9);

    let r = Mtz::new(MtzSettings {
        time_limit: Some(Duration::from_millis(300)),
        ..MtzSettings::default()
    })
    .unwrap()
    .solve(&p)
    .unwrap();
    assert_eq!(r.status, Status::TimeLimit);
    if let Some(b) = r.lower_bound {
        assert!(b <= r.length + 1e-6);
    }
}

#[test]
fn paper_ga_is_bit_for_bit_reproducible() {
    let pts = random_points(51, 3);
    let p = PathProblem::from_points(pts[0], &pts[1..], None).unwrap();
    let run = |seed| {
        PaperGa::new(PaperGaSettings {
            seed,
            ..PaperGaSettings::default()
        })
        .unwrap()
        .solve(&p)
        .unwrap()
    };
    let (a, b, c) = (run(7), run(7), run(8));
    assert_eq!(a.order, b.order);
    assert_eq!(a.length.to_bits(), b.length.to_bits());
    assert_eq!(a.stats.iterations, b.stats.iterations);
    assert_ne!(a.order, c.order, "another seed explores differently");
}

#[test]
fn paper_ga_gets_close_with_the_paper_budget() {
    // The paper fitted its budget so that the GA with P = 4 lands within 15% of the optimum; the
    // median run over seeds must do so here too.
    let exact = HeldKarp::new(ExactSettings::default()).unwrap();
    for n in [10, 20, 30] {
        let mut gaps: Vec<f64> = (0..11)
            .map(|seed| {
                let pts = random_points(n + 1, seed);
                let p = PathProblem::from_points(pts[0], &pts[1..], None).unwrap();
                let opt = exact.solve(&p).unwrap().length;
                let ga = PaperGa::new(PaperGaSettings {
                    seed,
                    ..PaperGaSettings::default()
                })
                .unwrap()
                .solve(&p)
                .unwrap();
                assert!(ga.length >= opt - 1e-9);
                ga.length / opt - 1.0
            })
            .collect();
        gaps.sort_by(f64::total_cmp);
        assert!(
            gaps[5] <= 0.15,
            "n = {n}: median gap {:.1}% (gaps {gaps:?})",
            100.0 * gaps[5]
        );
    }
}

#[test]
fn bad_input_gives_typed_errors() {
    let nan = Point3::new(f64::NAN, 0.0, 0.0);
    assert!(matches!(
        PathProblem::from_points(Point3::origin(), &[nan], None),
        Err(PlanError::InvalidPoint { .. })
    ));
    assert!(matches!(
        PathProblem::from_points(nan, &[], None),
        Err(PlanError::InvalidPoint { .. })
    ));
    let neg = vec![vec![0.0, -1.0], vec![1.0, 0.0]];
    assert!(matches!(
        PathProblem::from_cost_matrix(&neg, 0, None),
        Err(PlanError::InvalidCost { from: 0, to: 1, .. })
    ));
    let inf = vec![vec![0.0, f64::INFINITY], vec![1.0, 0.0]];
    assert!(matches!(
        PathProblem::from_cost_matrix(&inf, 0, None),
        Err(PlanError::InvalidCost { .. })
    ));
    let ragged = vec![vec![0.0, 1.0], vec![1.0]];
    assert!(matches!(
        PathProblem::from_cost_matrix(&ragged, 0, None),
        Err(PlanError::Matrix(_))
    ));
    let ok = vec![vec![0.0, 1.0], vec![1.0, 0.0]];
    assert!(matches!(
        PathProblem::from_cost_matrix(&ok, 0, Some(0)),
        Err(PlanError::Matrix(_))
    ));
    assert!(matches!(
        PathProblem::from_cost_matrix(&ok, 5, None),
        Err(PlanError::Matrix(_))
    ));
    assert!(matches!(
        PaperGa::new(PaperGaSettings {
            population: 6,
            ..PaperGaSettings::default()
        }),
        Err(PlanError::Setting {
            setting: "population",
            ..
        })
    ));
    assert!(matches!(
        Method::from_name("anneal"),
        Err(PlanError::Setting { .. })
    ));
    let p = PathProblem::from_points_2d([0.0, 0.0], &[[1.0, 1.0]], None).unwrap();
    assert!(matches!(p.with_ids(vec![1, 2]), Err(PlanError::Ids { .. })));
    let big: Vec<Point3<f64>> = random_points(12, 1);
    let p = PathProblem::from_points(big[0], &big[1..], None).unwrap();
    assert!(matches!(
        brute_force(&p),
        Err(PlanError::MethodLimit { .. })
    ));
}

#[test]
fn duplicate_points_are_fine() {
    let p = PathProblem::from_points_2d([0.0, 0.0], &[[1.0, 1.0]; 6], None).unwrap();
    for m in [Method::PaperGa, Method::Ga, Method::Mtz, Method::Exact] {
        let r = solve(&p, m, &PlanSettings::default()).unwrap();
        assert!(p.is_valid_order(&r.order));
        assert!((r.length - 2f64.sqrt()).abs() < 1e-9, "{m:?} {}", r.length);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Every method returns a permutation of the waypoints whose length is what it says.
    #[test]
    fn every_method_returns_a_valid_permutation(n in 0usize..25, seed in 0u64..1000, fixed in any::<bool>(), sym in any::<bool>()) {
        let p = if sym {
            let pts = random_points(n + 2, seed);
            PathProblem::from_points(pts[0], &pts[1..=n], fixed.then_some(pts[n + 1])).unwrap()
        } else {
            let m = random_matrix(n + 2, false, seed);
            PathProblem::from_cost_matrix(&m, 0, fixed.then_some(n + 1)).unwrap()
        };
        let mut methods = vec![Method::PaperGa, Method::Ga, Method::Exact];
        if n <= 8 {
            methods.push(Method::Mtz);
        }
        for m in methods {
            let r = solve(&p, m, &PlanSettings { seed, time_limit: None, effort: None }).unwrap();
            prop_assert!(p.is_valid_order(&r.order), "{:?}: {:?}", m, r.order);
            prop_assert!((r.length - p.length(&r.order)).abs() < 1e-9);
            let ids: Vec<u32> = r.order.iter().map(|&w| p.ids()[w]).collect();
            prop_assert_eq!(ids, r.ids);
        }
    }

    /// The default planner is never worse than the paper GA with the same seed and budget.
    #[test]
    fn default_planner_never_worse_than_paper_ga(n in 3usize..60, seed in 0u64..10_000, iters in 1u64..3000) {
        let pts = random_points(n + 1, seed);
        let p = PathProblem::from_points(pts[0], &pts[1..], None).unwrap();
        let ga = PaperGaSettings { seed, iterations: Some(iters), ..PaperGaSettings::default() };
        let paper = PaperGa::new(ga.clone()).unwrap().solve(&p).unwrap();
        let ours = Memetic::new(MemeticSettings { ga, ..MemeticSettings::default() }).unwrap().solve(&p).unwrap();
        prop_assert!(ours.length <= paper.length + 1e-9, "{} > {}", ours.length, paper.length);
    }
}

#[test]
fn receding_horizon_visits_every_waypoint_once() {
    use aps_core::flowers::{FieldBounds, FlowerMap};
    let map = FlowerMap::uniform(60, FieldBounds::PAPER_ROW, 0.2, 11).unwrap();
    let mut planner = RecedingHorizon::new(HorizonSettings::default(), map.flowers()).unwrap();
    let mut pos = Point3::new(0.0, 5.0, 0.2);
    let mut t = 0.0;
    let mut visited = Vec::new();
    for _ in 0..1000 {
        match planner
            .next(pos, t, &aps_core::clock::MonotonicClock::new())
            .unwrap()
        {
            Next::Waypoint { id, position } => {
                t += (position - pos).norm();
                pos = position;
                assert!(planner.mark_visited(id));
                visited.push(id);
            }
            Next::Transit(p) => {
                assert!(p.x > pos.x, "transit moves along the row");
                t += (p - pos).norm();
                pos = p;
            }
            Next::Done => break,
        }
    }
    visited.sort_unstable();
    assert_eq!(visited, (0..60).collect::<Vec<u32>>());
    assert!((pos.x - 100.0).abs() < 1e-9, "ends at the row's end");
    let (known, done) = planner.counts();
    assert_eq!((known, done), (60, 60));
    assert!(planner.stats().replans >= 60);
    assert!(
        planner.stats().max_window < 60,
        "the horizon limits the window"
    );
}

#[test]
fn receding_horizon_with_infinite_horizon_follows_the_exact_plan() {
    use aps_core::flowers::{FieldBounds, FlowerMap};
    let map = FlowerMap::uniform(12, FieldBounds::PAPER_ROW, 0.2, 4).unwrap();
    let start = Point3::new(0.0, 0.0, 0.2);
    let settings = HorizonSettings {
        distance_horizon: f64::INFINITY,
        method: Method::Exact,
        ..HorizonSettings::default()
    };
    let mut planner = RecedingHorizon::new(settings, map.flowers()).unwrap();
    let p = PathProblem::from_map(&map, start, None).unwrap();
    let exact = solve(&p, Method::Exact, &PlanSettings::default()).unwrap();
    match planner
        .next(start, 0.0, &aps_core::clock::MonotonicClock::new())
        .unwrap()
    {
        Next::Waypoint { id, .. } => assert_eq!(id, exact.ids[0]),
        other => panic!("{other:?}"),
    }
    assert_eq!(planner.plan(), exact.ids.as_slice());
    // The time horizon forces a replan even when nothing changed.
    assert!(!planner.replan_due(59.0));
    assert!(planner.replan_due(60.0));
    // Map updates trigger one too, and removed flowers leave the plan.
    planner.remove(&[exact.ids[0]]);
    assert!(planner.replan_due(1.0));
    assert!(!planner.plan().contains(&exact.ids[0]));
}

#[test]
fn horizon_settings_are_validated() {
    let bad = HorizonSettings {
        distance_horizon: -1.0,
        ..HorizonSettings::default()
    };
    assert!(RecedingHorizon::new(bad, &[]).is_err());
    let bad = HorizonSettings {
        time_horizon: f64::NAN,
        ..HorizonSettings::default()
    };
    assert!(RecedingHorizon::new(bad, &[]).is_err());
}

/// Issue 27 item 1: the default planner (`Effort::Thorough`) is within 0.1% of the proven
/// optimum on every row of the exact solver's 150-flower timing set (150 flowers uniform in the
/// paper's 100 m × 10 m row, seeds 0–9, start (0, 5), free end and fixed end (100, 5):
/// `ga_tuning -- 150 --timing-set`, where the worst row is free seed 2 at 0.083%). With one
/// start (`Effort::Quick`, the planner before the sweep) free seed 6 was 0.556% off and the
/// worst 0.918%. The optimum is proven within a node budget, so the verdict does not depend
/// on the machine's speed.
#[test]
fn default_planner_is_within_a_tenth_of_a_percent_on_every_150_flower_row() {
    use aps_core::flowers::{FieldBounds, FlowerMap};
    let exact = HeldKarp::new(ExactSettings {
        time_limit: None,
        node_limit: Some(200_000),
        ..ExactSettings::default()
    })
    .unwrap();
    let mut worst = (0.0f64, String::new());
    for end in [None, Some(Point3::new(100.0, 5.0, 0.2))] {
        for seed in 0..10 {
            let map = FlowerMap::uniform(150, FieldBounds::PAPER_ROW, 0.2, seed).unwrap();
            let p = PathProblem::from_map(&map, Point3::new(0.0, 5.0, 0.2), end).unwrap();
            let opt = exact.solve(&p).unwrap();
            let label = format!(
                "{} end, seed {seed}",
                if end.is_some() { "fixed" } else { "free" }
            );
            assert_eq!(opt.status, Status::Optimal, "{label}: not proven");
            let ours = solve(&p, Method::Ga, &PlanSettings::default()).unwrap();
            assert!(p.is_valid_order(&ours.order), "{label}");
            let gap = ours.length / opt.length - 1.0;
            assert!(
                gap >= -1e-9,
                "{label}: {} below the optimum {}",
                ours.length,
                opt.length
            );
            if gap > worst.0 {
                worst = (gap, label);
            }
        }
    }
    assert!(
        worst.0 <= 1e-3,
        "{}: {:.3}% off the optimum",
        worst.1,
        100.0 * worst.0
    );
}
