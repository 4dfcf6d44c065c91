//! The coupled pollination mission (formulation §4): the onboard [`Autopilot`] (planner,
//! flight controller, detection map, survey) flying in the simulated [`World`] (rapier vehicle,
//! wind, detector, estimate noise), judged by the [`Referee`], in lock step one pilot period at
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

use nalgebra::{Point3, Vector4};

use aps_autopilot::{Autopilot, Command, MissionArea, Tick};
use aps_control::qfcp::rest_state;
use aps_core::camera::CameraFrame;
use aps_core::clock::Clock;
use aps_core::flowers::{FieldBounds, Flower, FlowerMap};
use aps_core::model::{GRAVITY, State};
use aps_core::random::stream_seed;
use aps_core::vehicle::{Vehicle, VehicleSpec};

use crate::SimError;
pub use crate::event::{Event, MissionObserver, NoObserver, Sample, Solver};
use crate::referee::Referee;
pub use crate::settings::{EstimateNoise, Hold, MissionError, MissionSettings};
pub use crate::summary::{
    ErrorStats, FlowerOutcome, FlowerRecord, MissionEnd, MissionSummary, TimeStats,
};
use crate::world::{World, WorldSettings};

/// Where a mission over `map` takes place and the state at take-off (on the ground at the
/// start): the field (given, or the map's bounding box when the map is known up front), checked
/// to hold every flower. The world side and a separate autopilot process compute it alike.
pub fn take_off(
    map: &FlowerMap,
    settings: &MissionSettings,
) -> Result<(MissionArea, State), MissionError> {
    let field = match settings.field {
        Some(f) => f,
        None if map.is_empty() => {
            return Err(MissionError::Map(
                "the map is empty and no field is given: nothing to fly over".into(),
            ));
        }
        // Only a drone that knows the map up front may take the field from it: with
        // perception on, the flowers are what it is looking for.
        None if settings.autopilot.perception => {
            return Err(MissionError::Setting {
                setting: "field",
                message: "a perception mission needs the field it surveys (the true map is not known onboard); give `field`".into(),
            });
        }
        None => map.bounding_box(),
    };
    check_map_in_field(map, &field)?;
    let area = MissionArea::new(field, settings.start, settings.end);
    // The airframe rests on its 5 cm contact ball.
    let s = area.start;
    Ok((area, rest_state([s.x, s.y, s.z.max(0.05)])))
}

/// What the autopilot knows of the flowers before take-off: the whole map without perception,
/// nothing with it (it discovers them).
pub fn known_flowers<'m>(map: &'m FlowerMap, settings: &MissionSettings) -> &'m [Flower] {
    if settings.autopilot.perception {
        &[]
    } else {
        map.flowers()
    }
}

/// The autopilot of a mission over `map`, on the ground at the take-off point, as
/// [`Mission::new`] builds it: for a caller that runs it alone (the autopilot node, Python).
pub fn autopilot_of(
    vehicle: &Vehicle,
    map: &FlowerMap,
    settings: &MissionSettings,
) -> Result<Autopilot, MissionError> {
    let (area, x0) = take_off(map, settings)?;
    Ok(Autopilot::new(
        vehicle,
        settings.autopilot.clone(),
        settings.onboard_camera(),
        area,
        known_flowers(map, settings),
        &x0,
    )?)
}

/// The world of a mission over `map` (its wind, detector and estimate noise drawn from the
/// mission's seed, stepped every `period`), with the mission area and the state at take-off:
/// what [`SimSide`] flies, for a caller that steps the world itself.
pub fn world_of(
    vehicle: &Vehicle,
    map: &FlowerMap,
    settings: &MissionSettings,
    period: f64,
) -> Result<(World, MissionArea, State), MissionError> {
    let (area, x0) = take_off(map, settings)?;
    let mut sim = settings.sim;
    sim.wind.seed = stream_seed(settings.seed, "wind");
    let world_settings = WorldSettings {
        sim,
        detector: settings.detector,
        perception: settings.autopilot.perception,
        estimate_noise: settings.estimate_noise,
        hold: settings.hold,
        period,
        detector_seed: stream_seed(settings.seed, "detector"),
        noise_seed: stream_seed(settings.seed, "estimate"),
    };
    let world = World::new(vehicle, map, area.field, &world_settings, &x0)?;
    Ok((world, area, x0))
}

