//! The simulated world's log stream: what the in-process mission hands its log
//! observer, sent over the bus to a recorder node that writes the MCAP file
//! ([`aps_sim::log::McapLogger`]) — so that the log of a mission run as processes is the file the
//! in-process mission writes, and a recorder can die and restart without touching the flight.
//!
//! Each observer call is one [`Record`], encoded as CBOR (self-describing: NaN, options and the
//! tagged event enums survive the trip exactly) and cut into [`RecordMsg`] parts of at most
//! [`RECORD_BYTES`]. [`RecordSender`] is the world's observer; [`RecordReceiver`] reassembles
//! the records in order, counting those lost when the recorder fell more than
//! [`crate::msg::RECORD_BUFFER`] parts behind, and those it joined in the middle of.
//!
//! The scene ([`MissionObserver::start`]) is not sent: a recorder builds it from the mission's
//! options and seed, as the world does.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::bus::{Bus, BusError, Receiver, Sender};
use crate::msg::{Header, RECORD_BYTES, RECORDS, RecordMsg};
use aps_core::flowers::FieldBounds;

use aps_sim::detector::{Detector, TrueDetection};
use aps_sim::mission::{Event, MissionObserver, MissionSettings, MissionSummary, Sample, Solver};

/// One observer call of the mission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Record {
    /// [`MissionObserver::start`] (the scene is the recorder's own).
    Start,
    /// [`MissionObserver::sample`].
    Sample(Box<Sample>),
    /// [`MissionObserver::detections`].
    Detections {
        /// Mission time (s).
        time: f64,
        /// The frame's detections.
        detections: Vec<TrueDetection>,
    },
    /// [`MissionObserver::plan`].
    Plan {
        /// Mission time (s).
        time: f64,
        /// The confirmed candidates.
        candidates: Vec<(u32, Point3<f64>)>,
        /// The visiting order.
        order: Vec<Point3<f64>>,
    },
    /// [`MissionObserver::solve`].
    Solve {
        /// Mission time (s).
        time: f64,
        /// Which solver.
        solver: Solver,
        /// Its wall time (s).
        seconds: f64,
        /// Its status.
        status: String,
    },
    /// [`MissionObserver::event`].
    Event {
        /// Mission time (s).
        time: f64,
        /// The event.
        event: Event,
    },
    /// [`MissionObserver::progress`].
    Progress {
        /// Mission time (s).
        time: f64,
        /// Flowers handled.
        handled: usize,
        /// Flowers known.
        known: usize,
        /// The survey frontier (m).
        frontier: f64,
    },
    /// [`MissionObserver::finish`]: the last record of a mission.
    Finish(Box<MissionSummary>),
}

impl Record {
    /// The mission time of the record (0 for start, the mission time for the summary).
    pub fn time(&self) -> f64 {
        match self {
            Record::Start => 0.0,
            Record::Sample(s) => s.time,
            Record::Detections { time, .. }
            | Record::Plan { time, .. }
            | Record::Solve { time, .. }
            | Record::Event { time, .. }
            | Record::Progress { time, .. } => *time,
            Record::Finish(s) => s.mission_time,
        }
    }

    /// Hands the record to `observer` as the mission would have (start with the scene given).
    pub fn replay(
        &self,
        observer: &mut dyn MissionObserver,
        scene: (&Detector, &MissionSettings, &FieldBounds),
    ) {
        match self {
            Record::Start => observer.start(scene.0, scene.1, scene.2),
            Record::Sample(s) => observer.sample(s),
            Record::Detections { time, detections } => observer.detections(*time, detections),
            Record::Plan {
                time,
                candidates,
                order,
            } => observer.plan(*time, candidates, order),
            Record::Solve {
                time,
                solver,
                seconds,
                status,
            } => observer.solve(*time, *solver, *seconds, status),
            Record::Event { time, event } => observer.event(*time, event),
            Record::Progress {
                time,
                handled,
                known,
                frontier,
            } => observer.progress(*time, *handled, *known, *frontier),
            Record::Finish(s) => observer.finish(s),
        }
    }
}

/// The world's side: an observer that sends every call as a record. A failure to send is kept
/// and returned by [`Self::error`] (the flight goes on: losing the log must not lose the
/// vehicle).
///
/// With [`Self::watch_recorder`] it also watches that a recorder is alive (every
/// [`WATCH_PERIOD`] of wall time). A recorder found dead (a `kill -9`) is waited for — the
/// mission pauses in lock step, up to a deadline — and the records of the last two watch
/// periods, which may have gone to the dead one, are sent again to the new one: so a restarted
/// recorder's file goes on from where the killed one's last complete chunk ended (the gap is at
/// most the killed recorder's unfinished chunk). Records no recorder could take (none came back
/// in time, or in real time while it was gone) are counted ([`Self::lost_records`]) and
/// written into the summary (`log_records_lost`).
pub struct RecordSender {
    sender: Sender<RecordMsg>,
    mission: u64,
    seq: u64,
    buf: Vec<u8>,
    error: Option<String>,
    watch: Option<Watch>,
    lost: u64,
}

