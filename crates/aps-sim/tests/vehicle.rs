//! The rapier vehicle against the aps-core model and physics it must show.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use nalgebra::{Vector3, Vector4};

use aps_control::qfcp::{QfcpSettings, QfcpStatus, rest_state, solve};
use aps_core::model::{ATT, QuadModel, State};
use aps_core::vehicle::VehicleParams;
use aps_sim::vehicle::{Crash, QuadSim, SimSettings};
use aps_sim::wind::WindSettings;

fn hover_forces(v: &VehicleParams) -> Vector4<f64> {
    let m = v.validate().unwrap();
    m.forces_from_controls(&QuadModel::from_vehicle(v).hover_control())
}

#[test]
fn hover_holds_position_for_sixty_seconds() {
    for v in [VehicleParams::paper(), VehicleParams::crazyflie()] {
        let settings = SimSettings::calm(); // lag and drag on, no wind
        let mut sim = QuadSim::new(&v, settings, &rest_state([1.0, 2.0, 1.5])).unwrap();
        let f = hover_forces(&v);
        for _ in 0..60_000 {
            sim.step(&f).unwrap();
        }
        let x = sim.state();
        let drift = (x.fixed_rows::<3>(0) - Vector3::new(1.0, 2.0, 1.5)).norm();
        assert!((sim.time() - 60.0).abs() < 1e-6);
        assert!(drift < 1e-6, "{}: drifted {drift} m in 60 s", v.name);
        assert!(sim.crash().is_none());
    }
}

#[test]
fn simulator_agrees_with_the_rk4_model_on_the_reference_hop() {
    let v = VehicleParams::paper();
    let model = QuadModel::from_vehicle(&v);
    // Motor-realisable bounds: with the paper's bounds some motor forces go negative and the
    // simulator (rightly) saturates them.
    // No motor floor: the reference hop as the paper plans it (the floor changes the plan, not
    // what this test checks).
    let s = QfcpSettings {
        nodes: 41,
        bounds: aps_control::qfcp::Bounds::Motor,
        motor_floor: 0.0,
        ..QfcpSettings::paper()
    };
    let sol = solve(
        &v,
        &rest_state([0.3, 0.4, 1.5]),
        &rest_state([0.0, 0.0, 1.0]),
        &s,
    )
    .unwrap();
    assert_eq!(sol.status, QfcpStatus::Solved);
    let traj = sol.trajectory.unwrap();
    let mixer = v.validate().unwrap();
    let mut sim = QuadSim::new(&v, SimSettings::ideal(), &traj.states()[0]).unwrap();
    let (t, u) = (traj.times(), traj.controls());
    let dt = sim.dt();
    let mut x_model: State = traj.states()[0];
    let mut worst: f64 = 0.0;
    for k in 0..traj.len() - 1 {
        let steps = ((t[k + 1] - t[k]) / dt).round() as usize;
        for s in 0..steps {
            // First-order hold of the controls, sampled mid-step.
            let a = (s as f64 + 0.5) / steps as f64;
            let uk = u[k] + (u[k + 1] - u[k]) * a;
            sim.step(&mixer.forces_from_controls(&uk)).unwrap();
        }
        x_model = model.integrate_interval(
            &x_model,
            &u[k],
            &u[k + 1],
            t[k + 1] - t[k],
            40,
            &Vector3::zeros(),
        );
        let d = (sim.state().fixed_rows::<3>(0) - x_model.fixed_rows::<3>(0)).norm();
        worst = worst.max(d);
    }
    // The paper's rotational model drops the gyroscopic term and equates Euler-angle rates with
    // body rates; at the hop's small angles the two agree to 0.39 mm (measured 2026-12-19;
    // the README states it with this test's bound, 0.5 mm: the bound was 5 mm before issue 24).
    eprintln!("simulator vs RK4 model: largest position difference {worst:.3e} m");
    assert!(worst < 5e-4, "simulator and RK4 model differ by {worst} m");
}

