//! Tests of the fleet planner: coverage, the time model, the bound (against brute force on
//! small fields), the sortie cut (against every cut) and bad input.

#![allow(clippy::unwrap_used)]

use super::*;
use proptest::prelude::*;

fn row(n: usize) -> Vec<Point3<f64>> {
    (0..n)
        .map(|i| Point3::new(1.0 + (i % 25) as f64 * 2.0, (i / 25) as f64 * 1.5, 0.2))
        .collect()
}

#[test]
fn every_flower_is_visited_once_and_the_bound_holds() {
    let flowers = row(100);
    for k in [1, 2, 3, 5] {
        let p = FleetProblem::new(Point3::origin(), &flowers, None, k, 2.0, 3.0).unwrap();
        let plan = plan_fleet(&p, &PlanSettings::default()).unwrap();
        let mut seen: Vec<usize> = plan.routes.iter().flatten().copied().collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..100).collect::<Vec<_>>(), "K = {k}");
        assert_eq!(plan.routes.len(), k);
        assert!(
            plan.makespan + 1e-9 >= plan.lower_bound,
            "K = {k}: {plan:?}"
        );
        let longest = plan.times.iter().copied().fold(0.0, f64::max);
        assert!((longest - plan.makespan).abs() < 1e-12);
        for (r, t) in plan.routes.iter().zip(&plan.times) {
            assert!((p.route_time(r) - t).abs() < 1e-9);
        }
        eprintln!(
            "K = {k}: makespan {:.1} s, bound {:.1} s, gap {:.1}%",
            plan.makespan,
            plan.lower_bound,
            100.0 * plan.gap()
        );
    }
}

#[test]
fn two_clusters_two_drones_each_takes_one() {
    // Two tight clusters far apart on either side of the launch point: the best split is
    // one cluster each, and the bound (the farthest flower) is then nearly tight.
    let mut flowers = Vec::new();
    for i in 0..10 {
        flowers.push(Point3::new(50.0 + 0.1 * i as f64, 0.0, 0.0));
        flowers.push(Point3::new(-50.0 - 0.1 * i as f64, 0.0, 0.0));
    }
    let p = FleetProblem::new(Point3::origin(), &flowers, None, 2, 5.0, 1.0).unwrap();
    let plan = plan_fleet(&p, &PlanSettings::default()).unwrap();
    for r in &plan.routes {
        let east = r.iter().filter(|&&i| flowers[i].x > 0.0).count();
        assert!(east == 0 || east == r.len(), "{r:?} mixes the clusters");
        assert_eq!(r.len(), 10);
    }
    assert!(plan.gap() < 0.05, "{plan:?}");
}

#[test]
fn the_routes_never_take_longer_than_the_single_path_cut_and_bad_input_is_refused() {
    // With an end point (back to launch). The cut of the single path is where the search
    // starts, and it only improves: every K's makespan is at most the single path's time.
    let flowers = row(60);
    let o = Point3::origin();
    for k in 1..=4 {
        let p = FleetProblem::new(o, &flowers, Some(o), k, 2.0, 3.0).unwrap();
        let order = single_path(&p, &PlanSettings::default()).unwrap();
        let plan = plan_fleet(&p, &PlanSettings::default()).unwrap();
        assert!(plan.makespan <= p.route_time(&order) + 1e-9, "K = {k}");
        assert!(plan.makespan + 1e-9 >= plan.lower_bound, "K = {k}");
    }
    let o = Point3::origin();
    assert!(FleetProblem::new(o, &flowers, None, 0, 2.0, 3.0).is_err());
    assert!(FleetProblem::new(o, &flowers, None, 2, 0.0, 3.0).is_err());
    assert!(FleetProblem::new(o, &flowers, None, 2, 2.0, -1.0).is_err());
    assert!(
        FleetProblem::new(Point3::new(f64::NAN, 0.0, 0.0), &flowers, None, 2, 2.0, 3.0).is_err()
    );
    assert!(
        FleetProblem::new(o, &flowers, None, 2, 2.0, 3.0)
            .unwrap()
            .with_ids(vec![1])
            .is_err()
    );
    // No flower: nobody flies.
    let p = FleetProblem::new(o, &[], None, 3, 2.0, 3.0).unwrap();
    let plan = plan_fleet(&p, &PlanSettings::default()).unwrap();
    assert_eq!(plan.makespan, 0.0);
    assert!(plan.routes.iter().all(Vec::is_empty));
}

