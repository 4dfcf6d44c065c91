//! The world side of the inter-process runtime, lock-step: each pilot period
//! the world publishes the camera frame (when one was taken) and the state estimate, sleeps
//! until the autopilot's motor command for that tick arrives, takes the autopilot's events and
//! plan of the same tick, and steps. The step is the in-process mission's,
//! [`aps_sim::step::step`]: what answers its ticks is the autopilot at the other end of the bus
//! (a `BusLink`, with the failsafe answering while it is lost) instead of a function call, so
//! that a mission gives the same outcome and summary as the in-process
//! [`aps_sim::mission::Mission`].
//!
//! In lock step the world also acts as the operator: it commands the take-off.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::autopilot_msg::event_from_item;
use crate::bus::{Bus, BusError, DEFAULT_SPIN, ImageSender, Receiver, Sender, TickTimes, Waiter};
use crate::fleet_msg::{CREW, CrewMsg, ORDERS, OrdersMsg, drone_topic};
use crate::msg::{
    COMMANDS, CommandMsg, DETECTIONS, DetectionsMsg, ESTIMATES, EVENTS, EstimateMsg, EventsMsg,
    HEARTBEAT, HEARTBEAT_DEADLINE, Header, HeartbeatMsg, IMAGES, MOTORS, MotorMsg, PLAN, PlanMsg,
    node_kind,
};
use aps_autopilot::Event as Onboard;
use aps_autopilot::Tick;

use aps_core::clock::MonotonicClock;
use aps_sim::mission::{MissionEnd, MissionError, MissionObserver, Sensed, SimSide};
use aps_sim::step::Drone;

mod fleet;
mod link;
pub use fleet::{FleetLink, fleet_nodes};
use link::BusLink;

/// The node name of drone `drone`'s autopilot (`autopilot-<i>`), or the single drone's
/// (`autopilot`).
pub fn autopilot_node_name(drone: Option<usize>) -> String {
    match drone {
        Some(i) => format!("autopilot-{i}"),
        None => "autopilot".to_string(),
    }
}

/// How many take-off offers an autopilot may answer without taking off before the world gives
/// up on it ([`RuntimeError::NoTakeOff`]): an idle tick answers only the few offers that
/// overtook the take-off command while it connected.
pub const MAX_IDLE_OFFERS: u64 = 1000;

/// A failure of the world node.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// The transport failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The mission failed.
    #[error(transparent)]
    Mission(#[from] MissionError),
    /// The autopilot's process is gone.
    #[error(
        "the autopilot node died (tick {tick}, t = {time:.3} s, {waited:?} after the estimate)"
    )]
    AutopilotDead {
        /// The tick.
        tick: u64,
        /// Its mission time (s).
        time: f64,
        /// How long after the estimate it was noticed.
        waited: Duration,
    },
    /// The autopilot stopped beating: hung, stopped (SIGSTOP) or dead.
    #[error(
        "the autopilot stopped beating (tick {tick}, t = {time:.3} s, no heartbeat for {quiet:?}): hung or stopped"
    )]
    AutopilotHung {
        /// The tick.
        tick: u64,
        /// Its mission time (s).
        time: f64,
        /// How long it had been silent.
        quiet: Duration,
    },
    /// The autopilot did not answer within the deadline.
    #[error(
        "the autopilot did not answer tick {tick} (t = {time:.3} s) within {deadline:?}: is `aps node autopilot` running for this mission?"
    )]
    AutopilotSilent {
        /// The tick.
        tick: u64,
        /// Its mission time (s).
        time: f64,
        /// The deadline.
        deadline: Duration,
        /// How long it was waited for: from the unanswered estimate (lock step) or from the
        /// last answer (real time).
        waited: Duration,
    },
    /// The autopilot answered the take-off offer again and again without taking off.
    #[error(
        "the autopilot answered {answers} take-off offers without taking off: is it an autopilot of this mission (a resumed one must repeat its take-off)?"
    )]
    NoTakeOff {
        /// Answers without a take-off.
        answers: u64,
    },
}

impl RuntimeError {
    /// For a lost autopilot: how long after the unanswered estimate (dead, silent) or the
    /// last heartbeat (hung) the loss was noticed.
    pub fn reaction(&self) -> Option<Duration> {
        match *self {
            Self::AutopilotDead { waited, .. } | Self::AutopilotSilent { waited, .. } => {
                Some(waited)
            }
            Self::AutopilotHung { quiet, .. } => Some(quiet),
            _ => None,
        }
    }
}