#[test]
fn a_spinning_body_precesses_gyroscopic_term_applied() {
    let v = VehicleParams::paper();
    let mut x0 = rest_state([0.0, 0.0, 10.0]);
    // Body rates p = 1, r = 10 rad/s (Euler rates at zero attitude are body rates).
    x0[9] = 1.0;
    x0[11] = 10.0;
    let mut sim = QuadSim::new(&v, SimSettings::ideal(), &x0).unwrap();
    let f = hover_forces(&v);
    for _ in 0..10 {
        sim.step(&f).unwrap();
    }
    let w = sim.body_rate();
    let (ix, iy, iz) = (0.0142, 0.0142, 0.0071);
    // Euler's equations with no torque: Iy q̇ = (Iz − Ix) p r.
    let expected = (iz - ix) * 1.0 * 10.0 / iy * 0.01;
    assert!(
        (w.y - expected).abs() < 0.1 * expected.abs(),
        "q = {} after 10 ms, expected {expected}",
        w.y
    );
}

#[test]
fn steady_wind_pushes_a_hovering_drone_downwind() {
    let v = VehicleParams::paper();
    let settings = SimSettings {
        wind: WindSettings {
            steady: Vector3::new(0.0, 3.0, 0.0),
            ..WindSettings::calm()
        },
        ..SimSettings::calm()
    };
    let mut sim = QuadSim::new(&v, settings, &rest_state([0.0, 0.0, 2.0])).unwrap();
    let f = hover_forces(&v);
    for _ in 0..2000 {
        sim.step(&f).unwrap();
    }
    let x = sim.state();
    // Drag 0.1 N·s/m × 3 m/s on 0.56 kg: about 0.54 m/s², so y ≈ ½·0.54·2² ≈ 1.07 m (less as it speeds up).
    assert!(x[1] > 0.8 && x[1] < 1.1, "y = {}", x[1]);
    assert!(x[0].abs() < 1e-9);
}

#[test]
fn motors_off_is_a_ground_impact() {
    let v = VehicleParams::paper();
    let mut sim = QuadSim::new(&v, SimSettings::calm(), &rest_state([0.0, 0.0, 2.0])).unwrap();
    for _ in 0..2000 {
        sim.step(&Vector4::zeros()).unwrap();
    }
    match sim.crash() {
        Some(Crash::GroundImpact(speed)) => assert!(speed > 5.0, "{speed}"),
        other => panic!("expected a ground impact, got {other:?}"),
    }
    assert!(sim.state()[2] > -0.1, "the ground holds the airframe");
}

#[test]
fn contact_far_from_the_ground_is_skipped_but_never_missed() {
    // The airframe's collider is enabled only near the ground: a fall from 20 m (about 20 m/s
    // at impact, 2 cm per step) must still meet the ground, rest on it at the ball's radius,
    // and take off again under thrust, with the same flight as a world without a ground while
    // far above it.
    use aps_sim::vehicle::AIRFRAME_RADIUS;
    let v = VehicleParams::paper();
    let hover = hover_forces(&v);
    let start = rest_state([0.0, 0.0, 20.0]);
    let mut sim = QuadSim::new(&v, SimSettings::calm(), &start).unwrap();
    let mut free = QuadSim::new(
        &v,
        SimSettings {
            ground: false,
            ..SimSettings::calm()
        },
        &start,
    )
    .unwrap();
    let mut lowest = f64::INFINITY;
    for step in 0..4000 {
        sim.step(&Vector4::zeros()).unwrap();
        free.step(&Vector4::zeros()).unwrap();
        lowest = lowest.min(sim.state()[2]);
        if free.state()[2] > 1.0 {
            assert_eq!(
                sim.state(),
                free.state(),
                "step {step}: flight far above the ground"
            );
        }
    }
    assert!(matches!(sim.crash(), Some(Crash::GroundImpact(s)) if s > 15.0));
    assert!(
        lowest > 0.0,
        "the airframe went through the ground: z = {lowest}"
    );
    let z = sim.state()[2];
    assert!((z - AIRFRAME_RADIUS).abs() < 0.01, "rests at {z}");
    for _ in 0..1000 {
        sim.step(&(hover * 1.5)).unwrap();
    }
    assert!(sim.state()[2] > 1.0, "took off to {}", sim.state()[2]);
}

