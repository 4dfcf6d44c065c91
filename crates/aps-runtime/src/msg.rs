//! The fixed-size messages of the inter-process runtime (formulation §7), and the names of the
//! services that carry them.
//!
//! Every message is `#[repr(C)]`, holds no pointer and no heap data, and starts with a
//! [`Header`]: the mission id, a sequence number and a time stamp. Variable-length contents
//! (detections, events, plan points) are bounded arrays with a count; what does not fit is
//! counted in the message (`dropped`), never silently lost. Each message derives iceoryx2's
//! `ZeroCopySend` with an explicit, versioned type name, so that a publisher and a subscriber
//! built from different code refuse to connect instead of misreading each other. The onboard
//! crates never see these types: the conversions from and to the autopilot's own are
//! [`crate::autopilot_msg`]'s.
//!
//! Service names are `aps/<mission id as 16 hex digits>/<topic>` ([`service_name`]): two missions
//! on one machine never share a service.

// The derive writes `unsafe impl ZeroCopySend`: sound for `#[repr(C)]` types of plain numbers
// and fixed arrays of them, which is all these are.
#![allow(unsafe_code)]

use iceoryx2::prelude::ZeroCopySend;

use aps_core::camera::{CameraFrame, Detection};
use aps_core::model::State;
use nalgebra::{Point3, Vector3, Vector4};

/// Most detections in one [`DetectionsMsg`] (a frame with more comes in several messages of
/// its tick).
pub const MAX_DETECTIONS: usize = 128;
/// Most events in one [`EventsMsg`].
pub const MAX_EVENTS: usize = 32;
/// Most points in one [`PlanMsg`].
pub const MAX_PLAN: usize = 512;
/// Most confirmed candidates in one [`PlanMsg`].
pub const MAX_CANDIDATES: usize = 1024;

/// Topic of [`EstimateMsg`] (world → autopilot).
pub const ESTIMATES: &str = "estimates";
/// Topic of [`DetectionsMsg`] (world → autopilot).
pub const DETECTIONS: &str = "detections";
/// Topic of the camera's images (world → autopilot, `perception = "images"`): the RGB bytes
/// behind an [`ImageHeader`] ([`crate::bus::ImageSender`]).
pub const IMAGES: &str = "images";
/// Topic of [`MotorMsg`] (autopilot → world).
pub const MOTORS: &str = "motors";
/// Topic of [`CommandMsg`] (operator → autopilot).
pub const COMMANDS: &str = "commands";
/// Topic of [`EventsMsg`] (autopilot → recorder, referee).
pub const EVENTS: &str = "events";
/// Topic of [`PlanMsg`] (autopilot → recorder).
pub const PLAN: &str = "plan";
/// Topic of [`HeartbeatMsg`] (every node).
pub const HEARTBEAT: &str = "heartbeat";
/// Topic of [`RecordMsg`] (world → recorder).
pub const RECORDS: &str = "records";
/// Payload bytes in one [`RecordMsg`].
pub const RECORD_BYTES: usize = 4048;
/// How many [`RecordMsg`] a recorder may fall behind before the oldest are lost (the
/// subscriber's buffer of [`RECORDS`]; the other topics hold 64).
pub const RECORD_BUFFER: usize = 1024;

/// The name of the service of `topic` in mission `mission`.
pub fn service_name(mission: u64, topic: &str) -> String {
    format!("aps/{mission:016x}/{topic}")
}

/// The header of a camera image: the tick it was taken at and its size (a square of `side`
/// pixels, 3 bytes each, row by row from the north-west corner, as
/// [`aps_core::camera::CameraImage`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("aps::ipc::ImageHeader/1")]
#[repr(C)]
pub struct ImageHeader {
    /// Header (the time the image was taken).
    pub header: Header,
    /// Pixels a side.
    pub side: u32,
    /// Zero.
    pub reserved: u32,
}

/// What every message starts with.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("aps::ipc::Header/1")]
#[repr(C)]
pub struct Header {
    /// The mission (all nodes of one mission share it).
    pub mission: u64,
    /// Sequence number: per publisher, from 0, +1 per message. In lock step the world's tick.
    pub seq: u64,
    /// Mission time (s) the message refers to.
    pub time: f64,
}

