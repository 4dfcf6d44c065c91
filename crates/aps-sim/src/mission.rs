//! The coupled pollination mission (formulation §4): the onboard [`Autopilot`] (planner,
//! flight controller, detection map, survey) flying in the simulated [`World`](crate::world::World) (rapier vehicle,
//! wind, detector, estimate noise), judged by the [`Referee`](crate::referee::Referee), in lock step one pilot period at
//! a time ([`Mission::step`]; [`fly_mission`] runs one to its end). ARCHITECTURE.md draws the
//! data flow.
//!
//! The mission logic is the autopilot's (see [`aps_autopilot`]); the outcome of each flower is
//! the referee's, on the truth: *pollinated* when the vehicle settled and stayed within the
//! reach tolerance of the true flower's pose through the dwell, *missed* when not, a *false
//! positive visited* when the candidate came from clutter, a *duplicate* when its flower was
//! already pollinated. A crash (ground impact, tilt, a non-finite state, leaving the field)
//! ends the mission with that outcome; so do the time limit and a stop request (Ctrl-C). The
//! summary is always returned, partial if the mission ended early.
//!
//! Every random draw comes from the mission seed, so the same seed and settings give the same
//! mission bit for bit; wall-clock figures (solve times) come from the injected [`Clock`] and
//! are recorded only when `record_timings` is on.

use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::Vector4;

use aps_autopilot::{Autopilot, Command, Tick};
use aps_core::clock::Clock;
use aps_core::flowers::FlowerMap;
use aps_core::vehicle::{Vehicle, VehicleSpec};

use crate::SimError;
pub use crate::event::{Event, MissionObserver, NoObserver, Sample, Solver};
pub use crate::settings::{EstimateNoise, Hold, ImagesSettings, MissionError, MissionSettings};
pub use crate::setup::{autopilot_of, check_map_in_field, known_flowers, take_off, world_of};
pub use crate::side::{Sensed, SimSide};
pub use crate::step::{Answer, Answered, Drone, Lockstep, Takeover};
pub use crate::summary::{
    ErrorStats, FlowerOutcome, FlowerRecord, MissionEnd, MissionSummary, TimeStats,
};

/// Flies a whole mission on the system clock, with no stop and no observer: [`fly_mission`]
/// for a caller that needs only the summary.
pub fn fly(
    vehicle: &impl VehicleSpec,
    map: &FlowerMap,
    settings: &MissionSettings,
) -> Result<MissionSummary, MissionError> {
    fly_mission(
        vehicle,
        map,
        settings,
        &aps_core::clock::MonotonicClock::new(),
        None,
        &mut NoObserver,
    )
}

/// Flies a mission over the true flowers of `map` with `vehicle` (see [`Mission`]) to its end.
/// `clock` measures wall time only; `stop` (e.g. set by a Ctrl-C handler) ends the mission at
/// the next control step.
pub fn fly_mission(
    vehicle: &impl VehicleSpec,
    map: &FlowerMap,
    settings: &MissionSettings,
    clock: &dyn Clock,
    stop: Option<&AtomicBool>,
    observer: &mut dyn MissionObserver,
) -> Result<MissionSummary, MissionError> {
    let t_wall = clock.now();
    let mut mission = Mission::new(vehicle, map, settings)?;
    mission.start(observer)?;
    let end = loop {
        let stop = stop.is_some_and(|s| s.load(Ordering::Relaxed));
        if let Some(end) = mission.step(clock, stop, observer)? {
            break end;
        }
    };
    let wall = mission.timed((clock.now() - t_wall).as_secs_f64());
    Ok(mission.finish(end, wall, observer))
}

/// A mission in progress: the [`Autopilot`] flying in the simulated world ([`SimSide`]: the
/// [`World`](crate::world::World) judged by the [`Referee`](crate::referee::Referee)), stepped
/// in lock step one pilot period at a time ([`Lockstep::step`], which is [`crate::step::step`]):
///
/// ```text
/// World ──estimate, camera frame──▶ Autopilot::tick ──motor commands──▶ World::step
///   │                                   │ events
///   └──────── truth ──────────▶ Referee::observe ──judged events──▶ observer (log, progress)
/// ```
///
/// The world node (`aps_runtime::world_node`) steps the same way with an autopilot in another
/// process answering the ticks.
pub type Mission = Lockstep<Autopilot>;

impl Lockstep<Autopilot> {
    /// Builds and checks the three parts before take-off.
    pub fn new(
        vehicle: &impl VehicleSpec,
        map: &FlowerMap,
        settings: &MissionSettings,
    ) -> Result<Self, MissionError> {
        settings.validate()?;
        // Checked once; the autopilot, its pilot and MPCs, and the world take it as it is.
        let vehicle = vehicle.checked().map_err(SimError::from)?;
        let vehicle: &Vehicle = &vehicle;
        let period = settings.autopilot.pilot.tracker.period();
        let (sim, _, _) = SimSide::new(vehicle, map, settings, period)?;
        let autopilot = autopilot_of(vehicle, map, settings)?;
        let tick = autopilot.new_tick();
        Lockstep::from_parts(sim, vec![Drone::new(autopilot, tick)])
    }

    /// Tells the observer what the scene is and commands the take-off.
    pub fn start(&mut self, observer: &mut dyn MissionObserver) -> Result<(), MissionError> {
        self.sim.start(observer);
        for d in &mut self.drones {
            d.answerer_mut().command(Command::Start)?;
        }
        Ok(())
    }

    /// [`Self::step`] with the world driven by `motors` (N per motor; the motors clamp them to
    /// [0, F_max]) instead of the autopilot's commands: the autopilot still ticks (its plan,
    /// events and hops go on, judged as usual), so that a controller of one's own can fly in
    /// its place. Forces that are not finite are refused. Once the autopilot is done (motors
    /// off) the mission ends as usual.
    pub fn step_with_motors(
        &mut self,
        clock: &dyn Clock,
        stop: bool,
        observer: &mut dyn MissionObserver,
        motors: &Vector4<f64>,
    ) -> Result<Option<MissionEnd>, MissionError> {
        if motors.iter().any(|f| !f.is_finite()) {
            return Err(MissionError::Setting {
                setting: "motors",
                message: format!("motor forces must be finite numbers (N), got {motors:?}"),
            });
        }
        for d in &mut self.drones {
            d.override_motors(*motors);
        }
        self.step(clock, stop, observer)
    }

    /// The autopilot's answer in the last step.
    pub fn last_tick(&self) -> &Tick {
        self.drones[0].last_tick()
    }

    /// The autopilot.
    pub fn autopilot(&self) -> &Autopilot {
        self.drones[0].answerer()
    }

    /// The autopilot, to command it ([`Autopilot::command`]).
    pub fn autopilot_mut(&mut self) -> &mut Autopilot {
        self.drones[0].answerer_mut()
    }
}