#[test]
fn saturation_and_lag_shape_the_motor_forces() {
    let v = VehicleParams::paper();
    let mut sim = QuadSim::new(&v, SimSettings::calm(), &rest_state([0.0, 0.0, 5.0])).unwrap();
    let cmd = Vector4::new(50.0, -3.0, 0.0, 5.0);
    sim.step(&cmd).unwrap();
    let f = sim.motor_forces();
    // One 1 ms step of a 20 ms lag moves about 5% of the way.
    assert!(
        f[0] > 1.3734 && f[0] < 1.3734 + 0.06 * (10.0 - 1.3734),
        "{f}"
    );
    for _ in 0..500 {
        sim.step(&cmd).unwrap();
    }
    let f = sim.motor_forces();
    assert!(
        (f[0] - 10.0).abs() < 1e-6 && f[1].abs() < 1e-6 && f[2].abs() < 1e-6,
        "saturated to [0, F_max]: {f}"
    );
}

#[test]
fn gusty_wind_is_deterministic_from_its_seed() {
    let v = VehicleParams::paper();
    let run = |seed| {
        let settings = SimSettings {
            wind: WindSettings {
                steady: Vector3::new(1.0, 0.0, 0.0),
                gust_std: 0.8,
                seed,
                ..WindSettings::calm()
            },
            ..SimSettings::calm()
        };
        let mut sim = QuadSim::new(&v, settings, &rest_state([0.0, 0.0, 3.0])).unwrap();
        let f = hover_forces(&v);
        for _ in 0..3000 {
            sim.step(&f).unwrap();
        }
        sim.state()
    };
    let (a, b, c) = (run(3), run(3), run(4));
    assert!(
        a.iter()
            .zip(b.iter())
            .all(|(p, q)| p.to_bits() == q.to_bits()),
        "same seed, same flight, bit for bit"
    );
    assert_ne!(a, c);
    assert!(a[ATT].is_finite());
}

#[test]
fn bad_settings_are_rejected() {
    let v = VehicleParams::paper();
    let bad = SimSettings {
        physics_dt: 0.0,
        ..SimSettings::calm()
    };
    assert!(QuadSim::new(&v, bad, &rest_state([0.0; 3])).is_err());
    let bad = SimSettings {
        wind: WindSettings {
            gust_std: -1.0,
            ..WindSettings::calm()
        },
        ..SimSettings::calm()
    };
    assert!(QuadSim::new(&v, bad, &rest_state([0.0; 3])).is_err());
    let mut nan = rest_state([0.0; 3]);
    nan[0] = f64::NAN;
    assert!(QuadSim::new(&v, SimSettings::calm(), &nan).is_err());
}