/// Asserts what every plan must be: each flower once, no empty sortie, no sortie over the
/// endurance, the times by the time model, the makespan the longest and above the bound.
fn assert_valid(p: &FleetProblem, plan: &FleetPlan, what: &str) {
    let mut seen: Vec<usize> = plan.sorties.iter().flatten().flatten().copied().collect();
    seen.sort_unstable();
    assert_eq!(seen, (0..p.len()).collect::<Vec<_>>(), "{what}");
    assert_eq!(plan.sorties.len(), p.drones(), "{what}");
    let endurance = p.batteries().map_or(f64::INFINITY, |b| b.endurance);
    for (d, sorties) in plan.sorties.iter().enumerate() {
        assert_eq!(plan.routes[d], sorties.concat(), "{what}");
        if p.batteries().is_none() {
            assert!(sorties.len() <= 1, "{what}: drone {d} {sorties:?}");
        }
        for (i, s) in sorties.iter().enumerate() {
            assert!(!s.is_empty(), "{what}: drone {d}");
            let t = p.sortie_time(s, i + 1 == sorties.len());
            assert!(t <= endurance + 1e-9, "{what}: drone {d} sortie {i} {t} s");
        }
        assert!(
            (p.drone_time(sorties) - plan.times[d]).abs() < 1e-9,
            "{what}"
        );
    }
    let longest = plan.times.iter().copied().fold(0.0, f64::max);
    assert!((longest - plan.makespan).abs() < 1e-12, "{what}");
    assert!(plan.makespan + 1e-9 >= plan.lower_bound, "{what}: {plan:?}");
}

#[test]
fn with_batteries_every_sortie_is_within_the_endurance_and_swaps_are_timed() {
    let flowers = row(100);
    let o = Point3::origin();
    for (k, end) in [
        (1, None),
        (2, None),
        (3, Some(o)),
        (4, Some(Point3::new(50.0, 0.0, 0.2))),
    ] {
        let p = FleetProblem::new(o, &flowers, end, k, 2.0, 3.0)
            .unwrap()
            .with_batteries(120.0, 30.0)
            .unwrap();
        let plan = plan_fleet(&p, &PlanSettings::default()).unwrap();
        assert_valid(&p, &plan, &format!("K = {k}, end {end:?}"));
        // 300 s of hovering alone over 120 s sorties: more than one sortie per drone.
        let flown: usize = plan.sorties.iter().map(Vec::len).sum();
        assert!(flown >= 3, "K = {k}: {flown} sorties");
        // With a swap, a drone's time counts it between each two sorties.
        for (d, s) in plan.sorties.iter().enumerate() {
            let alone: f64 = s
                .iter()
                .enumerate()
                .map(|(i, x)| p.sortie_time(x, i + 1 == s.len()))
                .sum();
            let swaps = 30.0 * s.len().saturating_sub(1) as f64;
            assert!((alone + swaps - plan.times[d]).abs() < 1e-9);
        }
        eprintln!(
            "K = {k}, end {end:?}: {flown} sorties, makespan {:.1} s, bound {:.1} s, gap {:.1}%",
            plan.makespan,
            plan.lower_bound,
            100.0 * plan.gap()
        );
    }
}

#[test]
fn batteries_are_checked_and_an_unreachable_flower_is_named() {
    let o = Point3::origin();
    let flowers = [Point3::new(10.0, 0.0, 0.0), Point3::new(100.0, 0.0, 0.0)];
    let p = || FleetProblem::new(o, &flowers, None, 2, 2.0, 3.0).unwrap();
    for (e, s) in [
        (0.0, 1.0),
        (f64::NAN, 1.0),
        (f64::INFINITY, 1.0),
        (100.0, -1.0),
    ] {
        assert!(p().with_batteries(e, s).is_err(), "{e} {s}");
    }
    // Flower 1 is 100 m out: 100 s there and back at 2 m/s, with its hover 103 s.
    let err = p()
        .with_ids(vec![7, 9])
        .unwrap()
        .with_batteries(102.0, 0.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("flower 9") && err.contains("103.0 s"), "{err}");
    assert!(p().with_batteries(103.0, 0.0).is_ok());
}

/// The least makespan of `p` over every order of its flowers, every share among its drones
/// and every cut into sorties (brute force: for a handful of flowers).
fn brute_force(p: &FleetProblem) -> f64 {
    let n = p.len();
    let endurance = p.batteries().map_or(f64::INFINITY, |b| b.endurance);
    let gaps = n.saturating_sub(1);
    let mut perm: Vec<usize> = (0..n).collect();
    let mut best = f64::INFINITY;
    let mut c = vec![0usize; n];
    let mut visit = |perm: &[usize]| {
        // Each gap between consecutive flowers: 0 none, 1 a sortie break, 2 a drone break.
        let kinds: usize = if p.batteries().is_some() { 3 } else { 2 };
        for code in 0..kinds.pow(gaps as u32) {
            let mut cuts = Vec::with_capacity(gaps);
            let mut c = code;
            for _ in 0..gaps {
                let kind = c % kinds;
                cuts.push(if kinds == 2 && kind == 1 { 2 } else { kind });
                c /= kinds;
            }
            if cuts.iter().filter(|&&k| k == 2).count() + 1 > p.drones() {
                continue;
            }
            let mut drones: Vec<Vec<Vec<usize>>> = vec![vec![vec![perm[0]]]];
            for (g, &kind) in cuts.iter().enumerate() {
                let x = perm[g + 1];
                match kind {
                    0 => drones.last_mut().unwrap().last_mut().unwrap().push(x),
                    1 => drones.last_mut().unwrap().push(vec![x]),
                    _ => drones.push(vec![vec![x]]),
                }
            }
            let fits = drones.iter().all(|d| {
                d.iter()
                    .enumerate()
                    .all(|(i, s)| p.sortie_time(s, i + 1 == d.len()) <= endurance)
            });
            if fits {
                let m = drones.iter().map(|d| p.drone_time(d)).fold(0.0, f64::max);
                best = best.min(m);
            }
        }
    };
    // Heap's algorithm over the orders.
    visit(&perm);
    let mut i = 0;
    while i < n {
        if c[i] < i {
            if i % 2 == 0 {
                perm.swap(0, i);
            } else {
                perm.swap(c[i], i);
            }
            visit(&perm);
            c[i] += 1;
            i = 0;
        } else {
            c[i] = 0;
            i += 1;
        }
    }
    best
}

