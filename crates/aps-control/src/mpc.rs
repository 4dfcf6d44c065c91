//! Shrinking-horizon flight MPC for one hop (formulation §3.8).
//!
//! The hop of duration T has N nodes at step dt. At node 0 the controller solves the QFCP over
//! all N nodes; it applies the first `steps_per_solve` intervals of the plan, measures the state,
//! and re-solves from the measured state over the nodes that remain, and so on. When fewer than
//! `min_nodes` remain (the 6-DoF problem needs 6), the paper "skipped" the solve; here the
//! remaining time is re-planned on `min_nodes` finer nodes instead, so the wind is still fought
//! to the end of the hop. When a solve fails the last plan is kept, or the vehicle hovers if
//! there is none.
//!
//! The controller is a plain struct: the caller owns the clock and the vehicle (simulated or
//! real) and calls [`FlightMpc::controls`] at the re-solve instants.

use aps_core::clock::Clock;
use aps_core::model::{ATT, Control, QuadModel, State};
use aps_core::vehicle::{Vehicle, VehicleSpec};

use crate::ControlError;
use crate::qfcp::QfcpSettings;
use crate::workspace::{Outcome, QfcpWorkspace};

/// Settings of the flight MPC.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSettings {
    /// The QFCP of the whole hop: `nodes` = N and `duration` = T. Default N = 11, T = 2 s
    /// (dt = 0.2 s, the paper's demo).
    pub qfcp: QfcpSettings,
    /// Intervals applied between re-solves (m). Default 2 (re-solve every 0.4 s).
    pub steps_per_solve: usize,
    /// Fewest nodes of a re-solve: with fewer left, the remaining time is re-planned on this
    /// many finer nodes. Default 6.
    pub min_nodes: usize,
    /// Re-plan also when no more than one re-solve interval (m steps) is left. Default true.
    /// Such a plan must meet the target exactly, at rest, from wherever the vehicle is within
    /// m·dt; it rarely can (in the default mission 121 of 130 were infeasible, each after
    /// three 6-DoF attempts), and the last plan is kept anyway. A pilot, whose tracker holds
    /// the last plan to the target, sets it false.
    pub replan_last_interval: bool,
}

impl Default for MpcSettings {
    fn default() -> Self {
        Self {
            qfcp: QfcpSettings {
                nodes: 11,
                duration: 2.0,
                ..QfcpSettings::paper()
            },
            steps_per_solve: 2,
            min_nodes: 6,
            replan_last_interval: true,
        }
    }
}

impl MpcSettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), ControlError> {
        self.qfcp.validate()?;
        if self.steps_per_solve == 0 || self.steps_per_solve >= self.qfcp.nodes {
            return Err(ControlError::Setting {
                setting: "steps_per_solve",
                message: format!(
                    "must be from 1 to nodes − 1 = {}, got {}",
                    self.qfcp.nodes - 1,
                    self.steps_per_solve
                ),
            });
        }
        if self.min_nodes < 6 {
            return Err(ControlError::Setting {
                setting: "min_nodes",
                message: format!(
                    "the 6-DoF problem needs at least 6 nodes, got {}",
                    self.min_nodes
                ),
            });
        }
        Ok(())
    }

    /// The node step dt (s).
    pub fn dt(&self) -> f64 {
        self.qfcp.duration / (self.qfcp.nodes - 1) as f64
    }
}

/// What one call of the controller did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MpcAction {
    /// Re-solved from the measured state.
    Solved,
    /// At the end of the hop: kept the last plan.
    KeptPlan,
    /// The solve failed: kept the last plan.
    SolveFailedKeptPlan,
    /// The solve failed and there was no plan: hover.
    Hover,
    /// The solver reported success but its plan has a NaN or infinite entry: the plan was
    /// discarded (the last plan kept, or hover without one) and counted
    /// ([`FlightMpc::non_finite_solutions`]).
    NonFiniteDiscarded,
}

