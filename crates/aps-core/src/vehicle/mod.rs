//! Vehicle parameters: what the model, the controller and the simulator need to know about a
//! quadrotor, the paper's reference vehicle as a preset, and loading from URDF plus a TOML sidecar.
//!
//! Rotor layout and the paper's inputs (formulation §3.1): rotor *i* sits at (xᵢ, yᵢ) in the body frame
//! (x forward, y left, z up), pushes Fᵢ ∈ [0, F_max] along body z and spins with sign sᵢ = ±1.
//! Then roll torque τx = Σ yᵢFᵢ, pitch torque τy = −Σ xᵢFᵢ, yaw torque τz = Σ sᵢκFᵢ, and the
//! paper's inputs are u1 = ΣFᵢ, u2 = τx/l, u3 = τy/l, u4 = τz. The [`Mixer`] is that linear map.

mod envelope;
mod mixer;
pub mod power;
mod urdf;

use std::path::Path;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::VehicleError;
use crate::state::GRAVITY;

pub use envelope::{Envelope, EnvelopeLimit, GUST_SIGMAS, MAX_HOLD_THROTTLE, MAX_HOLD_TILT};
pub use mixer::Mixer;
pub use urdf::{RotorToml, VehicleToml, load_toml, load_urdf_str};

/// Names of the built-in presets.
pub const PRESETS: [&str; 2] = ["paper", "crazyflie"];

/// One rotor: position in the body frame (m) and spin sign (+1 or −1; the sign of its reaction
/// torque about body z per newton of thrust).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rotor {
    /// Position of the rotor hub relative to the centre of mass, body frame (m).
    pub position: Vector3<f64>,
    /// +1 or −1.
    pub spin: f64,
}

/// Everything APS needs to know about a quadrotor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleParams {
    /// Human-readable name.
    pub name: String,
    /// Total mass (kg).
    pub mass: f64,
    /// Inertia tensor about the centre of mass, body axes (kg·m²). The paper's model uses its
    /// diagonal; the simulator uses the whole tensor.
    pub inertia: Matrix3<f64>,
    /// Arm length l (m): the scale of the paper's u2 = τx/l, u3 = τy/l.
    pub arm_length: f64,
    /// The four rotors.
    pub rotors: [Rotor; 4],
    /// Largest thrust of one motor (N).
    pub f_max: f64,
    /// Rotor drag-torque-to-thrust ratio κ (m).
    pub kappa: f64,
    /// First-order motor time constant (s); 0 means instantaneous motors.
    pub motor_time_constant: f64,
    /// Linear aerodynamic drag coefficients per body axis (N·s/m).
    pub drag_linear: Vector3<f64>,
    /// Quadratic aerodynamic drag coefficients per body axis (N·s²/m²).
    pub drag_quadratic: Vector3<f64>,
}

/// Figures derived from the parameters, for people.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DerivedFigures {
    /// Weight m·g (N).
    pub weight: f64,
    /// Hover thrust of each motor (N), from the inverse mixer.
    pub hover_thrust_per_motor: [f64; 4],
    /// Hover thrust as a fraction of F_max, worst motor.
    pub hover_throttle: f64,
    /// Σ F_max / (m·g).
    pub thrust_to_weight: f64,
    /// Largest tilt (rad) at which full thrust still holds altitude: acos(m·g / ΣF_max), or
    /// `None` when the vehicle cannot hover.
    pub max_level_tilt: Option<f64>,
    /// Attitude authority (rad/s²): the largest roll or pitch angular acceleration the motors
    /// give at hover without changing the total thrust — each motor moved by up to the smaller
    /// of its margin to F_max and its hover thrust — the smaller of the two axes; 0 when the
    /// vehicle cannot hover.
    pub angular_acceleration: f64,
}

fn invalid(parameter: &'static str, message: String) -> VehicleError {
    VehicleError::Invalid { parameter, message }
}

impl VehicleParams {
    /// The paper's vehicle (after Lai et al. 2006): m = 0.56 kg, Ix = Iy = 0.0142, Iz = 0.0071
    /// kg·m², F_max = 10 N, plus-configuration rotors at l = 0.2 m.
    ///
    /// Assumptions the paper does not state, documented here: l = 0.2 m; κ = 0.016 m (a typical
    /// small-propeller drag-to-thrust ratio); motor time constant 0.02 s; linear drag 0.1 N·s/m
    /// per axis; no quadratic drag.
    pub fn paper() -> Self {
        let l = 0.2;
        Self {
            name: "paper".to_string(),
            mass: 0.56,
            inertia: Matrix3::from_diagonal(&Vector3::new(0.0142, 0.0142, 0.0071)),
            arm_length: l,
            rotors: plus_layout(l),
            f_max: 10.0,
            kappa: 0.016,
            motor_time_constant: 0.02,
            drag_linear: Vector3::repeat(0.1),
            drag_quadratic: Vector3::zeros(),
        }
    }

