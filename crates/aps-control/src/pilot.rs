//! The flight controller of a mission: hop after hop, each flown by the shrinking-horizon MPC
//! ([`crate::mpc`]) with the hover-LQR [`Tracker`] closing the loop at its own rate.
//!
//! A hop to a target at rest lasts max(min hop time, distance / cruise speed) (formulation §4), so its
//! node count N = T/dt + 1 varies; the MPC of each node count is built the first time it is
//! needed and kept (set-up cost once, allocation-free re-solves afterwards). Once a hop's time is
//! up, the tracker holds the target (hover).
//!
//! ```
//! use aps_control::pilot::{Pilot, PilotSettings};
//! use aps_control::qfcp::rest_state;
//! use aps_core::clock::MonotonicClock;
//! use aps_core::model::QuadModel;
//! use aps_core::vehicle::VehicleParams;
//! use nalgebra::Vector3;
//!
//! let v = VehicleParams::paper();
//! let model = QuadModel::from_vehicle(&v);
//! let mut pilot = Pilot::new(&v, PilotSettings::default()).unwrap();
//! let mut x = rest_state([0.0, 0.0, 1.0]);
//! let duration = pilot.start_hop(&x, &rest_state([1.0, 0.5, 1.2])).unwrap();
//! let h = pilot.period();
//! let mut t = 0.0;
//! while t < duration + 1.0 {
//!     let out = pilot.control(t, &x, &MonotonicClock::new()).unwrap();
//!     x = model.rk4_step(&x, &out.control, &out.control, h, &Vector3::zeros());
//!     t += h;
//! }
//! assert!((x.fixed_rows::<3>(0) - Vector3::new(1.0, 0.5, 1.2)).norm() < 0.02);
//! ```

use aps_core::clock::Clock;
use aps_core::model::{Control, POS, State};
use aps_core::vehicle::{Vehicle, VehicleSpec};

use crate::ControlError;
use crate::mpc::{FlightMpc, MpcAction, MpcSettings};
use crate::qfcp::QfcpSettings;
use crate::tracker::{Tracker, TrackerSettings};

/// Settings of the pilot.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PilotSettings {
    /// The QFCP of each hop; `nodes` and `duration` are set per hop (they are not read from a
    /// configuration). Default: Approach 2 with motor bounds (what a real vehicle can produce).
    pub qfcp: QfcpSettings,
    /// Node step dt (s). Default (`None`): from the vehicle's attitude authority
    /// ([`PilotSettings::control_figures`]) — the paper's 0.2 s for the paper's vehicle, finer
    /// for a small, quick one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Intervals between re-solves (m). Default (`None`): the paper's re-solve interval of
    /// 0.4 s over dt (2 for the paper's vehicle).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steps_per_solve: Option<usize>,
    /// Shortest hop (s). Default 2 (the paper's).
    pub min_hop_time: f64,
    /// Speed that sets the time of long hops (m/s). Default 1.5.
    pub cruise_speed: f64,
    /// Longest hop (s); a longer flight must be split into hops by the caller. Default 30.
    pub max_hop_time: f64,
    /// The feedback layer. Default on.
    pub feedback: bool,
    /// Its settings.
    pub tracker: TrackerSettings,
}

impl Default for PilotSettings {
    fn default() -> Self {
        Self {
            qfcp: QfcpSettings::default(),
            dt: None,
            steps_per_solve: None,
            min_hop_time: 2.0,
            cruise_speed: 1.5,
            max_hop_time: 30.0,
            feedback: true,
            tracker: TrackerSettings::default(),
        }
    }
}

/// The largest attitude change (rad) full differential thrust may make within one node step,
/// ½·α·dt², for the node step derived from a vehicle. The QFCP applies its torques piecewise
/// linearly between nodes: a vehicle that can turn much further than this in one step follows
/// the plan's torques into attitudes the linearisation never saw. Calibrated on the fleet in
/// `data/vehicles/` (100-flower missions at the default wind, before the tracker modelled the
/// motor lag): at dt = 0.2 s the paper's vehicle (0.77 rad) and the Iris (1.21) fly, the
/// Hummingbird (1.71), the 250 racer (3.9) and the Crazyflie (10.6) crash; at their derived
/// steps (all ≤ 1 rad) they fly.
pub const MAX_TURN_PER_NODE: f64 = 1.0;

/// The paper's re-solve interval (s): 2 node steps of 0.2 s. Derived re-solve counts keep it.
pub const RESOLVE_INTERVAL: f64 = 0.4;

/// The re-solve count that keeps [`RESOLVE_INTERVAL`] at node step `dt` (at least 1).
fn resolve_steps(dt: f64) -> usize {
    ((RESOLVE_INTERVAL / dt).round() as usize).max(1)
}