/// How often [`RecordSender`] checks that its recorder is alive (wall time).
pub const WATCH_PERIOD: std::time::Duration = std::time::Duration::from_millis(10);

/// The recorder watch of a [`RecordSender`].
struct Watch {
    bus: Bus,
    /// How long to wait for a new recorder (`None`: do not wait, real time).
    wait: Option<std::time::Duration>,
    checked: std::time::Instant,
    /// No recorder alive: records are counted lost until one is.
    down: bool,
    /// The encoded records sent in the last two watch periods, with when they were sent.
    recent: std::collections::VecDeque<(std::time::Instant, f64, Vec<u8>)>,
}

impl std::fmt::Debug for RecordSender {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordSender")
            .field("seq", &self.seq)
            .finish()
    }
}

impl RecordSender {
    /// The sender on `bus`.
    pub fn new(bus: &Bus) -> Result<Self, BusError> {
        Ok(Self {
            sender: bus.sender(RECORDS)?,
            mission: bus.mission(),
            seq: 0,
            buf: Vec::with_capacity(RECORD_BYTES),
            error: None,
            watch: None,
            lost: 0,
        })
    }

    /// Watches, through `bus` (a node of its own), that a recorder node of the mission is
    /// alive; a dead one is waited for up to `wait` (lock step: the mission pauses), or not at
    /// all (`None`: real time). See the type's docs.
    pub fn watch_recorder(&mut self, bus: Bus, wait: Option<std::time::Duration>) {
        self.watch = Some(Watch {
            bus,
            wait,
            checked: std::time::Instant::now(),
            down: false,
            recent: std::collections::VecDeque::new(),
        });
    }

    /// Records no recorder took (see the type's docs).
    pub fn lost_records(&self) -> u64 {
        self.lost
    }

    /// Whether a recorder is there to take records now; checks the watch when due (always for
    /// the last record), waits for a new recorder if one died, and sends the recent records
    /// again to a new one.
    fn recorder_ready(&mut self, last: bool) -> bool {
        let Some(w) = &mut self.watch else {
            return true;
        };
        let now = std::time::Instant::now();
        if !last && now.duration_since(w.checked) < WATCH_PERIOD && !w.down {
            return true;
        }
        w.checked = now;
        let alive = |w: &Watch| w.bus.alive("recorder").unwrap_or(false);
        if alive(w) {
            if !w.down {
                return true;
            }
        } else {
            if !w.down {
                // Its subscriber stays until its node's records are cleaned up: clean them,
                // so that the count of receivers says when a new one has subscribed.
                let cleaned = w.bus.clean_up_dead_nodes();
                crate::say(&format!(
                    "world: the recorder node is gone ({} dead node records removed){}",
                    cleaned.0,
                    match w.wait {
                        Some(d) => format!("; the mission pauses up to {d:?} for a new one"),
                        None => "; records are lost until a new one comes".into(),
                    }
                ));
                w.down = true;
            }
            let Some(wait) = w.wait else {
                return false;
            };
            let t0 = std::time::Instant::now();
            while !(alive(w) && self.sender.receivers() > 0) {
                if t0.elapsed() >= wait {
                    eprintln!(
                        "world: no recorder came back in {wait:?}: the rest of the log is lost"
                    );
                    w.wait = None;
                    return false;
                }
                std::thread::sleep(std::time::Duration::from_millis(2));
            }
        }
        if self.sender.receivers() == 0 {
            return false;
        }
        // A new recorder: the recent records again (the dead one may not have written them).
        w.down = false;
        let recent: Vec<(f64, Vec<u8>)> = w.recent.drain(..).map(|(_, t, b)| (t, b)).collect();
        for (time, bytes) in recent {
            self.send_encoded(&bytes, time);
        }
        true
    }

    /// Sends one encoded record as parts.
    fn send_encoded(&mut self, bytes: &[u8], time: f64) {
        let parts = bytes.len().div_ceil(RECORD_BYTES).max(1);
        let Ok(n) = u32::try_from(parts) else {
            self.error
                .get_or_insert("a record too large to send".into());
            return;
        };
        let mut msg = RecordMsg::default();
        for (k, chunk) in bytes.chunks(RECORD_BYTES).enumerate() {
            msg.header = Header {
                mission: self.mission,
                seq: self.seq,
                time,
            };
            msg.part = k as u32;
            msg.parts = n;
            msg.len = chunk.len() as u32;
            msg.bytes[..chunk.len()].copy_from_slice(chunk);
            self.seq += 1;
            if let Err(e) = self.sender.send(msg) {
                self.error.get_or_insert(e.to_string());
                return;
            }
        }
    }

    /// How many recorders are connected.
    pub fn recorders(&self) -> usize {
        self.sender.receivers()
    }