/// Checks that every flower of `map` lies in `field` (a mission's world must fit its field).
pub fn check_map_in_field(map: &FlowerMap, field: &FieldBounds) -> Result<(), MissionError> {
    match map
        .flowers()
        .iter()
        .find(|f| !field.contains(f.position.x, f.position.y))
    {
        Some(f) => Err(MissionError::Map(format!(
            "flower {} at ({:.2}, {:.2}) is outside the field x ∈ [{}, {}], y ∈ [{}, {}]; fix the map or widen the field",
            f.id, f.position.x, f.position.y, field.x_min, field.x_max, field.y_min, field.y_max
        ))),
        None => Ok(()),
    }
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
/// [`World`] judged by the [`Referee`]), stepped in lock step one pilot period at a time
/// ([`Mission::step`]):
///
/// ```text
/// World ──estimate, camera frame──▶ Autopilot::tick ──motor commands──▶ World::step
///   │                                   │ events
///   └──────── truth ──────────▶ Referee::observe ──judged events──▶ observer (log, progress)
/// ```
///
/// A step is [`SimSide::sense`], the autopilot's tick, then [`SimSide::apply`]: a runtime that
/// puts the autopilot in another process calls the same two halves around a message exchange.
#[derive(Debug)]
pub struct Mission {
    sim: SimSide,
    autopilot: Autopilot,
    /// The autopilot's answer, reused by every step.
    tick: Tick,
}

/// What the world side hands the autopilot for one tick (with the camera frame,
/// [`SimSide::camera_frame`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensed {
    /// Mission time (s).
    pub time: f64,
    /// The state estimate.
    pub estimate: State,
}

impl Sensed {
    /// Where the estimate places the vehicle (and its camera) (m).
    pub fn position(&self) -> Point3<f64> {
        Point3::new(self.estimate[0], self.estimate[1], self.estimate[2])
    }
}

/// The simulation side of a mission: the world and the referee that judges it, and what the
/// observer is told. Everything but the autopilot.
#[derive(Debug)]
pub struct SimSide {
    world: World,
    referee: Referee,
    settings: MissionSettings,
    log_every: u64,
    vehicle: Vehicle,
    ground: f64,
    period: f64,
    /// The estimate handed out by the last [`Self::sense`] (the camera frame is placed at it).
    sensed: Point3<f64>,
}

impl SimSide {
    /// Builds and checks the world side; returns it with the mission area and the state at
    /// take-off, from which the autopilot is built.
    pub fn new(
        vehicle: &Vehicle,
        map: &FlowerMap,
        settings: &MissionSettings,
        period: f64,
    ) -> Result<(Self, MissionArea, State), MissionError> {
        settings.validate()?;
        let weight = vehicle.mass * GRAVITY;
        if 4.0 * vehicle.f_max < 1.2 * weight {
            return Err(MissionError::CannotLift {
                thrust: 4.0 * vehicle.f_max,
                weight,
            });
        }
        let wind = &settings.sim.wind;
        let envelope = vehicle.envelope(wind.steady.norm(), wind.gust_std);
        if settings.check_envelope
            && let Some(limit) = envelope.exceeded()
        {
            return Err(MissionError::Envelope {
                vehicle: vehicle.name.clone(),
                steady: envelope.steady,
                gust_std: envelope.gust_std,
                design_wind: envelope.design_wind,
                tilt_deg: envelope.hold_tilt.to_degrees(),
                throttle_pct: 100.0 * envelope.hold_throttle,
                limit: limit.describe(),
                max_design_wind: envelope.max_design_wind,
            });
        }
        let (world, area, x0) = world_of(vehicle, map, settings, period)?;
        let referee = Referee::new(map, settings, area.field);
        let log_every = ((1.0 / settings.log_rate_hz) / period).round().max(1.0) as u64;
        let side = Self {
            world,
            referee,
            settings: settings.clone(),
            log_every,
            vehicle: vehicle.clone(),
            ground: area.start.z,
            period,
            sensed: Point3::new(x0[0], x0[1], x0[2]),
        };
        Ok((side, area, x0))
    }