/// A state estimate (world → autopilot), with the battery's state of charge when the vehicle
/// flies on a modelled battery.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("aps::ipc::EstimateMsg/2")]
#[repr(C)]
pub struct EstimateMsg {
    /// Header.
    pub header: Header,
    /// The state in the paper's convention (position, ZYX angles, velocity, angle rates).
    pub state: [f64; 12],
    /// The battery's state of charge (0–1; NaN: no battery modelled).
    pub soc: f64,
}

impl Default for EstimateMsg {
    fn default() -> Self {
        Self {
            header: Header::default(),
            state: [0.0; 12],
            soc: f64::NAN,
        }
    }
}

impl EstimateMsg {
    /// The message of `state` (no state of charge).
    pub fn new(header: Header, state: &State) -> Self {
        Self::with_soc(header, state, None)
    }

    /// The message of `state` and the state of charge `soc` (0–1), if there is one.
    pub fn with_soc(header: Header, state: &State, soc: Option<f64>) -> Self {
        let mut s = [0.0; 12];
        s.copy_from_slice(state.as_slice());
        Self {
            header,
            state: s,
            soc: soc.unwrap_or(f64::NAN),
        }
    }

    /// The state.
    pub fn to_state(&self) -> State {
        State::from_column_slice(&self.state)
    }

    /// The state of charge, if the world models the battery.
    pub fn soc(&self) -> Option<f64> {
        (!self.soc.is_nan()).then_some(self.soc)
    }
}

/// One detection: its id and its offset from the camera (m).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("aps::ipc::DetectionItem/1")]
#[repr(C)]
pub struct DetectionItem {
    /// The detection's id.
    pub id: u64,
    /// Offset from the camera (m, level world-aligned axes).
    pub offset: [f64; 3],
}

/// The detections of one camera frame (world → autopilot).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("aps::ipc::DetectionsMsg/1")]
#[repr(C)]
pub struct DetectionsMsg {
    /// Header (the time the frame was taken).
    pub header: Header,
    /// How many of `items` are set.
    pub count: u32,
    /// Detections of the frame that did not fit.
    pub dropped: u32,
    /// The detections.
    pub items: [DetectionItem; MAX_DETECTIONS],
}

impl Default for DetectionsMsg {
    fn default() -> Self {
        Self {
            header: Header::default(),
            count: 0,
            dropped: 0,
            items: [DetectionItem::default(); MAX_DETECTIONS],
        }
    }
}

impl DetectionsMsg {
    /// The message of `detections`; those beyond [`MAX_DETECTIONS`] are counted in `dropped`.
    pub fn new(header: Header, detections: &[Detection]) -> Self {
        let mut m = Self {
            header,
            ..Self::default()
        };
        for (slot, d) in m.items.iter_mut().zip(detections) {
            *slot = DetectionItem {
                id: d.id,
                offset: [d.offset.x, d.offset.y, d.offset.z],
            };
        }
        m.count = detections.len().min(MAX_DETECTIONS) as u32;
        m.dropped = detections.len().saturating_sub(MAX_DETECTIONS) as u32;
        m
    }

    /// The detections, into `out` (cleared first; no allocation once `out` holds
    /// [`MAX_DETECTIONS`]).
    pub fn detections_into(&self, out: &mut Vec<Detection>) {
        out.clear();
        self.append_to(out);
    }

    /// The detections, appended to `out` (a frame of more than [`MAX_DETECTIONS`] comes in
    /// several messages of the same tick).
    pub fn append_to(&self, out: &mut Vec<Detection>) {
        let n = (self.count as usize).min(MAX_DETECTIONS);
        out.extend(self.items[..n].iter().map(|d| Detection {
            id: d.id,
            offset: Vector3::from(d.offset),
        }));
    }

    /// The frame of these detections with the camera at `camera`, over the buffer `buf`.
    pub fn frame<'a>(&self, camera: Point3<f64>, buf: &'a mut Vec<Detection>) -> CameraFrame<'a> {
        self.detections_into(buf);
        CameraFrame::of_detections(camera, buf)
    }
}

