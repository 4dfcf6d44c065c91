//! The autopilot as a node of the runtime: it sleeps until the world publishes
//! a state estimate, ticks on it (with the camera frame of the same tick, if any, and the
//! operator's commands received meanwhile), and answers with its events, a new plan when it
//! replanned, and the motor commands — stamped with the estimate's sequence number, so that a
//! lock-step world knows which tick they answer.
//!
//! With [`AutopilotNode::checkpoint_to`] it also writes the autopilot's
//! [`Checkpoint`](aps_autopilot::Checkpoint) to a file in every tick that changed the progress
//! (take-off, a survey leg, a detection, a flower done, the end, a candidate retracted or
//! absorbed: [`Autopilot::revision`]) — atomically (a
//! temporary file renamed over the old one) and before that tick's answer leaves (write-ahead:
//! see [`aps_autopilot::checkpoint`]), so that a restarted node resumes from it
//! ([`aps_autopilot::Autopilot::resume`]) without a flower lost or flown to twice.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use crate::bus::{
    Bus, BusConfig, BusError, DEFAULT_SPIN, ImageReceiver, Receiver, Sender, TickTimes,
};
use crate::msg::{
    COMMANDS, CommandMsg, DETECTIONS, DetectionsMsg, ESTIMATES, EVENTS, EstimateMsg, EventsMsg,
    HEARTBEAT, HEARTBEAT_PERIOD, Header, HeartbeatMsg, IMAGES, MAX_DETECTIONS, MAX_EVENTS, MOTORS,
    MotorMsg, PLAN, PlanMsg, node_kind, node_state,
};
use aps_core::camera::{CameraFrame, CameraImage, Detection};
use aps_core::clock::Clock;
use nalgebra::Point3;

use crate::autopilot_msg::{command_from_msg, event_item, motor_msg};
use crate::fleet_msg::{CREW, CrewMsg, ORDERS, Orderly, OrdersMsg, drone_topic, orderly};
use aps_autopilot::{Activity, Autopilot, AutopilotError, Event, Tick};

/// Why [`AutopilotNode::run`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeEnd {
    /// The mission is done (landed, motors off).
    Done,
    /// Stopped on request.
    Stopped,
    /// No estimate arrived for the idle timeout: the world is gone.
    WorldSilent,
}