    /// Tells the observer what the scene is.
    pub fn start(&mut self, observer: &mut dyn MissionObserver) {
        observer.start(self.world.detector(), &self.settings, self.referee.field());
    }

    /// The first half of a step: the time and the state estimate for the autopilot (the
    /// camera frame taken with them is [`Self::camera_frame`]); the observer gets the frame's
    /// true detections.
    pub fn sense(&mut self, observer: &mut dyn MissionObserver) -> Sensed {
        let time = self.world.time();
        let estimate = self.world.estimate();
        if self.world.frame().is_some_and(|f| !f.is_empty()) {
            observer.detections(time, self.world.true_frame());
        }
        let sensed = Sensed { time, estimate };
        self.sensed = sensed.position();
        sensed
    }

    /// The camera frame of the last [`Self::sense`], if one was taken, placed where that
    /// estimate puts the camera (the onboard side knows no better).
    pub fn camera_frame(&self) -> Option<CameraFrame<'_>> {
        self.world.frame_at(self.sensed)
    }

    /// A wall time as recorded: 0 when timings are off.
    pub fn timed(&self, seconds: f64) -> f64 {
        self.referee.timed(seconds)
    }

    /// The second half of a step, with the autopilot's answer `tick` to the last
    /// [`Self::sense`]: its events are judged and told (its plan too, when it replanned), then
    /// its motor commands drive the world for one period. Returns how the mission ended, once
    /// it has (`stop`: a stop request).
    pub fn apply(
        &mut self,
        tick: &Tick,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        self.apply_after(tick, 0, stop, observer)
    }

    /// [`Self::apply`] of the tick that takes the vehicle back from the failsafe: its first
    /// `lost` events are those a lost autopilot sent for a tick it never answered, the rest
    /// the answering autopilot's (which, resumed from a checkpoint, begin with its repeats).
    pub fn apply_after(
        &mut self,
        tick: &Tick,
        lost: usize,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        let t = self.world.time();
        for (i, e) in tick.events().iter().enumerate() {
            if lost > 0 && i == lost {
                self.referee.autopilot_back();
            }
            match e {
                aps_autopilot::Event::PlanChanged { seconds } => {
                    observer.solve(t, Solver::Planner, self.timed(*seconds), "replanned");
                    if let Some(plan) = tick.plan() {
                        observer.plan(t, plan.candidates, plan.points);
                    }
                }
                aps_autopilot::Event::Progress {
                    handled,
                    known,
                    frontier,
                } => observer.progress(t, *handled, *known, *frontier),
                _ => {}
            }
            if let Some(judged) = self.referee.observe(t, e, &self.world) {
                observer.event(t, &judged);
            }
        }
        let world = &mut self.world;
        if tick.done {
            // Motors off: let it come to rest, then judge the landing.
            world.rest(0.5)?;
            let end = self.referee.landing(world);
            if end == MissionEnd::Completed {
                observer.event(world.time(), &Event::Landed);
            }
            return Ok(Some(end));
        }
        if let Some((action, seconds)) = tick.solve {
            self.referee.control_solve(seconds);
            let seconds = self.referee.timed(seconds);
            observer.solve(t, Solver::Control, seconds, &format!("{action:?}"));
        }
        self.referee.watch(&world.truth(), &tick.reference);
        world.step(&tick.motors)?;
        if world.ticks().is_multiple_of(self.log_every) {
            observer.sample(&Sample {
                time: world.time(),
                state: world.truth(),
                reference: tick.reference,
                control: tick.control,
                motor_forces: world.motor_forces(),
                wind: world.wind(),
            });
        }
        Ok(self.referee.check(world, stop))
    }

    /// Ends the mission that ended with `end`: tells the observer, and returns the summary;
    /// `wall` is the wall time it took (s).
    pub fn finish(
        self,
        end: MissionEnd,
        wall: f64,
        observer: &mut dyn MissionObserver,
    ) -> MissionSummary {
        if end != MissionEnd::Completed {
            observer.event(self.world.time(), &Event::Ended { end: end.clone() });
        }
        let summary = self.referee.summary(end, &self.world, wall);
        observer.finish(&summary);
        summary
    }

    /// The pilot period: mission time per step (s).
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Records a motor command that missed its tick in real time (counted in the summary).
    pub fn late_command(&mut self) {
        self.referee.late_command();
    }

    /// Records that the world's failsafe took the vehicle over (counted in the summary, told
    /// to the observer as [`Event::Failsafe`]).
    pub fn failsafe_took_over(
        &mut self,
        reason: &str,
        reaction: std::time::Duration,
        hold: Point3<f64>,
        observer: &mut dyn MissionObserver,
    ) {
        self.referee.failsafe_took_over(&self.world);
        observer.event(
            self.world.time(),
            &Event::Failsafe {
                reason: reason.to_string(),
                reaction: reaction.as_secs_f64(),
                hold: [hold.x, hold.y, hold.z],
            },
        );
    }

    /// The simulated world (truth included).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The world, to disturb it (e.g. [`World::displace`]).
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// The vehicle.
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// Height of the ground at the take-off point (m).
    pub fn ground(&self) -> f64 {
        self.ground
    }
}