/// Finest and coarsest node steps derived from a vehicle (s).
pub const DT_RANGE: (f64, f64) = (0.05, 0.2);

/// The control figures a pilot uses for one vehicle, and where each came from.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ControlFigures {
    /// The vehicle's attitude authority α (rad/s², [`aps_core::vehicle::DerivedFigures`]).
    pub angular_acceleration: f64,
    /// The node step (s).
    pub dt: f64,
    /// Whether `dt` was derived from the vehicle (false: set in the settings).
    pub dt_derived: bool,
    /// Intervals between re-solves.
    pub steps_per_solve: usize,
    /// Whether it was derived (false: set).
    pub steps_derived: bool,
    /// ½·α·dt²: how far full differential thrust turns the vehicle in one node step (rad).
    pub turn_per_node: f64,
    /// The angle trust region δX (rad; the same for every vehicle, see
    /// [`QfcpSettings::trust_angle`]).
    pub trust_angle: f64,
    /// The thrust trust region δU (N).
    pub trust_thrust: f64,
    /// Whether δU was derived from the vehicle's weight (false: set).
    pub trust_thrust_derived: bool,
    /// Roll and pitch angular accelerations (rad/s²) the fitted reference attitude may call on
    /// ([`QfcpSettings::fit_reference`]): [`crate::workspace::REACH_SHARE`] of what the plan's
    /// bounds allow at hover; `None` when the fit is off.
    pub reference_authority: Option<[f64; 2]>,
    /// The least thrust the plan gives a motor (N; [`QfcpSettings::motor_floor`] of the hover
    /// thrust, the smallest over the motors); `None` with the paper's bounds.
    pub motor_floor: Option<f64>,
}

impl PilotSettings {
    /// The node step and re-solve count for `vehicle`: as set, or derived. The derived node
    /// step is the largest in [`DT_RANGE`], on the tracker's period grid, with
    /// ½·α·dt² ≤ [`MAX_TURN_PER_NODE`]; the derived re-solve count keeps
    /// [`RESOLVE_INTERVAL`]. Errors when the result does not fit the shortest hop.
    pub fn control_figures(&self, vehicle: &Vehicle) -> Result<ControlFigures, ControlError> {
        let alpha = vehicle
            .derived()
            .map(|d| d.angular_acceleration)
            .unwrap_or(0.0);
        let period = self.tracker.period();
        let (lo, hi) = DT_RANGE;
        let dt = match self.dt {
            Some(dt) => dt,
            None if alpha > 0.0 => {
                let raw = (2.0 * MAX_TURN_PER_NODE / alpha).sqrt();
                let on_grid = if period > 0.0 && period.is_finite() {
                    (raw / period + 1e-9).floor() * period
                } else {
                    raw
                };
                on_grid.clamp(lo, hi)
            }
            None => hi,
        };
        let steps = match self.steps_per_solve {
            Some(m) => m,
            None => resolve_steps(dt),
        };
        let figures = ControlFigures {
            angular_acceleration: alpha,
            dt,
            dt_derived: self.dt.is_none(),
            steps_per_solve: steps,
            steps_derived: self.steps_per_solve.is_none(),
            turn_per_node: 0.5 * alpha * dt * dt,
            trust_angle: self.qfcp.trust_angle,
            trust_thrust: self
                .qfcp
                .trust_thrust
                .unwrap_or_else(|| crate::problem::trust_thrust_for(vehicle.mass)),
            trust_thrust_derived: self.qfcp.trust_thrust.is_none(),
            reference_authority: if self.qfcp.fit_reference {
                let a = crate::workspace::plan_torque_authority(vehicle, &self.qfcp)?;
                Some(a.map(|v| crate::workspace::REACH_SHARE * v))
            } else {
                None
            },
            motor_floor: crate::workspace::plan_motor_floor(vehicle, &self.qfcp)?,
        };
        self.check_steps(dt, steps)?;
        Ok(figures)
    }

    /// The settings with the node step and re-solve count resolved for `vehicle`.
    pub fn resolved(&self, vehicle: &Vehicle) -> Result<Self, ControlError> {
        let f = self.control_figures(vehicle)?;
        Ok(Self {
            dt: Some(f.dt),
            steps_per_solve: Some(f.steps_per_solve),
            ..self.clone()
        })
    }