fn small_field() -> impl Strategy<Value = (Vec<(f64, f64)>, usize, bool, f64, f64)> {
    (
        prop::collection::vec((-20.0..20.0f64, -20.0..20.0f64), 2..=6),
        1usize..=3,
        any::<bool>(),
        0.0..20.0f64,
        1.0..3.0f64,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// The bound never exceeds the optimum, and the plan is never below it (brute force over
    /// every order, share and sortie cut of up to 6 flowers), with and without batteries.
    #[test]
    fn the_bound_is_below_the_optimum_and_the_plan_above_it(
        (xy, k, back, swap, slack) in small_field()
    ) {
        let flowers: Vec<Point3<f64>> = xy.iter().map(|&(x, y)| Point3::new(x, y, 0.0)).collect();
        let o = Point3::origin();
        let end = back.then_some(Point3::new(5.0, -5.0, 0.0));
        let plain = FleetProblem::new(o, &flowers, end, k, 2.0, 3.0).unwrap();
        // An endurance `slack` times the longest sortie to a flower alone: some sorties must
        // be cut.
        let alone = (0..flowers.len())
            .map(|i| plain.sortie_time(&[i], false).max(plain.sortie_time(&[i], true)))
            .fold(0.0, f64::max);
        let with = plain.clone().with_batteries(alone * slack, swap).unwrap();
        for p in [plain, with] {
            let plan = plan_fleet(&p, &PlanSettings::default()).unwrap();
            assert_valid(&p, &plan, "small field");
            let optimum = brute_force(&p);
            prop_assert!(plan.lower_bound <= optimum + 1e-9, "bound {} > optimum {optimum}", plan.lower_bound);
            prop_assert!(plan.makespan + 1e-9 >= optimum, "plan {} < optimum {optimum}", plan.makespan);
        }
    }

    /// A drone's sorties cut optimally for their order: no cut of the same sequence into
    /// sorties within the endurance is quicker (every one of the 2^(n−1) cuts tried).
    #[test]
    fn the_sortie_cut_is_the_best_for_its_order(
        xy in prop::collection::vec((-30.0..30.0f64, -30.0..30.0f64), 1..=10),
        back in any::<bool>(),
        swap in 0.0..30.0f64,
        slack in 1.0..4.0f64,
    ) {
        let flowers: Vec<Point3<f64>> = xy.iter().map(|&(x, y)| Point3::new(x, y, 0.0)).collect();
        let o = Point3::origin();
        let end = back.then_some(Point3::new(-10.0, 10.0, 0.0));
        let plain = FleetProblem::new(o, &flowers, end, 1, 2.0, 3.0).unwrap();
        let alone = (0..flowers.len())
            .map(|i| plain.sortie_time(&[i], false).max(plain.sortie_time(&[i], true)))
            .fold(0.0, f64::max);
        let p = plain.with_batteries(alone * slack, swap).unwrap();
        let b = p.batteries().unwrap();
        let seq: Vec<usize> = (0..flowers.len()).collect();
        let (t, cut) = split::best_sorties(&p, b, &seq);
        prop_assert_eq!(cut.concat(), seq.clone());
        prop_assert!((p.drone_time(&cut) - t).abs() < 1e-9);
        let n = seq.len();
        let mut best = f64::INFINITY;
        for mask in 0u32..(1 << (n - 1)) {
            let mut sorties = vec![vec![seq[0]]];
            for g in 0..n - 1 {
                if mask & (1 << g) != 0 {
                    sorties.push(Vec::new());
                }
                sorties.last_mut().unwrap().push(seq[g + 1]);
            }
            let m = sorties.len();
            if sorties.iter().enumerate().all(|(i, s)| p.sortie_time(s, i + 1 == m) <= b.endurance) {
                best = best.min(p.drone_time(&sorties));
            }
        }
        prop_assert!((t - best).abs() < 1e-9, "cut {t} vs every cut {best}");
    }
}