/// The shrinking-horizon controller of one hop. Every solver it will need is built in
/// [`FlightMpc::new`] (or [`FlightMpc::set_nodes`]); a re-solve only overwrites numbers (see
/// [`QfcpWorkspace`]).
///
/// The re-solve with r nodes left is the same problem whatever the hop's length (r nodes, or
/// `min_nodes` when fewer, over (r − 1)·dt), so its workspace is kept by r: hops of another
/// length at the same node step reuse every workspace already built and build only the
/// missing ones.
#[derive(Debug)]
pub struct FlightMpc {
    settings: MpcSettings,
    vehicle: Vehicle,
    /// The workspace for r nodes left at index r (built on first need; never dropped).
    workspaces: Vec<Option<QfcpWorkspace>>,
    hover: Control,
    target: State,
    /// Where the vehicle hovers while the hop has no plan (its first solve failed): at rest
    /// where that solve found it.
    hold: Option<State>,
    /// The plan: hop times (s from the hop's start), controls and states.
    plan_t: Vec<f64>,
    plan: Vec<Control>,
    plan_x: Vec<State>,
    solve_seconds: Vec<f64>,
    non_finite: u64,
}

impl FlightMpc {
    /// A controller for `vehicle` (checked once here, not per re-solve workspace).
    pub fn new(vehicle: &impl VehicleSpec, settings: MpcSettings) -> Result<Self, ControlError> {
        settings.validate()?;
        let vehicle = vehicle.checked()?.into_owned();
        let hover = QuadModel::from_vehicle(&vehicle).hover_control();
        let mut mpc = Self {
            settings,
            vehicle,
            workspaces: Vec::new(),
            hover,
            target: State::zeros(),
            hold: None,
            plan_t: Vec::new(),
            plan: Vec::new(),
            plan_x: Vec::new(),
            solve_seconds: Vec::new(),
            non_finite: 0,
        };
        mpc.build_workspaces()?;
        Ok(mpc)
    }

    /// Re-targets the controller to hops of `nodes` nodes at the same node step (the hop's
    /// duration becomes (nodes − 1)·dt). Workspaces built for other hop lengths are reused;
    /// only the missing ones are built, so after every hop length has been seen this
    /// allocates nothing. The current hop, if any, is abandoned: call [`Self::start_hop`].
    pub fn set_nodes(&mut self, nodes: usize) -> Result<(), ControlError> {
        if nodes == self.settings.qfcp.nodes {
            return Ok(());
        }
        let dt = self.settings.dt();
        let settings = MpcSettings {
            qfcp: QfcpSettings {
                nodes,
                duration: nodes.saturating_sub(1) as f64 * dt,
                ..self.settings.qfcp.clone()
            },
            ..self.settings.clone()
        };
        settings.validate()?;
        self.settings = settings;
        self.build_workspaces()?;
        self.start_hop(self.target);
        Ok(())
    }

    /// Builds the missing workspaces of the re-solve instants k = 0, m, 2m, … of the current
    /// node count, and reserves the plan buffers.
    fn build_workspaces(&mut self) -> Result<(), ControlError> {
        let (n, m, dt) = (
            self.settings.qfcp.nodes,
            self.settings.steps_per_solve,
            self.settings.dt(),
        );
        if self.workspaces.len() <= n {
            self.workspaces.resize_with(n + 1, || None);
        }
        let mut k = 0;
        while self.resolves_at(k) {
            let remaining = n - k;
            if self.workspaces[remaining].is_none() {
                let s = QfcpSettings {
                    nodes: remaining.max(self.settings.min_nodes),
                    duration: (remaining - 1) as f64 * dt,
                    ..self.settings.qfcp.clone()
                };
                self.workspaces[remaining] = Some(QfcpWorkspace::new(&self.vehicle, &s)?);
            }
            k += m;
        }
        let most = n.max(self.settings.min_nodes);
        self.plan_t.reserve(most.saturating_sub(self.plan_t.len()));
        self.plan.reserve(most.saturating_sub(self.plan.len()));
        self.plan_x.reserve(most.saturating_sub(self.plan_x.len()));
        let solves = n / m + 1;
        self.solve_seconds
            .reserve(solves.saturating_sub(self.solve_seconds.len()));
        Ok(())
    }

