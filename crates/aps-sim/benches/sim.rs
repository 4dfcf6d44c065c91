//! Simulator benchmarks: physics steps per second for one vehicle, and the default mission end
//! to end (100 flowers in the 100 m × 10 m row, discovered in flight, 1 m/s wind with gusts; the
//! same as `cargo run --release` without the log files); the Gymnasium core's step against the
//! world's own; vehicle-steps per second of N vehicles in one airspace; a fleet's mission's wall
//! time per simulated second for K drones. `cargo bench --workspace --bench sim`.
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

/// One control period (5 ms) of the Gymnasium core ([`aps_sim::env::Env::step`], motors mode:
/// the one mission step with the agent answering, the referee crediting holds, the camera's
/// memory) against the world's own step of the same mission ([`aps_sim::world::World::step`]):
/// what an RL step costs over the physics, in still air. Each sample starts from a fresh
/// environment lifted for 200 periods (1 s) outside the timing, then hovers 200 periods.
fn env_steps(c: &mut Criterion) {
    use aps_core::clock::MonotonicClock;
    use aps_core::flowers::{FieldBounds, FlowerMap};
    use aps_sim::env::{ActionMode, Env, EnvSettings};
    use aps_sim::mission::MissionSettings;
    let field = FieldBounds::new(10.0, 10.0);
    let map = FlowerMap::uniform(5, field, 0.2, 0).unwrap();
    // Still air, as crates/aps-py/bench/gym_steps.py flies it (its worlds hover in place).
    let mut s = MissionSettings {
        field: Some(field),
        ..MissionSettings::default()
    };
    s.sim.wind = WindSettings::calm();
    let v = VehicleParams::paper();
    let hover = v
        .validate()
        .unwrap()
        .forces_from_controls(&QuadModel::from_vehicle(&v).hover_control());
    let motors = EnvSettings {
        action: ActionMode::Motors,
        ..EnvSettings::default()
    };
    let clock = MonotonicClock::new();
    let fresh = || {
        let mut e = Env::new(&v, &map, &s, motors).unwrap();
        // Off the ground, where an agent's steps are.
        for _ in 0..200 {
            e.step(&[2.0; 4], &clock).unwrap();
        }
        e
    };
    let mut g = c.benchmark_group("env");
    g.throughput(Throughput::Elements(200));
    g.bench_function("200 periods, env core (motors)", |b| {
        b.iter_batched_ref(
            fresh,
            |e| {
                for _ in 0..200 {
                    black_box(e.step(black_box(hover.as_slice()), &clock).unwrap());
                }
            },
            criterion::BatchSize::SmallInput,
        )
    });
    // The same world (the camera on, as the env has it), stepped by the same forces.
    let vehicle = aps_core::vehicle::Vehicle::new(v.clone()).unwrap();
    let mut seen = s.clone();
    seen.autopilot.perception = true.into();
    let period = s.autopilot.pilot.tracker.period();
    let lift = nalgebra::Vector4::repeat(2.0);
    g.bench_function("200 periods, world step alone", |b| {
        b.iter_batched_ref(
            || {
                let (mut w, _, _) =
                    aps_sim::mission::world_of(&vehicle, &map, &seen, period).unwrap();
                for _ in 0..200 {
                    w.step(std::slice::from_ref(&lift)).unwrap();
                }
                w
            },
            |w| {
                for _ in 0..200 {
                    w.step(black_box(std::slice::from_ref(&hover))).unwrap();
                }
            },
            criterion::BatchSize::SmallInput,
        )
    });
    g.finish();
}