/// What the autopilot's flight-control step did (in [`MotorMsg::solve`]).
pub mod solve {
    /// No re-solve this tick.
    pub const NONE: u32 = 0;
    /// Re-solved.
    pub const SOLVED: u32 = 1;
    /// The solve failed; the last plan is kept.
    pub const FAILED_KEPT_PLAN: u32 = 2;
    /// The plan was kept (no re-solve instant).
    pub const KEPT_PLAN: u32 = 3;
    /// No plan: hovering.
    pub const HOVER: u32 = 4;
    /// A solution with non-finite entries was discarded.
    pub const NON_FINITE_DISCARDED: u32 = 5;
}

/// Motor commands and what produced them (autopilot → world).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("aps::ipc::MotorMsg/1")]
#[repr(C)]
pub struct MotorMsg {
    /// Header: in lock step, the sequence number and time of the estimate it answers.
    pub header: Header,
    /// Motor thrust commands (N).
    pub motors: [f64; 4],
    /// The controls [u1..u4] behind them.
    pub control: [f64; 4],
    /// The reference state being tracked.
    pub reference: [f64; 12],
    /// Wall time of the control step when it re-solved (s), else 0.
    pub solve_seconds: f64,
    /// What the control step did ([`solve`]).
    pub solve: u32,
    /// 1 when the mission is over (motors off).
    pub done: u32,
}

impl MotorMsg {
    /// The motor commands.
    pub fn motors(&self) -> Vector4<f64> {
        Vector4::from(self.motors)
    }
}

/// An operator's command (in [`CommandMsg::command`]).
pub mod command {
    /// Take off or resume.
    pub const START: u32 = 0;
    /// Hover in place.
    pub const PAUSE: u32 = 1;
    /// Fly back and land at the take-off point.
    pub const RETURN_HOME: u32 = 2;
    /// Land below.
    pub const LAND: u32 = 3;
}

/// An operator's command (operator → autopilot).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("aps::ipc::CommandMsg/1")]
#[repr(C)]
pub struct CommandMsg {
    /// Header.
    pub header: Header,
    /// The command ([`command`]).
    pub command: u32,
    /// Reserved (0).
    pub reserved: u32,
}

/// One event, flattened: `kind` says which fields mean what (the autopilot crate converts).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("aps::ipc::EventItem/1")]
#[repr(C)]
pub struct EventItem {
    /// Which event.
    pub kind: u32,
    /// A candidate id, where the event has one.
    pub candidate: u32,
    /// A flag (settled), where the event has one.
    pub flag: u32,
    /// Reserved (0).
    pub reserved: u32,
    /// A detection id, where the event has one (`u64::MAX`: none).
    pub detection: u64,
    /// Up to four numbers (a point, a duration, counts), by kind.
    pub values: [f64; 4],
}

/// The events of one tick (autopilot → recorder, referee).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("aps::ipc::EventsMsg/1")]
#[repr(C)]
pub struct EventsMsg {
    /// Header.
    pub header: Header,
    /// How many of `items` are set.
    pub count: u32,
    /// Events of the tick that did not fit.
    pub dropped: u32,
    /// The events, in order.
    pub items: [EventItem; MAX_EVENTS],
}

impl Default for EventsMsg {
    fn default() -> Self {
        Self {
            header: Header::default(),
            count: 0,
            dropped: 0,
            items: [EventItem::default(); MAX_EVENTS],
        }
    }
}

impl EventsMsg {
    /// Appends `e`, or counts it in `dropped` when full.
    pub fn push(&mut self, e: EventItem) {
        match self.items.get_mut(self.count as usize) {
            Some(slot) => {
                *slot = e;
                self.count += 1;
            }
            None => self.dropped += 1,
        }
    }

    /// The events set.
    pub fn events(&self) -> &[EventItem] {
        &self.items[..(self.count as usize).min(MAX_EVENTS)]
    }
}

/// A confirmed candidate: its id and position (m).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("aps::ipc::CandidateItem/1")]
#[repr(C)]
pub struct CandidateItem {
    /// The candidate's id.
    pub id: u32,
    /// Reserved (0).
    pub reserved: u32,
    /// Its estimated position (m).
    pub position: [f64; 3],
}

/// A new plan: the visiting order as points and the confirmed candidates it was made over
/// (autopilot → recorder).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("aps::ipc::PlanMsg/1")]
#[repr(C)]
pub struct PlanMsg {
    /// Header.
    pub header: Header,
    /// How many of `points` are set.
    pub count: u32,
    /// Points of the plan that did not fit.
    pub dropped: u32,
    /// How many of `candidates` are set.
    pub candidate_count: u32,
    /// Candidates that did not fit.
    pub candidates_dropped: u32,
    /// The points (m), in visiting order.
    pub points: [[f64; 3]; MAX_PLAN],
    /// The confirmed candidates.
    pub candidates: [CandidateItem; MAX_CANDIDATES],
}

