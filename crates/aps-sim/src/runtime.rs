//! The world side of the inter-process runtime (feature `ipc`), lock-step: each pilot period
//! the world publishes the camera frame (when one was taken) and the state estimate, sleeps
//! until the autopilot's motor command for that tick arrives, takes the autopilot's events and
//! plan of the same tick, and steps — [`SimSide::sense`] and [`SimSide::apply`] around a
//! message exchange instead of a function call, so that a mission gives the same outcome and
//! summary as the in-process [`crate::mission::Mission`].
//!
//! In lock step the world also acts as the operator: it commands the take-off.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use nalgebra::Point3;

use aps_autopilot::ipc::{command_code, event_from_item, tick_output};
use aps_autopilot::{Command, Event as Onboard};
use aps_core::ipc::bus::{Bus, BusError, Receiver, Sender};
use aps_core::ipc::{
    COMMANDS, CommandMsg, DETECTIONS, DetectionsMsg, ESTIMATES, EVENTS, EstimateMsg, EventsMsg,
    Header, MOTORS, MotorMsg, PLAN, PlanMsg,
};

use crate::mission::{MissionEnd, MissionError, MissionObserver, SimSide};

/// A failure of the world node.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// The transport failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The mission failed.
    #[error(transparent)]
    Mission(#[from] MissionError),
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
    },
}

/// The world's ports.
pub struct WorldNode {
    estimates: Sender<EstimateMsg>,
    detections: Sender<DetectionsMsg>,
    commands: Sender<CommandMsg>,
    motors: Receiver<MotorMsg>,
    events: Receiver<EventsMsg>,
    plans: Receiver<PlanMsg>,
    mission: u64,
    onboard: Vec<Onboard>,
    plan: Vec<Point3<f64>>,
    candidates: Vec<(u32, Point3<f64>)>,
}

impl std::fmt::Debug for WorldNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorldNode")
            .field("mission", &self.mission)
            .finish()
    }
}

impl WorldNode {
    /// The ports on `bus`.
    pub fn new(bus: &Bus) -> Result<Self, RuntimeError> {
        Ok(Self {
            estimates: bus.sender(ESTIMATES)?,
            detections: bus.sender(DETECTIONS)?,
            commands: bus.sender(COMMANDS)?,
            motors: bus.receiver(MOTORS)?,
            events: bus.receiver(EVENTS)?,
            plans: bus.receiver(PLAN)?,
            mission: bus.mission(),
            onboard: Vec::with_capacity(64),
            plan: Vec::new(),
            candidates: Vec::new(),
        })
    }

    /// Flies the mission of `sim` in lock step with an autopilot node until it ends (`stop`: a
    /// stop request); waits at most `deadline` for each answer, and `connect` for the first.
    pub fn run(
        &mut self,
        sim: &mut SimSide<'_>,
        stop: &AtomicBool,
        deadline: Duration,
        connect: Duration,
        observer: &mut dyn MissionObserver,
    ) -> Result<MissionEnd, RuntimeError> {
        sim.start(observer);
        let mission = self.mission;
        let header = move |seq: u64, time: f64| Header { mission, seq, time };
        let start = CommandMsg {
            header: header(0, 0.0),
            command: command_code(Command::Start),
            reserved: 0,
        };
        // (The take-off hand-shake may use sequence numbers 0, 1, …: ticks count on from it.)
        let mut seq = 0u64;
        loop {
            let input = sim.sense(observer);
            let h = header(seq, input.time);
            let estimate = EstimateMsg::new(h, &input.estimate);
            let motor = if seq == 0 {
                let (m, first) = self.take_off(&input, &start, connect)?;
                seq = first;
                m
            } else {
                if let Some(d) = sim.world().frame() {
                    self.detections.send(DetectionsMsg::new(h, d))?;
                }
                self.estimates.send(estimate)?;
                let m = self.answer(seq, input.time, deadline)?;
                self.collect(seq)?;
                m
            };
            let out = tick_output(&motor);
            let end = sim.apply(
                input.time,
                &out,
                &self.onboard,
                &self.plan,
                &self.candidates,
                stop.load(Ordering::Relaxed),
                observer,
            )?;
            if let Some(end) = end {
                return Ok(end);
            }
            seq += 1;
        }
    }

    /// The hand-shake of the first tick: the take-off command and the first estimate, offered
    /// until the autopilot answers having taken off. An answer without take-off (the estimate
    /// overtook the command while the autopilot was connecting) came from an idle tick, which
    /// changes nothing in the autopilot: the offer is repeated under the next sequence number.
    /// While no answer comes, the same number is offered again (the autopilot ticks once per
    /// number). Returns the answer and its sequence number.
    fn take_off(
        &mut self,
        input: &crate::mission::Sensed,
        start: &CommandMsg,
        connect: Duration,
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
            self.estimates.send(EstimateMsg::new(h, &input.estimate))?;
            match self.answer(seq, input.time, step) {
                Ok(m) => {
                    self.collect(seq)?;
                    if self.onboard.contains(&Onboard::TakeOff) {
                        return Ok((m, seq));
                    }
                    seq += 1;
                }
                Err(RuntimeError::AutopilotSilent { .. }) if waited < connect => waited += step,
                Err(RuntimeError::AutopilotSilent { .. }) => {
                    return Err(RuntimeError::AutopilotSilent {
                        tick: seq,
                        time: input.time,
                        deadline: connect,
                    });
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// The motor command answering tick `seq` (older answers are dropped).
    fn answer(&self, seq: u64, time: f64, deadline: Duration) -> Result<MotorMsg, RuntimeError> {
        let mut waited = Duration::ZERO;
        let step = deadline
            .min(Duration::from_millis(10))
            .max(Duration::from_micros(1));
        loop {
            while let Some(m) = self.motors.try_recv()? {
                if m.header.seq == seq {
                    return Ok(m);
                }
            }
            if waited >= deadline {
                return Err(RuntimeError::AutopilotSilent {
                    tick: seq,
                    time,
                    deadline,
                });
            }
            if !self.motors.wait(step)? {
                waited += step;
            }
        }
    }

    /// The autopilot's events and plan of tick `seq` (sent before its motor command).
    fn collect(&mut self, seq: u64) -> Result<(), RuntimeError> {
        self.onboard.clear();
        while let Some(m) = self.events.try_recv()? {
            if m.header.seq == seq {
                self.onboard
                    .extend(m.events().iter().filter_map(event_from_item));
            }
        }
        while let Some(p) = self.plans.try_recv()? {
            if p.header.seq == seq {
                self.plan.clear();
                self.plan.extend(p.points());
                self.candidates.clear();
                self.candidates.extend(p.candidates());
            }
        }
        Ok(())
    }
}
