//! The HiGHS solvers (feature `highs`): they agree with the Held–Karp solver.
#![cfg(feature = "highs")]
#![allow(clippy::unwrap_used)]

use nalgebra::Point3;

use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_plan::exact::{ExactSettings, HeldKarp, HighsDfj, HighsMtz, HighsSettings};
use aps_plan::prelude::*;

fn row(n: usize, seed: u64, end: Option<Point3<f64>>) -> PathProblem {
    let map = FlowerMap::uniform(n, FieldBounds::PAPER_ROW, 0.2, seed).unwrap();
    PathProblem::from_map(&map, Point3::new(0.0, 5.0, 0.2), end).unwrap()
}

#[test]
fn dfj_agrees_with_held_karp_free_and_fixed_end() {
    let hk = HeldKarp::new(ExactSettings::default()).unwrap();
    let dfj = HighsDfj::new(HighsSettings::default()).unwrap();
    for (n, seed) in [(8, 1), (15, 2), (30, 3), (60, 4)] {
        for end in [None, Some(Point3::new(100.0, 5.0, 0.2))] {
            let p = row(n, seed, end);
            let a = hk.solve(&p).unwrap();
            let b = dfj.solve(&p).unwrap();
            assert_eq!(b.status, Status::Optimal);
            assert!(p.is_valid_order(&b.order));
            assert!(
                (a.length - b.length).abs() < 1e-6 * a.length,
                "N = {n}: Held–Karp {} vs DFJ {}",
                a.length,
                b.length
            );
        }
    }
}

#[test]
fn mtz_on_highs_agrees_with_held_karp() {
    let hk = HeldKarp::new(ExactSettings::default()).unwrap();
    let mtz = HighsMtz::new(HighsSettings::default()).unwrap();
    for (n, seed) in [(8, 5), (12, 6)] {
        let p = row(n, seed, None);
        let a = hk.solve(&p).unwrap();
        let b = mtz.solve(&p).unwrap();
        assert_eq!(b.status, Status::Optimal);
        assert!((a.length - b.length).abs() < 1e-6 * a.length);
    }
}

#[test]
fn the_dfj_method_goes_through_solve() {
    let p = row(20, 7, None);
    let a = solve(&p, Method::Exact, &PlanSettings::default()).unwrap();
    let b = solve(&p, Method::Dfj, &PlanSettings::default()).unwrap();
    assert_eq!(b.status, Status::Optimal);
    assert!((a.length - b.length).abs() < 1e-6 * a.length);
}