    fn check_steps(&self, dt: f64, steps: usize) -> Result<(), ControlError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ControlError::Setting {
                setting: "dt",
                message: format!("must be positive and finite, got {dt}"),
            });
        }
        let nodes = (self.min_hop_time / dt).round() as usize + 1;
        if nodes < 6 {
            return Err(ControlError::Setting {
                setting: "dt",
                message: format!(
                    "the shortest hop ({} s) must span at least 5 node steps; got dt = {} s",
                    self.min_hop_time, dt
                ),
            });
        }
        if steps == 0 || steps >= nodes - 1 {
            return Err(ControlError::Setting {
                setting: "steps_per_solve",
                message: format!(
                    "must be from 1 to {} (the shortest hop's intervals − 1), got {}",
                    nodes - 2,
                    steps
                ),
            });
        }
        Ok(())
    }

    /// Checks the settings (a node step or re-solve count left to the vehicle is checked
    /// when the pilot is built, [`Self::control_figures`]).
    pub fn validate(&self) -> Result<(), ControlError> {
        for (setting, v) in [
            ("dt", self.dt.unwrap_or(DT_RANGE.1)),
            ("min_hop_time", self.min_hop_time),
            ("cruise_speed", self.cruise_speed),
            ("max_hop_time", self.max_hop_time),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::Setting {
                    setting,
                    message: format!("must be positive and finite, got {v}"),
                });
            }
        }
        if self.max_hop_time < self.min_hop_time {
            return Err(ControlError::Setting {
                setting: "max_hop_time",
                message: format!(
                    "must be at least min_hop_time = {} s, got {}",
                    self.min_hop_time, self.max_hop_time
                ),
            });
        }
        if let Some(dt) = self.dt {
            let steps = self.steps_per_solve.unwrap_or_else(|| resolve_steps(dt));
            self.check_steps(dt, steps)?;
        } else if self.steps_per_solve == Some(0) {
            return Err(ControlError::Setting {
                setting: "steps_per_solve",
                message: "must be at least 1, got 0".into(),
            });
        }
        self.tracker.validate()?;
        Ok(())
    }
}

/// What [`Pilot::control`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotOutput {
    /// The control to apply until the next call.
    pub control: Control,
    /// The reference state being tracked.
    pub reference: State,
    /// When this call re-solved the QFCP: what the MPC did and how long it took (s).
    pub solve: Option<(MpcAction, f64)>,
}

#[derive(Debug, Clone, Copy)]
struct Hop {
    nodes: usize,
    next_k: usize,
}

/// Flies hops with the MPC and the tracker (see the module docs).
#[derive(Debug)]
pub struct Pilot {
    settings: PilotSettings,
    /// The node step and re-solve count in use ([`PilotSettings::control_figures`]).
    figures: ControlFigures,
    /// One MPC for every hop length: its re-solve workspaces are kept by nodes left.
    mpc: FlightMpc,
    tracker: Tracker,
    hop: Option<Hop>,
    points: Vec<(f64, Control)>,
}

impl Pilot {
    /// A pilot for `vehicle`. The MPC's workspaces for the shortest hop are built here; longer
    /// hops build the missing ones when first flown.
    pub fn new(vehicle: &impl VehicleSpec, settings: PilotSettings) -> Result<Self, ControlError> {
        settings.validate()?;
        let vehicle = vehicle.checked()?.into_owned();
        let tracker = Tracker::new(&vehicle, settings.tracker)?;
        let figures = settings.control_figures(&vehicle)?;
        let nodes = Self::nodes_for(settings.min_hop_time, figures.dt);
        let mpc = FlightMpc::new(
            &vehicle,
            MpcSettings {
                qfcp: QfcpSettings {
                    nodes,
                    duration: (nodes - 1) as f64 * figures.dt,
                    ..settings.qfcp.clone()
                },
                steps_per_solve: figures.steps_per_solve,
                min_nodes: 6,
                // The tracker flies the last plan to the target.
                replan_last_interval: false,
            },
        )?;
        let mut p = Self {
            settings,
            figures,
            mpc,
            tracker,
            hop: None,
            points: Vec::new(),
        };
        p.set_nodes(nodes)?;
        Ok(p)
    }

    /// The settings.
    pub fn settings(&self) -> &PilotSettings {
        &self.settings
    }

    /// The node step and re-solve count in use, and where they came from.
    pub fn control_figures(&self) -> &ControlFigures {
        &self.figures
    }

    /// The period at which [`Self::control`] should be called (s): the tracker's.
    pub fn period(&self) -> f64 {
        self.settings.tracker.period()
    }

    /// The tracker.
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// The duration of a hop over `distance` metres (s).
    pub fn hop_time(&self, distance: f64) -> f64 {
        let s = &self.settings;
        (distance / s.cruise_speed).clamp(s.min_hop_time, s.max_hop_time)
    }

    /// Nodes of a hop of `duration` at node step `dt`.
    fn nodes_for(duration: f64, dt: f64) -> usize {
        (duration / dt).ceil() as usize + 1
    }

