//! The core of a reinforcement-learning environment ([`Env`]; Python's `aps.gym`): an agent
//! flies the vehicle of a mission's world, either by choosing where to hop next (flown by the
//! autopilot's [`Pilot`]: MPC and tracker) or by commanding the four motors itself, and the
//! referee credits its holds at flowers ([`crate::referee::Referee::credit_holds`]).
//!
//! Each control period is the mission's one step ([`crate::step::step`]) with the agent
//! ([`Agent`]) answering; the observation is the state estimate and the camera's detections of
//! the last second, nearest first. A flower pollinated earns 1 and the energy spent costs
//! `energy_weight` per N²·s of ∫u1² dt. An episode ends when every flower is pollinated or the
//! mission ends (a crash, leaving the field, its time limit), and is cut at `max_time`.

use std::collections::VecDeque;

use nalgebra::{Point3, Vector3, Vector4};

use aps_autopilot::Tick;
use aps_control::pilot::Pilot;
use aps_control::qfcp::rest_state;
use aps_core::camera::CameraFrame;
use aps_core::clock::Clock;
use aps_core::flowers::FlowerMap;
use aps_core::model::State;
use aps_core::vehicle::{Vehicle, VehicleSpec};

use crate::SimError;
use crate::config::{ConfigError, MissionConfig, Overrides};
use crate::event::{Answered, Event, MissionObserver};
use crate::settings::{MissionError, MissionSettings};
use crate::side::{Sensed, SimSide};
use crate::step::{Answer, Drone, Lockstep};
use crate::summary::{MissionEnd, MissionSummary};

/// Why an environment could not be made or reset.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The mission (its settings, its world, a step).
    #[error(transparent)]
    Mission(#[from] MissionError),
    /// The mission configuration (a new episode's map or settings).
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// What an action is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionMode {
    /// A target (x, y, z in m), flown to rest by the pilot and held for the dwell time: one
    /// step is a few seconds of flight.
    Hop,
    /// Four motor forces (N, clipped to [0, F_max]) for one control period.
    Motors,
}

/// Settings of an [`Env`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvSettings {
    /// What an action is.
    pub action: ActionMode,
    /// Detections kept in the observation (the nearest ones; ≥ 1).
    pub max_detections: usize,
    /// Reward cost per N²·s of ∫u1² dt (≥ 0).
    pub energy_weight: f64,
    /// Mission seconds after which an episode is truncated (> 0).
    pub max_time: f64,
}

impl Default for EnvSettings {
    fn default() -> Self {
        Self {
            action: ActionMode::Hop,
            max_detections: 16,
            energy_weight: 1e-4,
            max_time: 300.0,
        }
    }
}

impl EnvSettings {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), MissionError> {
        let bad = |setting, message: String| Err(MissionError::Setting { setting, message });
        if self.max_detections < 1 {
            return bad(
                "max_detections",
                format!("must be at least 1, got {}", self.max_detections),
            );
        }
        if !(self.energy_weight.is_finite() && self.energy_weight >= 0.0) {
            return bad(
                "energy_weight",
                format!("must be a number ≥ 0, got {}", self.energy_weight),
            );
        }
        if !(self.max_time.is_finite() && self.max_time > 0.0) {
            return bad(
                "max_time",
                format!(
                    "must be a positive number of seconds, got {}",
                    self.max_time
                ),
            );
        }
        Ok(())
    }
}

/// The agent as what answers the ticks: the motors it commanded, or the pilot flying its hop.
#[derive(Debug)]
pub struct Agent {
    vehicle: Vehicle,
    pilot: Pilot,
    /// The motor forces of a motors action (N).
    motors: Vector4<f64>,
    /// Flying a hop: the hop time (s) of the next tick.
    hop: Option<f64>,
    /// The reference behind the last commands (the start point, at rest, before any hop).
    reference: State,
}

impl Answer for Agent {
    type Error = MissionError;