/// A failure of the node.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The transport failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The autopilot failed.
    #[error(transparent)]
    Autopilot(#[from] AutopilotError),
    /// A fleet's order could not be carried out (a sortie's autopilot not built, an order the
    /// autopilot refused).
    #[error("the fleet's order could not be carried out: {0}")]
    Order(#[from] aps_sim::mission::MissionError),
    /// The checkpoint could not be written.
    #[error("cannot write the checkpoint {}: {source}", path.display())]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// Writes `checkpoint` to `path` atomically: a temporary file beside it, flushed to disk, then
/// renamed over it (a reader sees the old checkpoint or the new one, never a torn one).
pub fn write_checkpoint(
    path: &Path,
    checkpoint: &aps_autopilot::Checkpoint,
) -> std::io::Result<()> {
    let json = serde_json::to_vec_pretty(checkpoint).map_err(std::io::Error::other)?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&json)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// Reads a checkpoint written by [`write_checkpoint`].
pub fn read_checkpoint(path: &Path) -> std::io::Result<aps_autopilot::Checkpoint> {
    let bytes = std::fs::read(path)?;
    serde_json::from_slice(&bytes)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
}

/// The autopilot's ports.
pub struct AutopilotNode {
    estimates: Receiver<EstimateMsg>,
    detections: Receiver<DetectionsMsg>,
    /// The camera's images (`perception = "images"`).
    images: ImageReceiver,
    commands: Receiver<CommandMsg>,
    motors: Sender<MotorMsg>,
    events: Sender<EventsMsg>,
    plans: Sender<PlanMsg>,
    mission: u64,
    buf: Vec<Detection>,
    refused: u64,
    /// The sequence number of the last estimate ticked on: a repeated estimate is not ticked
    /// twice.
    last: Option<u64>,
    /// Where the checkpoint goes.
    checkpoint: Option<PathBuf>,
    /// For the heartbeat thread's own node.
    bus_config: BusConfig,
    /// How long to spin for the next estimate before sleeping on its event.
    spin: Duration,
    /// The compute time of each tick (estimate received → motor command sent), if asked for.
    tick_times: Option<TickTimes>,
    /// Flowers this node reported done so far.
    flowers_done: usize,
    /// An injected fault ([`Self::inject_fault`]).
    fault: Option<(Fault, fn() -> !)>,
    /// The autopilot's [`Autopilot::revision`] at the last checkpoint written.
    saved_revision: Option<u64>,
    /// The autopilot's answer, reused by every tick.
    answer: Tick,
    /// The drone of a fleet this node flies, if it is one.
    drone: Option<usize>,
    /// A fleet's drone: the fleet's orders and what it broadcasts of itself.
    fleet: Option<FleetSide>,
}

/// How long a fleet's autopilot node asked to stop answers on while its world lives (see
/// [`AutopilotNode::run`]).
pub const FLEET_STOP_GRACE: Duration = Duration::from_secs(2);

/// What a fleet's autopilot needs to fly the sorties it is ordered to fly
/// ([`aps_sim::fleet::sortie_autopilot`]): the fleet's vehicle, settings and whole field.
#[derive(Debug, Clone)]
pub struct Sorties {
    /// The vehicle.
    pub vehicle: aps_core::vehicle::Vehicle,
    /// The mission's settings (every drone's).
    pub settings: aps_sim::mission::MissionSettings,
    /// The whole field.
    pub field: aps_core::flowers::FieldBounds,
}

/// A fleet's autopilot node's own ports and state.
struct FleetSide {
    orders: Receiver<OrdersMsg>,
    crew: Sender<CrewMsg>,
    sorties: Sorties,
    /// The flowers of the next sortie, as ordered so far.
    known: Vec<aps_core::flowers::Flower>,
    /// A node of its own to ask whether the drone's world node lives.
    watch: Bus,
    /// The fleet is done with this drone.
    leaving: bool,
}

impl std::fmt::Debug for AutopilotNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AutopilotNode")
            .field("mission", &self.mission)
            .finish()
    }
}

impl AutopilotNode {
    /// The ports on `bus`.
    pub fn new(bus: &Bus) -> Result<Self, NodeError> {
        Self::ports(bus, None)
    }

    /// The ports of drone `drone` of a fleet on `bus` (its topics, `drone<i>/…`), which flies
    /// the sorties the fleet orders ([`crate::fleet_msg`]) with `sorties`, and tells the fleet
    /// after each tick what it needs to know ([`CrewMsg`]). It ends when the fleet tells it to
    /// leave, or when its world node is gone; a flight that is over is not its end (the fleet
    /// may send it out again).
    pub fn for_drone(bus: &Bus, drone: usize, sorties: Sorties) -> Result<Self, NodeError> {
        let mut node = Self::ports(bus, Some(drone))?;
        let t = |topic: &str| drone_topic(Some(drone), topic);
        node.fleet = Some(FleetSide {
            orders: bus.receiver(&t(ORDERS))?,
            crew: bus.sender(&t(CREW))?,
            sorties,
            known: Vec::new(),
            watch: Bus::new(
                bus.mission(),
                &format!("autopilot-{drone}-watch"),
                bus.bus_config(),
            )?,
            leaving: false,
        });
        Ok(node)
    }