/// What the world does when the autopilot is lost (a flight controller's failsafe; the flight
/// is [`aps_sim::failsafe::FailsafeFlight`], shared with a fleet's mission in process).
pub use aps_sim::failsafe::Failsafe;

/// How the world's clock runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClockMode {
    /// The world advances one pilot period only when the autopilot has answered it: the
    /// outcome equals the in-process mission's, whatever the machine's load.
    LockStep,
    /// The world paces itself to the wall clock, `speed` × real time (1 = real time). A motor
    /// command that has not arrived when its period is over is late: the world holds the
    /// previous command for that period (as a motor controller does) and counts it
    /// ([`aps_sim::mission::MissionSummary::late_commands`]); a late answer that arrives later is
    /// dropped. Events are never dropped: those of a late tick are taken with the next one.
    RealTime {
        /// Simulated seconds per wall second (> 0).
        speed: f64,
    },
}

/// The wall-clock pacing of a real-time run.
struct Pace {
    wall0: std::time::Instant,
    t0: f64,
    speed: f64,
    last: MotorMsg,
    answered: std::time::Instant,
}

impl Pace {
    /// Pacing from now, at mission time `t0`, `speed` × real time; `last` is the command held.
    fn start(t0: f64, speed: f64, last: MotorMsg) -> Self {
        let now = std::time::Instant::now();
        Self {
            wall0: now,
            t0,
            speed,
            last,
            answered: now,
        }
    }

    /// The wall instant at which mission time `t` is due.
    fn due(&self, t: f64) -> std::time::Instant {
        self.wall0 + Duration::from_secs_f64(((t - self.t0) / self.speed).max(0.0))
    }
}

/// The world's ports.
pub struct WorldNode {
    bus: Bus,
    failsafe: Failsafe,
    estimates: Sender<EstimateMsg>,
    detections: Sender<DetectionsMsg>,
    /// The camera's images (`perception = "images"`), set up by [`Self::run`] when the world
    /// takes them.
    images: Option<ImageSender>,
    commands: Sender<CommandMsg>,
    motors: Receiver<MotorMsg>,
    events: Receiver<EventsMsg>,
    plans: Receiver<PlanMsg>,
    mission: u64,
    clock: ClockMode,
    heartbeats: Receiver<HeartbeatMsg>,
    waiter: Waiter,
    /// When the autopilot last beat (`None`: not yet, or a new autopilot).
    beat: std::cell::Cell<Option<std::time::Instant>>,
    /// How long to spin for an answer before sleeping on its event.
    spin: Duration,
    /// Each lock-step tick's round trip (estimate sent → motor command received), if asked.
    round_trips: Option<TickTimes>,
    /// The autopilot's node name (`autopilot`, or a fleet's `autopilot-<i>`).
    autopilot: String,
    /// The drone of a fleet whose autopilot this is, if it is one.
    drone: Option<usize>,
    /// A fleet's drone: its autopilot's broadcasts and the fleet's orders to it.
    fleet: Option<(Receiver<CrewMsg>, Sender<OrdersMsg>)>,
    /// How long an autopilot may go without a beat before it is taken for hung.
    hang_after: Duration,
}

/// How long a fleet's autopilot may go without a heartbeat before it is taken for hung
/// (a single drone's: [`HEARTBEAT_DEADLINE`]). A fleet's lost drone stays lost, and K + 1
/// processes share the machine's cores: a beat late by tens of milliseconds under load
/// (seen with one autopilot on a loaded machine) must not cost the fleet a drone. A dead
/// process is still noticed within about 10 ms (its node is gone), and one that beats but
/// never answers after the answer deadline.
pub const FLEET_HANG: Duration = Duration::from_secs(1);

impl std::fmt::Debug for WorldNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorldNode")
            .field("mission", &self.mission)
            .finish()
    }
}

impl WorldNode {
    /// The ports on `bus`; `failsafe` says what to do when the autopilot is lost.
    pub fn new(bus: Bus, failsafe: Failsafe) -> Result<Self, RuntimeError> {
        Self::for_drone(bus, failsafe, None)
    }

