//! Nothing allocates per GA generation after set-up: the number of allocations of a solve does
//! not depend on how many generations it runs. A counting global allocator measures it, per
//! thread (the test harness's own threads allocate at times of their own).
#![allow(clippy::unwrap_used, unsafe_code, missing_docs)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use aps_plan::ga::{PaperGa, PaperGaSettings};
use aps_plan::prelude::*;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    let _ = ALLOCS.try_with(|a| a.set(a.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, s: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(p, l, s) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn allocations_for(ga: &mut PaperGa, p: &PathProblem) -> u64 {
    let before = ALLOCS.with(Cell::get);
    let r = ga.solve(p).unwrap();
    let after = ALLOCS.with(Cell::get);
    assert!(p.is_valid_order(&r.order));
    after - before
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