    fn ports(bus: &Bus, drone: Option<usize>) -> Result<Self, NodeError> {
        let t = |topic: &str| drone_topic(drone, topic);
        Ok(Self {
            estimates: bus.receiver(&t(ESTIMATES))?,
            detections: bus.receiver(&t(DETECTIONS))?,
            images: bus.image_receiver(&t(IMAGES))?,
            commands: bus.receiver(&t(COMMANDS))?,
            motors: bus.sender(&t(MOTORS))?,
            events: bus.sender(&t(EVENTS))?,
            plans: bus.sender(&t(PLAN))?,
            mission: bus.mission(),
            buf: Vec::with_capacity(8 * MAX_DETECTIONS),
            refused: 0,
            last: None,
            checkpoint: None,
            bus_config: bus.bus_config().clone(),
            spin: DEFAULT_SPIN,
            tick_times: None,
            flowers_done: 0,
            fault: None,
            saved_revision: None,
            answer: Tick::default(),
            drone,
            fleet: None,
        })
    }

    /// Spins for up to `spin` for the next estimate before sleeping on its event (default
    /// [`DEFAULT_SPIN`]; zero: sleep at once). See [`crate::bus::spin_until`].
    pub fn set_spin(&mut self, spin: Duration) {
        self.spin = spin;
    }

    /// Records the compute time of up to `capacity` ticks (from the estimate taken to the
    /// motor command handed to the transport), for latency measurements: the world's round
    /// trip minus this is what the transport cost.
    pub fn time_ticks(&mut self, capacity: usize) {
        self.tick_times = Some(TickTimes::with_capacity(capacity));
    }

    /// The tick times recorded (with [`Self::time_ticks`]).
    pub fn tick_times(&self) -> Option<&TickTimes> {
        self.tick_times.as_ref()
    }

    /// Writes the autopilot's checkpoint to `path` whenever its progress changes.
    pub fn checkpoint_to(&mut self, path: impl Into<PathBuf>) {
        self.checkpoint = Some(path.into());
    }

    /// Waits up to `timeout` for a state estimate and returns the newest (without ticking on
    /// it): a resuming autopilot starts from where the vehicle is.
    pub fn wait_estimate(
        &mut self,
        timeout: Duration,
    ) -> Result<Option<aps_core::model::State>, NodeError> {
        let t0 = std::time::Instant::now();
        loop {
            if let Some(e) = self.latest_estimate()? {
                return Ok(Some(e.to_state()));
            }
            let left = timeout.saturating_sub(t0.elapsed());
            if left.is_zero() {
                return Ok(None);
            }
            self.estimates.wait(left.min(Duration::from_millis(50)))?;
        }
    }

    /// Commands refused so far (they made no sense in the autopilot's state).
    pub fn refused_commands(&self) -> u64 {
        self.refused
    }

    /// Runs `autopilot` until the mission is done, `stop` is set, or no estimate arrives for
    /// `idle` (checking `stop` at least every `poll`). Meanwhile a thread of its own beats
    /// every [`HEARTBEAT_PERIOD`] on [`HEARTBEAT`] with the last tick handled, so that the world
    /// tells a hung or stopped autopilot (no beat) from a busy one (beats, no answer yet).
    pub fn run(
        &mut self,
        autopilot: &mut Autopilot,
        clock: &dyn Clock,
        stop: &AtomicBool,
        idle: Duration,
        poll: Duration,
    ) -> Result<NodeEnd, NodeError> {
        let progress = AtomicU64::new(0);
        let done = AtomicBool::new(false);
        let (mission, config, drone) = (self.mission, self.bus_config.clone(), self.drone);
        std::thread::scope(|scope| {
            scope.spawn(|| beat(mission, &config, drone, &progress, &done));
            let end = self.ticks(autopilot, clock, stop, idle, poll, &progress);
            done.store(true, Ordering::SeqCst);
            end
        })
    }

