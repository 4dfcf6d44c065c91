//! The quadrotor on rapier3d (formulation §5): [`QuadSim`], an [`Airspace`] of one vehicle.
//!
//! One dynamic rigid body carries the vehicle's mass and full inertia tensor (no collider mass).
//! Each physics step: motor forces follow their commands through saturation [0, F_max] and an
//! optional first-order lag (exact discretisation); each rotor's thrust is applied at its position
//! along body z; the yaw reaction torque Σ sᵢκFᵢ about body z; linear and quadratic drag against
//! the air velocity in body axes; gravity along −z. Rapier integrates the rotation with the
//! gyroscopic term ω × (Iω) (on by default; a test checks that a spinning body precesses). The
//! physics is the airspace's ([`crate::airspace`]); its settings ([`SimSettings`]) and crash
//! kinds ([`Crash`]) are re-exported here.
//!
//! [`QuadSim::state`] reports the paper's state: position, ZYX Euler angles (φ, θ, ψ), velocity and
//! Euler-angle rates, so the simulator and the aps-core model can be compared directly.

use nalgebra::{Vector3, Vector4};

use aps_core::model::State;
use aps_core::vehicle::{Mixer, VehicleSpec};

use crate::SimError;
use crate::airspace::Airspace;

pub use crate::airspace::{
    AIRFRAME_RADIUS, CONTACT_BAND, Crash, SimSettings, body_rates, euler, euler_rates,
};

/// The simulated quadrotor: an [`Airspace`] of one vehicle.
#[derive(Debug)]
pub struct QuadSim {
    air: Airspace,
    mixer: Mixer,
}

impl QuadSim {
    /// A simulation of `vehicle` starting at the paper-convention state `initial`, with the
    /// motors at hover thrust.
    pub fn new(
        vehicle: &impl VehicleSpec,
        settings: SimSettings,
        initial: &State,
    ) -> Result<Self, SimError> {
        let vehicle = vehicle.checked()?;
        let mut air = Airspace::new(settings)?;
        air.add(&*vehicle, initial)?;
        Ok(Self {
            air,
            mixer: *vehicle.mixer(),
        })
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.air.time()
    }

    /// Physics steps taken.
    pub fn steps(&self) -> u64 {
        self.air.steps()
    }

    /// The physics step (s).
    pub fn dt(&self) -> f64 {
        self.air.dt()
    }

    /// Current motor forces (N).
    pub fn motor_forces(&self) -> Vector4<f64> {
        self.air.motor_forces(0)
    }

    /// The wind velocity of the last step (m/s).
    pub fn wind(&self) -> Vector3<f64> {
        self.air.wind()
    }

    /// The vehicle's mixer.
    pub fn mixer(&self) -> &Mixer {
        &self.mixer
    }

    /// A crash, once one has happened (the simulation keeps running but reports it).
    pub fn crash(&self) -> Option<Crash> {
        self.air.crash(0)
    }

    /// One physics step with motor-force commands `command` (N; saturated to [0, F_max]). A
    /// non-finite command is an error and the step is not taken.
    pub fn step(&mut self, command: &Vector4<f64>) -> Result<(), SimError> {
        self.air.step(std::slice::from_ref(command))
    }

    /// Moves the vehicle by `offset` (m) at once, keeping its attitude and velocities: an
    /// injected disturbance (a knock, a collision) for tests of what judges the flight.
    pub fn displace(&mut self, offset: &Vector3<f64>) -> Result<(), SimError> {
        self.air.displace(0, offset)
    }

    /// The position of the centre of mass (m): [`Self::state`]'s first three entries, without
    /// the attitude and rate conversions.
    pub fn position(&self) -> nalgebra::Point3<f64> {
        self.air.position(0)
    }

    /// The state in the paper's convention.
    pub fn state(&self) -> State {
        self.air.state(0)
    }

    /// The body angular velocity (rad/s, body axes).
    pub fn body_rate(&self) -> Vector3<f64> {
        self.air.body_rate(0)
    }

    /// The airspace of this one vehicle.
    pub fn airspace(&self) -> &Airspace {
        &self.air
    }
}
