//! The simulation side of a mission ([`SimSide`]): the world and the referee that judges it,
//! and what the observer is told — everything but what answers the ticks. A step senses
//! ([`SimSide::sense`]) and applies the answer ([`SimSide::apply_answered`]); the step itself
//! is [`crate::step::step`].

use nalgebra::Point3;

use aps_autopilot::MissionArea;
use aps_autopilot::Tick;
use aps_core::camera::CameraFrame;
use aps_core::flowers::FlowerMap;
use aps_core::model::{GRAVITY, State};
use aps_core::vehicle::Vehicle;

use crate::event::Answered;
use crate::event::{Event, MissionObserver, Sample, Solver};
use crate::referee::Referee;
use crate::settings::{MissionError, MissionSettings};
use crate::setup::world_of;
use crate::summary::{MissionEnd, MissionSummary};
use crate::world::World;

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

    /// The second half of a step, with the answer `tick` to the last [`Self::sense`] (as
    /// [`Self::apply_answered`] of an answer on time).
    pub fn apply(
        &mut self,
        tick: &Tick,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        self.apply_answered(tick, &Answered::default(), stop, observer)
    }

    /// The second half of a step, with the answer `tick` to the last [`Self::sense`] and what
    /// the simulation side learnt of it (`answered`: late, a failsafe's takeover, landing or
    /// release): its events are judged and told (its plan too, when it replanned), then its
    /// motor commands drive the world for one period. Returns how the mission ended, once it
    /// has (`stop`: a stop request).
    pub fn apply_answered(
        &mut self,
        tick: &Tick,
        answered: &Answered,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        let t = self.world.time();
        if answered.late {
            self.referee.late_command();
        }
        if let Some(took) = &answered.took_over {
            self.referee.failsafe_took_over(&self.world, took);
            observer.event(
                t,
                &Event::Failsafe {
                    reason: took.reason.clone(),
                    reaction: took.reaction.as_secs_f64(),
                    hold: [took.hold.x, took.hold.y, took.hold.z],
                },
            );
        }
        if answered.landing {
            observer.event(t, &Event::FailsafeLanding);
        }
        if answered.released {
            self.referee.failsafe_released();
            observer.event(t, &Event::FailsafeReleased);
        }
        let lost = if answered.released {
            answered.lost_events
        } else {
            0
        };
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
            if !matches!(end, MissionEnd::Crashed(_)) {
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
        for judged in self.referee.credit_hold(world).into_iter().flatten() {
            observer.event(world.time(), &judged);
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

    /// Judges an agent that reports no visits: the referee credits its holds at flowers
    /// ([`Referee::credit_holds`], with the mission's dwell time).
    pub fn credit_holds(&mut self) {
        self.referee.credit_holds(self.settings.autopilot.dwell);
    }

    /// The summary so far, as if the mission had ended with `end` now (wall time 0).
    pub fn summary(&self, end: MissionEnd) -> MissionSummary {
        self.referee.summary(end, &self.world, 0.0)
    }

    /// The referee.
    pub fn referee(&self) -> &Referee {
        &self.referee
    }

    /// The mission's settings.
    pub fn settings(&self) -> &MissionSettings {
        &self.settings
    }

    /// Vehicles in the world: one drone answers each ([`crate::step::step`]).
    pub fn vehicles(&self) -> usize {
        1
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