    fn ticks(
        &mut self,
        autopilot: &mut Autopilot,
        clock: &dyn Clock,
        stop: &AtomicBool,
        idle: Duration,
        poll: Duration,
        progress: &AtomicU64,
    ) -> Result<NodeEnd, NodeError> {
        self.answer = autopilot.new_tick();
        let mut silent = Duration::ZERO;
        let mut stopping: Option<std::time::Instant> = None;
        loop {
            if stop.load(Ordering::Relaxed) {
                // A fleet's drone answers on for a while (up to FLEET_STOP_GRACE): a Ctrl-C
                // reaches every node at once, and the world ends the fleet's mission at its
                // next step and then tells each drone to leave; gone before that, it would be
                // taken for lost (a failsafe line per drone).
                let since = *stopping.get_or_insert_with(std::time::Instant::now);
                if self.fleet.is_none()
                    || since.elapsed() >= FLEET_STOP_GRACE
                    || !self.world_alive()?
                {
                    return Ok(NodeEnd::Stopped);
                }
            }
            if self.leaving() {
                return Ok(NodeEnd::Done);
            }
            let Some(estimate) = self.latest_estimate()? else {
                // A fleet's drone on the ground hears its orders (a new sortie, or to leave)
                // without estimates.
                self.take_orders(autopilot)?;
                // A bounded spin first: the next estimate usually comes within microseconds
                // of the world's physics step; only then sleep on the event.
                if self.estimates.spin(self.spin)? {
                    continue;
                }
                if self.estimates.wait(poll)? {
                    silent = Duration::ZERO;
                } else {
                    silent += poll;
                    if silent >= idle {
                        // A fleet's drone on the ground waits for as long as its world lives.
                        if self.world_alive()? {
                            silent = Duration::ZERO;
                            continue;
                        }
                        return Ok(NodeEnd::WorldSilent);
                    }
                }
                continue;
            };
            silent = Duration::ZERO;
            if self.last.is_some_and(|l| estimate.header.seq <= l) {
                continue;
            }
            self.last = Some(estimate.header.seq);
            progress.store(estimate.header.seq, Ordering::Relaxed);
            if self.tick(autopilot, &estimate, clock)? && self.fleet.is_none() {
                return Ok(NodeEnd::Done);
            }
        }
    }

    /// A fleet's drone: the fleet told it to leave.
    fn leaving(&self) -> bool {
        self.fleet.as_ref().is_some_and(|f| f.leaving)
    }

    /// A fleet's drone: whether its world node lives (else: no fleet, false).
    fn world_alive(&self) -> Result<bool, NodeError> {
        match (&self.fleet, self.drone) {
            (Some(f), Some(i)) => Ok(f.watch.alive(&format!("world-{i}"))?),
            _ => Ok(false),
        }
    }

    /// A fleet's drone: carries out the orders received, in order (a sortie replaces the
    /// autopilot with the sortie's: [`aps_sim::fleet::sortie_autopilot`]).
    fn take_orders(&mut self, autopilot: &mut Autopilot) -> Result<(), NodeError> {
        use aps_sim::fleet::Crew;
        let Some(f) = &mut self.fleet else {
            return Ok(());
        };
        while let Some(msg) = f.orders.try_recv()? {
            for item in msg.items() {
                match orderly(item) {
                    Some(Orderly::Order(o)) => autopilot.order(o)?,
                    Some(Orderly::Known(flower)) => f.known.push(flower),
                    Some(Orderly::Sortie(range, from, home)) => {
                        let sortie = aps_sim::fleet::Sortie {
                            range,
                            from,
                            home,
                            known: std::mem::take(&mut f.known),
                        };
                        let s = &f.sorties;
                        *autopilot = aps_sim::fleet::sortie_autopilot(
                            &s.vehicle,
                            &s.settings,
                            &s.field,
                            &sortie,
                        )?;
                    }
                    Some(Orderly::Leave) => f.leaving = true,
                    None => self.refused += 1,
                }
            }
        }
        Ok(())
    }

    /// The newest estimate received (older ones are superseded).
    fn latest_estimate(&self) -> Result<Option<EstimateMsg>, NodeError> {
        let mut last = None;
        while let Some(e) = self.estimates.try_recv()? {
            last = Some(e);
        }
        Ok(last)
    }

