#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nalgebra::{SMatrix, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::vehicle::VehicleParams;

/// The central-difference Jacobian of `f` at `v`, with step `h`.
fn central_difference<const N: usize>(
    v: &SMatrix<f64, N, 1>,
    h: f64,
    f: impl Fn(&SMatrix<f64, N, 1>) -> State,
) -> SMatrix<f64, 12, N> {
    let mut jacobian = SMatrix::<f64, 12, N>::zeros();
    for j in 0..N {
        let (mut plus, mut minus) = (*v, *v);
        plus[j] += h;
        minus[j] -= h;
        jacobian.set_column(j, &((f(&plus) - f(&minus)) / (2.0 * h)));
    }
    jacobian
}

fn model() -> QuadModel {
    QuadModel::from_vehicle(&VehicleParams::paper())
}

fn random_state(rng: &mut ChaCha8Rng) -> State {
    let mut x = State::zeros();
    for i in 0..12 {
        x[i] = rng.random_range(-1.0..1.0);
    }
    // Angles anywhere in ±π.
    for i in ATT..ATT + 3 {
        x[i] = rng.random_range(-3.1..3.1);
    }
    x
}

fn random_control(rng: &mut ChaCha8Rng) -> Control {
    Control::new(
        rng.random_range(0.0..40.0),
        rng.random_range(-20.0..20.0),
        rng.random_range(-20.0..20.0),
        rng.random_range(-20.0..20.0),
    )
}

#[test]
fn hover_is_an_equilibrium() {
    let m = model();
    let xd = m.derivative(&State::zeros(), &m.hover_control());
    assert!(xd.norm() < 1e-12, "{xd}");
    // Also at any position and yaw.
    let mut x = State::zeros();
    x[0] = 3.0;
    x[2] = 1.5;
    x[ATT + 2] = 0.7;
    assert!(m.derivative(&x, &m.hover_control()).norm() < 1e-12);
    assert!((m.hover_control()[0] - 0.56 * 9.81).abs() < 1e-12);
}

#[test]
fn split_form_equals_full_dynamics() {
    let m = model();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (a, b, g) = (m.A(), m.B_L(), m.g_star());
    for _ in 0..100 {
        let x = random_state(&mut rng);
        let u = random_control(&mut rng);
        let split = a * x + g + b * u + m.f_NL(&x, &u);
        assert!((split - m.derivative(&x, &u)).norm() < 1e-12);
    }
}

#[test]
fn jacobians_match_finite_differences() {
    let m = model();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let h = 1e-6;
    for _ in 0..200 {
        let x = random_state(&mut rng);
        let u = random_control(&mut rng);
        let jx = m.df_NL_dX(&x, &u);
        let ju = m.df_NL_dU(&x);
        let fd_x = central_difference(&x, h, |x| m.f_NL(x, &u));
        let fd_u = central_difference(&u, h, |u| m.f_NL(&x, u));
        let scale = 1.0 + u[0] / m.mass;
        assert!(
            (jx - fd_x).abs().max() < 1e-6 * scale,
            "dX: {}",
            (jx - fd_x).abs().max()
        );
        assert!(
            (ju - fd_u).abs().max() < 1e-7,
            "dU: {}",
            (ju - fd_u).abs().max()
        );
    }
}

#[test]
fn thrust_direction_is_a_unit_vector_and_level_is_up() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..100 {
        let d = thrust_direction(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
        );
        assert!((d.norm() - 1.0).abs() < 1e-12);
    }
    assert_eq!(thrust_direction(0.0, 0.0, 0.0), Vector3::new(0.0, 0.0, 1.0));
    // Positive pitch tilts thrust toward +x, positive roll toward −y (at zero yaw).
    assert!(thrust_direction(0.0, 0.1, 0.0).x > 0.0);
    assert!(thrust_direction(0.1, 0.0, 0.0).y < 0.0);
}

/// A smooth, nonlinear manoeuvre over 1 s integrated in `n` RK4 steps.
fn manoeuvre(n: usize) -> State {
    let u0 = Control::new(7.0, 0.02, -0.015, 0.01);
    let u1 = Control::new(4.0, -0.03, 0.02, -0.01);
    let mut x0 = State::zeros();
    x0[2] = 1.0;
    x0[ATT] = 0.2;
    model().integrate_interval(&x0, &u0, &u1, 1.0, n, &Vector3::new(0.1, -0.2, 0.0))
}

/// Error of [`manoeuvre`] in `n` steps against `reference`.
fn rk4_error(n: usize, reference: &State) -> f64 {
    (manoeuvre(n) - reference).norm()
}

#[test]
fn rk4_converges_at_fourth_order() {
    let reference = manoeuvre(4096);
    let e: Vec<f64> = [8, 16, 32, 64]
        .iter()
        .map(|&n| rk4_error(n, &reference))
        .collect();
    for w in e.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (3.7..4.4).contains(&order),
            "observed order {order} from errors {e:?}"
        );
    }
}

#[test]
fn resimulating_an_exact_trajectory_reports_zero_error() {
    let m = model();
    // A hover trajectory: the re-simulation must stay put exactly.
    let n = 11;
    let mut x = State::zeros();
    x[2] = 2.0;
    let traj = Trajectory::new(
        (0..n).map(|k| k as f64 * 0.2).collect(),
        vec![x; n],
        vec![m.hover_control(); n],
    )
    .unwrap();
    let r = m.resimulate(&traj, 10);
    assert!(r.final_position_error < 1e-12 && r.max_position_deviation < 1e-12);
    assert!((traj.thrust_energy() - (0.56f64 * 9.81).powi(2) * 2.0).abs() < 1e-9);

    // A trajectory whose states disagree with its controls is caught.
    let mut falling = vec![x; n];
    for (k, s) in falling.iter_mut().enumerate() {
        s[2] = 2.0 - 0.01 * k as f64;
    }
    let bad = Trajectory::new(traj.times().to_vec(), falling, vec![m.hover_control(); n]).unwrap();
    let r = m.resimulate(&bad, 10);
    assert!((r.final_position_error - 0.1).abs() < 1e-9);
}

#[test]
fn r9_thrust_direction_is_the_z_y_x_rotation_of_body_z() {
    use nalgebra::Rotation3;
    for (phi, theta, psi) in [(0.3, -0.2, 1.1), (-0.7, 0.4, -2.5), (0.05, 0.9, 3.0)] {
        // nalgebra's from_euler_angles(roll, pitch, yaw) is Rz(yaw)·Ry(pitch)·Rx(roll).
        let r = Rotation3::from_euler_angles(phi, theta, psi);
        let zyx = Rotation3::from_axis_angle(&Vector3::z_axis(), psi)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), theta)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), phi);
        assert!((r.matrix() - zyx.matrix()).norm() < 1e-12);
        let d = thrust_direction(phi, theta, psi);
        assert!((d - zyx * Vector3::z()).norm() < 1e-12);
        // Z-X-Y (Rz·Rx·Ry) gives another direction: the comment must not claim it.
        let zxy = Rotation3::from_axis_angle(&Vector3::z_axis(), psi)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), phi)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), theta);
        assert!((d - zxy * Vector3::z()).norm() > 1e-3);
    }
}