/// Vehicle-steps per second for N vehicles in free flight in one airspace (lag, drag, gusts, a
/// ground far below, 5 m apart: no collider is enabled), against the same vehicles each in a
/// scene of its own (`QuadSim`).
fn airspace_steps(c: &mut Criterion) {
    use aps_sim::airspace::Airspace;
    let v = VehicleParams::paper();
    let hover = v
        .validate()
        .unwrap()
        .forces_from_controls(&QuadModel::from_vehicle(&v).hover_control());
    let settings = SimSettings {
        wind: WindSettings {
            steady: Vector3::new(1.0, 0.5, 0.0),
            gust_std: 0.5,
            ..WindSettings::calm()
        },
        ..SimSettings::calm()
    };
    let starts = |n: usize| -> Vec<[f64; 3]> {
        (0..n)
            .map(|i| [5.0 * (i % 8) as f64, 5.0 * (i / 8) as f64, 10.0])
            .collect()
    };
    let mut g = c.benchmark_group("airspace");
    for n in [1usize, 2, 4, 8, 32] {
        g.throughput(Throughput::Elements(1000 * n as u64));
        let fresh = || {
            let mut air = Airspace::new(settings).unwrap();
            for s in starts(n) {
                air.add(&v, &rest_state(s)).unwrap();
            }
            air
        };
        let commands = vec![hover; n];
        g.bench_function(format!("1000 steps, {n} vehicles, one scene"), |b| {
            b.iter_batched_ref(
                fresh,
                |air| {
                    for _ in 0..1000 {
                        air.step(black_box(&commands)).unwrap();
                    }
                },
                criterion::BatchSize::LargeInput,
            )
        });
        if n == 8 {
            let apart = || -> Vec<QuadSim> {
                starts(n)
                    .into_iter()
                    .map(|s| QuadSim::new(&v, settings, &rest_state(s)).unwrap())
                    .collect()
            };
            g.bench_function(format!("1000 steps, {n} vehicles, a scene each"), |b| {
                b.iter_batched_ref(
                    apart,
                    |sims| {
                        for _ in 0..1000 {
                            for sim in sims.iter_mut() {
                                sim.step(black_box(&hover)).unwrap();
                            }
                        }
                    },
                    criterion::BatchSize::LargeInput,
                )
            });
        }
    }
    g.finish();
}

/// A fleet's mission, wall time per 10 simulated seconds for K = 1, 2, 4, 8 drones (each its
/// 10 m strip of a 10K m × 10 m field with 5 known flowers, 1 m/s wind): the first 10 s after
/// take-off (2 000 steps of every autopilot, its MPC solves and the shared world), from a fresh
/// mission each sample (outside the timing).
fn fleet_steps(c: &mut Criterion) {
    use aps_core::clock::MonotonicClock;
    use aps_core::flowers::{FieldBounds, FlowerMap};
    use aps_sim::fleet::{FleetMission, FleetSettings};
    use aps_sim::mission::{MissionSettings, NoObserver};
    let v = VehicleParams::paper();
    let clock = MonotonicClock::new();
    let mut g = c.benchmark_group("fleet");
    g.sample_size(10);
    for k in [1usize, 2, 4, 8] {
        // Five flowers every 10 m, evenly: strips of 10 m, as wide as the separation rule
        // wants (a uniform draw could cut a strip narrower, and the fleet would be refused).
        let field = FieldBounds::new(10.0 * k as f64, 10.0);
        let at: Vec<_> = (0..5 * k)
            .map(|j| nalgebra::Point3::new(1.0 + 2.0 * j as f64, 2.0 + 2.0 * (j % 4) as f64, 0.2))
            .collect();
        let map = FlowerMap::from_positions(&at).unwrap();
        let mut s = MissionSettings {
            field: Some(field),
            ..MissionSettings::default()
        };
        s.autopilot.perception = false.into();
        let fleet = FleetSettings {
            drones: k,
            ..FleetSettings::default()
        };
        g.throughput(Throughput::Elements(2000 * k as u64));
        g.bench_function(format!("10 s simulated, {k} drones"), |b| {
            b.iter_batched_ref(
                || {
                    let mut m = FleetMission::new(&v, &map, &s, &fleet).unwrap();
                    m.start(&mut NoObserver).unwrap();
                    m
                },
                |m| {
                    for _ in 0..2000 {
                        black_box(m.step(&clock, false, &mut NoObserver).unwrap());
                    }
                },
                criterion::BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    physics_steps,
    default_mission,
    env_steps,
    airspace_steps,
    fleet_steps
);
criterion_main!(benches);