    /// Sets the MPC to hops of `nodes` nodes (its workspaces are shared between hop lengths)
    /// and reserves the control-point buffer for them.
    fn set_nodes(&mut self, nodes: usize) -> Result<(), ControlError> {
        self.mpc.set_nodes(nodes)?;
        self.points
            .reserve((nodes + 2).saturating_sub(self.points.len()));
        Ok(())
    }

    /// Starts a hop from the measured state `x` to `target` (a state, normally at rest); returns
    /// its duration (s). Hop time 0 is now.
    pub fn start_hop(&mut self, x: &State, target: &State) -> Result<f64, ControlError> {
        self.start_hop_slower(x, target, 1.0)
    }

    /// [`Self::start_hop`] with the hop's time stretched `slower` times (≥ 1; at most the
    /// longest hop): a hop flown again after a recovery. Returns its duration (s).
    pub fn start_hop_slower(
        &mut self,
        x: &State,
        target: &State,
        slower: f64,
    ) -> Result<f64, ControlError> {
        if !(slower.is_finite() && slower >= 1.0) {
            return Err(ControlError::Input(format!(
                "a hop can be stretched by a factor ≥ 1, got {slower}"
            )));
        }
        if !x.iter().chain(target.iter()).all(|v| v.is_finite()) {
            return Err(ControlError::Input(
                "the state or the hop target has a non-finite entry".into(),
            ));
        }
        let d = (target.fixed_rows::<3>(POS) - x.fixed_rows::<3>(POS)).norm();
        let time =
            (self.hop_time(d) * slower).min(self.settings.max_hop_time.max(self.hop_time(d)));
        let nodes = Self::nodes_for(time, self.figures.dt);
        self.set_nodes(nodes)?;
        self.mpc.start_hop(*target);
        self.hop = Some(Hop { nodes, next_k: 0 });
        Ok((nodes - 1) as f64 * self.figures.dt)
    }

    /// The duration of the current hop (s), if one has started.
    pub fn hop_duration(&self) -> Option<f64> {
        self.hop.map(|h| (h.nodes - 1) as f64 * self.figures.dt)
    }

    /// The control at hop time `t` (s since [`Self::start_hop`]) for the measured state `x`:
    /// re-solves the QFCP when a re-solve instant has come, then tracks the plan (after the
    /// hop's end: holds its target). Calling it before any [`Self::start_hop`] is an error.
    /// `clock` times the re-solves (the caller owns time).
    pub fn control(
        &mut self,
        t: f64,
        x: &State,
        clock: &dyn Clock,
    ) -> Result<PilotOutput, ControlError> {
        if !x.iter().all(|v| v.is_finite()) || !t.is_finite() {
            return Err(ControlError::Input(
                "the measured state or the time is not finite".into(),
            ));
        }
        let Some(mut hop) = self.hop else {
            return Err(ControlError::Input(
                "no hop has been started (call start_hop first)".into(),
            ));
        };
        // The control-point buffer goes back into `self` on every path, errors included, so
        // that its capacity (reserved at set-up) is never lost.
        let mut points = std::mem::take(&mut self.points);
        let out = self.step(t, x, &mut hop, &mut points, clock);
        self.points = points;
        if out.is_ok() {
            self.hop = Some(hop);
        }
        out
    }

    /// [`Self::control`] after its input checks, with the hop and the buffer held by the caller.
    fn step(
        &mut self,
        t: f64,
        x: &State,
        hop: &mut Hop,
        points: &mut Vec<(f64, Control)>,
        clock: &dyn Clock,
    ) -> Result<PilotOutput, ControlError> {
        let dt = self.figures.dt;
        let m = self.figures.steps_per_solve;
        let feedback = self.settings.feedback;
        let mut solve = None;
        let mpc = &mut self.mpc;
        if hop.next_k + 1 < hop.nodes && t >= hop.next_k as f64 * dt - 1e-9 {
            let before = mpc.solve_times().len();
            let action = mpc.controls_into(hop.next_k, x, points, clock)?;
            // This call's solve time, if it solved (none at the hop's end, where the plan is kept).
            let times = mpc.solve_times();
            let seconds = if times.len() > before {
                times.last().copied().unwrap_or(0.0)
            } else {
                0.0
            };
            solve = Some((action, seconds));
            hop.next_k += m;
        }
        let (reference, u_ref) = mpc.reference(t);
        let control = if feedback {
            self.tracker.control(x, &reference, &u_ref)?
        } else if u_ref.iter().all(|v| v.is_finite()) {
            u_ref
        } else {
            return Err(ControlError::NonFinite {
                what: "the plan's control",
            });
        };
        Ok(PilotOutput {
            control,
            reference,
            solve,
        })
    }
}
