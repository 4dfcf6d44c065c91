//! Several quadrotors in one rapier3d scene ([`Airspace`]): the physics of a fleet (formulation
//! §5 for each vehicle; [`crate::vehicle::QuadSim`] is an airspace of one).
//!
//! Each vehicle is one dynamic rigid body with its mass and full inertia tensor (no collider
//! mass). Each physics step, for every vehicle: motor forces follow their commands through
//! saturation [0, F_max] and an optional first-order lag (exact discretisation); each rotor's
//! thrust acts along body z at its position, with the yaw reaction torque Σ sᵢκFᵢ about body z;
//! linear and quadratic drag act against the air velocity in body axes; gravity along −z. Rapier
//! integrates the rotation with the gyroscopic term ω × (Iω).
//!
//! **Contact.** With a ground, each airframe carries a small ball (radius [`AIRFRAME_RADIUS`])
//! that lands on it. With more than one vehicle, each also carries its *hull*, a ball of radius
//! [`airframe_radius`] (the rotor discs' reach) that collides with the other vehicles' hulls
//! only: airframes that meet bounce off each other as rigid bodies and every meeting is counted
//! ([`Airspace::collisions`]). Both colliders are enabled only near what they could touch (the
//! ground ball within [`CONTACT_BAND`] of its resting height, a hull within [`CONTACT_BAND`] of
//! another hull), so vehicles in free flight, apart, cost no collision detection.
//!
//! **The air.** One wind for the whole airspace: the steady wind plus one seeded gust process,
//! the same at every vehicle (the field is small against the gusts' length scale). **No
//! downwash or other rotor-wake interaction is modelled**: a vehicle flying below another feels
//! nothing of it. The separation rule (the referee's minimum) is what keeps them out of each
//! other's wake.

use nalgebra::{Isometry3, Matrix3, Point3, UnitQuaternion, Vector3, Vector4};
use rapier3d_f64::prelude::*;

use aps_core::model::{ATT, RATE, State, VEL};
use aps_core::vehicle::{Mixer, VehicleParams, VehicleSpec};

use crate::SimError;
use crate::wind::{Wind, WindSettings};

/// Radius of the airframe's landing ball (m): it rests on the ground at z = this.
pub const AIRFRAME_RADIUS: f64 = 0.05;

/// Distance (m) within which a collider is enabled: the landing ball above its resting height,
/// a hull from another hull (plus twice the distance a step covers at the closing speed).
pub const CONTACT_BAND: f64 = 0.25;

/// How far the rotor discs reach beyond the rotor hubs, as a fraction of the farthest hub's
/// distance from the centre of mass: a propeller radius of about half the hub distance (the
/// Crazyflie's 23 mm propellers on its 40 mm arms; a 10-inch propeller on the paper's 0.2 m
/// arms, which the paper does not state). The battery's power model uses the same radius.
pub use aps_core::vehicle::power::ROTOR_REACH;

/// Two hulls within this distance of each other (m) touch: rapier's contact stops rigid
/// bodies at their surfaces (a meeting at 2 m/s leaves them 1e-16 m apart), so a meeting is
/// counted at the gap's closing, not at an overlap.
pub const TOUCH_TOLERANCE: f64 = 1e-3;

// Collision groups: landing balls meet the ground, hulls meet hulls.
const BALLS: Group = Group::GROUP_1;
const GROUND: Group = Group::GROUP_2;
const HULLS: Group = Group::GROUP_3;

/// The radius of a vehicle's hull (m): the farthest rotor hub from the centre of mass plus the
/// rotor's reach ([`ROTOR_REACH`]). Two vehicles whose centres are closer than the sum of their
/// radii have collided.
pub fn airframe_radius(vehicle: &VehicleParams) -> f64 {
    aps_core::vehicle::power::farthest_hub(vehicle) * (1.0 + ROTOR_REACH)
}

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

/// Checks motor commands for a step of `vehicles` vehicles: one per vehicle, each finite (the
/// first that is not is named).
pub fn check_commands(commands: &[Vector4<f64>], vehicles: usize) -> Result<(), SimError> {
    if commands.len() != vehicles {
        return Err(SimError::Input(format!(
            "{} motor commands for {vehicles} vehicle(s): give one per vehicle",
            commands.len()
        )));
    }
    for (vehicle, command) in commands.iter().enumerate() {
        if let Some((motor, &value)) = command.iter().enumerate().find(|(_, f)| !f.is_finite()) {
            return Err(SimError::NonFiniteCommand {
                vehicle,
                motor,
                value,
            });
        }
    }
    Ok(())
}

