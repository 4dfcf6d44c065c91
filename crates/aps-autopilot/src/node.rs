//! The autopilot as a node of the runtime (feature `ipc`): it sleeps until the world publishes
//! a state estimate, ticks on it (with the camera frame of the same tick, if any, and the
//! operator's commands received meanwhile), and answers with its events, a new plan when it
//! replanned, and the motor commands — stamped with the estimate's sequence number, so that a
//! lock-step world knows which tick they answer.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use aps_core::camera::Detection;
use aps_core::clock::Clock;
use aps_core::ipc::bus::{Bus, BusError, Receiver, Sender};
use aps_core::ipc::{
    COMMANDS, CommandMsg, DETECTIONS, DetectionsMsg, ESTIMATES, EVENTS, EstimateMsg, EventsMsg,
    Header, MAX_DETECTIONS, MAX_EVENTS, MOTORS, MotorMsg, PLAN, PlanMsg,
};
use nalgebra::Point3;

use crate::ipc::{command_from_msg, event_item, motor_msg};
use crate::{Autopilot, AutopilotError, Event};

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
}

/// The autopilot's ports.
pub struct AutopilotNode {
    estimates: Receiver<EstimateMsg>,
    detections: Receiver<DetectionsMsg>,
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
        Ok(Self {
            estimates: bus.receiver(ESTIMATES)?,
            detections: bus.receiver(DETECTIONS)?,
            commands: bus.receiver(COMMANDS)?,
            motors: bus.sender(MOTORS)?,
            events: bus.sender(EVENTS)?,
            plans: bus.sender(PLAN)?,
            mission: bus.mission(),
            buf: Vec::with_capacity(MAX_DETECTIONS),
            refused: 0,
            last: None,
        })
    }

    /// Commands refused so far (they made no sense in the autopilot's state).
    pub fn refused_commands(&self) -> u64 {
        self.refused
    }

    /// Runs `autopilot` until the mission is done, `stop` is set, or no estimate arrives for
    /// `idle` (checking `stop` at least every `poll`).
    pub fn run(
        &mut self,
        autopilot: &mut Autopilot,
        clock: &dyn Clock,
        stop: &AtomicBool,
        idle: Duration,
        poll: Duration,
    ) -> Result<NodeEnd, NodeError> {
        let mut silent = Duration::ZERO;
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(NodeEnd::Stopped);
            }
            let Some(estimate) = self.latest_estimate()? else {
                if self.estimates.wait(poll)? {
                    silent = Duration::ZERO;
                } else {
                    silent += poll;
                    if silent >= idle {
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
            if self.tick(autopilot, &estimate, clock)? {
                return Ok(NodeEnd::Done);
            }
        }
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
        while let Some(c) = self.commands.try_recv()? {
            match command_from_msg(&c).map(|c| autopilot.command(c)) {
                Some(Ok(())) => {}
                _ => self.refused += 1,
            }
        }
        let seq = estimate.header.seq;
        // The frame of this tick, if the world took one (published before the estimate).
        let mut frame_msg = None;
        while let Some(d) = self.detections.try_recv()? {
            if d.header.seq == seq {
                frame_msg = Some(d);
            }
        }
        let state = estimate.to_state();
        let camera = Point3::new(state[0], state[1], state[2]);
        let frame = frame_msg.as_ref().map(|d| d.frame(camera, &mut self.buf));
        let out = autopilot.tick(estimate.header.time, &state, frame.as_ref(), clock)?;
        let header = Header {
            mission: self.mission,
            seq,
            time: estimate.header.time,
        };
        // Events, then the plan, then the motors: a lock-step world has all three once the
        // motor command arrives.
        let mut msg = EventsMsg {
            header,
            ..EventsMsg::default()
        };
        let mut replanned = false;
        for e in autopilot.events() {
            replanned |= matches!(e, Event::PlanChanged { .. });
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
        if replanned {
            let candidates: Vec<(u32, Point3<f64>)> = autopilot.map().confirmed().collect();
            self.plans
                .send(PlanMsg::new(header, autopilot.plan(), &candidates))?;
        }
        self.motors.send(motor_msg(header, &out))?;
        Ok(out.done)
    }
}
