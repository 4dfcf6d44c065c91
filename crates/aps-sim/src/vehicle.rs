//! The quadrotor on rapier3d (formulation §5).
//!
//! One dynamic rigid body carries the vehicle's mass and full inertia tensor (no collider mass).
//! Each physics step: motor forces follow their commands through saturation [0, F_max] and an
//! optional first-order lag (exact discretisation); each rotor's thrust is applied at its position
//! along body z; the yaw reaction torque Σ sᵢκFᵢ about body z; linear and quadratic drag against
//! the air velocity in body axes; gravity along −z. Rapier integrates the rotation with the
//! gyroscopic term ω × (Iω) (on by default; a test checks that a spinning body precesses).
//!
//! [`QuadSim::state`] reports the paper's state: position, ZYX Euler angles (φ, θ, ψ), velocity and
//! Euler-angle rates, so the simulator and the aps-core model can be compared directly.

use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3, Vector4};
use rapier3d_f64::prelude::*;

use aps_core::model::{ATT, RATE, State, VEL};
use aps_core::vehicle::{Mixer, VehicleParams, VehicleSpec};

use crate::SimError;
use crate::wind::{Wind, WindSettings};

/// Radius of the airframe's collision ball (m): it rests on the ground at z = this.
pub const AIRFRAME_RADIUS: f64 = 0.05;

/// Height above its resting height (m) below which the airframe's collider is enabled (plus
/// twice the distance a step covers at the vertical speed).
pub const CONTACT_BAND: f64 = 0.25;

/// Settings of the vehicle simulation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimSettings {
    /// Physics step (s). Default 0.001 (1 kHz).
    pub physics_dt: f64,
    /// Motors follow their commands with the vehicle's first-order time constant. Default true.
    pub motor_lag: bool,
    /// Aerodynamic drag. Default true.
    pub drag: bool,
    /// Wind. Default none.
    pub wind: WindSettings,
    /// A ground plane at z = 0 (contact at speed is a crash). Default true.
    pub ground: bool,
    /// Tilt beyond which the flight counts as crashed (rad). Default 1.2 (≈ 69°).
    pub max_tilt: f64,
    /// Touching the ground faster than this is a crash (m/s). Default 1.
    pub crash_speed: f64,
    /// Rapier substeps per physics step (its `num_solver_iterations`). Default 1: at 1 kHz a
    /// quadrotor's flight and its landing need no more, and each substep costs a whole
    /// velocity integration (rapier's default, 4, made a flying step 1.3× and a step resting on
    /// the ground 1.5× slower; the reference hop's flight agrees with the RK4 model to 0.4 mm
    /// either way). Raise it for stiffer contact.
    pub substeps: usize,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            physics_dt: 0.001,
            motor_lag: true,
            drag: true,
            wind: WindSettings::default(),
            ground: true,
            max_tilt: 1.2,
            crash_speed: 1.0,
            substeps: 1,
        }
    }
}

impl SimSettings {
    /// The default simulation in still air ([`WindSettings::calm`]): the vehicle's behaviour
    /// with nothing pushing it.
    pub fn calm() -> Self {
        Self {
            wind: WindSettings::calm(),
            ..Self::default()
        }
    }

    /// The ideal vehicle of the paper's model: no lag, no drag, no wind, no ground.
    pub fn ideal() -> Self {
        Self {
            motor_lag: false,
            drag: false,
            ground: false,
            ..Self::calm()
        }
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(self.physics_dt.is_finite() && self.physics_dt > 0.0 && self.physics_dt <= 0.02) {
            return Err(SimError::Setting {
                setting: "physics_dt",
                message: format!("must be in (0, 0.02] s, got {}", self.physics_dt),
            });
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.max_tilt) || !positive(self.crash_speed) {
            return Err(SimError::Setting {
                setting: "crash detection",
                message: format!(
                    "max_tilt and crash_speed must be positive, got {} and {}",
                    self.max_tilt, self.crash_speed
                ),
            });
        }
        if !(1..=16).contains(&self.substeps) {
            return Err(SimError::Setting {
                setting: "substeps",
                message: format!("must be from 1 to 16, got {}", self.substeps),
            });
        }
        self.wind.validate()
    }
}

