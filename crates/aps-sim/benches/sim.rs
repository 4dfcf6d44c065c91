//! Simulator benchmarks: physics steps per second for one vehicle, and the default mission end
//! to end (100 flowers in the 100 m × 10 m row, discovered in flight, 1 m/s wind with gusts; the
//! same as `cargo run --release` without the log files). `cargo bench --workspace --bench sim`.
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
    // Each sample starts a fresh vehicle (outside the timing) so every case measures what its
    // name says: open-loop hover forces drift in gusts, and a vehicle that drifted down to the
    // ground would turn a flight case into a resting-contact one.
    let v = VehicleParams::paper();
    let hover = v
        .validate()
        .unwrap()
        .forces_from_controls(&QuadModel::from_vehicle(&v).hover_control());
    let gusty = WindSettings {
        steady: Vector3::new(1.0, 0.5, 0.0),
        gust_std: 0.5,
        ..WindSettings::calm()
    };
    let mut g = c.benchmark_group("physics");
    g.throughput(Throughput::Elements(1000));
    for (name, settings, start, command) in [
        ("ideal", SimSettings::ideal(), 2.0, hover),
        (
            "lag, drag, gusts, no ground",
            SimSettings {
                wind: gusty,
                ground: false,
                ..SimSettings::calm()
            },
            2.0,
            hover,
        ),
        (
            "full (lag, drag, gusts, ground), flying at 2 m",
            SimSettings {
                wind: gusty,
                ..SimSettings::calm()
            },
            2.0,
            hover,
        ),
        (
            "full, resting on the ground (contact every step)",
            SimSettings {
                wind: gusty,
                ..SimSettings::calm()
            },
            aps_sim::vehicle::AIRFRAME_RADIUS,
            hover * 0.5,
        ),
    ] {
        let fresh = || QuadSim::new(&v, settings, &rest_state([0.0, 0.0, start])).unwrap();
        let mut sim = fresh();
        g.bench_function(format!("1000 steps, {name}"), |b| {
            b.iter_custom(|iters| {
                let mut total = std::time::Duration::ZERO;
                for _ in 0..iters {
                    // Back to the start (untimed) once the open-loop vehicle has drifted 0.5 m.
                    if (sim.state()[2] - start).abs() > 0.5 {
                        sim = fresh();
                        sim.step(&command).unwrap();
                    }
                    let t = std::time::Instant::now();
                    for _ in 0..1000 {
                        sim.step(black_box(&command)).unwrap();
                    }
                    total += t.elapsed();
                }
                total
            })
        });
    }
    g.finish();
}

fn default_mission(c: &mut Criterion) {
    use aps_core::clock::MonotonicClock;
    use aps_core::flowers::{FieldBounds, FlowerMap};
    use aps_sim::mission::{MissionSettings, NoObserver, fly_mission};
    let field = FieldBounds::new(100.0, 10.0);
    let map = FlowerMap::uniform(100, field, 0.2, 0).unwrap();
    let mut s = MissionSettings {
        field: Some(field),
        ..MissionSettings::default()
    };
    s.sim.wind = WindSettings {
        steady: Vector3::new(0.0, 1.0, 0.0),
        gust_std: 0.3,
        ..WindSettings::calm()
    };
    let v = VehicleParams::paper();
    let clock = MonotonicClock::new();
    // One run for the figures the benchmark cannot show.
    let sum = fly_mission(&v, &map, &s, &clock, None, &mut NoObserver).unwrap();
    eprintln!(
        "default mission: {} of {} pollinated, {:.1} s simulated, {} physics steps, wall {:.2} s, {:.0}x real time",
        sum.pollinated,
        sum.flowers_in_field,
        sum.mission_time,
        sum.physics_steps,
        sum.wall_seconds,
        sum.real_time_factor
    );
    let mut g = c.benchmark_group("mission");
    g.sample_size(10);
    g.bench_function("default mission end to end", |b| {
        b.iter(|| fly_mission(&v, black_box(&map), &s, &clock, None, &mut NoObserver).unwrap())
    });
    g.finish();
}

criterion_group!(benches, physics_steps, default_mission);
criterion_main!(benches);
