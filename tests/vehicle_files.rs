//! The shared real-world URDF through the library API.

use aps::core::model::QuadModel;
use aps::core::vehicle::VehicleParams;

use crate::harness::shared_data;

#[test]
fn crazyflie_urdf_agrees_with_the_crazyflie_preset() {
    let (urdf, _notes) = VehicleParams::load(shared_data("cf2x.urdf").to_str().unwrap()).unwrap();
    let preset = VehicleParams::crazyflie();
    assert!((urdf.mass - preset.mass).abs() < 1e-15);
    assert!((urdf.inertia - preset.inertia).abs().max() < 1e-15);
    assert!((urdf.f_max - preset.f_max).abs() < 1e-12);
    assert!((urdf.kappa - preset.kappa).abs() < 1e-12);
    assert!((urdf.arm_length - 0.0397).abs() < 1e-12);
    for (a, b) in urdf.rotors.iter().zip(preset.rotors.iter()) {
        assert!((a.position - b.position).norm() < 1e-15);
        assert_eq!(a.spin, b.spin);
    }
    // The X layout's mixer gives equal hover thrusts, and hover is an equilibrium of its model.
    let d = urdf.derived().unwrap();
    for f in d.hover_thrust_per_motor {
        assert!((f - urdf.mass * 9.81 / 4.0).abs() < 1e-12);
    }
    let m = QuadModel::from_vehicle(&urdf);
    assert!(m.derivative(&Default::default(), &m.hover_control()).norm() < 1e-12);
}
