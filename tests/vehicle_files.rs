//! The vehicle files the repository ships (`data/vehicles/`) through the library API.

use aps::core::model::QuadModel;
use aps::core::vehicle::VehicleParams;

use crate::harness::repo_data;

fn load(name: &str) -> (VehicleParams, Vec<String>) {
    VehicleParams::load(repo_data(name).to_str().unwrap()).unwrap()
}

/// Asserts that two vehicles agree in every parameter (names aside).
fn assert_same_vehicle(a: &VehicleParams, b: &VehicleParams, what: &str) {
    assert!((a.mass - b.mass).abs() < 1e-15, "{what}: mass");
    assert!(
        (a.inertia - b.inertia).abs().max() < 1e-15,
        "{what}: inertia"
    );
    assert!((a.arm_length - b.arm_length).abs() < 1e-12, "{what}: arm");
    assert!((a.f_max - b.f_max).abs() < 1e-12, "{what}: f_max");
    assert!((a.kappa - b.kappa).abs() < 1e-12, "{what}: kappa");
    assert!(
        (a.motor_time_constant - b.motor_time_constant).abs() < 1e-15,
        "{what}: motor lag"
    );
    assert!(
        (a.drag_linear - b.drag_linear).norm() < 1e-15,
        "{what}: drag"
    );
    assert!(
        (a.drag_quadratic - b.drag_quadratic).norm() < 1e-15,
        "{what}: drag²"
    );
    for (k, (ra, rb)) in a.rotors.iter().zip(b.rotors.iter()).enumerate() {
        assert!(
            (ra.position - rb.position).norm() < 1e-15,
            "{what}: rotor {k}"
        );
        assert_eq!(ra.spin, rb.spin, "{what}: rotor {k} spin");
    }
}

#[test]
fn shipped_vehicle_files_are_the_presets() {
    for (file, preset) in [
        ("vehicles/paper.toml", VehicleParams::paper()),
        ("vehicles/crazyflie.toml", VehicleParams::crazyflie()),
    ] {
        let (v, notes) = load(file);
        assert_same_vehicle(&v, &preset, file);
        assert_eq!(v.name, preset.name, "{file}");
        assert!(notes.is_empty(), "{file} leaves nothing assumed: {notes:?}");
    }
}

#[test]
fn crazyflie_urdf_alone_reads_its_properties_and_says_what_it_assumed() {
    let (urdf, notes) = load("vehicles/crazyflie.urdf");
    let preset = VehicleParams::crazyflie();
    assert!((urdf.mass - preset.mass).abs() < 1e-15);
    assert!((urdf.inertia - preset.inertia).abs().max() < 1e-15);
    // From <properties thrust2weight km kf arm>.
    assert!((urdf.f_max - preset.f_max).abs() < 1e-12);
    assert!((urdf.kappa - preset.kappa).abs() < 1e-12);
    assert!((urdf.arm_length - 0.0397).abs() < 1e-12);
    for (a, b) in urdf.rotors.iter().zip(preset.rotors.iter()) {
        assert!((a.position - b.position).norm() < 1e-15);
        assert_eq!(a.spin, b.spin);
    }
    // The URDF cannot hold the motor lag: assumed, and said so.
    assert!(
        notes.iter().any(|n| n.contains("motor time constant")),
        "{notes:?}"
    );
    assert!(
        !notes
            .iter()
            .any(|n| n.contains("F_max") || n.contains("kappa"))
    );
    // The X layout's mixer gives equal hover thrusts, and hover is an equilibrium of its model.
    let d = urdf.derived().unwrap();
    for f in d.hover_thrust_per_motor {
        assert!((f - urdf.mass * 9.81 / 4.0).abs() < 1e-12);
    }
    let m = QuadModel::from_vehicle(&urdf);
    assert!(m.derivative(&Default::default(), &m.hover_control()).norm() < 1e-12);
}
