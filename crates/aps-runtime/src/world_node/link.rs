//! [`BusLink`]: the autopilot node at the other end of the bus as what answers the world's
//! ticks ([`aps_sim::step::Answer`]), with the failsafe that answers while it is lost.

use std::ops::DerefMut;
use std::time::Duration;

use aps_autopilot::{Command, Tick};
use aps_core::camera::CameraFrame;
use aps_core::clock::Clock;
use aps_core::vehicle::Vehicle;
use aps_sim::failsafe::FailsafeFlight;
use aps_sim::mission::Sensed;
use aps_sim::step::{Answer, Answered};

use super::{ClockMode, Pace, RuntimeError, WorldNode};
use crate::autopilot_msg::{command_code, read_motor_msg};
use crate::bus::BusError;
use crate::msg::{
    CommandMsg, DetectionsMsg, EstimateMsg, Header, ImageHeader, MAX_DETECTIONS, MotorMsg,
};

/// The autopilot node at the other end of the bus as what answers the world's ticks: it
/// publishes each tick's camera frame and estimate and puts the node's answer (its events, plan
/// and motor command) into the tick; while the autopilot is lost, the failsafe answers.
pub(super) struct BusLink<W> {
    node: W,
    deadline: Duration,
    connect: Duration,
    /// The pilot period (s).
    period: f64,
    vehicle: Vehicle,
    ground: f64,
    start: CommandMsg,
    /// The tick being answered (the take-off hand-shake may use sequence numbers 0, 1, …:
    /// ticks count on from it).
    seq: u64,
    /// Real time: the pacing (from the take-off answer on).
    pace: Option<Pace>,
    /// Real time: pace again from the next tick, holding this command (an autopilot took the
    /// vehicle back from the failsafe).
    repace: Option<MotorMsg>,
    /// The failsafe, while it has the vehicle.
    failsafe: Option<Holding>,
    /// An autopilot that answers while the failsafe has the vehicle takes it back (a
    /// restarted node); a fleet's lost drone stays lost.
    hand_back: bool,
}

/// The failsafe while it has the vehicle: its flight, the tick it took over at and when (wall
/// clock: with no autopilot to keep step with, it runs in real time).
struct Holding {
    flight: FailsafeFlight,
    lost_seq: u64,
    wall0: std::time::Instant,
}

impl WorldNode {
    /// Publishes tick `seq`'s camera frame (if one was taken) and estimate; returns when the
    /// estimate was handed to the transport (a round trip's start).
    fn publish(
        &self,
        seq: u64,
        sensed: &Sensed,
        frame: Option<&CameraFrame<'_>>,
    ) -> Result<std::time::Instant, RuntimeError> {
        let h = Header {
            mission: self.mission,
            seq,
            time: sensed.time,
        };
        if let Some(f) = frame {
            match (f.image, &self.images) {
                (None, _) => {
                    // A frame's detections in as many messages as they fill (at least one:
                    // a frame with none is a frame too).
                    let mut parts = f.detections.chunks(MAX_DETECTIONS);
                    let first = parts.next().unwrap_or(&[]);
                    self.detections.send(DetectionsMsg::new(h, first))?;
                    for part in parts {
                        self.detections.send(DetectionsMsg::new(h, part))?;
                    }
                }
                (Some(img), Some(images)) => {
                    let side = u32::try_from(img.side)
                        .map_err(|_| BusError(format!("an image of {} pixels a side", img.side)))?;
                    let header = ImageHeader {
                        header: h,
                        side,
                        reserved: 0,
                    };
                    images.send(header, img.pixels)?;
                }
                (Some(_), None) => {
                    return Err(BusError(
                        "a camera image with no images' topic set up (WorldNode::run sets it up)"
                            .into(),
                    )
                    .into());
                }
            }
        }
        let sent = std::time::Instant::now();
        self.estimates
            .send(EstimateMsg::with_soc(h, &sensed.estimate, sensed.soc))?;
        Ok(sent)
    }
}