/// One vehicle of an [`Airspace`].
struct Airframe {
    body: RigidBodyHandle,
    /// The landing ball (with a ground).
    ball: Option<ColliderHandle>,
    /// The hull (with more than one vehicle): created disabled, enabled near another hull.
    hull: Option<ColliderHandle>,
    radius: f64,
    vehicle: VehicleParams,
    mixer: Mixer,
    motors: Vector4<f64>,
    /// The motors' first-order lag over one physics step, 1 − exp(−dt/τ) (none: instantaneous).
    lag: Option<f64>,
    crash: Option<Crash>,
    /// Parked on the ground ([`Airspace::park`]): held fixed, no forces, no crash checks.
    parked: bool,
}

/// Several quadrotors in one physics scene (see the module docs). Vehicles are numbered from 0
/// in the order they were added.
pub struct Airspace {
    world: PhysicsWorld,
    settings: SimSettings,
    /// cos of the settings' largest tilt.
    cos_max_tilt: f64,
    wind: Wind,
    wind_now: Vector3<f64>,
    craft: Vec<Airframe>,
    /// The ground plane is in the scene (it is added with the first vehicle).
    has_ground: bool,
    /// Per pair (i < j, row-major): whether their hulls overlap now.
    touching: Vec<bool>,
    /// Per vehicle: whether its hull is near another, and its position and velocity (buffers
    /// of [`Self::arm_contacts`]).
    near: Vec<bool>,
    kinematics: Vec<(Vector3<f64>, Vector3<f64>)>,
    collisions: u64,
    time: f64,
    steps: u64,
}

impl std::fmt::Debug for Airspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Airspace")
            .field("vehicles", &self.craft.len())
            .field("time", &self.time)
            .field("steps", &self.steps)
            .field("collisions", &self.collisions)
            .finish_non_exhaustive()
    }
}