    /// The Crazyflie 2.x in X configuration, with the figures of the public cf2x model
    /// (m = 0.027 kg, rotors at (±0.028, ±0.028) m, thrust-to-weight 2.25, κ = km/kf).
    pub fn crazyflie() -> Self {
        let a = 0.028;
        let mass = 0.027;
        Self {
            name: "crazyflie".to_string(),
            mass,
            inertia: Matrix3::from_diagonal(&Vector3::new(1.4e-5, 1.4e-5, 2.17e-5)),
            arm_length: 0.0397,
            rotors: [
                Rotor {
                    position: Vector3::new(a, a, 0.0),
                    spin: 1.0,
                },
                Rotor {
                    position: Vector3::new(-a, a, 0.0),
                    spin: -1.0,
                },
                Rotor {
                    position: Vector3::new(-a, -a, 0.0),
                    spin: 1.0,
                },
                Rotor {
                    position: Vector3::new(a, -a, 0.0),
                    spin: -1.0,
                },
            ],
            f_max: 2.25 * mass * GRAVITY / 4.0,
            kappa: 7.94e-12 / 3.16e-10,
            motor_time_constant: 0.01,
            drag_linear: Vector3::repeat(0.01),
            drag_quadratic: Vector3::zeros(),
        }
    }

    /// A built-in preset by name (see [`PRESETS`]).
    pub fn preset(name: &str) -> Result<Self, VehicleError> {
        match name.to_ascii_lowercase().as_str() {
            "paper" => Ok(Self::paper()),
            "crazyflie" | "cf2x" => Ok(Self::crazyflie()),
            _ => Err(VehicleError::UnknownPreset {
                name: name.to_string(),
                known: PRESETS.join(", "),
            }),
        }
    }

    /// Loads a preset name, a `.urdf` file or a `.toml` file. Returns the vehicle and the
    /// assumptions made for values the source did not give.
    pub fn load(spec: &str) -> Result<(Self, Vec<String>), VehicleError> {
        let path = Path::new(spec);
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("urdf") => urdf::load_urdf_file(path, &VehicleToml::default()),
            Some("toml") => urdf::load_toml_file(path),
            _ if path.exists() => Err(VehicleError::Invalid {
                parameter: "vehicle",
                message: format!("{spec}: expected a .urdf or .toml file"),
            }),
            _ => Ok((Self::preset(spec)?, Vec::new())),
        }
    }

    /// Checks that the parameters describe a physically possible quadrotor and returns its mixer.
    pub fn validate(&self) -> Result<Mixer, VehicleError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(self.mass) && self.mass < 1.0e4) {
            return Err(invalid(
                "mass",
                format!(
                    "must be a positive number of kg below 10⁴, got {}",
                    self.mass
                ),
            ));
        }
        let i = &self.inertia;
        if i.iter().any(|v| !v.is_finite()) {
            return Err(invalid("inertia", "has a non-finite entry".into()));
        }
        if (i - i.transpose()).abs().max() > 1e-9 * i.abs().max().max(1e-30) {
            return Err(invalid("inertia", format!("must be symmetric, got {i}")));
        }
        // Bounded iterations (the unbounded decomposition need not end on extreme inputs).
        let Some(eig) =
            nalgebra::SymmetricEigen::try_new(*i, f64::EPSILON, 1000).map(|e| e.eigenvalues)
        else {
            return Err(invalid(
                "inertia",
                format!("its principal moments cannot be computed from {i}"),
            ));
        };
        if eig.iter().any(|&e| e <= 0.0) {
            return Err(invalid(
                "inertia",
                format!(
                    "must be positive definite (principal moments {:.3e}, {:.3e}, {:.3e})",
                    eig[0], eig[1], eig[2]
                ),
            ));
        }
        // A rigid body's principal moments satisfy the triangle inequality.
        let tol = 1e-6 * eig.max();
        if eig[0] + eig[1] < eig[2] - tol
            || eig[1] + eig[2] < eig[0] - tol
            || eig[0] + eig[2] < eig[1] - tol
        {
            return Err(invalid(
                "inertia",
                format!(
                    "principal moments {:.3e}, {:.3e}, {:.3e} break the triangle inequality; no rigid body has them",
                    eig[0], eig[1], eig[2]
                ),
            ));
        }
        if !(pos(self.arm_length) && self.arm_length < 100.0) {
            return Err(invalid(
                "arm_length",
                format!(
                    "must be a positive length in metres, got {}",
                    self.arm_length
                ),
            ));
        }
        if !(pos(self.f_max) && self.f_max < 1.0e6) {
            return Err(invalid(
                "f_max",
                format!("must be a positive force in newtons, got {}", self.f_max),
            ));
        }
        if !(pos(self.kappa) && self.kappa < 10.0) {
            return Err(invalid(
                "kappa",
                format!(
                    "drag-torque-to-thrust ratio must be positive (metres, typically 0.005–0.05), got {}",
                    self.kappa
                ),
            ));
        }
        if !(self.motor_time_constant.is_finite()
            && (0.0..10.0).contains(&self.motor_time_constant))
        {
            return Err(invalid(
                "motor_time_constant",
                format!("must be in [0, 10) s, got {}", self.motor_time_constant),
            ));
        }
        for (name, d) in [
            ("drag_linear", &self.drag_linear),
            ("drag_quadratic", &self.drag_quadratic),
        ] {
            if d.iter().any(|v| !v.is_finite() || *v < 0.0) {
                return Err(invalid(
                    name,
                    format!("coefficients must be finite and ≥ 0, got {d:?}"),
                ));
            }
        }
        for (k, r) in self.rotors.iter().enumerate() {
            if r.position.iter().any(|v| !v.is_finite()) {
                return Err(invalid(
                    "rotors",
                    format!("rotor {k} has a non-finite position"),
                ));
            }
            if r.spin != 1.0 && r.spin != -1.0 {
                return Err(invalid(
                    "rotors",
                    format!("rotor {k} spin must be +1 or -1, got {}", r.spin),
                ));
            }
        }
        Mixer::new(&self.rotors, self.arm_length, self.kappa)
    }

    /// Principal moments used by the paper's model: the diagonal [Ix, Iy, Iz].
    pub fn inertia_diagonal(&self) -> Vector3<f64> {
        self.inertia.diagonal()
    }

    /// Derived figures: hover thrust per motor, thrust-to-weight, tilt margin.
    pub fn derived(&self) -> Result<DerivedFigures, VehicleError> {
        let mixer = self.validate()?;
        let weight = self.mass * GRAVITY;
        let hover = mixer.forces_from_controls(&nalgebra::Vector4::new(weight, 0.0, 0.0, 0.0));
        let hover_thrust_per_motor = [hover[0], hover[1], hover[2], hover[3]];
        let hover_throttle = hover.max() / self.f_max;
        let thrust_to_weight = 4.0 * self.f_max / weight;
        let max_level_tilt = (thrust_to_weight >= 1.0).then(|| (1.0 / thrust_to_weight).acos());
        let (mut tx, mut ty) = (0.0, 0.0);
        for (r, &h) in self.rotors.iter().zip(hover.iter()) {
            let delta = (self.f_max - h).min(h).max(0.0);
            tx += r.position.y.abs() * delta;
            ty += r.position.x.abs() * delta;
        }
        let angular_acceleration = (tx / self.inertia[(0, 0)]).min(ty / self.inertia[(1, 1)]);
        Ok(DerivedFigures {
            weight,
            hover_thrust_per_motor,
            hover_throttle,
            thrust_to_weight,
            max_level_tilt,
            angular_acceleration: if angular_acceleration.is_finite() {
                angular_acceleration
            } else {
                0.0
            },
        })
    }
}