impl<W: DerefMut<Target = WorldNode>> BusLink<W> {
    /// The link through `node` to its autopilot, for a vehicle of `(period, vehicle, ground)`:
    /// the pilot period (s), the vehicle and the ground's height at take-off (m).
    pub(super) fn new(
        node: W,
        (period, vehicle, ground): (f64, Vehicle, f64),
        deadline: Duration,
        connect: Duration,
    ) -> Self {
        let mission = node.mission;
        Self {
            node,
            deadline,
            connect,
            period,
            vehicle,
            ground,
            start: CommandMsg {
                header: Header {
                    mission,
                    seq: 0,
                    time: 0.0,
                },
                command: command_code(Command::Start),
                reserved: 0,
            },
            seq: 0,
            pace: None,
            repace: None,
            failsafe: None,
            hand_back: true,
        }
    }

    /// Whether the failsafe has the vehicle, and its flight.
    pub(super) fn failsafe(&self) -> Option<&FailsafeFlight> {
        self.failsafe.as_ref().map(|h| &h.flight)
    }

    /// A lost autopilot stays lost: an answer while the failsafe has the vehicle is not taken
    /// (a fleet's drone, whose part the others take over), and the failsafe runs in lock step.
    pub(super) fn never_hand_back(&mut self) {
        self.hand_back = false;
    }

    /// The world node's ports.
    pub(super) fn node(&self) -> &WorldNode {
        &self.node
    }

    /// The answer of tick `seq` while the autopilot is linked: the node's motor command, its
    /// events and plan. `Err(loss)` of a lost autopilot hands the tick to the failsafe.
    fn linked(
        &mut self,
        seq: u64,
        sensed: &Sensed,
        frame: Option<&CameraFrame<'_>>,
        tick: &mut Tick,
        answered: &mut Answered,
    ) -> Result<Result<MotorMsg, RuntimeError>, RuntimeError> {
        let node = &mut *self.node;
        if let Some(p) = &mut self.pace {
            // Real time: publish when the tick is due, take the answer if it comes before the
            // next one is.
            let due = p.due(sensed.time);
            let now = std::time::Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
            let next = p.due(sensed.time + self.period);
            node.publish(seq, sensed, frame)?;
            let (answer, newest) = node.newest_by(seq, next)?;
            answered.late = answer.is_none();
            return Ok(match answer.or(newest) {
                Some(m) => {
                    // On time, or the newest late answer (a command that missed its tick is
                    // still the autopilot's latest word: its last, motors off, too).
                    p.last = m;
                    p.answered = std::time::Instant::now();
                    node.collect(seq, tick)?;
                    Ok(m)
                }
                None => {
                    let silent = p.answered.elapsed();
                    if silent > self.deadline {
                        Err(RuntimeError::AutopilotSilent {
                            tick: seq,
                            time: sensed.time,
                            deadline: self.deadline,
                            waited: silent,
                        })
                    } else if !node.bus.alive(&node.autopilot)? {
                        Err(RuntimeError::AutopilotDead {
                            tick: seq,
                            time: sensed.time,
                            waited: silent,
                        })
                    } else {
                        node.collect(seq, tick)?;
                        Ok(p.last)
                    }
                }
            });
        }
        let sent = node.publish(seq, sensed, frame)?;
        match node.answer(seq, sensed.time, self.deadline, true) {
            Ok(m) => {
                if let Some(t) = &mut node.round_trips {
                    t.record(seq, sent.elapsed());
                }
                node.collect(seq, tick)?;
                Ok(Ok(m))
            }
            Err(
                e @ (RuntimeError::AutopilotDead { .. }
                | RuntimeError::AutopilotHung { .. }
                | RuntimeError::AutopilotSilent { .. }),
            ) => Ok(Err(e)),
            Err(e) => Err(e),
        }
    }