    fn answer(
        &mut self,
        sensed: &Sensed,
        _frame: Option<&CameraFrame<'_>>,
        clock: &dyn Clock,
        tick: &mut Tick,
    ) -> Result<Answered, MissionError> {
        tick.clear();
        tick.solve = None;
        tick.done = false;
        match &mut self.hop {
            Some(t) => {
                let out = self.pilot.control(*t, &sensed.estimate, clock)?;
                *t += self.pilot.period();
                self.reference = out.reference;
                tick.control = out.control;
                tick.motors = self
                    .vehicle
                    .mixer()
                    .forces_from_controls(&out.control)
                    .map(|f| f.clamp(0.0, self.vehicle.f_max));
                tick.solve = out.solve;
            }
            None => {
                tick.motors = self.motors;
                tick.control = aps_core::model::Control::zeros();
            }
        }
        tick.reference = self.reference;
        Ok(Answered::default())
    }
}

/// What one [`Env::step`] gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// Flowers pollinated less the energy's cost.
    pub reward: f64,
    /// Flowers pollinated in the step.
    pub pollinated: usize,
    /// The episode is over: every flower pollinated, or the mission ended.
    pub terminated: bool,
    /// The episode was cut at `max_time`.
    pub truncated: bool,
}

/// Counts the flowers the referee judged pollinated.
#[derive(Default)]
struct Gains {
    pollinated: usize,
}

impl MissionObserver for Gains {
    fn event(&mut self, _time: f64, e: &Event) {
        if matches!(e, Event::Pollinated { .. }) {
            self.pollinated += 1;
        }
    }
}

/// A pollination environment over one mission's world (see the module docs).
#[derive(Debug)]
pub struct Env {
    vehicle: Vehicle,
    map: FlowerMap,
    mission: MissionSettings,
    settings: EnvSettings,
    lockstep: Lockstep<Agent>,
    /// Detections of the last second: time and estimated position (m).
    seen: VecDeque<(f64, Point3<f64>)>,
    end: Option<MissionEnd>,
    pollinated: usize,
    energy: f64,
    low: [f64; 3],
    high: [f64; 3],
    /// The configuration a new episode's seed generates its map from, if it was given.
    config: Option<MissionConfig>,
}

impl Env {
    /// The environment of a mission over the true flowers of `map` (its world, seed and
    /// vehicle; the camera on), episodes as `settings` say.
    pub fn new(
        vehicle: &impl VehicleSpec,
        map: &FlowerMap,
        mission: &MissionSettings,
        settings: EnvSettings,
    ) -> Result<Self, MissionError> {
        settings.validate()?;
        let vehicle = vehicle.checked().map_err(SimError::from)?.into_owned();
        let mission = Self::mission_of(map, mission);
        let lockstep = Self::build(&vehicle, map, &mission)?;
        let mut env = Self {
            low: [0.0; 3],
            high: [0.0; 3],
            vehicle,
            map: map.clone(),
            mission,
            settings,
            lockstep,
            seen: VecDeque::new(),
            end: None,
            pollinated: 0,
            energy: 0.0,
            config: None,
        };
        env.bounds();
        Ok(env)
    }

    /// [`Self::new`] over the mission of `config` (its map, settings and seed): a new
    /// episode's seed ([`Self::reset`]) is the configuration's seed, so that a generated map is
    /// generated anew from it, as `aps mission --seed` would.
    pub fn from_config(
        vehicle: &impl VehicleSpec,
        config: &MissionConfig,
        settings: EnvSettings,
    ) -> Result<Self, EnvError> {
        let (map, field) = config.flower_map()?;
        let mission = config.settings(field)?;
        let mut env = Self::new(vehicle, &map, &mission, settings)?;
        env.config = Some(config.clone());
        Ok(env)
    }

    /// The mission an agent flies: the camera on for it, the referee judging on the true
    /// flowers, the field the map's when none is given.
    fn mission_of(map: &FlowerMap, mission: &MissionSettings) -> MissionSettings {
        let mut mission = mission.clone();
        mission.autopilot.perception = aps_autopilot::Perception::Detections;
        if mission.field.is_none() {
            mission.field = Some(map.bounding_box());
        }
        mission
    }

    /// The hop targets' box: the field, from 0.3 m above the ground to the survey altitude.
    fn bounds(&mut self) {
        let sim = self.lockstep.sim();
        let field = *sim.referee().field();
        let ground = sim.ground();
        let ceiling = sim.referee().ceiling();
        self.low = [field.x_min, field.y_min, ground + 0.3];
        self.high = [field.x_max, field.y_max, (ground + 3.0).max(ceiling)];
    }