    /// The ports of drone `drone` of a fleet on `bus` (its topics, `drone<i>/…`:
    /// [`drone_topic`]; its autopilot node, `autopilot-<i>`), or the single drone's (`None`).
    pub fn for_drone(
        bus: Bus,
        failsafe: Failsafe,
        drone: Option<usize>,
    ) -> Result<Self, RuntimeError> {
        let t = |topic: &str| drone_topic(drone, topic);
        Ok(Self {
            estimates: bus.sender(&t(ESTIMATES))?,
            detections: bus.sender(&t(DETECTIONS))?,
            images: None,
            commands: bus.sender(&t(COMMANDS))?,
            motors: bus.receiver(&t(MOTORS))?,
            events: bus.receiver(&t(EVENTS))?,
            plans: bus.receiver(&t(PLAN))?,
            mission: bus.mission(),
            clock: ClockMode::LockStep,
            heartbeats: bus.receiver(&t(HEARTBEAT))?,
            waiter: Waiter::new()?,
            beat: std::cell::Cell::new(None),
            spin: DEFAULT_SPIN,
            round_trips: None,
            autopilot: autopilot_node_name(drone),
            fleet: match drone {
                Some(_) => Some((bus.receiver(&t(CREW))?, bus.sender(&t(ORDERS))?)),
                None => None,
            },
            hang_after: if drone.is_some() {
                FLEET_HANG
            } else {
                HEARTBEAT_DEADLINE
            },
            drone,
            bus,
            failsafe,
        })
    }

    /// Sets up the camera images' topic (its drone's), for images of `bytes`.
    fn open_images(&mut self, bytes: usize) -> Result<(), RuntimeError> {
        let topic = drone_topic(self.drone, IMAGES);
        self.images = Some(self.bus.image_sender(&topic, bytes)?);
        Ok(())
    }

    /// The bus it is on.
    pub fn bus(&self) -> &Bus {
        &self.bus
    }

    /// Spins for up to `spin` for the autopilot's answer before sleeping on its event
    /// (default [`DEFAULT_SPIN`]; zero: sleep at once). See [`crate::bus::spin_until`].
    pub fn set_spin(&mut self, spin: Duration) {
        self.spin = spin;
    }

    /// Records the round trip of up to `capacity` lock-step ticks: from the state estimate
    /// handed to the transport to the motor command answering it received.
    pub fn time_round_trips(&mut self, capacity: usize) {
        self.round_trips = Some(TickTimes::with_capacity(capacity));
    }

    /// The round trips recorded (with [`Self::time_round_trips`]).
    pub fn round_trips(&self) -> Option<&TickTimes> {
        self.round_trips.as_ref()
    }

    /// Runs the world's clock as `mode` says (default lock step). A real-time speed that is not
    /// a positive finite number is refused.
    pub fn set_clock(&mut self, mode: ClockMode) -> Result<(), RuntimeError> {
        if let ClockMode::RealTime { speed } = mode
            && !(speed.is_finite() && speed > 0.0)
        {
            return Err(RuntimeError::Mission(MissionError::Setting {
                setting: "clock speed",
                message: format!(
                    "must be a positive number of simulated seconds per wall second, got {speed}"
                ),
            }));
        }
        self.clock = mode;
        Ok(())
    }

    /// Flies the mission of `sim` in lock step with an autopilot node until it ends (`stop`: a
    /// stop request); waits at most `deadline` for each answer, and `connect` for the first.
    /// Each period is [`aps_sim::step::step`] with the autopilot node answering.
    pub fn run(
        &mut self,
        sim: &mut SimSide,
        stop: &AtomicBool,
        deadline: Duration,
        connect: Duration,
        observer: &mut dyn MissionObserver,
    ) -> Result<MissionEnd, RuntimeError> {
        if let Some(bytes) = sim.world().image_bytes() {
            if let ClockMode::RealTime { .. } = self.clock {
                return Err(MissionError::Setting {
                    setting: "autopilot.perception",
                    message: "\"images\" flies in lock step only: drawing a camera frame takes \
                              longer than its period allows in real time here (about 0.8 s for \
                              3000 px), and the onboard detector runs inside the control tick; \
                              use --clock lock-step, or perception = true in real time"
                        .into(),
                }
                .into());
            }
            self.open_images(bytes)?;
        }
        sim.start(observer);
        let link = BusLink::new(
            self,
            (sim.period(), sim.vehicle().clone(), sim.ground()),
            deadline,
            connect,
        );
        let mut drones = [Drone::new(link, Tick::with_capacity(64, 0))];
        let clock = MonotonicClock::new();
        loop {
            let stop = stop.load(Ordering::Relaxed);
            if let Some(end) = aps_sim::step::step(sim, &mut drones, &clock, stop, observer)? {
                return Ok(end);
            }
        }
    }