    /// The failsafe takes over at tick `seq`, whose estimate was `sensed`, after `loss`.
    fn take_over(
        &mut self,
        seq: u64,
        sensed: &Sensed,
        loss: &RuntimeError,
        answered: &mut Answered,
    ) -> Result<(), RuntimeError> {
        let reason = loss.to_string();
        let reaction = loss.reaction().unwrap_or_default();
        // The autopilot that comes back is judged by its own beats.
        self.node.beat.set(None);
        let (flight, took) = FailsafeFlight::take_over(
            &self.vehicle,
            self.node.failsafe,
            sensed,
            self.ground,
            reason,
            reaction,
        )?;
        let p0 = took.hold;
        let who = self
            .node
            .drone
            .map_or(String::new(), |i| format!("drone {i}: "));
        crate::say(&format!(
            "{who}failsafe: {}; noticed {:.1} ms after; holding ({:.2}, {:.2}, {:.2})",
            took.reason,
            reaction.as_secs_f64() * 1e3,
            p0.x,
            p0.y,
            p0.z
        ));
        answered.took_over = Some(took);
        self.failsafe = Some(Holding {
            flight,
            lost_seq: seq,
            wall0: std::time::Instant::now(),
        });
        Ok(())
    }

    /// The answer of tick `seq` under the failsafe: its own commands, or the answer of an
    /// autopilot that answers this tick (a restarted node resuming from its checkpoint), which
    /// takes the vehicle back from here on, in lock step again. With no autopilot to keep step
    /// with, it runs in real time (paced to the wall clock), and it goes on offering each
    /// tick's estimate.
    fn hold(
        &mut self,
        seq: u64,
        sensed: &Sensed,
        tick: &mut Tick,
        answered: &mut Answered,
    ) -> Result<(), RuntimeError> {
        let node = &*self.node;
        let Some(h) = &mut self.failsafe else {
            return Ok(());
        };
        // The failsafe's own commands (no events, no plan), unless an autopilot answers.
        answered.landing = h.flight.command(sensed, tick)?;
        if !self.hand_back {
            return Ok(());
        }
        let since = sensed.time - h.flight.lost_at();
        // Real time: wait for the wall clock to reach this tick, taking an autopilot's answer
        // to it if one comes meanwhile.
        let due = h.wall0 + Duration::from_secs_f64(since.max(0.0));
        let lost_seq = h.lost_seq;
        if let (Some(m), _) = node.newest_by(seq, due)? {
            answered.lost_events = node.collect_after_loss(lost_seq, seq, tick)?;
            answered.released = true;
            eprintln!(
                "failsafe: an autopilot answered tick {seq} (t = {:.3} s); it has the vehicle again",
                sensed.time
            );
            read_motor_msg(&m, tick);
            self.failsafe = None;
            if self.pace.is_some() {
                // Real time again from the tick after the one answered.
                self.repace = Some(m);
            }
        }
        Ok(())
    }
}

impl<W: DerefMut<Target = WorldNode>> Answer for BusLink<W> {
    type Error = RuntimeError;

    fn answer(
        &mut self,
        sensed: &Sensed,
        frame: Option<&CameraFrame<'_>>,
        _clock: &dyn Clock,
        tick: &mut Tick,
    ) -> Result<Answered, RuntimeError> {
        let mut answered = Answered::default();
        let seq = self.seq;
        self.seq += 1;
        if let (Some(m), Some(p)) = (self.repace.take(), &mut self.pace) {
            *p = Pace::start(sensed.time, p.speed, m);
        }
        if self.failsafe.is_some() {
            self.node.publish(seq, sensed, frame)?;
            self.hold(seq, sensed, tick, &mut answered)?;
            return Ok(answered);
        }
        if seq == 0 {
            let (m, first) = self
                .node
                .take_off(sensed, &self.start, self.connect, tick)?;
            self.seq = first + 1;
            if let ClockMode::RealTime { speed } = self.node.clock {
                self.pace = Some(Pace::start(sensed.time, speed, m));
            }
            read_motor_msg(&m, tick);
            return Ok(answered);
        }
        match self.linked(seq, sensed, frame, tick, &mut answered)? {
            Ok(m) => read_motor_msg(&m, tick),
            Err(loss) => {
                self.take_over(seq, sensed, &loss, &mut answered)?;
                self.hold(seq, sensed, tick, &mut answered)?;
            }
        }
        Ok(answered)
    }
}
