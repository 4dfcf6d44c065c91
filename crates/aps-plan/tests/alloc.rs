//! Nothing allocates per GA generation after set-up: the number of allocations of a solve does
//! not depend on how many generations it runs. A counting global allocator measures it, per
//! thread (the test harness's own threads allocate at times of their own).
#![allow(clippy::unwrap_used, unsafe_code, missing_docs)]

use aps_plan::ga::{PaperGa, PaperGaSettings};
use aps_plan::prelude::*;

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;

#[global_allocator]
static A: counting_alloc::Counting = counting_alloc::Counting;

fn allocations_for(ga: &mut PaperGa, p: &PathProblem) -> u64 {
    let (r, allocs, _) = counting_alloc::count(|| ga.solve(p).unwrap());
    assert!(p.is_valid_order(&r.order));
    allocs
}

#[test]
fn ga_generations_do_not_allocate() {
    let pts: Vec<[f64; 2]> = (0..80)
        .map(|i| [(i * 37 % 100) as f64, (i * 13 % 10) as f64])
        .collect();
    let p = PathProblem::from_points_2d([0.0, 0.0], &pts, None).unwrap();
    let mut short = PaperGa::new(PaperGaSettings {
        iterations: Some(100),
        population: 8,
        ..PaperGaSettings::default()
    })
    .unwrap();
    let mut long = PaperGa::new(PaperGaSettings {
        iterations: Some(20_000),
        population: 8,
        ..PaperGaSettings::default()
    })
    .unwrap();
    let a = allocations_for(&mut short, &p);
    let b = allocations_for(&mut long, &p);
    assert_eq!(
        a, b,
        "a solve of 20 000 generations allocated {b} times, one of 100 generations {a} times"
    );
    // Re-solving with the same GA reuses its buffers: only the result is allocated.
    let c = allocations_for(&mut long, &p);
    assert!(c <= a, "{c} > {a}");
}