/// Plus layout with arm `l`, numbered so the paper's mixer holds: u2 = F4 − F2, u3 = F3 − F1,
/// u4 = κ(F1 − F2 + F3 − F4). Rotor 1 front (+x), 2 right (−y), 3 back (−x), 4 left (+y).
pub fn plus_layout(l: f64) -> [Rotor; 4] {
    [
        Rotor {
            position: Vector3::new(l, 0.0, 0.0),
            spin: 1.0,
        },
        Rotor {
            position: Vector3::new(0.0, -l, 0.0),
            spin: -1.0,
        },
        Rotor {
            position: Vector3::new(-l, 0.0, 0.0),
            spin: 1.0,
        },
        Rotor {
            position: Vector3::new(0.0, l, 0.0),
            spin: -1.0,
        },
    ]
}

#[cfg(test)]
mod tests;

/// Vehicle parameters that passed [`VehicleParams::validate`], with the [`Mixer`] the check
/// produced: validated once, then handed to every part that needs the vehicle (simulator,
/// tracker, MPC, autopilot) without checking it again. Reads as the parameters (`Deref`).
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    params: VehicleParams,
    mixer: Mixer,
}

impl Vehicle {
    /// Checks `params` (see [`VehicleParams::validate`]).
    pub fn new(params: VehicleParams) -> Result<Self, VehicleError> {
        let mixer = params.validate()?;
        Ok(Self { params, mixer })
    }

    /// The parameters.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// The motor mixer.
    pub fn mixer(&self) -> &Mixer {
        &self.mixer
    }
}

impl std::ops::Deref for Vehicle {
    type Target = VehicleParams;
    fn deref(&self) -> &VehicleParams {
        &self.params
    }
}

/// What a constructor that needs a vehicle takes: a checked [`Vehicle`] (used as it is) or
/// [`VehicleParams`] (checked now).
pub trait VehicleSpec {
    /// The checked vehicle.
    fn checked(&self) -> Result<std::borrow::Cow<'_, Vehicle>, VehicleError>;
}

impl VehicleSpec for Vehicle {
    fn checked(&self) -> Result<std::borrow::Cow<'_, Vehicle>, VehicleError> {
        Ok(std::borrow::Cow::Borrowed(self))
    }
}

impl VehicleSpec for VehicleParams {
    fn checked(&self) -> Result<std::borrow::Cow<'_, Vehicle>, VehicleError> {
        Vehicle::new(self.clone()).map(std::borrow::Cow::Owned)
    }
}