#[test]
fn r9_non_finite_motor_commands_are_rejected_not_zeroed() {
    let v = VehicleParams::paper();
    let mut sim = QuadSim::new(&v, SimSettings::calm(), &rest_state([0.0, 0.0, 5.0])).unwrap();
    let before = (sim.state(), sim.time(), sim.motor_forces());
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let e = sim.step(&Vector4::new(1.0, 1.0, bad, 1.0)).unwrap_err();
        assert!(
            matches!(e, aps_sim::SimError::NonFiniteCommand { motor: 2, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("motor command 2"), "{e}");
    }
    // No step was taken.
    assert_eq!((sim.state(), sim.time(), sim.motor_forces()), before);
}

/// Several vehicles in one scene: apart they fly as alone; meeting, they collide.
mod airspace {
    use super::*;
    use aps_sim::airspace::{Airspace, airframe_radius};

    fn gusty() -> SimSettings {
        SimSettings {
            wind: WindSettings {
                steady: Vector3::new(1.0, 0.5, 0.0),
                gust_std: 0.5,
                seed: 7,
                ..WindSettings::calm()
            },
            ..SimSettings::calm()
        }
    }

    #[test]
    fn vehicles_apart_fly_exactly_as_each_would_alone() {
        let v = VehicleParams::paper();
        let starts = [
            [0.0, 0.0, 2.0],
            [10.0, 0.0, 2.0],
            [0.0, 10.0, 3.0],
            [5.0, 5.0, 4.0],
        ];
        let f = hover_forces(&v);
        // Each vehicle gets its own commands: hover plus a small, different imbalance.
        let command = |i: usize, k: usize| {
            let s = (k as f64 * 0.01 + i as f64).sin() * 0.05;
            f + Vector4::new(s, -s, 0.5 * s, 0.0)
        };
        let mut air = Airspace::new(gusty()).unwrap();
        for s in starts {
            air.add(&v, &rest_state(s)).unwrap();
        }
        let mut alone: Vec<QuadSim> = starts
            .iter()
            .map(|s| QuadSim::new(&v, gusty(), &rest_state(*s)).unwrap())
            .collect();
        let mut commands = vec![Vector4::zeros(); starts.len()];
        for k in 0..2000 {
            for (i, c) in commands.iter_mut().enumerate() {
                *c = command(i, k);
            }
            air.step(&commands).unwrap();
            for (i, sim) in alone.iter_mut().enumerate() {
                sim.step(&commands[i]).unwrap();
            }
        }
        for (i, sim) in alone.iter().enumerate() {
            assert_eq!(air.state(i), sim.state(), "vehicle {i}");
            assert_eq!(air.motor_forces(i), sim.motor_forces(), "vehicle {i}");
        }
        assert_eq!(air.collisions(), 0);
        assert_eq!(air.wind(), alone[0].wind());
    }

    #[test]
    fn airframes_that_meet_collide_and_do_not_pass_through() {
        let v = VehicleParams::paper();
        let r = airframe_radius(&v);
        assert!(
            (r - 0.3).abs() < 1e-12,
            "the paper's 0.2 m arms reach 0.3 m: {r}"
        );
        let f = hover_forces(&v);
        let mut air = Airspace::new(SimSettings::calm()).unwrap();
        // Two vehicles 2 m apart at the same height, flying at each other at 2 m/s each.
        for (x, vx) in [(-1.0, 2.0), (1.0, -2.0)] {
            let mut s = rest_state([x, 0.0, 3.0]);
            s[aps_core::model::VEL] = vx;
            air.add(&v, &s).unwrap();
        }
        let mut closest = f64::INFINITY;
        for _ in 0..1500 {
            air.step(&[f, f]).unwrap();
            let d = (air.position(0) - air.position(1)).norm();
            closest = closest.min(d);
        }
        assert_eq!(air.collisions(), 1, "one meeting");
        // Rigid hulls: they stop at each other's surface (rapier's default restitution is 0:
        // an inelastic meeting), no penetration.
        assert!(closest > 2.0 * r - 1e-3, "closest {closest} m");
        assert!(
            air.position(0).x < air.position(1).x,
            "they passed through each other"
        );
        let closing = air.state(0)[aps_core::model::VEL] - air.state(1)[aps_core::model::VEL];
        assert!(closing < 1e-6, "still closing at {closing} m/s");
    }

    #[test]
    fn vehicles_that_pass_close_but_apart_do_not_collide() {
        let v = VehicleParams::paper();
        let r = airframe_radius(&v);
        let f = hover_forces(&v);
        let mut air = Airspace::new(SimSettings::calm()).unwrap();
        // Crossing with 5 cm to spare between the hulls.
        for (x, y, vx) in [(-1.0, 0.0, 2.0), (1.0, 2.0 * r + 0.05, -2.0)] {
            let mut s = rest_state([x, y, 3.0]);
            s[aps_core::model::VEL] = vx;
            air.add(&v, &s).unwrap();
        }
        for _ in 0..1000 {
            air.step(&[f, f]).unwrap();
        }
        assert_eq!(air.collisions(), 0);
        assert!(
            air.position(0).x > 0.5 && air.position(1).x < -0.5,
            "they flew on"
        );
        // They never touched: each kept its course.
        assert!((air.state(0)[1]).abs() < 1e-9);
    }

    #[test]
    fn bad_steps_are_refused_and_name_the_vehicle() {
        let v = VehicleParams::paper();
        let f = hover_forces(&v);
        let mut air = Airspace::new(SimSettings::calm()).unwrap();
        for x in [0.0, 5.0, 10.0] {
            air.add(&v, &rest_state([x, 0.0, 2.0])).unwrap();
        }
        let e = air.step(&[f, f]).unwrap_err();
        assert!(
            e.to_string().contains("2 motor commands for 3 vehicle(s)"),
            "{e}"
        );
        let e = air
            .step(&[f, f, Vector4::new(1.0, f64::NAN, 1.0, 1.0)])
            .unwrap_err();
        assert!(
            matches!(
                e,
                aps_sim::SimError::NonFiniteCommand {
                    vehicle: 2,
                    motor: 1,
                    ..
                }
            ),
            "{e}"
        );
        assert_eq!(air.steps(), 0, "no step was taken");
        assert!(air.displace(3, &Vector3::x()).is_err());
        assert_eq!(air.state(7), State::zeros());
    }
}
