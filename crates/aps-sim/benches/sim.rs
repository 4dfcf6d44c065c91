//! Simulator benchmarks: physics steps per second for one vehicle.
//! `cargo bench --workspace --bench sim`.
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector3;

use aps_control::qfcp::rest_state;
use aps_core::model::QuadModel;
use aps_core::vehicle::VehicleParams;
use aps_sim::vehicle::{QuadSim, SimSettings};
use aps_sim::wind::WindSettings;

fn physics_steps(c: &mut Criterion) {
    let v = VehicleParams::paper();
    let hover = v
        .validate()
        .unwrap()
        .forces_from_controls(&QuadModel::from_vehicle(&v).hover_control());
    let mut g = c.benchmark_group("physics");
    g.throughput(Throughput::Elements(1000));
    for (name, settings) in [
        ("ideal", SimSettings::ideal()),
        (
            "lag, drag, gusts, no ground",
            SimSettings {
                wind: WindSettings {
                    steady: Vector3::new(1.0, 0.5, 0.0),
                    gust_std: 0.5,
                    ..WindSettings::default()
                },
                ground: false,
                ..SimSettings::default()
            },
        ),
        (
            "full (lag, drag, gusts, ground)",
            SimSettings {
                wind: WindSettings {
                    steady: Vector3::new(1.0, 0.5, 0.0),
                    gust_std: 0.5,
                    ..WindSettings::default()
                },
                ..SimSettings::default()
            },
        ),
    ] {
        let mut sim = QuadSim::new(&v, settings, &rest_state([0.0, 0.0, 2.0])).unwrap();
        g.bench_function(format!("1000 steps, {name}"), |b| {
            b.iter(|| {
                for _ in 0..1000 {
                    sim.step(black_box(&hover));
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, physics_steps);
criterion_main!(benches);