impl Mission {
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
        let (sim, area, x0) = SimSide::new(vehicle, map, settings, period)?;
        let autopilot = Autopilot::new(
            vehicle,
            settings.autopilot.clone(),
            settings.onboard_camera(),
            area,
            known_flowers(map, settings),
            &x0,
        )?;
        let tick = autopilot.new_tick();
        Ok(Self {
            sim,
            autopilot,
            tick,
        })
    }

    /// Tells the observer what the scene is and commands the take-off.
    pub fn start(&mut self, observer: &mut dyn MissionObserver) -> Result<(), MissionError> {
        self.sim.start(observer);
        self.autopilot.command(Command::Start)?;
        Ok(())
    }

    /// One pilot period: [`SimSide::sense`], the autopilot's tick, [`SimSide::apply`]. Returns
    /// how the mission ended, once it has (`stop`: a stop request).
    pub fn step(
        &mut self,
        clock: &dyn Clock,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        self.step_inner(clock, stop, observer, None)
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
        self.step_inner(clock, stop, observer, Some(motors))
    }

    fn step_inner(
        &mut self,
        clock: &dyn Clock,
        stop: bool,
        observer: &mut dyn MissionObserver,
        motors: Option<&Vector4<f64>>,
    ) -> Result<Option<MissionEnd>, MissionError> {
        let input = self.sim.sense(observer);
        self.autopilot.tick(
            input.time,
            &input.estimate,
            self.sim.camera_frame().as_ref(),
            clock,
            &mut self.tick,
        )?;
        if let Some(m) = motors {
            self.tick.motors = *m;
        }
        self.sim.apply(&self.tick, stop, observer)
    }

    /// The autopilot's answer in the last step.
    pub fn last_tick(&self) -> &Tick {
        &self.tick
    }

    /// Ends the mission that ended with `end` (from [`Self::step`], or a stop of the caller's):
    /// tells the observer, and returns the summary; `wall` is the wall time it took (s).
    pub fn finish(
        self,
        end: MissionEnd,
        wall: f64,
        observer: &mut dyn MissionObserver,
    ) -> MissionSummary {
        self.sim.finish(end, wall, observer)
    }

    /// A wall time as recorded: 0 when timings are off.
    pub fn timed(&self, seconds: f64) -> f64 {
        self.sim.timed(seconds)
    }

    /// The simulated world (truth included).
    pub fn world(&self) -> &World {
        self.sim.world()
    }

    /// The world, to disturb it (e.g. [`World::displace`]).
    pub fn world_mut(&mut self) -> &mut World {
        self.sim.world_mut()
    }

    /// The autopilot.
    pub fn autopilot(&self) -> &Autopilot {
        &self.autopilot
    }

    /// The autopilot, to command it ([`Autopilot::command`]).
    pub fn autopilot_mut(&mut self) -> &mut Autopilot {
        &mut self.autopilot
    }
}