    /// The hand-shake of the first tick: the take-off command and the first estimate, offered
    /// until the autopilot answers having taken off. An answer without take-off (the estimate
    /// overtook the command while the autopilot was connecting) came from an idle tick, which
    /// changes nothing in the autopilot: the offer is repeated under the next sequence number.
    /// While no answer comes, the same number is offered again (the autopilot ticks once per
    /// number). Returns the answer and its sequence number.
    fn take_off(
        &self,
        input: &Sensed,
        start: &CommandMsg,
        connect: Duration,
        tick: &mut Tick,
    ) -> Result<(MotorMsg, u64), RuntimeError> {
        let step = Duration::from_millis(10);
        let (mut seq, mut waited) = (0u64, Duration::ZERO);
        loop {
            let h = Header {
                mission: self.mission,
                seq,
                time: input.time,
            };
            self.commands.send(CommandMsg {
                header: h,
                ..*start
            })?;
            self.estimates
                .send(EstimateMsg::with_soc(h, &input.estimate, input.soc))?;
            // Before take-off an absent autopilot has not started yet: no liveness check.
            match self.answer(seq, input.time, step, false) {
                Ok(m) => {
                    self.collect(seq, tick)?;
                    if tick.events().contains(&Onboard::TakeOff) {
                        // The autopilot that took off is judged by its own beats: the last
                        // beat seen may be of one that died in the hand-shake (killed in its
                        // take-off tick and restarted), and the new one may answer before its
                        // first beat — taken for a hang at the next tick, it once was.
                        self.beat.set(None);
                        return Ok((m, seq));
                    }
                    // An idle tick answers at most a few offers (the ones that overtook the
                    // command); one that never takes off would keep the world here for good.
                    if seq >= MAX_IDLE_OFFERS {
                        return Err(RuntimeError::NoTakeOff { answers: seq + 1 });
                    }
                    seq += 1;
                }
                Err(RuntimeError::AutopilotSilent { .. }) if waited < connect => waited += step,
                Err(RuntimeError::AutopilotSilent { .. }) => {
                    return Err(RuntimeError::AutopilotSilent {
                        tick: seq,
                        time: input.time,
                        deadline: connect,
                        waited,
                    });
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// The motor command answering tick `seq` (older answers are dropped). It sleeps on the
    /// answer and the autopilot's heartbeat at once (a WaitSet); with `check_alive`, an
    /// autopilot that stops beating for [`HEARTBEAT_DEADLINE`] (a fleet's drone: [`FLEET_HANG`];
    /// hung, stopped, dead) is lost,
    /// and one whose process is gone is noticed within about 10 ms. An autopilot that beats
    /// but does not answer (a long solve) is waited for up to `deadline`.
    fn answer(
        &self,
        seq: u64,
        time: f64,
        deadline: Duration,
        check_alive: bool,
    ) -> Result<MotorMsg, RuntimeError> {
        let t0 = std::time::Instant::now();
        let look = |this: &Self| -> Result<Option<MotorMsg>, RuntimeError> {
            while let Some(m) = this.motors.try_recv()? {
                if m.header.seq == seq {
                    return Ok(Some(m));
                }
            }
            Ok(None)
        };
        let mut checked = t0;
        loop {
            if let Some(m) = look(self)? {
                return Ok(m);
            }
            while let Some(b) = self.heartbeats.try_recv()? {
                if b.node == node_kind::AUTOPILOT {
                    self.beat.set(Some(std::time::Instant::now()));
                }
            }
            let now = std::time::Instant::now();
            if check_alive {
                let stale = self
                    .beat
                    .get()
                    .map(|b| now - b)
                    .filter(|&q| q > self.hang_after);
                // Every 10 ms, and at once when the beats have gone stale: a killed process
                // stops beating before its exit is complete, and it is told dead, not hung,
                // if it is gone by the time its silence is noticed.
                let dead = (stale.is_some() || now - checked >= Duration::from_millis(10)) && {
                    checked = now;
                    !self.bus.alive(&self.autopilot)?
                };
                if stale.is_some() || dead {
                    // One more look: it may have answered just before it went.
                    if let Some(m) = look(self)? {
                        return Ok(m);
                    }
                    return Err(match stale {
                        Some(quiet) if !dead => RuntimeError::AutopilotHung {
                            tick: seq,
                            time,
                            quiet,
                        },
                        _ => RuntimeError::AutopilotDead {
                            tick: seq,
                            time,
                            waited: t0.elapsed(),
                        },
                    });
                }
            }
            let waited = now - t0;
            if waited >= deadline {
                return Err(RuntimeError::AutopilotSilent {
                    tick: seq,
                    time,
                    deadline,
                    waited,
                });
            }
            let mut timeout = (deadline - waited).min(Duration::from_millis(10));
            if check_alive && let Some(b) = self.beat.get() {
                timeout = timeout.min((b + self.hang_after).saturating_duration_since(now));
            }
            // A bounded spin first (an answer within microseconds is seen at once), then sleep.
            if self
                .waiter
                .spin(&[&self.motors, &self.heartbeats], self.spin)?
            {
                continue;
            }
            self.waiter.wait(
                &[&self.motors, &self.heartbeats],
                timeout.max(Duration::from_micros(50)),
            )?;
        }
    }

    /// The motor command answering tick `seq` if one arrives before `due`, and else the newest
    /// answer to an earlier tick received meanwhile (a late one, which real time still uses).
    fn newest_by(
        &self,
        seq: u64,
        due: std::time::Instant,
    ) -> Result<(Option<MotorMsg>, Option<MotorMsg>), RuntimeError> {
        let mut newest: Option<MotorMsg> = None;
        loop {
            while let Some(m) = self.motors.try_recv()? {
                if m.header.seq == seq {
                    return Ok((Some(m), None));
                }
                if m.header.seq < seq && newest.is_none_or(|n| m.header.seq > n.header.seq) {
                    newest = Some(m);
                }
            }
            let now = std::time::Instant::now();
            if now >= due {
                return Ok((None, newest));
            }
            if !self.motors.spin(self.spin.min(due - now))? {
                let now = std::time::Instant::now();
                if now < due {
                    self.motors.wait(due - now)?;
                }
            }
        }
    }

    /// The newest plan of the ticks up to `seq`, into `tick`.
    fn take_plans(&self, seq: u64, tick: &mut Tick) -> Result<(), RuntimeError> {
        while let Some(p) = self.plans.try_recv()? {
            if p.header.seq <= seq {
                tick.set_plan(p.points(), p.candidates());
            }
        }
        Ok(())
    }

    /// [`Self::collect`] at the tick `seq` that ends a failsafe taken at tick `lost`: the events
    /// of the lost autopilot's unanswered ticks (up to `lost`: sent before it died, its motor
    /// command never came) first, then the answering autopilot's; returns how many are the
    /// former. (A kill between a tick's events and its motor message leaves them queued.)
    fn collect_after_loss(
        &self,
        lost: u64,
        seq: u64,
        tick: &mut Tick,
    ) -> Result<usize, RuntimeError> {
        tick.clear();
        let mut msgs = Vec::new();
        while let Some(m) = self.events.try_recv()? {
            if m.header.seq <= seq {
                msgs.push(m);
            }
        }
        // Two publishers (the lost autopilot and the one back): in tick order.
        msgs.sort_by_key(|m| m.header.seq);
        let mut lost_events = 0;
        for m in &msgs {
            for e in m.events().iter().filter_map(event_from_item) {
                tick.push_event(e);
                if m.header.seq <= lost {
                    lost_events += 1;
                }
            }
        }
        self.take_plans(seq, tick)?;
        Ok(lost_events)
    }

    /// The autopilot's events and plan of every tick up to `seq` (sent before its motor
    /// command; in real time a late tick's events come with a later one).
    fn collect(&self, seq: u64, tick: &mut Tick) -> Result<(), RuntimeError> {
        tick.clear();
        while let Some(m) = self.events.try_recv()? {
            if m.header.seq <= seq {
                for e in m.events().iter().filter_map(event_from_item) {
                    tick.push_event(e);
                }
            }
        }
        self.take_plans(seq, tick)
    }
}
