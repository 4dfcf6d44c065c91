//! Flight-control benchmarks on the paper's reference hop ((0.3, 0.4, 1.5) → origin, 2 s):
//! Approach 2 end to end, one MPC re-solve (the shrinking horizon's node counts 11, 9, 7), and
//! Problem 4 alone. `cargo bench -p aps-control` (or `cargo bench --workspace`).
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

use aps_control::prelude::*;
use aps_control::workspace::QfcpWorkspace;
use aps_core::clock::MonotonicClock;
use aps_core::vehicle::VehicleParams;

fn approach2(c: &mut Criterion) {
    let v = VehicleParams::paper();
    let (x0, xf) = (rest_state([0.3, 0.4, 1.5]), rest_state([0.0; 3]));
    let mut g = c.benchmark_group("approach2_end_to_end");
    g.sample_size(20);
    for n in [10, 20, 50, 100, 400] {
        let s = QfcpSettings {
            nodes: n,
            ..QfcpSettings::paper()
        };
        g.bench_with_input(BenchmarkId::from_parameter(n), &s, |b, s| {
            b.iter(|| {
                let sol = solve(&v, &x0, &xf, s).unwrap();
                assert_eq!(sol.status, QfcpStatus::Solved);
                black_box(sol)
            })
        });
    }
    g.finish();
}

fn mpc_resolve(c: &mut Criterion) {
    // One re-solve of the paper's MPC (dt = 0.2 s) on its prebuilt workspace, from a perturbed
    // state over the remaining nodes: the allocation-free onboard path.
    let v = VehicleParams::paper();
    let clock = MonotonicClock::new();
    let mut x0 = rest_state([0.2, 0.35, 1.1]);
    x0[6] = -0.2;
    x0[8] = -0.8;
    let xf = rest_state([0.0; 3]);
    let mut g = c.benchmark_group("mpc_resolve");
    for n in [11, 9, 7] {
        let s = QfcpSettings {
            nodes: n,
            duration: 0.2 * (n - 1) as f64,
            ..QfcpSettings::paper()
        };
        let mut ws = QfcpWorkspace::new(&v, &s).unwrap();
        g.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter(|| black_box(ws.solve(&x0, &xf, &clock).unwrap()))
        });
    }
    g.finish();
}

fn problem4_alone(c: &mut Criterion) {
    let v = VehicleParams::paper();
    let (x0, xf) = (rest_state([0.3, 0.4, 1.5]), rest_state([0.0; 3]));
    let clock = MonotonicClock::new();
    let mut g = c.benchmark_group("problem4");
    for n in [10, 100, 400] {
        let mut ws = QfcpWorkspace::new(
            &v,
            &QfcpSettings {
                nodes: n,
                ..QfcpSettings::paper()
            },
        )
        .unwrap();
        g.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter(|| black_box(ws.solve_problem4(&x0, &xf, &clock).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, approach2, mpc_resolve, problem4_alone);
criterion_main!(benches);