    /// One tick on `estimate`; returns whether the mission is done.
    fn tick(
        &mut self,
        autopilot: &mut Autopilot,
        estimate: &EstimateMsg,
        clock: &dyn Clock,
    ) -> Result<bool, NodeError> {
        let started = std::time::Instant::now();
        // A fleet's orders come ahead of the estimate of the tick they come before.
        self.take_orders(autopilot)?;
        if self.leaving() {
            return Ok(false);
        }
        while let Some(c) = self.commands.try_recv()? {
            match command_from_msg(&c).map(|c| autopilot.command(c)) {
                Some(Ok(())) => {}
                _ => self.refused += 1,
            }
        }
        let seq = estimate.header.seq;
        // The frame of this tick, if the world took one (published before the estimate, in
        // as many messages as its detections fill).
        let mut framed = false;
        while let Some(d) = self.detections.try_recv()? {
            if d.header.seq == seq {
                if !framed {
                    self.buf.clear();
                    framed = true;
                }
                d.append_to(&mut self.buf);
            }
        }
        // Or its image (the newest is kept; one of an earlier tick is stale).
        let mut image = None;
        while let Some(i) = self.images.try_recv()? {
            if i.user_header().header.seq == seq {
                image = Some(i);
            }
        }
        let state = estimate.to_state();
        // The battery's state of charge, as the in-process mission hands it over before the
        // tick (`aps_sim::step::Answer for Autopilot`).
        if let Some(soc) = estimate.soc() {
            autopilot.battery(soc)?;
        }
        let camera = Point3::new(state[0], state[1], state[2]);
        let frame = match &image {
            Some(i) => Some(CameraFrame {
                camera,
                detections: &[],
                image: Some(CameraImage {
                    side: i.user_header().side as usize,
                    pixels: i.payload(),
                }),
            }),
            None => framed.then(|| CameraFrame::of_detections(camera, &self.buf)),
        };
        // (Taken out of the node for the tick and put back after: no allocation.)
        let mut out = std::mem::take(&mut self.answer);
        let r = autopilot.tick(
            estimate.header.time,
            &state,
            frame.as_ref(),
            clock,
            &mut out,
        );
        let r = r
            .map_err(NodeError::from)
            .and_then(|()| self.send_answer(autopilot, &out, estimate.header, started));
        self.answer = out;
        r
    }

    /// Checkpoints the tick `out` on the estimate of `header` if it made progress, then sends
    /// its answer (events, plan, motors); returns whether the mission is done.
    fn send_answer(
        &mut self,
        autopilot: &Autopilot,
        out: &Tick,
        header: Header,
        started: std::time::Instant,
    ) -> Result<bool, NodeError> {
        let seq = header.seq;
        let header = Header {
            mission: self.mission,
            ..header
        };
        // Write-ahead: the progress of this tick is on disk before any of its messages leaves,
        // so that nothing the world may judge (a flower done) is lost by a kill in between; the
        // checkpoint keeps the tick's reports, which a resumed autopilot repeats (see
        // `aps_autopilot::checkpoint`). It is written at every decision too (a hop started): the map
        // the decision was taken on, refined by the frames since the last detection, is what a
        // resumed autopilot must aim with (without it, it flew to an older, cruder estimate of
        // the same flower and missed it). The frontier moves on most frames of a survey leg; it
        // is saved with the next survey, hop, detection or flower (a resumed autopilot
        // re-surveys at most one leg).
        let events = out.events();
        let flowers_done = events
            .iter()
            .filter(|e| matches!(e, Event::FlowerDone { .. }))
            .count();
        if let Some(path) = &self.checkpoint {
            let progressed = events.iter().any(|e| {
                matches!(
                    e,
                    Event::TakeOff
                        | Event::Survey { .. }
                        | Event::HopStarted { .. }
                        | Event::Detected { .. }
                        | Event::FlowerDone { .. }
                        | Event::MissionDone
                )
            });
            // A change of the map that no event reports (an absorption) is progress too.
            let revised = self.saved_revision != Some(autopilot.revision());
            if progressed || revised {
                self.saved_revision = Some(autopilot.revision());
                write_checkpoint(path, &autopilot.checkpoint()).map_err(|source| {
                    NodeError::Checkpoint {
                        path: path.clone(),
                        source,
                    }
                })?;
            }
        }
        self.fault_point(autopilot, flowers_done, Stage::BeforeAnswer);
        // Events, then the plan, then the motors: a lock-step world has all three once the
        // motor command arrives.
        let mut msg = EventsMsg {
            header,
            ..EventsMsg::default()
        };
        for e in events {
            if msg.count as usize == MAX_EVENTS {
                // Full: send it and go on in the next message of the same tick.
                self.events.send(msg)?;
                msg = EventsMsg {
                    header,
                    ..EventsMsg::default()
                };
            }
            msg.push(event_item(e));
        }
        if msg.count > 0 {
            self.events.send(msg)?;
        }
        if let Some(plan) = out.plan() {
            self.plans
                .send(PlanMsg::new(header, plan.points, plan.candidates))?;
        }
        if let Some(f) = &self.fleet {
            f.crew.send(CrewMsg::new(header, autopilot, out))?;
        }
        self.fault_point(autopilot, flowers_done, Stage::EventsSent);
        let msg = motor_msg(header, out);
        if let Some(t) = &mut self.tick_times {
            t.record(seq, started.elapsed());
        }
        self.motors.send(msg)?;
        self.fault_point(autopilot, flowers_done, Stage::Answered);
        self.flowers_done += flowers_done;
        Ok(out.done)
    }
}

