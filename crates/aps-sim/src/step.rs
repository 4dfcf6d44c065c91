//! One mission step, written once ([`step`]):
//!
//! ```text
//! world.sense ──time, estimate, camera──▶ answer (a Tick) ──▶ referee.observe ──▶ world.step
//! ```
//!
//! Whatever answers a tick is an [`Answer`]: the in-process [`Autopilot`] ([`crate::mission::Mission`]),
//! an autopilot in another process over the bus (`aps_runtime::world_node`, whose failsafe
//! answers while it is lost), an agent's own commands (the Gymnasium core, [`crate::env`]).
//! They are given only what a drone has — the time, the state estimate and the camera's output
//! — and write everything they decided into one [`Tick`]; what only the simulation side may
//! know of the answer (it came late, a failsafe took over) comes back as [`Answered`].
//!
//! [`Lockstep`] holds the world side and its drones and steps them; the in-process mission is
//! `Lockstep<Autopilot>`. The step takes a slice of drones, one per vehicle of the world: a
//! world of one vehicle, or a fleet's (several vehicles in one physics scene, a referee each,
//! [`SimSide::fleet`]) through the same function.

use nalgebra::Vector4;

use aps_autopilot::{Autopilot, Tick};
use aps_core::camera::CameraFrame;
use aps_core::clock::Clock;

use crate::event::MissionObserver;
pub use crate::event::{Answered, Takeover};
use crate::settings::MissionError;
use crate::side::{Sensed, SimSide};
use crate::summary::{FleetSummary, MissionEnd, MissionSummary};
use crate::world::World;

/// What answers a tick: given what a drone has, it decides the motor commands (and the rest of
/// a [`Tick`]).
pub trait Answer {
    /// Its errors (a mission error is one of them).
    type Error: From<MissionError>;

    /// Answers the tick of `sensed` (time and state estimate) and `frame` (the camera's
    /// output, if it took a frame), writing the answer into `tick` (a buffer reused from tick
    /// to tick: [`Tick::clear`] it first when it holds events); `clock` times any work it does.
    fn answer(
        &mut self,
        sensed: &Sensed,
        frame: Option<&CameraFrame<'_>>,
        clock: &dyn Clock,
        tick: &mut Tick,
    ) -> Result<Answered, Self::Error>;
}

impl Answer for Autopilot {
    type Error = MissionError;

    fn answer(
        &mut self,
        sensed: &Sensed,
        frame: Option<&CameraFrame<'_>>,
        clock: &dyn Clock,
        tick: &mut Tick,
    ) -> Result<Answered, MissionError> {
        if let Some(soc) = sensed.soc {
            self.battery(soc)?;
        }
        self.tick(sensed.time, &sensed.estimate, frame, clock, tick)?;
        Ok(Answered::default())
    }
}

/// What answers through a borrow answers as itself (a caller that keeps its answerer, e.g. an
/// autopilot owned elsewhere, steps it without handing it over).
impl<A: Answer + ?Sized> Answer for &mut A {
    type Error = A::Error;

    fn answer(
        &mut self,
        sensed: &Sensed,
        frame: Option<&CameraFrame<'_>>,
        clock: &dyn Clock,
        tick: &mut Tick,
    ) -> Result<Answered, A::Error> {
        (**self).answer(sensed, frame, clock, tick)
    }
}

/// One drone of a [`Lockstep`]: what answers its ticks and its last answer.
#[derive(Debug)]
pub struct Drone<A> {
    answer: A,
    tick: Tick,
    motors: Option<Vector4<f64>>,
}

impl<A> Drone<A> {
    /// A drone answered by `answer`, its answers written into `tick` (a buffer made with room
    /// for them, e.g. [`Autopilot::new_tick`]).
    pub fn new(answer: A, tick: Tick) -> Self {
        Self {
            answer,
            tick,
            motors: None,
        }
    }

    /// What answers its ticks.
    pub fn answerer(&self) -> &A {
        &self.answer
    }

    /// What answers its ticks, to command it.
    pub fn answerer_mut(&mut self) -> &mut A {
        &mut self.answer
    }

    /// Its answer in the last step.
    pub fn last_tick(&self) -> &Tick {
        &self.tick
    }

