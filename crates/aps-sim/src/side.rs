//! The simulation side of a mission ([`SimSide`]): the world and the referee that judges it,
//! and what the observer is told — everything but what answers the ticks. A step senses
//! ([`SimSide::sense`]) and applies the answer ([`SimSide::apply_answered`]); the step itself
//! is [`crate::step::step`].

use nalgebra::{Point3, Vector4};

use aps_autopilot::MissionArea;
use aps_autopilot::Tick;
use aps_core::camera::CameraFrame;
use aps_core::flowers::FlowerMap;
use aps_core::model::{Control, GRAVITY, State};
use aps_core::vehicle::Vehicle;

use crate::event::Answered;
use crate::event::{Event, MissionObserver, Sample, Solver};
use crate::referee::Referee;
use crate::settings::{MissionError, MissionSettings};
use crate::setup::world_of;
use crate::summary::{FleetFigures, FleetSummary, MissionEnd, MissionSummary};
use crate::world::World;

/// What the world side hands the autopilot for one tick (with the camera frame,
/// [`SimSide::camera_frame`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensed {
    /// Mission time (s).
    pub time: f64,
    /// The state estimate.
    pub estimate: State,
    /// The battery's state of charge (0–1; its monitor), if batteries are modelled.
    pub soc: Option<f64>,
}

impl Sensed {
    /// Where the estimate places the vehicle (and its camera) (m).
    pub fn position(&self) -> Point3<f64> {
        Point3::new(self.estimate[0], self.estimate[1], self.estimate[2])
    }
}

/// The simulation side of a mission: the world and the referees that judge it (one per
/// vehicle), and what the observer is told. Everything but the autopilots.
#[derive(Debug)]
pub struct SimSide {
    world: World,
    referees: Vec<Referee>,
    settings: MissionSettings,
    log_every: u64,
    vehicle: Vehicle,
    ground: f64,
    period: f64,
    /// Per vehicle: the estimate handed out by the last [`Self::sense`] (the camera frame is
    /// placed at it), its motor commands for the next world step, and how far it is.
    sensed: Vec<Point3<f64>>,
    motors: Vec<Vector4<f64>>,
    /// Per vehicle: the reference and controls of its last answer (for the samples).
    references: Vec<(State, Control)>,
    flight: Vec<Flight>,
    /// The fleet's separation rule and what the referee counted of it.
    separation: Separation,
    /// Per vehicle: when the battery swap it landed for is done (s).
    swap_due: Vec<Option<f64>>,
}

/// How far a fleet's vehicle is (a world of one vehicle ends with it instead).
#[derive(Debug, Clone, PartialEq)]
enum Flight {
    Flying,
    /// Its autopilot is done: motors off since then (s), coming to rest.
    Landing(f64),
    /// Its part is over: how, and when (s).
    Ended(MissionEnd, f64),
}

/// The separation between vehicles: the minimum (m) and, per pair, whether it is violated now.
#[derive(Debug, Clone, Default)]
struct Separation {
    minimum: f64,
    inside: Vec<bool>,
    violations: u64,
    closest: f64,
}

/// Seconds a landed vehicle rests with its motors off before its landing is judged.
pub const REST: f64 = 0.5;

impl SimSide {
    /// Builds and checks the world side; returns it with the mission area and the state at
    /// take-off, from which the autopilot is built.
    pub fn new(
        vehicle: &Vehicle,
        map: &FlowerMap,
        settings: &MissionSettings,
        period: f64,
    ) -> Result<(Self, MissionArea, State), MissionError> {
        check_vehicle(vehicle, settings)?;
        let (world, area, x0) = world_of(vehicle, map, settings, period)?;
        let side = Self::around(world, vehicle, map, settings, &area, period, 0.0);
        Ok((side, area, x0))
    }