impl AutopilotNode {
    /// Makes the node die (`die` must not return; e.g. a SIGKILL to itself) or hang at the
    /// point `fault` names: fault injection, for tests of what a kill or a hang at a given
    /// moment leaves.
    pub fn inject_fault(&mut self, fault: Fault, die: fn() -> !) {
        self.fault = Some((fault, die));
    }

    /// Dies (or hangs) here if the injected fault says so (`stage`: where in the tick's
    /// answer; `flowers_done`: the flowers this tick reported done).
    fn fault_point(&mut self, autopilot: &Autopilot, flowers_done: usize, stage: Stage) {
        let Some((fault, die)) = self.fault else {
            return;
        };
        if self.flowers_done < fault.after_flowers {
            return;
        }
        let before = stage == Stage::BeforeAnswer;
        let now = match fault.moment {
            FaultMoment::FlyingToFlower => {
                before && autopilot.activity() == Activity::FlyingToFlower
            }
            FaultMoment::Settling => before && autopilot.activity() == Activity::Settling,
            FaultMoment::Dwelling => before && autopilot.activity() == Activity::Dwelling,
            FaultMoment::FlowerDone => before && flowers_done > 0,
            FaultMoment::FlowerDoneEventsSent => stage == Stage::EventsSent && flowers_done > 0,
            FaultMoment::FlowerDoneAnswered => stage == Stage::Answered && flowers_done > 0,
            FaultMoment::AfterFlowerDone => {
                before && flowers_done == 0 && self.flowers_done > fault.after_flowers
            }
        };
        if !now {
            return;
        }
        match fault.action {
            FaultAction::Die => {
                eprintln!(
                    "autopilot: injected fault at {:?} after {} flowers: dying now",
                    fault.moment, self.flowers_done
                );
                die();
            }
            FaultAction::Hang => {
                eprintln!(
                    "autopilot: injected fault at {:?} after {} flowers: hanging (the heartbeat goes on)",
                    fault.moment, self.flowers_done
                );
                // A solve that never ends, as the world sees it: alive, beating, silent.
                loop {
                    std::thread::sleep(Duration::from_secs(3600));
                }
            }
        }
    }
}

/// Where in a tick's answer a [`AutopilotNode::fault_point`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    /// Checkpoint written, nothing sent.
    BeforeAnswer,
    /// Events (and plan) sent, motor command not.
    EventsSent,
    /// Motor command sent.
    Answered,
}

