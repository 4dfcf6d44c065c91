//! Planner benchmarks on the paper's instances: N flowers uniform in the 100 m × 10 m row, start
//! at the row's entry (0, 5), free end (and, for the exact solver, the fixed end (100, 5) too).
//!
//! `cargo bench -p aps-plan` (or `cargo bench --workspace`). Before timing the default planner it
//! prints its median gap to the proven optimum over 11 instances.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::Point3;

use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_plan::Effort;
use aps_plan::exact::{ExactSettings, HeldKarp, Mtz, MtzSettings};
use aps_plan::ga::{Memetic, MemeticSettings, PaperGa, PaperGaSettings};
use aps_plan::prelude::*;

fn instance(n: usize, seed: u64) -> PathProblem {
    let map = FlowerMap::uniform(n, FieldBounds::PAPER_ROW, 0.2, seed).unwrap();
    PathProblem::from_map(&map, Point3::new(0.0, 5.0, 0.2), None).unwrap()
}

/// The same row with the fixed end (100, 5).
fn fixed_end_instance(n: usize, seed: u64) -> PathProblem {
    let map = FlowerMap::uniform(n, FieldBounds::PAPER_ROW, 0.2, seed).unwrap();
    PathProblem::from_map(
        &map,
        Point3::new(0.0, 5.0, 0.2),
        Some(Point3::new(100.0, 5.0, 0.2)),
    )
    .unwrap()
}

fn paper_ga(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper_ga");
    for n in [20, 50, 100] {
        let p = instance(n, 1);
        let mut ga = PaperGa::new(PaperGaSettings::default()).unwrap();
        g.bench_with_input(BenchmarkId::from_parameter(n), &p, |b, p| {
            b.iter(|| black_box(ga.solve(p).unwrap()))
        });
    }
    g.finish();
}

fn default_planner(c: &mut Criterion) {
    // Optima for the gap figures; an instance the exact solver cannot prove in 20 s is left out
    // of the gap statistic (and counted).
    let exact = HeldKarp::new(ExactSettings {
        time_limit: Some(Duration::from_secs(20)),
        ..ExactSettings::default()
    })
    .unwrap();
    // `default_ga`: `aps plan`'s thorough effort; `default_ga_quick`: the receding horizon's.
    for (group, effort) in [
        ("default_ga", Effort::Thorough),
        ("default_ga_quick", Effort::Quick),
    ] {
        let settings = MemeticSettings {
            effort,
            ..MemeticSettings::default()
        };
        let mut g = c.benchmark_group(group);
        g.sample_size(20);
        for n in [20, 50, 100, 150] {
            let count = if n > 100 { 5 } else { 11 };
            let mut gaps: Vec<f64> = (0..count)
                .filter_map(|seed| {
                    let p = instance(n, 100 + seed);
                    let opt = exact.solve(&p).unwrap();
                    let ours = Memetic::new(settings.clone()).unwrap().solve(&p).unwrap();
                    (opt.status == Status::Optimal).then(|| ours.length / opt.length - 1.0)
                })
                .collect();
            gaps.sort_by(f64::total_cmp);
            if let (Some(mid), Some(max)) = (gaps.get(gaps.len() / 2), gaps.last()) {
                eprintln!(
                    "{group}/{n}: median gap to optimum {:.3}% (max {:.3}%) over {} proven instances of {count}",
                    100.0 * mid,
                    100.0 * max,
                    gaps.len()
                );
            }
            let p = instance(n, 1);
            let mut planner = Memetic::new(settings.clone()).unwrap();
            g.bench_with_input(BenchmarkId::from_parameter(n), &p, |b, p| {
                b.iter(|| black_box(planner.solve(p).unwrap()))
            });
        }
        g.finish();
    }
}

fn fast_exact(c: &mut Criterion) {
    let exact = HeldKarp::new(ExactSettings::default()).unwrap();
    let mut g = c.benchmark_group("exact");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(10));
    // Seed 0: a typical instance (the spread over seeds is in the crate README).
    for (label, fixed) in [("free", false), ("fixed", true)] {
        for n in [20, 50, 100, 150] {
            let p = if fixed {
                fixed_end_instance(n, 0)
            } else {
                instance(n, 0)
            };
            g.bench_with_input(BenchmarkId::new(label, n), &p, |b, p| {
                b.iter(|| {
                    let r = exact.solve(p).unwrap();
                    assert_eq!(r.status, Status::Optimal);
                    black_box(r)
                })
            });
        }
    }
    g.finish();
}

fn mtz(c: &mut Criterion) {
    let mtz = Mtz::new(MtzSettings::default()).unwrap();
    let mut g = c.benchmark_group("mtz");
    g.sample_size(10);
    for n in [8, 12, 15] {
        let p = instance(n, 1);
        g.bench_with_input(BenchmarkId::from_parameter(n), &p, |b, p| {
            b.iter(|| black_box(mtz.solve(p).unwrap()))
        });
    }
    g.finish();
}

/// The fleet planner (issue 27): 400 flowers in 8 beds over 40 m × 20 m and 1 000 in 10 beds
/// over 100 m × 20 m, launch at (0, 0), speed 2 m/s, hover 3 s, K = 2, 4, 8; then the same
/// with batteries (`/batteries`: 300 s a sortie, 60 s a swap). Prints each makespan with its
/// bound before timing.
fn fleet(c: &mut Criterion) {
    use aps_core::flowers::BedsSpec;
    use aps_plan::fleet::{FleetProblem, plan_fleet};
    let mut g = c.benchmark_group("fleet");
    g.sample_size(10);
    for (n, beds, length, width) in [(400, 8, 40.0, 20.0), (1000, 10, 100.0, 20.0)] {
        let spec = BedsSpec {
            bounds: FieldBounds::new(length, width),
            beds,
            ..BedsSpec::default()
        };
        let map = FlowerMap::beds(n, &spec, 1).unwrap();
        for batteries in [false, true] {
            for k in [2, 4, 8] {
                let p = FleetProblem::new(
                    Point3::new(0.0, 0.0, 0.2),
                    &map.positions(),
                    None,
                    k,
                    2.0,
                    3.0,
                )
                .unwrap();
                let p = if batteries {
                    p.with_batteries(300.0, 60.0).unwrap()
                } else {
                    p
                };
                let plan = plan_fleet(&p, &PlanSettings::default()).unwrap();
                let name = if batteries {
                    format!("{n}/batteries")
                } else {
                    format!("{n}")
                };
                eprintln!(
                    "fleet {name} flowers, K = {k}: makespan {:.1} s, bound {:.1} s, gap {:.2}%, {} sorties",
                    plan.makespan,
                    plan.lower_bound,
                    100.0 * plan.gap(),
                    plan.sorties.iter().map(Vec::len).sum::<usize>()
                );
                g.bench_with_input(BenchmarkId::new(name, k), &p, |b, p| {
                    b.iter(|| black_box(plan_fleet(p, &PlanSettings::default()).unwrap()))
                });
            }
        }
    }
    g.finish();
}

criterion_group!(benches, paper_ga, default_planner, fast_exact, mtz, fleet);
criterion_main!(benches);