impl Default for PlanMsg {
    fn default() -> Self {
        Self {
            header: Header::default(),
            count: 0,
            dropped: 0,
            candidate_count: 0,
            candidates_dropped: 0,
            points: [[0.0; 3]; MAX_PLAN],
            candidates: [CandidateItem::default(); MAX_CANDIDATES],
        }
    }
}

impl PlanMsg {
    /// The message of `plan` over `candidates`; what does not fit is counted.
    pub fn new(header: Header, plan: &[Point3<f64>], candidates: &[(u32, Point3<f64>)]) -> Self {
        let mut m = Self {
            header,
            ..Self::default()
        };
        for (slot, p) in m.points.iter_mut().zip(plan) {
            *slot = [p.x, p.y, p.z];
        }
        m.count = plan.len().min(MAX_PLAN) as u32;
        m.dropped = plan.len().saturating_sub(MAX_PLAN) as u32;
        for (slot, (id, p)) in m.candidates.iter_mut().zip(candidates) {
            *slot = CandidateItem {
                id: *id,
                reserved: 0,
                position: [p.x, p.y, p.z],
            };
        }
        m.candidate_count = candidates.len().min(MAX_CANDIDATES) as u32;
        m.candidates_dropped = candidates.len().saturating_sub(MAX_CANDIDATES) as u32;
        m
    }

    /// The points set.
    pub fn points(&self) -> impl Iterator<Item = Point3<f64>> + '_ {
        self.points[..(self.count as usize).min(MAX_PLAN)]
            .iter()
            .map(|p| Point3::from(*p))
    }

    /// The candidates set, as (id, position).
    pub fn candidates(&self) -> impl Iterator<Item = (u32, Point3<f64>)> + '_ {
        self.candidates[..(self.candidate_count as usize).min(MAX_CANDIDATES)]
            .iter()
            .map(|c| (c.id, Point3::from(c.position)))
    }
}

/// A node's state (in [`HeartbeatMsg::state`]).
pub mod node_state {
    /// Starting up.
    pub const STARTING: u32 = 0;
    /// Running.
    pub const RUNNING: u32 = 1;
    /// Stopping cleanly.
    pub const STOPPING: u32 = 2;
}

/// Which node (in [`HeartbeatMsg::node`]).
pub mod node_kind {
    /// The world (simulator, or the vehicle interface).
    pub const WORLD: u32 = 0;
    /// The autopilot.
    pub const AUTOPILOT: u32 = 1;
    /// The recorder.
    pub const RECORDER: u32 = 2;
}

/// I am alive (every node, periodically).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("aps::ipc::HeartbeatMsg/2")]
#[repr(C)]
pub struct HeartbeatMsg {
    /// Header (`seq` counts the beats; `time`: the mission time of the node's last tick).
    pub header: Header,
    /// Which node ([`node_kind`]).
    pub node: u32,
    /// Its state ([`node_state`]).
    pub state: u32,
    /// The node's progress: the sequence number of the last tick it handled (a beating node
    /// whose progress stands still is stuck, not slow).
    pub progress: u64,
}