    /// Whether node k (a multiple of m) is a re-solve instant: at least 2 nodes left, and more
    /// than one re-solve interval unless [`MpcSettings::replan_last_interval`].
    fn resolves_at(&self, k: usize) -> bool {
        let (n, m) = (self.settings.qfcp.nodes, self.settings.steps_per_solve);
        k + 2 <= n && (self.settings.replan_last_interval || k == 0 || n - 1 - k > m)
    }

    /// Starts a hop to `target` (the plan is made at the first call of [`Self::controls`]).
    pub fn start_hop(&mut self, target: State) {
        self.target = target;
        self.hold = None;
        self.solve_seconds.clear();
        self.plan.clear();
        self.plan_t.clear();
        self.plan_x.clear();
    }

    /// The target of the current hop.
    pub fn target(&self) -> &State {
        &self.target
    }

    /// The hop's duration T (s).
    pub fn duration(&self) -> f64 {
        self.settings.qfcp.duration
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// Called at node `k` (a multiple of `steps_per_solve`) with the measured state: re-solves
    /// from it and returns what it did and the control profile until node k + m as (hop time,
    /// control) points — the coarse nodes plus any finer plan nodes between them — to be applied
    /// piecewise linearly. `clock` times the solve (the caller owns time).
    pub fn controls(
        &mut self,
        k: usize,
        x: &State,
        clock: &dyn Clock,
    ) -> Result<(MpcAction, Vec<(f64, Control)>), ControlError> {
        let mut out = Vec::with_capacity(self.settings.qfcp.nodes.max(self.settings.min_nodes) + 2);
        let action = self.controls_into(k, x, &mut out, clock)?;
        Ok((action, out))
    }

    /// [`Self::controls`] into a caller-owned buffer: with its capacity reserved up front
    /// (nodes + 2), a re-solve allocates nothing in this crate.
    pub fn controls_into(
        &mut self,
        k: usize,
        x: &State,
        out: &mut Vec<(f64, Control)>,
        clock: &dyn Clock,
    ) -> Result<MpcAction, ControlError> {
        let n = self.settings.qfcp.nodes;
        let m = self.settings.steps_per_solve;
        let dt = self.settings.dt();
        if !x.iter().all(|v| v.is_finite()) {
            return Err(ControlError::Input(
                "the measured state has a non-finite entry".into(),
            ));
        }
        let mut action = MpcAction::KeptPlan;
        let ws = if k.is_multiple_of(m) && self.resolves_at(k) {
            self.workspaces.get_mut(n - k).and_then(Option::as_mut)
        } else {
            None
        };
        if let Some(ws) = ws {
            let t = clock.now();
            let (outcome, _) = ws.solve(x, &self.target, clock)?;
            if self.solve_seconds.len() < self.solve_seconds.capacity() {
                self.solve_seconds.push((clock.now() - t).as_secs_f64());
            }
            // Only a "solved" plan is checked: a failed solve is discarded anyway.
            let finite = || {
                ws.controls()
                    .iter()
                    .all(|u| u.iter().all(|v| v.is_finite()))
                    && ws.states().iter().all(|x| x.iter().all(|v| v.is_finite()))
            };
            if outcome == Outcome::Solved && !finite() {
                self.non_finite += 1;
                action = MpcAction::NonFiniteDiscarded;
            } else if outcome == Outcome::Solved {
                let t0 = k as f64 * dt;
                self.plan_t.clear();
                self.plan.clear();
                self.plan_x.clear();
                for (j, (u, x)) in ws.controls().iter().zip(ws.states()).enumerate() {
                    self.plan_t.push(t0 + j as f64 * ws.dt());
                    self.plan.push(*u);
                    self.plan_x.push(*x);
                }
                action = MpcAction::Solved;
            } else {
                action = if self.plan.is_empty() {
                    if self.hold.is_none() {
                        let mut hold = State::zeros();
                        hold.fixed_rows_mut::<3>(0).copy_from(&x.fixed_rows::<3>(0));
                        hold[ATT + 2] = x[ATT + 2];
                        self.hold = Some(hold);
                    }
                    MpcAction::Hover
                } else {
                    MpcAction::SolveFailedKeptPlan
                };
            }
        }
        let (ta, tb) = (k as f64 * dt, (k + m).min(n - 1) as f64 * dt);
        out.clear();
        out.push((ta, self.sample(ta)));
        for (t, u) in self.plan_t.iter().zip(&self.plan) {
            if *t > ta + 1e-9 && *t < tb - 1e-9 {
                out.push((*t, *u));
            }
        }
        out.push((tb, self.sample(tb)));
        Ok(action)
    }

    /// The reference (state, control) of the current plan at hop time `t`, for a feedback
    /// layer such as [`crate::tracker::Tracker`]: positions and angles by cubic Hermite
    /// interpolation with their rates, rates and controls linear between plan nodes. Before the
    /// first plan it is the hop's target at rest with hover controls — unless a solve of this
    /// hop has failed without a plan: then it is the position where that solve found the
    /// vehicle, at rest (a hover where it is, not a saturated dash at the target). After the
    /// plan's end it is the target (so a tracker holds the target once the hop is over).
    pub fn reference(&self, t: f64) -> (State, Control) {
        let (ts, xs) = (&self.plan_t, &self.plan_x);
        let last = ts.len().saturating_sub(1);
        if ts.is_empty() {
            return (self.hold.unwrap_or(self.target), self.hover);
        }
        if t >= ts[last] - 1e-12 {
            return (self.target, self.hover);
        }
        if t <= ts[0] {
            return (xs[0], self.plan[0]);
        }
        let i = ts.iter().position(|&tk| tk >= t).unwrap_or(last).max(1);
        let h = ts[i] - ts[i - 1];
        let s = ((t - ts[i - 1]) / h).clamp(0.0, 1.0);
        let (a, b) = (&xs[i - 1], &xs[i]);
        let (h00, h10, h01, h11) = (
            2.0 * s * s * s - 3.0 * s * s + 1.0,
            s * s * s - 2.0 * s * s + s,
            -2.0 * s * s * s + 3.0 * s * s,
            s * s * s - s * s,
        );
        let mut x = a + (b - a) * s;
        for j in 0..6 {
            x[j] = h00 * a[j] + h10 * h * a[j + 6] + h01 * b[j] + h11 * h * b[j + 6];
        }
        (x, self.sample(t))
    }

    /// The plan's control at hop time `t`, linear between plan nodes; hover without a plan.
    fn sample(&self, t: f64) -> Control {
        let (ts, us) = (&self.plan_t, &self.plan);
        match ts.iter().position(|&tk| tk >= t - 1e-9) {
            None => us.last().copied().unwrap_or(self.hover),
            Some(0) => us.first().copied().unwrap_or(self.hover),
            Some(i) => {
                let a = (t - ts[i - 1]) / (ts[i] - ts[i - 1]);
                us[i - 1] + (us[i] - us[i - 1]) * a.clamp(0.0, 1.0)
            }
        }
    }

    /// The time (s) of every solve of the current hop (cleared by [`Self::start_hop`]).
    pub fn solve_times(&self) -> &[f64] {
        &self.solve_seconds
    }

    /// How many solves reported success with a non-finite plan (discarded), over the
    /// controller's life.
    pub fn non_finite_solutions(&self) -> u64 {
        self.non_finite
    }
}
