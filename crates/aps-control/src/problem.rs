//! What the QFCP's solvers share (formulation §3.2–3.6): its settings, and the formulas both
//! the one-shot solver ([`crate::qfcp`]) and the allocation-free workspace
//! ([`crate::workspace`]) use — the trapezoidal weights, the thrust limit, the attitude
//! recovery and Clarabel's settings. Both import from here; neither imports the other's
//! internals.

use clarabel::solver::{DefaultSettings, DefaultSettingsBuilder};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use aps_core::vehicle::VehicleParams;

use crate::ControlError;

/// Which 6-DoF objective is minimised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Approach {
    /// Approach 1 (Problem 2): Σ w_k u1,k².
    One,
    /// Approach 2 (Problem 5, default): stay close to the 3-DoF solution.
    #[default]
    Two,
}

/// The form of the Approach 2 objective.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviationForm {
    /// W1‖[φ, θ, ψ] − [φ*, θ*, ψ*]‖² + W2 (u1 − u1*)² (default).
    #[default]
    Attitude,
    /// W1‖X − X*‖² + W2‖U − U*‖² over the full state and control.
    FullState,
}

/// Control bounds of the 6-DoF problem.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Bounds {
    /// The paper's: u1 ∈ [−10, 40] N, u2..u4 ∈ [−20, 20].
    #[default]
    Paper,
    /// What the motors can realise: 0 ≤ M⁻¹U ≤ F_max (linear in U).
    Motor,
}

/// The yaw ψ* held by the attitude recovery along the hop.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum YawSchedule {
    /// Linear from the initial state's yaw to the final state's (default; 0 for the paper's hop).
    #[default]
    Boundary,
    /// The same yaw throughout (rad).
    Constant(f64),
}

impl YawSchedule {
    /// ψ* at node `k` of `n`, given the boundary yaws.
    pub fn at(&self, k: usize, n: usize, yaw0: f64, yawf: f64) -> f64 {
        match *self {
            YawSchedule::Boundary => yaw0 + (yawf - yaw0) * k as f64 / (n - 1).max(1) as f64,
            YawSchedule::Constant(y) => y,
        }
    }
}

/// The paper's vehicle's weight (N): δU = 1 N was set for it.
const PAPER_WEIGHT: f64 = 0.56 * aps_core::model::GRAVITY;

/// The default thrust trust region δU (N) of a vehicle of `mass` (kg): the paper's 1 N scaled
/// by the weight — 1 N for the paper's 0.56 kg vehicle, 0.048 N for a 27 g Crazyflie, 3.6 N
/// for a 2 kg frame. A fixed 1 N is four times a Crazyflie's weight (no trust region at all)
/// and 5% of a 2 kg frame's hover thrust (a needlessly tight one).
pub fn trust_thrust_for(mass: f64) -> f64 {
    mass * aps_core::model::GRAVITY / PAPER_WEIGHT
}