impl Airspace {
    /// An empty airspace (with a ground plane at z = 0 when the settings say so); add the
    /// vehicles with [`Self::add`].
    pub fn new(settings: SimSettings) -> Result<Self, SimError> {
        settings.validate()?;
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -aps_core::model::GRAVITY);
        world.integration_parameters.dt = settings.physics_dt;
        world.integration_parameters.num_solver_iterations = settings.substeps;
        Ok(Self {
            world,
            wind: Wind::new(settings.wind)?,
            wind_now: settings.wind.steady,
            // A limit of π or more is never passed.
            cos_max_tilt: if settings.max_tilt < std::f64::consts::PI {
                settings.max_tilt.cos()
            } else {
                -2.0
            },
            settings,
            craft: Vec::new(),
            has_ground: false,
            touching: Vec::new(),
            near: Vec::new(),
            kinematics: Vec::new(),
            collisions: 0,
            time: 0.0,
            steps: 0,
        })
    }

    /// Adds `vehicle` at the paper-convention state `initial`, its motors at hover thrust;
    /// returns its number.
    pub fn add(&mut self, vehicle: &impl VehicleSpec, initial: &State) -> Result<usize, SimError> {
        let vehicle = vehicle.checked()?;
        let mixer = *vehicle.mixer();
        let vehicle: &VehicleParams = &vehicle;
        if initial.iter().any(|v| !v.is_finite()) {
            return Err(SimError::Input(
                "the initial state has a non-finite entry".into(),
            ));
        }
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
        let body = self.world.insert_body(rb);
        let mut ball = None;
        if self.settings.ground {
            // A small massless ball on a half-space: the cheapest contact pair (a cylinder on a
            // box took six times the step time) and enough to land on and to detect impacts.
            let c = ColliderBuilder::ball(AIRFRAME_RADIUS)
                .density(0.0)
                .collision_groups(InteractionGroups::new(
                    BALLS,
                    GROUND,
                    InteractionTestMode::And,
                ))
                .build();
            ball = Some(self.world.insert_collider(c, Some(body)));
            if !self.has_ground {
                // The ground after the first vehicle's ball, as a scene of one vehicle has
                // always been built: the contact pair's order (and so its arithmetic, to the
                // last bit) follows the colliders' order.
                let ground = ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(Vector::Z))
                    .collision_groups(InteractionGroups::new(
                        GROUND,
                        BALLS,
                        InteractionTestMode::And,
                    ))
                    .build();
                self.world.insert_collider(ground, None);
                self.has_ground = true;
            }
        }
        let hover = mixer.forces_from_controls(&Vector4::new(
            vehicle.mass * aps_core::model::GRAVITY,
            0.0,
            0.0,
            0.0,
        ));
        self.craft.push(Airframe {
            body,
            ball,
            hull: None,
            radius: airframe_radius(vehicle),
            vehicle: vehicle.clone(),
            mixer,
            motors: hover.map(|f| f.clamp(0.0, vehicle.f_max)),
            lag: (self.settings.motor_lag && vehicle.motor_time_constant > 0.0)
                .then(|| 1.0 - (-self.settings.physics_dt / vehicle.motor_time_constant).exp()),
            crash: None,
            parked: false,
        });
        if self.craft.len() == 2 {
            // The hulls exist once there is something to meet.
            for i in 0..2 {
                self.add_hull(i);
            }
        } else if self.craft.len() > 2 {
            self.add_hull(self.craft.len() - 1);
        }
        let n = self.craft.len();
        self.touching = vec![false; n * (n - 1) / 2];
        self.near = vec![false; n];
        self.kinematics = Vec::with_capacity(n);
        self.arm_contacts();
        Ok(n - 1)
    }

    fn add_hull(&mut self, i: usize) {
        let a = &self.craft[i];
        let c = ColliderBuilder::ball(a.radius)
            .density(0.0)
            .enabled(false)
            .collision_groups(InteractionGroups::new(
                HULLS,
                HULLS,
                InteractionTestMode::And,
            ))
            .build();
        let body = a.body;
        let handle = self.world.insert_collider(c, Some(body));
        self.craft[i].hull = Some(handle);
    }

    /// Vehicles in the airspace.
    pub fn len(&self) -> usize {
        self.craft.len()
    }

    /// Whether it holds no vehicle.
    pub fn is_empty(&self) -> bool {
        self.craft.is_empty()
    }

    fn body(&self, i: usize) -> Option<&RigidBody> {
        self.craft
            .get(i)
            .and_then(|a| self.world.bodies.get(a.body))
    }

    /// Enables each collider only within reach of what it could touch (see the module docs);
    /// the contact itself is unchanged. Counts the hulls' meetings.
    fn arm_contacts(&mut self) {
        let dt = self.settings.physics_dt;
        let n = self.craft.len();
        self.kinematics.clear();
        for a in &self.craft {
            let Some(rb) = self.world.bodies.get(a.body) else {
                // Never: a vehicle's body stays in the scene. Far away, it touches nothing.
                self.kinematics
                    .push((Vector3::repeat(f64::INFINITY), Vector3::zeros()));
                continue;
            };
            let p: Vector3<f64> = rb.translation().into();
            let v: Vector3<f64> = rb.linvel().into();
            self.kinematics.push((p, v));
            let Some(handle) = a.ball else {
                continue;
            };
            let height = p.z - AIRFRAME_RADIUS;
            let near = height < CONTACT_BAND + 2.0 * v.z.abs() * dt;
            if let Some(c) = self.world.colliders.get_mut(handle)
                && c.is_enabled() != near
            {
                c.set_enabled(near);
            }
        }
        if n < 2 {
            return;
        }
        self.near.fill(false);
        let mut pair = 0;
        for i in 0..n {
            let (pi, vi) = self.kinematics[i];
            let (ri, si) = (self.craft[i].radius, vi.norm());
            for j in i + 1..n {
                let (pj, vj) = self.kinematics[j];
                let d2 = (pi - pj).norm_squared();
                let reach = ri + self.craft[j].radius;
                // |v_i − v_j| ≤ |v_i| + |v_j|: a band at least as wide as the closing speed asks.
                let band = reach + CONTACT_BAND + 2.0 * (si + vj.norm()) * dt;
                if d2 < band * band {
                    self.near[i] = true;
                    self.near[j] = true;
                }
                let touch = reach + TOUCH_TOLERANCE;
                let touching = d2 < touch * touch;
                if touching && !self.touching[pair] {
                    self.collisions += 1;
                }
                self.touching[pair] = touching;
                pair += 1;
            }
        }
        for (a, &want) in self.craft.iter().zip(&self.near) {
            if let Some(c) = a.hull.and_then(|h| self.world.colliders.get_mut(h))
                && c.is_enabled() != want
            {
                c.set_enabled(want);
            }
        }
    }

    /// One physics step with the motor-force commands `commands` (N; one per vehicle, in their
    /// order; saturated to [0, F_max]). A non-finite command, or a count that is not one per
    /// vehicle, is an error and the step is not taken.
    pub fn step(&mut self, commands: &[Vector4<f64>]) -> Result<(), SimError> {
        check_commands(commands, self.craft.len())?;
        let dt = self.settings.physics_dt;
        self.wind_now = self.wind.step(dt);
        for (a, command) in self.craft.iter_mut().zip(commands) {
            if a.parked {
                continue;
            }
            let v = &a.vehicle;
            let target = command.map(|f| f.clamp(0.0, v.f_max));
            if let Some(k) = a.lag {
                a.motors += (target - a.motors) * k;
            } else {
                a.motors = target;
            }
            let Some(rb) = self.world.bodies.get_mut(a.body) else {
                return Err(SimError::Input(
                    "a vehicle's body is missing from the physics world".into(),
                ));
            };
            rb.reset_forces(false);
            rb.reset_torques(false);
            let iso: Isometry3<f64> = (*rb.position()).into();
            let rot = iso.rotation;
            // Thrust and its moments are summed in body axes and applied at the centre of mass:
            // this does not depend on rapier's world centre of mass, which is stale until the
            // first step after a body is inserted (a 2 N·m phantom torque at (0.3, 0.4) m, found
            // by the comparison with the RK4 model).
            let mut thrust = 0.0;
            let mut torque = Vector3::zeros();
            for (r, f) in v.rotors.iter().zip(a.motors.iter()) {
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
        }
        self.arm_contacts();
        self.world.step();
        self.time += dt;
        self.steps += 1;
        for i in 0..self.craft.len() {
            if self.craft[i].crash.is_none() && !self.craft[i].parked {
                self.craft[i].crash = self.check_crash(i);
            }
        }
        Ok(())
    }

    /// Vehicle `i`'s crash after this step, if it crashed: from the pose and velocities as
    /// rapier holds them (the Euler angles and rates of [`Self::state`] are not needed).
    fn check_crash(&self, i: usize) -> Option<Crash> {
        let rb = self.body(i)?;
        let p: Vector3<f64> = rb.translation().into();
        let v: Vector3<f64> = rb.linvel().into();
        let w: Vector3<f64> = rb.angvel().into();
        let q: UnitQuaternion<f64> = rb.position().rotation.into();
        let q = q.quaternion().coords;
        // A sum is finite only when every term is (short of an overflow far beyond any flight).
        if !(p.sum() + v.sum() + w.sum() + q.sum()).is_finite() {
            return Some(Crash::NonFinite);
        }
        // The angle between body z and world z: cos = R₃₃ = 1 − 2(qx² + qy²) (= cos φ cos θ).
        let cos_tilt = (1.0 - 2.0 * (q.x * q.x + q.y * q.y)).clamp(-1.0, 1.0);
        if cos_tilt < self.cos_max_tilt {
            return Some(Crash::Tilt(cos_tilt.acos()));
        }
        // The landing ball (radius 0.05 m) rests at z = 0.05; anything faster than the crash
        // speed within 5 cm of that, descending, is an impact (a fast take-off is not).
        if self.settings.ground && p.z < 0.1 && v.z < 0.0 {
            let speed = v.norm();
            if speed > self.settings.crash_speed {
                return Some(Crash::GroundImpact(speed));
            }
        }
        None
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

    /// The settings.
    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }

    /// The wind velocity of the last step (m/s), the same at every vehicle.
    pub fn wind(&self) -> Vector3<f64> {
        self.wind_now
    }

    /// Parks vehicle `i` where it rests (`true`) or frees it again (`false`): a parked vehicle
    /// is held fixed, as its landing gear would hold a real one on its pad (the airframe's one
    /// landing ball would let a vehicle resting with its motors off roll over in the wind over
    /// a fleet's long wait), its motors are off, it is not checked for crashes, and the others
    /// can still meet it. Freed, it flies from its parked pose at rest.
    pub fn park(&mut self, i: usize, parked: bool) -> Result<(), SimError> {
        let a = self
            .craft
            .get_mut(i)
            .ok_or_else(|| SimError::Input(format!("there is no vehicle {i} to park")))?;
        if a.parked == parked {
            return Ok(());
        }
        a.parked = parked;
        a.motors = Vector4::zeros();
        if let Some(rb) = self.world.bodies.get_mut(a.body) {
            if parked {
                rb.set_linvel(Vector::ZERO, false);
                rb.set_angvel(Vector::ZERO, false);
                rb.set_body_type(RigidBodyType::Fixed, false);
            } else {
                rb.set_body_type(RigidBodyType::Dynamic, true);
                rb.set_linvel(Vector::ZERO, true);
                rb.set_angvel(Vector::ZERO, true);
            }
        }
        Ok(())
    }

    /// Whether vehicle `i` is parked ([`Self::park`]).
    pub fn is_parked(&self, i: usize) -> bool {
        self.craft.get(i).is_some_and(|a| a.parked)
    }

    /// Vehicle `i`'s motor forces (N; zero for a vehicle that does not exist).
    pub fn motor_forces(&self, i: usize) -> Vector4<f64> {
        self.craft.get(i).map_or_else(Vector4::zeros, |a| a.motors)
    }

    /// Vehicle `i`'s mixer.
    pub fn mixer(&self, i: usize) -> Option<&Mixer> {
        self.craft.get(i).map(|a| &a.mixer)
    }

    /// Vehicle `i`'s hull radius (m, [`airframe_radius`]).
    pub fn radius(&self, i: usize) -> Option<f64> {
        self.craft.get(i).map(|a| a.radius)
    }

    /// Vehicle `i`'s crash, once one has happened (the simulation keeps running but reports it).
    pub fn crash(&self, i: usize) -> Option<Crash> {
        self.craft.get(i).and_then(|a| a.crash)
    }

    /// Meetings of two hulls so far (a pair that stays in contact counts once; counted at every
    /// physics step, before it).
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// Moves vehicle `i` by `offset` (m) at once, keeping its attitude and velocities: an
    /// injected disturbance (a knock) for tests of what judges the flight.
    pub fn displace(&mut self, i: usize, offset: &Vector3<f64>) -> Result<(), SimError> {
        if !offset.iter().all(|v| v.is_finite()) {
            return Err(SimError::Input(format!(
                "the offset {offset} is not finite"
            )));
        }
        let rb = self
            .craft
            .get(i)
            .and_then(|a| self.world.bodies.get_mut(a.body))
            .ok_or_else(|| {
                SimError::Input(format!(
                    "there is no vehicle {i}: the airspace holds {}",
                    self.craft.len()
                ))
            })?;
        let t: Vector3<f64> = rb.translation().into();
        rb.set_translation((t + offset).into(), true);
        Ok(())
    }

    /// Vehicle `i`'s centre of mass (m): [`Self::state`]'s first three entries, without the
    /// attitude and rate conversions (the origin for a vehicle that does not exist).
    pub fn position(&self, i: usize) -> Point3<f64> {
        match self.body(i) {
            Some(rb) => {
                let t: Vector3<f64> = rb.translation().into();
                t.into()
            }
            None => Point3::origin(),
        }
    }

    /// Vehicle `i`'s state in the paper's convention (zeros for a vehicle that does not exist).
    pub fn state(&self, i: usize) -> State {
        let mut x = State::zeros();
        let Some(rb) = self.body(i) else {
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

    /// Vehicle `i`'s body angular velocity (rad/s, body axes).
    pub fn body_rate(&self, i: usize) -> Vector3<f64> {
        self.body(i)
            .map(|rb| {
                let iso: Isometry3<f64> = (*rb.position()).into();
                let w: Vector3<f64> = rb.angvel().into();
                iso.rotation.inverse() * w
            })
            .unwrap_or_default()
    }
}