/// Why a flight ended badly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Crash {
    /// Touched the ground faster than the crash speed (m/s).
    GroundImpact(f64),
    /// Tilted beyond the limit (rad).
    Tilt(f64),
    /// The state became non-finite.
    NonFinite,
}

/// The simulated quadrotor.
pub struct QuadSim {
    world: PhysicsWorld,
    body: RigidBodyHandle,
    /// The airframe's collider (with a ground): enabled only near the ground (see
    /// [`QuadSim::step`]), so a flight far above it costs no collision detection.
    airframe: Option<ColliderHandle>,
    vehicle: VehicleParams,
    mixer: Mixer,
    settings: SimSettings,
    wind: Wind,
    wind_now: Vector3<f64>,
    motors: Vector4<f64>,
    time: f64,
    steps: u64,
    crash: Option<Crash>,
}

impl std::fmt::Debug for QuadSim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("QuadSim")
            .field("time", &self.time)
            .field("steps", &self.steps)
            .finish_non_exhaustive()
    }
}

/// ZYX Euler angles (φ, θ, ψ) of a rotation (R = Rz(ψ)·Ry(θ)·Rx(φ)).
pub fn euler(q: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    q.euler_angles()
}

/// Body angular velocity from Euler angles and their rates (ZYX).
pub fn body_rates(phi: f64, theta: f64, rates: &Vector3<f64>) -> Vector3<f64> {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    Vector3::new(
        rates.x - rates.z * st,
        rates.y * cf + rates.z * ct * sf,
        -rates.y * sf + rates.z * ct * cf,
    )
}

/// Euler-angle rates from the body angular velocity (ZYX); singular at θ = ±90°.
pub fn euler_rates(phi: f64, theta: f64, w: &Vector3<f64>) -> Vector3<f64> {
    let (sf, cf) = phi.sin_cos();
    let (tt, ct) = (theta.tan(), theta.cos());
    Vector3::new(
        w.x + (w.y * sf + w.z * cf) * tt,
        w.y * cf - w.z * sf,
        (w.y * sf + w.z * cf) / ct,
    )
}