/// Settings of a QFCP solve. [`Default`] is what the missions fly (the pilot's, the mission
/// file's): the motors' own bounds and the fitted reference; [`QfcpSettings::paper`] is the
/// paper's reference set-up (its control bounds, Problem 4's attitudes as they are). The two
/// differ in those two settings only.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QfcpSettings {
    /// Number of nodes N (≥ 4 for Problem 4, ≥ 6 for the 6-DoF problem). Default 10. Not a
    /// configuration key: a hop's own (the pilot sets it per hop from the hop's duration).
    #[serde(skip)]
    pub nodes: usize,
    /// Duration t_f − t_0 (s). Default 2. Not a configuration key: a hop's own.
    #[serde(skip)]
    pub duration: f64,
    /// 6-DoF objective. Default [`Approach::Two`].
    pub approach: Approach,
    /// Form of the Approach 2 objective. Default [`DeviationForm::Attitude`].
    pub form: DeviationForm,
    /// Control bounds. Default [`Bounds::Motor`]; the paper's set-up [`Bounds::Paper`].
    pub bounds: Bounds,
    /// W1, the attitude (or state) deviation weight. Default 1.
    pub w1: f64,
    /// W2, the thrust (or control) deviation weight. Default 1.
    pub w2: f64,
    /// Penalty on u2..u4, which removes node-to-node oscillation of the attitude correction.
    /// Default 1e-4.
    pub regularisation: f64,
    /// Angle trust region δX (rad). Default 0.1 for every vehicle: it bounds the error of the
    /// linearised thrust direction (1 − cos δX = 0.5%), which does not depend on the vehicle.
    pub trust_angle: f64,
    /// Thrust trust region δU (N). Default `None`: from the vehicle's weight,
    /// [`trust_thrust_for`] (the paper's 1 N on its 0.56 kg vehicle, an acceleration of
    /// 1.79 m/s² along the thrust for every vehicle).
    pub trust_thrust: Option<f64>,
    /// Times the trust region may be doubled when the 6-DoF set is empty. Default 5.
    pub trust_retries: usize,
    /// Yaw schedule ψ*(t) of the attitude recovery. Default [`YawSchedule::Boundary`].
    pub yaw: YawSchedule,
    /// Clarabel's gap and feasibility tolerances (absolute and relative). Default 1e-8. (1e-6
    /// saves an interior-point iteration per problem with J within 3·10⁻⁸, but leaves the
    /// weakly penalised torques less converged: on the 41-node reference hop the simulator then
    /// departs 7 mm from the RK4 model instead of 0.3 mm.)
    pub tolerance: f64,
    /// Relinearisation passes after the first 6-DoF solve (0 = the paper's method). Default 0.
    pub refine_iterations: usize,
    /// Refinement stops when no state changes by more than this. Default 1e-6.
    pub refine_tolerance: f64,
    /// RK4 steps per node interval in the validation, at most: no step is shorter than
    /// [`crate::qfcp::MIN_RESIM_STEP`]. Default 50.
    pub resim_substeps: usize,
    /// With [`Bounds::Motor`]: the least thrust the plan gives each motor, as a fraction of its
    /// hover thrust (the 3-DoF problem keeps its vertical thrust above the same fraction of
    /// the weight). A plan that idles the motors — a steep descent at zero thrust — leaves the
    /// feedback no torque to hold the attitude with; a floor keeps that authority. Default 0.3;
    /// 0 gives the plan the motors' whole range. Ignored with [`Bounds::Paper`].
    pub motor_floor: f64,
    /// Move Problem 5's reference attitude, where it is out of the vehicle's reach from the
    /// pinned boundary states, to the nearest reachable attitude (with the plan's own torque
    /// authority, [`QfcpWorkspace::torque_authority`](crate::workspace::QfcpWorkspace::torque_authority)).
    /// A reference the vehicle cannot turn to in time empties the trust region about it and
    /// costs widening re-solves. Default true; false in the paper's set-up (its method: Problem
    /// 4's attitudes as they are).
    pub fit_reference: bool,
    /// Solve each problem's equality relaxation (its bounds and trust regions dropped: one
    /// linear solve) first, and accept its optimum when it satisfies every dropped constraint —
    /// then it is the problem's optimum; when it violates linear rows only, continue with the
    /// active-set solve on the same factorisation, whose answers are taken only once checked
    /// (formulation §3.5a); otherwise solve the whole problem. Default true; false always runs
    /// the interior-point solve (the same answers, several times slower).
    pub relaxation_first: bool,
}

impl Default for QfcpSettings {
    fn default() -> Self {
        Self {
            nodes: 10,
            duration: 2.0,
            approach: Approach::Two,
            form: DeviationForm::Attitude,
            bounds: Bounds::Motor,
            w1: 1.0,
            w2: 1.0,
            regularisation: 1e-4,
            trust_angle: 0.1,
            trust_thrust: None,
            trust_retries: 5,
            yaw: YawSchedule::Boundary,
            tolerance: 1e-8,
            refine_iterations: 0,
            refine_tolerance: 1e-6,
            resim_substeps: 50,
            relaxation_first: true,
            fit_reference: true,
            motor_floor: 0.3,
        }
    }
}

impl QfcpSettings {
    /// The paper's reference set-up: its control bounds (u1 ∈ [−10, 40] N, u2..u4 ∈ [−20, 20])
    /// and Problem 4's attitudes as the 6-DoF reference; otherwise [`Default`]'s. What `aps
    /// qfcp`, the reproduction and the solver's tests run.
    pub fn paper() -> Self {
        Self {
            bounds: Bounds::Paper,
            fit_reference: false,
            ..Self::default()
        }
    }
}