    /// The world side of a fleet: one `vehicle` at each start state of `starts` over `map` in
    /// the field of `area`, a referee per vehicle, and `separation` (m) the minimum distance
    /// between two vehicles' centres below which the referee counts a violation.
    pub fn fleet(
        vehicle: &Vehicle,
        map: &FlowerMap,
        settings: &MissionSettings,
        period: f64,
        starts: &[State],
        separation: f64,
    ) -> Result<(Self, MissionArea), MissionError> {
        check_vehicle(vehicle, settings)?;
        if !(separation.is_finite() && separation >= 0.0) {
            return Err(MissionError::Setting {
                setting: "separation",
                message: format!("must be a distance ≥ 0 m, got {separation}"),
            });
        }
        let (world, area) = crate::setup::fleet_world_of(vehicle, map, settings, period, starts)?;
        let side = Self::around(world, vehicle, map, settings, &area, period, separation);
        Ok((side, area))
    }

    fn around(
        world: World,
        vehicle: &Vehicle,
        map: &FlowerMap,
        settings: &MissionSettings,
        area: &MissionArea,
        period: f64,
        separation: f64,
    ) -> Self {
        let n = world.vehicles();
        let referees = (0..n)
            .map(|i| Referee::new(map, settings, area.field).of_vehicle(i))
            .collect();
        let log_every = ((1.0 / settings.log_rate_hz) / period).round().max(1.0) as u64;
        let sensed = (0..n).map(|i| world.position(i)).collect();
        Self {
            referees,
            settings: settings.clone(),
            log_every,
            vehicle: vehicle.clone(),
            ground: area.start.z,
            period,
            sensed,
            motors: vec![Vector4::zeros(); n],
            references: vec![(State::zeros(), Control::zeros()); n],
            flight: vec![Flight::Flying; n],
            swap_due: vec![None; n],
            separation: Separation {
                minimum: separation,
                inside: vec![false; n * n.saturating_sub(1) / 2],
                violations: 0,
                closest: f64::INFINITY,
            },
            world,
        }
    }

    /// Tells the observer what the scene is.
    pub fn start(&mut self, observer: &mut dyn MissionObserver) {
        observer.start(
            self.world.detector(),
            &self.settings,
            self.referees[0].field(),
        );
    }

    /// The first half of vehicle `i`'s part of a step: the time and its state estimate for
    /// its autopilot (the camera frame taken with them is [`Self::camera_frame`]); the observer
    /// gets the frame's true detections.
    pub fn sense(&mut self, i: usize, observer: &mut dyn MissionObserver) -> Sensed {
        let time = self.world.time();
        let estimate = self.world.estimate(i);
        if self.world.frame(i).is_some_and(|f| !f.is_empty()) {
            observer.detections(time, self.world.true_frame(i));
        }
        let soc = self.world.state_of_charge(i);
        let sensed = Sensed {
            time,
            estimate,
            soc,
        };
        if let Some(p) = self.sensed.get_mut(i) {
            *p = sensed.position();
        }
        sensed
    }