impl QuadSim {
    /// A simulation of `vehicle` starting at the paper-convention state `initial`, with the
    /// motors at hover thrust.
    pub fn new(
        vehicle: &impl VehicleSpec,
        settings: SimSettings,
        initial: &State,
    ) -> Result<Self, SimError> {
        settings.validate()?;
        let vehicle = vehicle.checked()?;
        let mixer = *vehicle.mixer();
        let vehicle: &VehicleParams = &vehicle;
        if initial.iter().any(|v| !v.is_finite()) {
            return Err(SimError::Input(
                "the initial state has a non-finite entry".into(),
            ));
        }
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -aps_core::model::GRAVITY);
        world.integration_parameters.dt = settings.physics_dt;
        world.integration_parameters.num_solver_iterations = settings.substeps;
        let inertia: Matrix3<f64> = vehicle.inertia;
        let mprops =
            MassProperties::with_inertia_matrix(Vector::ZERO, vehicle.mass, inertia.into());
        let (phi, theta, psi) = (initial[ATT], initial[ATT + 1], initial[ATT + 2]);
        let rot = UnitQuaternion::from_euler_angles(phi, theta, psi);
        let iso =
            Isometry3::from_parts(Vector3::new(initial[0], initial[1], initial[2]).into(), rot);
        let w_body = body_rates(
            phi,
            theta,
            &Vector3::new(initial[RATE], initial[RATE + 1], initial[RATE + 2]),
        );
        let w_world = rot * w_body;
        let rb = RigidBodyBuilder::dynamic()
            .pose(iso.into())
            .linvel(Vector3::new(initial[VEL], initial[VEL + 1], initial[VEL + 2]).into())
            .angvel(w_world.into())
            .additional_mass_properties(mprops)
            .can_sleep(false)
            .build();
        let body = world.insert_body(rb);
        let mut airframe_collider = None;
        if settings.ground {
            // A small massless ball on a half-space: the cheapest contact pair (a cylinder on a
            // box took six times the step time) and enough to land on and to detect impacts.
            let airframe = ColliderBuilder::ball(AIRFRAME_RADIUS).density(0.0).build();
            airframe_collider = Some(world.insert_collider(airframe, Some(body)));
            let ground =
                ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(Vector::Z)).build();
            world.insert_collider(ground, None);
        }
        let hover = mixer.forces_from_controls(&Vector4::new(
            vehicle.mass * aps_core::model::GRAVITY,
            0.0,
            0.0,
            0.0,
        ));
        let mut sim = Self {
            world,
            body,
            airframe: airframe_collider,
            vehicle: vehicle.clone(),
            mixer,
            wind: Wind::new(settings.wind)?,
            wind_now: settings.wind.steady,
            settings,
            motors: hover.map(|f| f.clamp(0.0, vehicle.f_max)),
            time: 0.0,
            steps: 0,
            crash: None,
        };
        sim.arm_contact();
        Ok(sim)
    }

    /// Enables the airframe's collider only within reach of the ground: below
    /// [`CONTACT_BAND`] + 2·|v_z|·dt above its resting height (one step moves the vehicle far
    /// less), so collision detection runs near the ground only. The contact itself is unchanged.
    fn arm_contact(&mut self) {
        let (Some(handle), Some(rb)) = (self.airframe, self.world.bodies.get(self.body)) else {
            return;
        };
        let height = rb.translation().z - AIRFRAME_RADIUS;
        let near = height < CONTACT_BAND + 2.0 * rb.linvel().z.abs() * self.settings.physics_dt;
        if let Some(c) = self.world.colliders.get_mut(handle)
            && c.is_enabled() != near
        {
            c.set_enabled(near);
        }
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Physics steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The physics step (s).
    pub fn dt(&self) -> f64 {
        self.settings.physics_dt
    }

    /// Current motor forces (N).
    pub fn motor_forces(&self) -> Vector4<f64> {
        self.motors
    }

    /// The wind velocity of the last step (m/s).
    pub fn wind(&self) -> Vector3<f64> {
        self.wind_now
    }

    /// The vehicle's mixer.
    pub fn mixer(&self) -> &Mixer {
        &self.mixer
    }

    /// A crash, once one has happened (the simulation keeps running but reports it).
    pub fn crash(&self) -> Option<Crash> {
        self.crash
    }

    /// One physics step with motor-force commands `command` (N; saturated to [0, F_max]). A
    /// non-finite command is an error and the step is not taken.
    pub fn step(&mut self, command: &Vector4<f64>) -> Result<(), SimError> {
        if let Some((motor, &value)) = command.iter().enumerate().find(|(_, f)| !f.is_finite()) {
            return Err(SimError::NonFiniteCommand { motor, value });
        }
        let dt = self.settings.physics_dt;
        let v = &self.vehicle;
        let target = command.map(|f| f.clamp(0.0, v.f_max));
        if self.settings.motor_lag && v.motor_time_constant > 0.0 {
            let a = 1.0 - (-dt / v.motor_time_constant).exp();
            self.motors += (target - self.motors) * a;
        } else {
            self.motors = target;
        }
        self.wind_now = self.wind.step(dt);
        let Some(rb) = self.world.bodies.get_mut(self.body) else {
            return Err(SimError::Input(
                "the vehicle's body is missing from the physics world".into(),
            ));
        };
        rb.reset_forces(false);
        rb.reset_torques(false);
        let iso: Isometry3<f64> = (*rb.position()).into();
        let rot = iso.rotation;
        // Thrust and its moments are summed in body axes and applied at the centre of mass: this
        // does not depend on rapier's world centre of mass, which is stale until the first step
        // after a body is inserted (a 2 N·m phantom torque at (0.3, 0.4) m, found by the
        // comparison with the RK4 model).
        let mut thrust = 0.0;
        let mut torque = Vector3::zeros();
        for (r, f) in v.rotors.iter().zip(self.motors.iter()) {
            thrust += f;
            torque += r.position.cross(&Vector3::new(0.0, 0.0, *f));
            torque.z += r.spin * v.kappa * f;
        }
        rb.add_force((rot * Vector3::new(0.0, 0.0, thrust)).into(), true);
        rb.add_torque((rot * torque).into(), true);
        if self.settings.drag {
            let vel: Vector3<f64> = rb.linvel().into();
            let air_body = rot.inverse() * (vel - self.wind_now);
            let drag_body = -(v.drag_linear.component_mul(&air_body)
                + v.drag_quadratic
                    .component_mul(&air_body.abs().component_mul(&air_body)));
            rb.add_force((rot * drag_body).into(), true);
        }
        self.arm_contact();
        self.world.step();
        self.time += dt;
        self.steps += 1;
        if self.crash.is_none() {
            self.crash = self.check_crash();
        }
        Ok(())
    }

    fn check_crash(&self) -> Option<Crash> {
        let x = self.state();
        if x.iter().any(|v| !v.is_finite()) {
            return Some(Crash::NonFinite);
        }
        let tilt = aps_core::model::tilt(&x);
        if tilt > self.settings.max_tilt {
            return Some(Crash::Tilt(tilt));
        }
        // The airframe ball (radius 0.05 m) rests at z = 0.05; anything faster than the crash
        // speed within 5 cm of that, descending, is an impact (a fast take-off is not).
        if self.settings.ground && x[2] < 0.1 && x[VEL + 2] < 0.0 {
            let speed = x.fixed_rows::<3>(VEL).norm();
            if speed > self.settings.crash_speed {
                return Some(Crash::GroundImpact(speed));
            }
        }
        None
    }

    /// Moves the vehicle by `offset` (m) at once, keeping its attitude and velocities: an
    /// injected disturbance (a knock, a collision) for tests of what judges the flight.
    pub fn displace(&mut self, offset: &Vector3<f64>) -> Result<(), SimError> {
        if !offset.iter().all(|v| v.is_finite()) {
            return Err(SimError::Input(format!(
                "the offset {offset} is not finite"
            )));
        }
        let Some(rb) = self.world.bodies.get_mut(self.body) else {
            return Err(SimError::Input(
                "the vehicle's body is missing from the physics world".into(),
            ));
        };
        let t: Vector3<f64> = rb.translation().into();
        rb.set_translation((t + offset).into(), true);
        Ok(())
    }

    /// The position of the centre of mass (m): [`Self::state`]'s first three entries, without
    /// the attitude and rate conversions.
    pub fn position(&self) -> nalgebra::Point3<f64> {
        match self.world.bodies.get(self.body) {
            Some(rb) => {
                let t: Vector3<f64> = rb.translation().into();
                t.into()
            }
            None => nalgebra::Point3::origin(),
        }
    }

    /// The state in the paper's convention.
    pub fn state(&self) -> State {
        let mut x = State::zeros();
        let Some(rb) = self.world.bodies.get(self.body) else {
            return x;
        };
        let iso: Isometry3<f64> = (*rb.position()).into();
        let (phi, theta, psi) = euler(&iso.rotation);
        let v: Vector3<f64> = rb.linvel().into();
        let w_world: Vector3<f64> = rb.angvel().into();
        let rates = euler_rates(phi, theta, &(iso.rotation.inverse() * w_world));
        x[0] = iso.translation.x;
        x[1] = iso.translation.y;
        x[2] = iso.translation.z;
        x[ATT] = phi;
        x[ATT + 1] = theta;
        x[ATT + 2] = psi;
        x[VEL] = v.x;
        x[VEL + 1] = v.y;
        x[VEL + 2] = v.z;
        x[RATE] = rates.x;
        x[RATE + 1] = rates.y;
        x[RATE + 2] = rates.z;
        x
    }

    /// The body angular velocity (rad/s, body axes).
    pub fn body_rate(&self) -> Vector3<f64> {
        self.world
            .bodies
            .get(self.body)
            .map(|rb| {
                let iso: Isometry3<f64> = (*rb.position()).into();
                let w: Vector3<f64> = rb.angvel().into();
                iso.rotation.inverse() * w
            })
            .unwrap_or_default()
    }
}