    /// What answers its ticks and its tick buffer, given back.
    pub fn into_parts(self) -> (A, Tick) {
        (self.answer, self.tick)
    }

    /// Drives its vehicle in the next step with `motors` (N) instead of its answer's commands
    /// (the answer is still judged): a controller of one's own flying in the answerer's place.
    pub fn override_motors(&mut self, motors: Vector4<f64>) {
        self.motors = Some(motors);
    }
}

/// One pilot period of `drones` against the world side `sim` (see the module docs): for each
/// drone in turn, the world senses its vehicle, the drone answers, its referee and the observer
/// take the answer; then the world steps once with every vehicle's motor commands. Returns how
/// the mission ended, once it has (`stop`: a stop request). `drones` must hold one drone per
/// vehicle of the world, in the vehicles' order; a fleet's drone whose part is over (landed,
/// crashed) is no longer asked.
pub fn step<A: Answer>(
    sim: &mut SimSide,
    drones: &mut [Drone<A>],
    clock: &dyn Clock,
    stop: bool,
    observer: &mut dyn MissionObserver,
) -> Result<Option<MissionEnd>, A::Error> {
    check_drones(sim, drones.len())?;
    let fleet = drones.len() > 1;
    for (i, d) in drones.iter_mut().enumerate() {
        if sim.is_over(i) {
            continue;
        }
        if fleet {
            observer.drone(i);
        }
        let sensed = sim.sense(i, observer);
        let answered = {
            let frame = sim.camera_frame(i);
            d.answer
                .answer(&sensed, frame.as_ref(), clock, &mut d.tick)?
        };
        if let Some(m) = d.motors.take() {
            d.tick.motors = m;
        }
        if let Some(end) = sim.judge(i, &d.tick, &answered, observer)? {
            return Ok(Some(end));
        }
    }
    Ok(sim.advance(stop, observer)?)
}

fn check_drones(sim: &SimSide, n: usize) -> Result<(), MissionError> {
    if n == sim.vehicles() {
        return Ok(());
    }
    Err(MissionError::Setting {
        setting: "drones",
        message: format!(
            "the world flies {} vehicle(s) and {n} drone(s) were given: give one drone per vehicle",
            sim.vehicles()
        ),
    })
}

/// The world side and the drones that fly in it, stepped in lock step ([`step`]).
#[derive(Debug)]
pub struct Lockstep<A> {
    pub(crate) sim: SimSide,
    pub(crate) drones: Vec<Drone<A>>,
}

impl<A: Answer> Lockstep<A> {
    /// The world side `sim` with `drones`, one per vehicle of its world.
    pub fn from_parts(sim: SimSide, drones: Vec<Drone<A>>) -> Result<Self, MissionError> {
        check_drones(&sim, drones.len())?;
        Ok(Self { sim, drones })
    }

    /// One pilot period ([`step`]). Returns how the mission ended, once it has (`stop`: a stop
    /// request).
    pub fn step(
        &mut self,
        clock: &dyn Clock,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, A::Error> {
        step(&mut self.sim, &mut self.drones, clock, stop, observer)
    }
}

impl<A> Lockstep<A> {
    /// Ends a fleet's mission that ended with `end` (from [`Self::step`], or a stop of the
    /// caller's): each vehicle's summary and the fleet's figures ([`SimSide::finish_fleet`]);
    /// `wall` is the wall time it took (s).
    pub fn finish_fleet(
        self,
        end: MissionEnd,
        wall: f64,
        observer: &mut dyn MissionObserver,
    ) -> FleetSummary {
        self.sim.finish_fleet(end, wall, observer)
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

    /// The world side.
    pub fn sim(&self) -> &SimSide {
        &self.sim
    }

    /// The simulated world (truth included).
    pub fn world(&self) -> &World {
        self.sim.world()
    }

    /// The world, to disturb it (e.g. [`World::displace`]).
    pub fn world_mut(&mut self) -> &mut World {
        self.sim.world_mut()
    }

    /// The drones.
    pub fn drones(&self) -> &[Drone<A>] {
        &self.drones
    }

    /// The drones, to command them.
    pub fn drones_mut(&mut self) -> &mut [Drone<A>] {
        &mut self.drones
    }
}
