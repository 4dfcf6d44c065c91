//! # aps-sim — simulation and the coupled pollination mission
//!
//! The rapier3d vehicle ([`vehicle::QuadSim`]): the airframe as a rigid body with the vehicle's
//! mass and full inertia, each motor's thrust applied at its rotor along body z, yaw reaction
//! torques, motor saturation and first-order lag, aerodynamic drag against the air velocity,
//! steady wind with seeded gusts, a ground, crash detection, at a fixed physics step.
//!
//! The simulated flower detector and the map its detections build ([`detector`]); the world
//! around the vehicle ([`world`]) and the referee that judges it on the truth ([`referee`]);
//! the coupled mission loop of autopilot, world and referee ([`mission`]), with its settings
//! ([`settings`]), what it reports ([`summary`], [`event`]) and its configuration file and
//! overrides ([`config`]); the MCAP recorder that logs a mission for Foxglove ([`log`]); and the
//! synthetic orthoimages ([`ortho`]). No IPC: the mission as processes is `aps-runtime`'s.
#![warn(missing_docs)]

pub mod airspace;
pub mod config;
pub mod detector;
pub mod env;
pub mod event;
pub mod failsafe;
pub mod fleet;
pub mod log;
pub mod mission;
pub mod ortho;
pub mod referee;
pub mod settings;
pub mod setup;
pub mod side;
pub mod step;
pub mod summary;
pub mod vehicle;
pub mod wind;
pub mod world;

/// Errors from the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A setting is out of range.
    #[error("invalid simulator setting `{setting}`: {message}")]
    Setting {
        /// The setting.
        setting: &'static str,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// The vehicle parameters are invalid.
    #[error(transparent)]
    Vehicle(#[from] aps_core::VehicleError),
    /// An input is malformed.
    #[error("invalid input: {0}")]
    Input(String),
    /// The camera's images could not be drawn.
    #[error(transparent)]
    Images(#[from] crate::ortho::OrthoError),
    /// A motor command is NaN or infinite: the step was not taken (a real flight controller
    /// would reject the command too; it is never silently replaced).
    #[error(
        "motor command {motor} of vehicle {vehicle} is {value}; commands must be finite (the step was not taken)"
    )]
    NonFiniteCommand {
        /// The vehicle (0-based; 0 when there is one).
        vehicle: usize,
        /// The motor (0-based).
        motor: usize,
        /// The value.
        value: f64,
    },
}

impl From<aps_core::camera::SettingError> for SimError {
    fn from(e: aps_core::camera::SettingError) -> Self {
        SimError::Setting {
            setting: e.setting,
            message: e.message,
        }
    }
}