    fn build(
        vehicle: &Vehicle,
        map: &FlowerMap,
        mission: &MissionSettings,
    ) -> Result<Lockstep<Agent>, MissionError> {
        let period = mission.autopilot.pilot.tracker.period();
        let (mut sim, _, x0) = SimSide::new(vehicle, map, mission, period)?;
        sim.credit_holds();
        let agent = Agent {
            vehicle: vehicle.clone(),
            pilot: Pilot::new(vehicle, mission.autopilot.pilot.clone())?,
            motors: Vector4::zeros(),
            hop: None,
            reference: rest_state([x0[0], x0[1], x0[2]]),
        };
        Lockstep::from_parts(sim, vec![Drone::new(agent, Tick::with_capacity(0, 0))])
    }

    /// Starts a new episode with the mission seed `seed` (wind, detector, estimate noise; and
    /// the map, when it is generated from a configuration's seed: [`Self::from_config`]).
    pub fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        match &mut self.config {
            Some(config) => {
                Overrides {
                    seed: Some(seed),
                    ..Overrides::default()
                }
                .apply(config)?;
                let (map, field) = if config.field.map.is_some() {
                    let field = self
                        .mission
                        .field
                        .unwrap_or_else(|| self.map.bounding_box());
                    (self.map.clone(), field)
                } else {
                    config.flower_map()?
                };
                self.mission = Self::mission_of(&map, &config.settings(field)?);
                self.map = map;
            }
            None => self.mission.seed = seed,
        }
        self.lockstep = Self::build(&self.vehicle, &self.map, &self.mission)?;
        self.bounds();
        self.seen.clear();
        self.end = None;
        self.pollinated = 0;
        self.energy = 0.0;
        Ok(())
    }

    /// The length of an action: 3 (hop) or 4 (motors).
    pub fn action_len(&self) -> usize {
        match self.settings.action {
            ActionMode::Hop => 3,
            ActionMode::Motors => 4,
        }
    }

    /// The bounds of an action.
    pub fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        match self.settings.action {
            ActionMode::Hop => (self.low.to_vec(), self.high.to_vec()),
            ActionMode::Motors => (vec![0.0; 4], vec![self.vehicle.f_max; 4]),
        }
    }

    /// The length of an observation: 12 + 4 × `max_detections`.
    pub fn observation_len(&self) -> usize {
        12 + 4 * self.settings.max_detections
    }

    /// Whether the episode is over (call [`Self::reset`]).
    pub fn is_over(&self) -> bool {
        self.end.is_some() || self.pollinated == self.map.len()
    }

    /// One action (see [`ActionMode`]; its values clipped to [`Self::action_bounds`]).
    pub fn step(&mut self, action: &[f64], clock: &dyn Clock) -> Result<StepOutcome, MissionError> {
        if self.is_over() {
            return Err(MissionError::Setting {
                setting: "action",
                message: "the episode has ended: call reset()".into(),
            });
        }
        if action.len() != self.action_len() || action.iter().any(|v| !v.is_finite()) {
            return Err(MissionError::Setting {
                setting: "action",
                message: format!(
                    "the action must be {} finite numbers, got {} values",
                    self.action_len(),
                    action.len()
                ),
            });
        }
        let (low, high) = self.action_bounds();
        let a: Vec<f64> = (0..action.len())
            .map(|i| action[i].clamp(low[i], high[i]))
            .collect();
        let mut gains = Gains::default();
        match self.settings.action {
            ActionMode::Motors => {
                self.agent_mut().motors = Vector4::new(a[0], a[1], a[2], a[3]);
                self.agent_mut().hop = None;
                self.tick(clock, &mut gains)?;
            }
            ActionMode::Hop => {
                let x = self.lockstep.world_mut().estimate(0);
                let target = rest_state([a[0], a[1], a[2]]);
                let agent = self.agent_mut();
                let duration = agent.pilot.start_hop(&x, &target)?;
                agent.hop = Some(0.0);
                let period = agent.pilot.period();
                // Fly the hop, settle, and hold for the dwell time: a flower there gets
                // pollinated.
                let hold = duration + 1.0 + self.mission.autopilot.dwell + 0.2;
                let mut t = 0.0;
                while t < hold && !self.is_over_with(&gains) {
                    self.tick(clock, &mut gains)?;
                    t += period;
                }
            }
        }
        self.pollinated += gains.pollinated;
        let energy = self.lockstep.world().energy(0).0;
        let reward = gains.pollinated as f64 - self.settings.energy_weight * (energy - self.energy);
        self.energy = energy;
        let terminated = self.is_over();
        let truncated = !terminated && self.lockstep.world().time() >= self.settings.max_time;
        Ok(StepOutcome {
            reward,
            pollinated: gains.pollinated,
            terminated,
            truncated,
        })
    }

    fn is_over_with(&self, gains: &Gains) -> bool {
        self.end.is_some() || self.pollinated + gains.pollinated == self.map.len()
    }

    fn agent_mut(&mut self) -> &mut Agent {
        self.lockstep.drones_mut()[0].answerer_mut()
    }

    /// One control period, then the camera's frame (if one was taken) into the memory.
    fn tick(&mut self, clock: &dyn Clock, gains: &mut Gains) -> Result<(), MissionError> {
        if let Some(end) = self.lockstep.step(clock, false, gains)? {
            self.end = Some(end);
        }
        let world = self.lockstep.world_mut();
        let t = world.time();
        if world.frame(0).is_some_and(|d| !d.is_empty()) {
            let x = world.estimate(0);
            let camera = Vector3::new(x[0], x[1], x[2]);
            if let Some(d) = world.frame(0) {
                self.seen
                    .extend(d.iter().map(|d| (t, Point3::from(camera + d.offset))));
            }
        }
        while self.seen.front().is_some_and(|s| s.0 < t - 1.0) {
            self.seen.pop_front();
        }
        Ok(())
    }

    /// The observation into `out` ([`Self::observation_len`] values): a state estimate
    /// (position, roll/pitch/yaw, velocity, angle rates), then per detection of the last second,
    /// nearest first, its estimated position (x, y, z) and 1 (rows of zeros when fewer).
    pub fn observe(&mut self, out: &mut [f64]) -> Result<(), MissionError> {
        if out.len() != self.observation_len() {
            return Err(MissionError::Setting {
                setting: "observation",
                message: format!(
                    "the buffer holds {} values, an observation {}",
                    out.len(),
                    self.observation_len()
                ),
            });
        }
        let x = self.lockstep.world_mut().estimate(0);
        out.fill(0.0);
        out[..12].copy_from_slice(x.as_slice());
        let at = Point3::new(x[0], x[1], x[2]);
        let mut near: Vec<(f64, Point3<f64>)> = self
            .seen
            .iter()
            .map(|(_, p)| ((p - at).norm(), *p))
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (row, (_, p)) in out[12..].chunks_exact_mut(4).zip(near) {
            row.copy_from_slice(&[p.x, p.y, p.z, 1.0]);
        }
        Ok(())
    }

    /// Mission time (s).
    pub fn time(&self) -> f64 {
        self.lockstep.world().time()
    }

    /// Flowers pollinated in the episode.
    pub fn pollinated(&self) -> usize {
        self.pollinated
    }

    /// How the mission ended, if it did (a crash, leaving the field, its time limit).
    pub fn end(&self) -> Option<&MissionEnd> {
        self.end.as_ref()
    }

    /// ∫ u1² dt (N²·s) and ∫ ΣFᵢ dt (N·s) of the episode.
    pub fn energy(&self) -> (f64, f64) {
        self.lockstep.world().energy(0)
    }

    /// The referee's summary of the episode so far.
    pub fn summary(&self) -> MissionSummary {
        let end = match &self.end {
            Some(e) => e.clone(),
            None if self.pollinated == self.map.len() => MissionEnd::Completed,
            None => MissionEnd::Interrupted,
        };
        self.lockstep.sim().summary(end)
    }

    /// The world side (the world and its referee).
    pub fn sim(&self) -> &SimSide {
        self.lockstep.sim()
    }
}