/// A moment of a hop at which [`AutopilotNode::inject_fault`] makes the node die.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultMoment {
    /// A tick flying to a flower, before its answer.
    FlyingToFlower,
    /// A tick settling at a flower's pose, before its answer.
    Settling,
    /// A tick of the dwell, before its answer.
    Dwelling,
    /// The tick that reports a flower done: after its checkpoint is written, before its
    /// answer leaves (the world never hears of it from this node).
    FlowerDone,
    /// The tick that reports a flower done, after its answer was sent (before the next).
    FlowerDoneAnswered,
    /// The tick after the one that reported a flower done, before its answer.
    AfterFlowerDone,
    /// The tick that reports a flower done, after its events (and plan) message and before
    /// its motor message: the world has the events of a tick that is never answered.
    FlowerDoneEventsSent,
}

impl std::str::FromStr for FaultMoment {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "flying" => Self::FlyingToFlower,
            "settling" => Self::Settling,
            "dwelling" => Self::Dwelling,
            "flower-done" => Self::FlowerDone,
            "flower-done-answered" => Self::FlowerDoneAnswered,
            "after-flower-done" => Self::AfterFlowerDone,
            "flower-done-events-sent" => Self::FlowerDoneEventsSent,
            _ => {
                return Err(format!(
                    "unknown moment `{s}`: expected flying, settling, dwelling, flower-done, flower-done-events-sent, flower-done-answered or after-flower-done"
                ));
            }
        })
    }
}

/// What an injected fault does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultAction {
    /// The process dies (the `die` function given to [`AutopilotNode::inject_fault`]).
    Die,
    /// The tick never ends (a solve that hangs); the heartbeat thread goes on beating.
    Hang,
}

/// Where [`AutopilotNode::inject_fault`] strikes: at the first `moment` once
/// `after_flowers` flowers were reported done (for the flower-done moments: the report of
/// flower number `after_flowers + 1`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fault {
    /// The moment of the hop.
    pub moment: FaultMoment,
    /// Flowers reported done before it.
    pub after_flowers: usize,
    /// What it does. Parsed: [`FaultAction::Die`].
    pub action: FaultAction,
}

impl std::str::FromStr for Fault {
    type Err = String;
    /// `MOMENT` or `MOMENT:N` (N flowers done before it; default 1).
    fn from_str(s: &str) -> Result<Self, String> {
        let (moment, n) = s.split_once(':').unwrap_or((s, "1"));
        let after_flowers = n
            .parse()
            .map_err(|_| format!("`{n}` in `{s}` is not a number of flowers"))?;
        Ok(Self {
            moment: moment.parse()?,
            after_flowers,
            action: FaultAction::Die,
        })
    }
}

/// The heartbeat thread: its own node (`autopilot-beat`), a beat every [`HEARTBEAT_PERIOD`]
/// until `done`. A heartbeat that cannot start is reported and given up: the world then falls
/// back to its answer deadline.
fn beat(
    mission: u64,
    config: &BusConfig,
    drone: Option<usize>,
    progress: &AtomicU64,
    done: &AtomicBool,
) {
    let name = format!("{}-beat", crate::world_node::autopilot_node_name(drone));
    let sender = Bus::new(mission, &name, config).and_then(|bus| {
        let s: Sender<HeartbeatMsg> = bus.sender(&drone_topic(drone, HEARTBEAT))?;
        Ok((bus, s))
    });
    let (_bus, sender) = match sender {
        Ok(s) => s,
        Err(e) => {
            eprintln!("warning: the autopilot's heartbeat did not start: {e}");
            return;
        }
    };
    let mut seq = 0u64;
    while !done.load(Ordering::SeqCst) {
        let msg = HeartbeatMsg {
            header: Header {
                mission,
                seq,
                time: 0.0,
            },
            node: node_kind::AUTOPILOT,
            state: node_state::RUNNING,
            progress: progress.load(Ordering::Relaxed),
        };
        if let Err(e) = sender.send(msg) {
            eprintln!("warning: the autopilot's heartbeat stopped: {e}");
            return;
        }
        seq += 1;
        std::thread::sleep(HEARTBEAT_PERIOD);
    }
}