fn bad(setting: &'static str, message: String) -> ControlError {
    ControlError::Setting { setting, message }
}

impl QfcpSettings {
    /// Checks every setting (node counts below the feasible minimum are a status, not an error).
    pub fn validate(&self) -> Result<(), ControlError> {
        if self.nodes < 2 || self.nodes > 100_000 {
            return Err(bad(
                "nodes",
                format!("must be from 2 to 100000, got {}", self.nodes),
            ));
        }
        if !(self.duration.is_finite() && self.duration > 0.0 && self.duration < 1e5) {
            return Err(bad(
                "duration",
                format!("must be a positive time in seconds, got {}", self.duration),
            ));
        }
        for (name, v) in [
            ("w1", self.w1),
            ("w2", self.w2),
            ("regularisation", self.regularisation),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(
                    "weights",
                    format!("{name} must be finite and ≥ 0, got {v}"),
                ));
            }
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.trust_angle) || !self.trust_thrust.is_none_or(positive) {
            return Err(bad(
                "trust region",
                format!(
                    "δX and δU must be positive, got {} and {:?}",
                    self.trust_angle, self.trust_thrust
                ),
            ));
        }
        if let YawSchedule::Constant(y) = self.yaw
            && !y.is_finite()
        {
            return Err(bad("yaw", format!("must be finite, got {y}")));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance < 1e-2) {
            return Err(bad(
                "tolerance",
                format!("must be in (0, 0.01), got {}", self.tolerance),
            ));
        }
        if !(self.refine_tolerance.is_finite() && self.refine_tolerance > 0.0) {
            return Err(bad(
                "refine_tolerance",
                format!("must be positive, got {}", self.refine_tolerance),
            ));
        }
        if self.resim_substeps == 0 {
            return Err(bad("resim_substeps", "must be at least 1".into()));
        }
        if !(self.motor_floor.is_finite() && (0.0..1.0).contains(&self.motor_floor)) {
            return Err(bad(
                "motor_floor",
                format!(
                    "must be a fraction of the hover thrust in [0, 1), got {}",
                    self.motor_floor
                ),
            ));
        }
        Ok(())
    }
}

/// Trapezoidal weights w = dt·[½, 1, …, 1, ½].
pub fn trapezoid_weights(n: usize, dt: f64) -> Vec<f64> {
    (0..n)
        .map(|k| if k == 0 || k + 1 == n { 0.5 * dt } else { dt })
        .collect()
}

/// Clarabel's settings for the QFCP's programs at `tolerance`.
pub(crate) fn solver_settings(tolerance: f64) -> DefaultSettings<f64> {
    let mut s = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .unwrap_or_default();
    s.verbose = false;
    s.presolve_enable = false;
    s.input_sparse_dropzeros = false;
    s.max_iter = 200;
    // Iterative refinement of the KKT solves costs about 40% of a re-solve on these well-scaled
    // problems and changed no figure of the reference sweep (N = 5..400); it stays off.
    s.iterative_refinement_enable = false;
    s.tol_gap_abs = tolerance;
    s.tol_gap_rel = tolerance;
    s.tol_feas = tolerance;
    s
}

/// Largest thrust magnitude of the 3-DoF cone under the chosen bounds.
pub(crate) fn thrust_limit(vehicle: &VehicleParams, bounds: Bounds) -> f64 {
    match bounds {
        Bounds::Paper => 40.0,
        Bounds::Motor => 4.0 * vehicle.f_max,
    }
}

/// Attitude and thrust recovered from a thrust vector for yaw ψ*.
pub fn recover_attitude(u: &Vector3<f64>, yaw: f64) -> (f64, f64, f64) {
    let u1 = u.norm();
    if u1 < 1e-12 {
        return (0.0, 0.0, 0.0);
    }
    let (s, c) = yaw.sin_cos();
    let phi = ((u.x * s - u.y * c) / u1).clamp(-1.0, 1.0).asin();
    let theta = (u.x * c + u.y * s).atan2(u.z);
    (u1, phi, theta)
}