    /// The first failure to send, if any.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Sends one record.
    pub fn send(&mut self, record: &Record) {
        self.buf.clear();
        if let Err(e) = ciborium::into_writer(record, &mut self.buf) {
            self.error
                .get_or_insert(format!("cannot encode a record: {e}"));
            self.lost += 1;
            return;
        }
        let last = matches!(record, Record::Finish(_));
        if !self.recorder_ready(last) {
            self.lost += 1;
            return;
        }
        let bytes = std::mem::take(&mut self.buf);
        self.send_encoded(&bytes, record.time());
        if let Some(w) = &mut self.watch {
            let now = std::time::Instant::now();
            while w
                .recent
                .front()
                .is_some_and(|(t, _, _)| now.duration_since(*t) > 2 * WATCH_PERIOD)
            {
                w.recent.pop_front();
            }
            w.recent.push_back((now, record.time(), bytes.clone()));
        }
        self.buf = bytes;
    }
}

impl MissionObserver for RecordSender {
    fn start(&mut self, _d: &Detector, _s: &MissionSettings, _f: &FieldBounds) {
        self.send(&Record::Start);
    }
    fn sample(&mut self, s: &Sample) {
        self.send(&Record::Sample(Box::new(*s)));
    }
    fn detections(&mut self, time: f64, d: &[TrueDetection]) {
        self.send(&Record::Detections {
            time,
            detections: d.to_vec(),
        });
    }
    fn plan(&mut self, time: f64, candidates: &[(u32, Point3<f64>)], order: &[Point3<f64>]) {
        self.send(&Record::Plan {
            time,
            candidates: candidates.to_vec(),
            order: order.to_vec(),
        });
    }
    fn solve(&mut self, time: f64, solver: Solver, seconds: f64, status: &str) {
        self.send(&Record::Solve {
            time,
            solver,
            seconds,
            status: status.into(),
        });
    }
    fn event(&mut self, time: f64, event: &Event) {
        self.send(&Record::Event {
            time,
            event: event.clone(),
        });
    }
    fn progress(&mut self, time: f64, handled: usize, known: usize, frontier: f64) {
        self.send(&Record::Progress {
            time,
            handled,
            known,
            frontier,
        });
    }
    fn finish(&mut self, summary: &MissionSummary) {
        let mut summary = summary.clone();
        summary.log_records_lost += self.lost;
        self.send(&Record::Finish(Box::new(summary)));
    }
}

/// The recorder's side: reassembles the records in the order they were sent.
pub struct RecordReceiver {
    receiver: Receiver<RecordMsg>,
    /// The parts of the record being assembled, and the sequence number expected next.
    partial: Vec<u8>,
    next: Option<u64>,
    lost_parts: u64,
    skipped: u64,
}

impl std::fmt::Debug for RecordReceiver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordReceiver")
            .field("next", &self.next)
            .field("lost_parts", &self.lost_parts)
            .finish()
    }
}

/// A record that could not be decoded.
#[derive(Debug, thiserror::Error)]
#[error(
    "a record of the log stream could not be decoded ({0}): are the world and recorder nodes built from the same APS?"
)]
pub struct DecodeError(String);

impl RecordReceiver {
    /// The receiver on `bus`.
    pub fn new(bus: &Bus) -> Result<Self, BusError> {
        Ok(Self {
            receiver: bus.receiver(RECORDS)?,
            partial: Vec::with_capacity(RECORD_BYTES),
            next: None,
            lost_parts: 0,
            skipped: 0,
        })
    }

    /// Parts lost because this recorder fell behind (the sender's sequence jumped).
    pub fn lost_parts(&self) -> u64 {
        self.lost_parts
    }

    /// Parts dropped because their record began before this recorder joined.
    pub fn skipped_parts(&self) -> u64 {
        self.skipped
    }

    /// Sleeps until a part arrives or `timeout` passes; returns whether woken.
    pub fn wait(&self, timeout: std::time::Duration) -> Result<bool, BusError> {
        self.receiver.wait(timeout)
    }

    /// The next complete record received, if any.
    pub fn try_recv(&mut self) -> Result<Option<Record>, RecvError> {
        while let Some(m) = self.receiver.try_recv()? {
            let seq = m.header.seq;
            if let Some(next) = self.next
                && seq != next
            {
                // A jump: the parts between were overwritten before this recorder read them.
                self.lost_parts += seq.saturating_sub(next);
                self.partial.clear();
            }
            self.next = Some(seq + 1);
            if m.part == 0 {
                self.partial.clear();
            } else if self.partial.is_empty() {
                // The middle of a record whose beginning this recorder never saw.
                self.skipped += 1;
                continue;
            }
            self.partial.extend_from_slice(m.payload());
            if m.part + 1 >= m.parts {
                let record = ciborium::from_reader(self.partial.as_slice())
                    .map_err(|e| RecvError::Decode(DecodeError(e.to_string())))?;
                self.partial.clear();
                return Ok(Some(record));
            }
        }
        Ok(None)
    }
}

/// A failure of [`RecordReceiver::try_recv`].
#[derive(Debug, thiserror::Error)]
pub enum RecvError {
    /// The transport failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// A record could not be decoded.
    #[error(transparent)]
    Decode(#[from] DecodeError),
}