    /// Vehicle `i`'s camera frame of the last [`Self::sense`], if one was taken, placed where
    /// that estimate puts the camera (the onboard side knows no better).
    pub fn camera_frame(&self, i: usize) -> Option<CameraFrame<'_>> {
        let at = self.sensed.get(i)?;
        self.world.frame_at(i, *at)
    }

    /// A wall time as recorded: 0 when timings are off.
    pub fn timed(&self, seconds: f64) -> f64 {
        self.referees[0].timed(seconds)
    }

    /// The second half of a step of a world of one vehicle, with the answer `tick` to the last
    /// [`Self::sense`] (as [`Self::apply_answered`] of an answer on time).
    pub fn apply(
        &mut self,
        tick: &Tick,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        self.apply_answered(tick, &Answered::default(), stop, observer)
    }

    /// The second half of a step of a world of one vehicle, with the answer `tick` to the last
    /// [`Self::sense`] and what the simulation side learnt of it (`answered`: late, a
    /// failsafe's takeover, landing or release): its events are judged and told (its plan too,
    /// when it replanned), then its motor commands drive the world for one period. Returns how
    /// the mission ended, once it has (`stop`: a stop request).
    pub fn apply_answered(
        &mut self,
        tick: &Tick,
        answered: &Answered,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        if let Some(end) = self.judge(0, tick, answered, observer)? {
            return Ok(Some(end));
        }
        self.advance(stop, observer)
    }

    /// Vehicle `i`'s part of the mission begins again (a fleet's next wave, with a new
    /// autopilot on the ground at its pad): it is sensed and answered again, and judged by the
    /// same referee.
    pub fn relaunch(&mut self, i: usize) -> Result<(), MissionError> {
        self.world.park(i, false)?;
        if let Some(f) = self.flight.get_mut(i) {
            *f = Flight::Flying;
        }
        if let Some(r) = self.referees.get_mut(i) {
            r.relaunched();
        }
        Ok(())
    }

    /// Whether vehicle `i`'s part of the mission is over (a fleet's vehicle that landed or
    /// crashed): it is sensed and answered no more, and its motors stay off.
    pub fn is_over(&self, i: usize) -> bool {
        matches!(self.flight.get(i), Some(Flight::Ended(..)) | None)
    }

    /// Where vehicle `i`'s last state estimate ([`Self::sense`]) placed it (m).
    pub fn last_sensed(&self, i: usize) -> Option<Point3<f64>> {
        self.sensed.get(i).copied()
    }

    /// How vehicle `i`'s part of the mission ended, once it has (a fleet's vehicle).
    pub fn ended(&self, i: usize) -> Option<&MissionEnd> {
        match self.flight.get(i) {
            Some(Flight::Ended(end, _)) => Some(end),
            _ => None,
        }
    }

    /// Vehicle `i`'s answer `tick` to the last [`Self::sense`], with what the simulation side
    /// learnt of it (`answered`): its events are judged by its referee and told, and its
    /// motor commands are kept for the next [`Self::advance`]. In a world of one vehicle, an
    /// autopilot that is done ends the mission here (the vehicle rests, its landing is judged:
    /// the end is returned); in a fleet, the vehicle rests while the others fly on and its
    /// landing is judged after [`REST`] s.
    pub fn judge(
        &mut self,
        i: usize,
        tick: &Tick,
        answered: &Answered,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        if i >= self.referees.len() {
            return Err(MissionError::Setting {
                setting: "drones",
                message: format!(
                    "there is no vehicle {i}: the world flies {}",
                    self.referees.len()
                ),
            });
        }
        let t = self.world.time();
        let timings = self.settings.record_timings;
        let referee = &mut self.referees[i];
        if answered.late {
            referee.late_command();
        }
        if let Some(took) = &answered.took_over {
            referee.failsafe_took_over(&self.world, took);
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
            referee.failsafe_released();
            observer.event(t, &Event::FailsafeReleased);
        }
        let lost = if answered.released {
            answered.lost_events
        } else {
            0
        };
        let timed = |seconds: f64| if timings { seconds } else { 0.0 };
        for (k, e) in tick.events().iter().enumerate() {
            if lost > 0 && k == lost {
                referee.autopilot_back();
            }
            match e {
                aps_autopilot::Event::PlanChanged { seconds } => {
                    observer.solve(t, Solver::Planner, timed(*seconds), "replanned");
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
            if let Some(judged) = referee.observe(t, e, &self.world) {
                observer.event(t, &judged);
            }
            if matches!(e, aps_autopilot::Event::Swapping) {
                // Landed for a swap: held on its gear while the crew swaps the battery.
                self.swap_due[i] = Some(t + self.settings.autopilot.battery.swap_time);
                self.world.park(i, true)?;
            }
        }
        if tick.done {
            self.motors[i] = Vector4::zeros();
            if self.referees.len() == 1 {
                // Motors off: let it come to rest, then judge the landing.
                let world = &mut self.world;
                world.rest(REST)?;
                let end = self.referees[0].landing(world);
                if !matches!(end, MissionEnd::Crashed(_)) {
                    observer.event(world.time(), &Event::Landed);
                }
                return Ok(Some(end));
            }
            if self.flight[i] == Flight::Flying {
                self.flight[i] = Flight::Landing(t);
            }
            return Ok(None);
        }
        if let Some((action, seconds)) = tick.solve {
            referee.control_solve(seconds);
            observer.solve(t, Solver::Control, timed(seconds), &format!("{action:?}"));
        }
        referee.watch(&self.world.truth(i), &tick.reference);
        self.motors[i] = tick.motors;
        self.references[i] = (tick.reference, tick.control);
        Ok(None)
    }

    /// Steps the world one period with the motor commands the vehicles' answers left
    /// ([`Self::judge`]; off for a vehicle done or over), then judges: each referee's holds
    /// and checks, a fleet's landings and separation. Returns how the mission ended, once it
    /// has (every vehicle's part over; `stop`: a stop request).
    pub fn advance(
        &mut self,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        let world = &mut self.world;
        world.step(&self.motors)?;
        for (i, due) in self.swap_due.iter_mut().enumerate() {
            if due.is_some_and(|d| world.time() >= d - 1e-9) {
                *due = None;
                world.swap_battery(i)?;
                world.park(i, false)?;
                if self.referees.len() > 1 {
                    observer.drone(i);
                }
                let (_, swaps) = world.electric_energy(i);
                observer.event(world.time(), &Event::BatterySwapped { swaps });
            }
        }
        let n = self.referees.len();
        let fleet = n > 1;
        let log = world.ticks().is_multiple_of(self.log_every);
        for (i, (referee, (reference, control))) in
            self.referees.iter_mut().zip(&self.references).enumerate()
        {
            if fleet {
                observer.drone(i);
            }
            if log {
                observer.sample(&Sample {
                    time: world.time(),
                    state: world.truth(i),
                    reference: *reference,
                    control: *control,
                    motor_forces: world.motor_forces(i),
                    wind: world.wind(),
                    soc: world.state_of_charge(i),
                });
            }
            for judged in referee.credit_hold(world).into_iter().flatten() {
                observer.event(world.time(), &judged);
            }
        }
        if !fleet {
            return Ok(self.referees[0].check(world, stop));
        }
        self.separation.watch(world);
        let t = world.time();
        for (i, referee) in self.referees.iter().enumerate() {
            let end = match self.flight[i] {
                Flight::Ended(..) => continue,
                Flight::Landing(since) if t - since >= REST - 1e-9 => {
                    let end = referee.landing(world);
                    if !matches!(end, MissionEnd::Crashed(_)) {
                        observer.drone(i);
                        observer.event(t, &Event::Landed);
                    }
                    Some(end)
                }
                _ => referee.check(world, stop),
            };
            if let Some(end) = end {
                self.motors[i] = Vector4::zeros();
                if matches!(end, MissionEnd::Completed | MissionEnd::Failsafe(_)) {
                    // Landed (by its autopilot, on its pad until its next wave if any; or by
                    // the failsafe, where it was): held by its landing gear.
                    world.park(i, true)?;
                }
                self.flight[i] = Flight::Ended(end, t);
            }
        }
        let mut ends = self.flight.iter().map(|f| match f {
            Flight::Ended(end, _) => Some(end),
            _ => None,
        });
        if ends.clone().any(|e| e.is_none()) {
            return Ok(None);
        }
        Ok(ends
            .find(|e| e.is_some_and(|e| *e != MissionEnd::Completed))
            .flatten()
            .cloned()
            .or(Some(MissionEnd::Completed)))
    }

    /// Ends the mission that ended with `end`: tells the observer, and returns the summary;
    /// `wall` is the wall time it took (s). A world of one vehicle; a fleet's is
    /// [`Self::finish_fleet`] (this gives vehicle 0's part of it).
    pub fn finish(
        self,
        end: MissionEnd,
        wall: f64,
        observer: &mut dyn MissionObserver,
    ) -> MissionSummary {
        if end != MissionEnd::Completed {
            observer.event(self.world.time(), &Event::Ended { end: end.clone() });
        }
        let summary = self.referees[0].summary(end, &self.world, wall);
        observer.finish(&summary);
        summary
    }

    /// Ends a fleet's mission that ended with `end` (from [`Self::advance`], or a stop of the
    /// caller's): the summary of each vehicle's part (as its referee saw it; the observer is
    /// told each, after [`MissionObserver::drone`]) and the fleet's figures; `wall` is the wall
    /// time it took (s).
    pub fn finish_fleet(
        self,
        end: MissionEnd,
        wall: f64,
        observer: &mut dyn MissionObserver,
    ) -> FleetSummary {
        let t = self.world.time();
        let mut drones = Vec::with_capacity(self.referees.len());
        let mut finished = Vec::with_capacity(self.referees.len());
        for (i, referee) in self.referees.iter().enumerate() {
            let (own, at) = match &self.flight[i] {
                Flight::Ended(e, at) => (e.clone(), *at),
                _ => (end.clone(), t),
            };
            observer.drone(i);
            if own != MissionEnd::Completed {
                observer.event(t, &Event::Ended { end: own.clone() });
            }
            let summary = referee.summary(own, &self.world, wall);
            observer.finish(&summary);
            drones.push(summary);
            finished.push(at);
        }
        let s = &self.separation;
        FleetSummary::of(
            end,
            drones,
            &finished,
            FleetFigures {
                collisions: self.world.airspace().collisions(),
                separation: s.minimum,
                separation_violations: s.violations,
                closest: s.closest,
            },
        )
    }

    /// The pilot period: mission time per step (s).
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Judges an agent that reports no visits: the referees credit its holds at flowers
    /// ([`Referee::credit_holds`], with the mission's dwell time).
    pub fn credit_holds(&mut self) {
        for r in &mut self.referees {
            r.credit_holds(self.settings.autopilot.dwell);
        }
    }

    /// The summary so far of vehicle 0, as if the mission had ended with `end` now (wall time
    /// 0).
    pub fn summary(&self, end: MissionEnd) -> MissionSummary {
        self.referees[0].summary(end, &self.world, 0.0)
    }

    /// The referee of vehicle 0 (of a world of one vehicle: the referee).
    pub fn referee(&self) -> &Referee {
        &self.referees[0]
    }

    /// The referees, one per vehicle.
    pub fn referees(&self) -> &[Referee] {
        &self.referees
    }

    /// The mission's settings.
    pub fn settings(&self) -> &MissionSettings {
        &self.settings
    }

    /// Vehicles in the world: one drone answers each ([`crate::step::step`]).
    pub fn vehicles(&self) -> usize {
        self.referees.len()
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

impl Separation {
    /// Counts the pairs of vehicles that came closer than the minimum (once per approach) and
    /// the closest distance seen.
    fn watch(&mut self, world: &World) {
        let n = world.vehicles();
        let mut pair = 0;
        for i in 0..n {
            let p = world.position(i);
            for j in i + 1..n {
                let d = (p - world.position(j)).norm();
                self.closest = self.closest.min(d);
                let inside = d < self.minimum;
                if inside && !self.inside[pair] {
                    self.violations += 1;
                }
                self.inside[pair] = inside;
                pair += 1;
            }
        }
    }
}

/// Checks that `vehicle` can fly the mission of `settings`: it lifts 1.2 × its weight and, when
/// the settings ask, holds in their wind.
fn check_vehicle(vehicle: &Vehicle, settings: &MissionSettings) -> Result<(), MissionError> {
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
    Ok(())
}