/// How often a node beats (the autopilot's heartbeat thread).
pub const HEARTBEAT_PERIOD: std::time::Duration = std::time::Duration::from_millis(10);
/// A node silent this long is lost (hung, stopped or dead): four beats missed. With the world's
/// wake-up on the next beat due (at most a beat period later), a lost node is noticed within
/// 50 ms of its last beat (formulation §7's deadline).
pub const HEARTBEAT_DEADLINE: std::time::Duration = std::time::Duration::from_millis(40);

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn estimates_round_trip() {
        let x = State::from_fn(|i, _| i as f64 * 0.5 - 1.0);
        let h = Header {
            mission: 7,
            seq: 3,
            time: 1.25,
        };
        let m = EstimateMsg::new(h, &x);
        assert_eq!(m.to_state(), x);
        assert_eq!(m.header, h);
    }

    #[test]
    fn detections_round_trip_and_overflow_is_counted() {
        let dets: Vec<Detection> = (0..(MAX_DETECTIONS as u64 + 5))
            .map(|i| Detection {
                id: 1000 + i,
                offset: Vector3::new(i as f64, -(i as f64), -2.5),
            })
            .collect();
        let m = DetectionsMsg::new(Header::default(), &dets[..3]);
        let mut buf = Vec::new();
        let f = m.frame(Point3::new(1.0, 2.0, 3.0), &mut buf);
        assert_eq!(f.detections, &dets[..3]);
        assert_eq!(f.position(&dets[1]), Point3::new(2.0, 1.0, 0.5));
        let m = DetectionsMsg::new(Header::default(), &dets);
        assert_eq!((m.count as usize, m.dropped), (MAX_DETECTIONS, 5));
        m.detections_into(&mut buf);
        assert_eq!(buf, dets[..MAX_DETECTIONS]);
        // A corrupt count never reads past the array.
        let bad = DetectionsMsg {
            count: u32::MAX,
            ..m
        };
        bad.detections_into(&mut buf);
        assert_eq!(buf.len(), MAX_DETECTIONS);
    }

    #[test]
    fn events_and_plans_are_bounded() {
        let mut e = EventsMsg::default();
        for k in 0..(MAX_EVENTS as u32 + 2) {
            e.push(EventItem {
                kind: k,
                ..EventItem::default()
            });
        }
        assert_eq!((e.events().len(), e.dropped), (MAX_EVENTS, 2));
        assert_eq!(e.events()[3].kind, 3);
        let plan: Vec<Point3<f64>> = (0..(MAX_PLAN + 1))
            .map(|i| Point3::new(i as f64, 0.0, 0.5))
            .collect();
        let cands: Vec<(u32, Point3<f64>)> = (0..3).map(|i| (i, plan[i as usize])).collect();
        let p = PlanMsg::new(Header::default(), &plan, &cands);
        assert_eq!((p.count as usize, p.dropped), (MAX_PLAN, 1));
        assert_eq!(p.points().nth(7), Some(plan[7]));
        assert_eq!(p.candidates().collect::<Vec<_>>(), cands);
    }

    #[test]
    fn service_names_carry_the_mission() {
        assert_eq!(
            service_name(0xab, ESTIMATES),
            "aps/00000000000000ab/estimates"
        );
        assert_ne!(service_name(1, MOTORS), service_name(2, MOTORS));
    }

    #[test]
    fn messages_have_a_stable_layout() {
        use std::mem::size_of;
        assert_eq!(size_of::<Header>(), 24);
        assert_eq!(size_of::<EstimateMsg>(), 24 + 96 + 8);
        assert_eq!(size_of::<MotorMsg>(), 24 + 32 + 32 + 96 + 8 + 8);
        assert_eq!(size_of::<DetectionsMsg>(), 24 + 8 + 32 * MAX_DETECTIONS);
        assert_eq!(size_of::<EventsMsg>(), 24 + 8 + 56 * MAX_EVENTS);
    }
}

/// One part of a record of the simulated world's log stream (world → recorder): what the
/// in-process mission hands its log observer, encoded by the world (`aps-sim`'s recorder
/// module says how) and cut into parts of at most [`RECORD_BYTES`]. `header.seq` counts the
/// parts the world sent (from 0, +1 each), so a recorder sees a gap when it fell behind.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("aps::ipc::RecordMsg/1")]
#[repr(C)]
pub struct RecordMsg {
    /// Header (`time`: the mission time of the record).
    pub header: Header,
    /// Which part of its record this is (from 0).
    pub part: u32,
    /// How many parts the record has.
    pub parts: u32,
    /// Bytes of `bytes` that are set.
    pub len: u32,
    /// Zero.
    pub reserved: u32,
    /// The part's bytes.
    pub bytes: [u8; RECORD_BYTES],
}

impl Default for RecordMsg {
    fn default() -> Self {
        Self {
            header: Header::default(),
            part: 0,
            parts: 0,
            len: 0,
            reserved: 0,
            bytes: [0; RECORD_BYTES],
        }
    }
}

impl RecordMsg {
    /// The part's payload.
    pub fn payload(&self) -> &[u8] {
        &self.bytes[..(self.len as usize).min(RECORD_BYTES)]
    }
}
