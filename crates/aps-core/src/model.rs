//! The quadrotor model of the paper (formulation §3.1).
//!
//! State X = [x, y, z, φ, θ, ψ, ẋ, ẏ, ż, φ̇, θ̇, ψ̇], control U = [u1, u2, u3, u4]:
//!
//! - ẍ = (u1/m)(sin ψ sin φ + cos ψ sin θ cos φ)
//! - ÿ = (u1/m)(−cos ψ sin φ + sin ψ sin θ cos φ)
//! - z̈ = (u1/m) cos θ cos φ − g
//! - φ̈ = l·u2/Ix, θ̈ = l·u3/Iy, ψ̈ = u4/Iz
//!
//! written as Ẋ = A·X + g* + B_L·U + f_NL(X, U), with A = [0 I₆; 0 0], g* = −g in the z̈ row,
//! B_L the constant map of u2..u4 to the angular accelerations and f_NL = (u1/m)·d(φ, θ, ψ) in the
//! translational-acceleration rows. Every function here is pure and works on stack-allocated
//! nalgebra types: nothing allocates per call.
#![allow(non_snake_case)] // A, B_L and f_NL keep the paper's notation.

use nalgebra::{SMatrix, Vector3};

pub use crate::state::{ATT, Control, GRAVITY, POS, RATE, State, VEL};
use crate::trajectory::Trajectory;
use crate::vehicle::VehicleParams;

/// The parameters of the paper's model: mass, principal moments, arm length, gravity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadModel {
    /// Mass m (kg).
    pub mass: f64,
    /// Roll moment of inertia Ix (kg·m²).
    pub ix: f64,
    /// Pitch moment of inertia Iy (kg·m²).
    pub iy: f64,
    /// Yaw moment of inertia Iz (kg·m²).
    pub iz: f64,
    /// Arm length l (m).
    pub arm_length: f64,
    /// Gravity g (m/s²).
    pub gravity: f64,
}

/// The tilt of the body z axis from the vertical (rad) for state `x`: acos(cos φ · cos θ).
pub fn tilt(x: &State) -> f64 {
    (x[ATT].cos() * x[ATT + 1].cos()).clamp(-1.0, 1.0).acos()
}

/// The thrust direction d(φ, θ, ψ): the body z axis in the world frame, R·e_z for the Z-Y-X
/// (yaw–pitch–roll) rotation R = Rz(ψ)·Ry(θ)·Rx(φ) that the paper's equations use.
#[inline]
pub fn thrust_direction(phi: f64, theta: f64, psi: f64) -> Vector3<f64> {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    Vector3::new(sp * sf + cp * st * cf, -cp * sf + sp * st * cf, ct * cf)
}

/// Partial derivatives of d with respect to φ, θ, ψ (columns).
#[inline]
pub fn thrust_direction_jacobian(phi: f64, theta: f64, psi: f64) -> SMatrix<f64, 3, 3> {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    SMatrix::<f64, 3, 3>::new(
        sp * cf - cp * st * sf,
        cp * ct * cf,
        cp * sf - sp * st * cf,
        -cp * cf - sp * st * sf,
        sp * ct * cf,
        sp * sf + cp * st * cf,
        -ct * sf,
        -st * cf,
        0.0,
    )
}

impl QuadModel {
    /// The model of a vehicle: its mass, the diagonal of its inertia, its arm length.
    pub fn from_vehicle(v: &VehicleParams) -> Self {
        let d = v.inertia_diagonal();
        Self {
            mass: v.mass,
            ix: d.x,
            iy: d.y,
            iz: d.z,
            arm_length: v.arm_length,
            gravity: GRAVITY,
        }
    }

    /// Hover controls [m·g, 0, 0, 0].
    #[inline]
    pub fn hover_control(&self) -> Control {
        Control::new(self.mass * self.gravity, 0.0, 0.0, 0.0)
    }

    /// The constant matrix A = [0 I₆; 0 0].
    pub fn A(&self) -> SMatrix<f64, 12, 12> {
        let mut a = SMatrix::<f64, 12, 12>::zeros();
        for i in 0..6 {
            a[(i, i + 6)] = 1.0;
        }
        a
    }

    /// The constant vector g* (−g in the z̈ row).
    pub fn g_star(&self) -> State {
        let mut g = State::zeros();
        g[VEL + 2] = -self.gravity;
        g
    }

    /// The constant input matrix B_L (u2..u4 to angular accelerations; u1 enters only f_NL).
    pub fn B_L(&self) -> SMatrix<f64, 12, 4> {
        let mut b = SMatrix::<f64, 12, 4>::zeros();
        b[(RATE, 1)] = self.arm_length / self.ix;
        b[(RATE + 1, 2)] = self.arm_length / self.iy;
        b[(RATE + 2, 3)] = 1.0 / self.iz;
        b
    }

    /// The nonlinear part f_NL(X, U) = (u1/m)·d(φ, θ, ψ) in the translational-acceleration rows.
    #[inline]
    pub fn f_NL(&self, x: &State, u: &Control) -> State {
        let d = thrust_direction(x[ATT], x[ATT + 1], x[ATT + 2]) * (u[0] / self.mass);
        let mut f = State::zeros();
        f.fixed_rows_mut::<3>(VEL).copy_from(&d);
        f
    }

    /// ∂f_NL/∂X: nonzero only in the translational-acceleration rows and the angle columns.
    #[inline]
    pub fn df_NL_dX(&self, x: &State, u: &Control) -> SMatrix<f64, 12, 12> {
        let j = thrust_direction_jacobian(x[ATT], x[ATT + 1], x[ATT + 2]) * (u[0] / self.mass);
        let mut m = SMatrix::<f64, 12, 12>::zeros();
        m.fixed_view_mut::<3, 3>(VEL, ATT).copy_from(&j);
        m
    }

    /// ∂f_NL/∂U: d/m in the u1 column of the translational-acceleration rows.
    #[inline]
    pub fn df_NL_dU(&self, x: &State) -> SMatrix<f64, 12, 4> {
        let d = thrust_direction(x[ATT], x[ATT + 1], x[ATT + 2]) / self.mass;
        let mut m = SMatrix::<f64, 12, 4>::zeros();
        m.fixed_view_mut::<3, 1>(VEL, 0).copy_from(&d);
        m
    }

    /// Ẋ = f(X, U), the full nonlinear dynamics.
    #[inline]
    pub fn derivative(&self, x: &State, u: &Control) -> State {
        self.derivative_with_accel(x, u, &Vector3::zeros())
    }

    /// Ẋ with an extra translational acceleration (e.g. wind force / m) the model does not know.
    #[inline]
    pub fn derivative_with_accel(&self, x: &State, u: &Control, accel: &Vector3<f64>) -> State {
        let mut xd = State::zeros();
        // A·X: positions and angles move with their rates.
        for i in 0..6 {
            xd[i] = x[i + 6];
        }
        let d = thrust_direction(x[ATT], x[ATT + 1], x[ATT + 2]) * (u[0] / self.mass);
        xd[VEL] = d.x + accel.x;
        xd[VEL + 1] = d.y + accel.y;
        xd[VEL + 2] = d.z - self.gravity + accel.z;
        xd[RATE] = self.arm_length * u[1] / self.ix;
        xd[RATE + 1] = self.arm_length * u[2] / self.iy;
        xd[RATE + 2] = u[3] / self.iz;
        xd
    }

    /// One RK4 step of length `dt` with the control interpolated linearly from `u0` (at the
    /// start) to `u1` (at the end), plus a constant extra acceleration.
    #[inline]
    pub fn rk4_step(
        &self,
        x: &State,
        u0: &Control,
        u1: &Control,
        dt: f64,
        accel: &Vector3<f64>,
    ) -> State {
        let um = (u0 + u1) * 0.5;
        let k1 = self.derivative_with_accel(x, u0, accel);
        let k2 = self.derivative_with_accel(&(x + k1 * (0.5 * dt)), &um, accel);
        let k3 = self.derivative_with_accel(&(x + k2 * (0.5 * dt)), &um, accel);
        let k4 = self.derivative_with_accel(&(x + k3 * dt), u1, accel);
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
    }

    /// Integrates across one node interval `[0, dt]` in `substeps` RK4 steps, controls linear
    /// from `u0` to `u1`.
    pub fn integrate_interval(
        &self,
        x: &State,
        u0: &Control,
        u1: &Control,
        dt: f64,
        substeps: usize,
        accel: &Vector3<f64>,
    ) -> State {
        let n = substeps.max(1);
        let h = dt / n as f64;
        let mut s = *x;
        for k in 0..n {
            let a = u0 + (u1 - u0) * (k as f64 / n as f64);
            let b = u0 + (u1 - u0) * ((k + 1) as f64 / n as f64);
            s = self.rk4_step(&s, &a, &b, h, accel);
        }
        s
    }

    /// Re-simulates a trajectory's controls through the nonlinear model from its first state
    /// (controls piecewise-linear between nodes, `substeps` RK4 steps per interval) and compares
    /// the result with the trajectory's own states (formulation §3.6).
    pub fn resimulate(&self, traj: &Trajectory, substeps: usize) -> Rk4Report {
        let times = traj.times();
        let states = traj.states();
        let controls = traj.controls();
        let mut x = states[0];
        let mut max_dev: f64 = 0.0;
        for k in 1..times.len() {
            x = self.integrate_interval(
                &x,
                &controls[k - 1],
                &controls[k],
                times[k] - times[k - 1],
                substeps,
                &Vector3::zeros(),
            );
            let dev = (x.fixed_rows::<3>(POS) - states[k].fixed_rows::<3>(POS)).norm();
            max_dev = max_dev.max(dev);
        }
        let last = states[states.len() - 1];
        Rk4Report {
            final_state: x,
            final_position_error: (x.fixed_rows::<3>(POS) - last.fixed_rows::<3>(POS)).norm(),
            final_velocity_error: (x.fixed_rows::<3>(VEL) - last.fixed_rows::<3>(VEL)).norm(),
            max_position_deviation: max_dev,
        }
    }
}

/// The result of re-simulating a trajectory through the nonlinear model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rk4Report {
    /// The re-simulated final state.
    pub final_state: State,
    /// ‖p_sim(t_f) − p_plan(t_f)‖ (m).
    pub final_position_error: f64,
    /// ‖v_sim(t_f) − v_plan(t_f)‖ (m/s).
    pub final_velocity_error: f64,
    /// max over nodes of ‖p_sim(t_k) − p_plan(t_k)‖ (m).
    pub max_position_deviation: f64,
}

#[cfg(test)]
mod tests;
