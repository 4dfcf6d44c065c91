//! The MCAP recorder of a mission (formulation §6): a [`MissionObserver`] that writes a file Foxglove
//! opens without plugins.
//!
//! | topic | schema | encoding | what |
//! |---|---|---|---|
//! | `/drone/pose` | `foxglove.PoseInFrame` | protobuf | the vehicle's pose in `world` |
//! | `/tf` | `foxglove.FrameTransform` | protobuf | `world` → `drone` |
//! | `/field` | `foxglove.SceneUpdate` | protobuf | true flowers (coloured by outcome) and clutter |
//! | `/map` | `foxglove.SceneUpdate` | protobuf | the confirmed candidates the planner knows |
//! | `/plan` | `foxglove.SceneUpdate` | protobuf | the planned visiting order as a line |
//! | `/log` | `foxglove.Log` | protobuf | the events as text |
//! | `/aps/state` | `aps.State` | json | full state, reference and wind |
//! | `/aps/control` | `aps.Control` | json | commanded controls and motor forces |
//! | `/aps/detections` | `aps.Detections` | json | each camera frame's detections |
//! | `/aps/events` | `aps.Event` | json | the mission's events |
//! | `/aps/timing` | `aps.Timing` | json | each solve: solver, seconds, status |
//!
//! A fleet's log ([`McapLogger::fleet`]) has one `/field` and every other topic once per drone
//! under `/drone<i>` (`/drone2/drone/pose`, `/drone2/tf` with the frame `drone2`, …), each
//! drone's summary as `aps.summary.drone<i>`; the command line adds the fleet's as `aps.fleet`.
//!
//! The Foxglove schemas come from the `foxglove` crate (its protobuf descriptors); the project's
//! own are small JSON schemas defined here (numbers in them rounded to 1e-6). The mission settings travel in the file as the
//! metadata record `aps.config`, the mission summary as `aps.summary` (and the caller may attach its configuration file with
//! [`McapLogger::attach_config`]). log_time = publish_time = simulation time in ns. The chunk is
//! closed every `flush_every` seconds of simulated time, so a killed process leaves a file whose
//! completed chunks a stream reader recovers; [`McapLogger::finish`] writes the summary and
//! footer. Nothing in the file depends on the wall clock, so a repeatable mission gives a
//! byte-identical file.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use foxglove::Encode;
use foxglove::messages::{
    CubePrimitive, Duration as FoxDuration, FrameTransform, Log, Pose, PoseInFrame, Quaternion,
    SceneEntity, SceneUpdate, Vector3 as FoxVector,
};
use nalgebra::{Point3, UnitQuaternion};
use serde_json::json;

use aps_core::flowers::FieldBounds;

mod fox;
use fox::{color, flower_entity, line_strip, ns, pose_at, r6, stamp};

use crate::detector::{Detector, Source, TrueDetection};
use crate::mission::{
    Event, FlowerOutcome, MissionObserver, MissionSettings, MissionSummary, Sample, Solver,
};

/// Errors of the recorder.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// Writing the MCAP file failed.
    #[error("MCAP log: {0}")]
    Mcap(#[from] mcap::McapError),
    /// Encoding a message failed.
    #[error("MCAP log: encoding a {what} message failed: {message}")]
    Encode {
        /// The message type.
        what: &'static str,
        /// The encoder's error.
        message: String,
    },
}

const STATE_SCHEMA: &str = r#"{"title":"aps.State","type":"object","properties":{"t":{"type":"number","description":"simulation time (s)"},"position":{"type":"array","items":{"type":"number"}},"attitude":{"type":"array","description":"roll, pitch, yaw (rad, ZYX)","items":{"type":"number"}},"velocity":{"type":"array","items":{"type":"number"}},"rates":{"type":"array","description":"Euler-angle rates (rad/s)","items":{"type":"number"}},"reference":{"type":"array","description":"the controller's reference state (12)","items":{"type":"number"}},"wind":{"type":"array","items":{"type":"number"}},"soc":{"type":"number","description":"the battery's state of charge (0-1), when batteries are modelled"}}}"#;
const CONTROL_SCHEMA: &str = r#"{"title":"aps.Control","type":"object","properties":{"t":{"type":"number"},"controls":{"type":"array","description":"u1 (N), u2, u3 (N), u4 (N m)","items":{"type":"number"}},"motor_forces":{"type":"array","description":"produced motor forces (N)","items":{"type":"number"}}}}"#;
const DETECTIONS_SCHEMA: &str = r#"{"title":"aps.Detections","type":"object","properties":{"t":{"type":"number"},"detections":{"type":"array","items":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"source":{"type":"string","description":"ground truth: flower <id> or clutter <k>"}}}}}}"#;
const EVENT_SCHEMA: &str = r#"{"title":"aps.Event","type":"object","properties":{"t":{"type":"number"},"kind":{"type":"string"}},"additionalProperties":true}"#;
const TIMING_SCHEMA: &str = r#"{"title":"aps.Timing","type":"object","properties":{"t":{"type":"number"},"solver":{"type":"string","enum":["planner","control"]},"seconds":{"type":"number","description":"wall time of the solve, 0 when timings are not recorded"},"status":{"type":"string"}}}"#;

/// Channel ids.
#[derive(Debug, Clone, Copy)]
struct Channels {
    pose: u16,
    tf: u16,
    field: u16,
    map: u16,
    plan: u16,
    log: u16,
    state: u16,
    control: u16,
    detections: u16,
    events: u16,
    timing: u16,
}

/// The recorder. Errors during the mission are kept and returned by [`Self::finish`].
pub struct McapLogger<W: Write + Seek> {
    writer: mcap::Writer<W>,
    /// Per drone (one for a single drone's mission).
    drones: Vec<Channels>,
    /// A fleet's log (topics under `/drone<i>`).
    fleet: bool,
    /// The drone the calls are about ([`MissionObserver::drone`]).
    current: usize,
    /// A fleet's flowers some drone's visit was judged (they keep their colour at the end).
    judged: std::collections::BTreeSet<u32>,
    seq: u32,
    buf: Vec<u8>,
    error: Option<LogError>,
    flush_every: f64,
    last_flush: f64,
    flowers: BTreeMap<u32, Point3<f64>>,
    messages: u64,
}

impl<W: Write + Seek> std::fmt::Debug for McapLogger<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapLogger")
            .field("messages", &self.messages)
            .finish_non_exhaustive()
    }
}

/// A protobuf channel on `topic` with the Foxglove `schema`.
fn fox<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    topic: &str,
    schema: Option<foxglove::Schema>,
) -> Result<u16, LogError> {
    let Some(schema) = schema else {
        return Err(LogError::Encode {
            what: "schema",
            message: format!("no Foxglove schema for {topic}"),
        });
    };
    let sid = writer.add_schema(&schema.name, &schema.encoding, &schema.data)?;
    Ok(writer.add_channel(sid, topic, "protobuf", &BTreeMap::new())?)
}

/// A drone's channels, its topics under `prefix` ("" for a single drone's), `/field` the
/// fleet's `field` if given, else a channel of its own (`prefix` + `/field`).
fn channels<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    prefix: &str,
    field: Option<u16>,
) -> Result<Channels, LogError> {
    let t = |name: &str| format!("{prefix}{name}");
    let pose = fox(writer, &t("/drone/pose"), PoseInFrame::get_schema())?;
    let tf = fox(writer, &t("/tf"), FrameTransform::get_schema())?;
    let field = match field {
        Some(f) => f,
        None => fox(writer, &t("/field"), SceneUpdate::get_schema())?,
    };
    let map = fox(writer, &t("/map"), SceneUpdate::get_schema())?;
    let plan = fox(writer, &t("/plan"), SceneUpdate::get_schema())?;
    let log = fox(writer, &t("/log"), Log::get_schema())?;
    let mut js = |topic: &str, name: &str, schema: &str| -> Result<u16, LogError> {
        let sid = writer.add_schema(name, "jsonschema", schema.as_bytes())?;
        Ok(writer.add_channel(sid, &t(topic), "json", &BTreeMap::new())?)
    };
    Ok(Channels {
        pose,
        tf,
        field,
        map,
        plan,
        log,
        state: js("/aps/state", "aps.State", STATE_SCHEMA)?,
        control: js("/aps/control", "aps.Control", CONTROL_SCHEMA)?,
        detections: js("/aps/detections", "aps.Detections", DETECTIONS_SCHEMA)?,
        events: js("/aps/events", "aps.Event", EVENT_SCHEMA)?,
        timing: js("/aps/timing", "aps.Timing", TIMING_SCHEMA)?,
    })
}

impl<W: Write + Seek> McapLogger<W> {
    /// A recorder of a single drone's mission writing to `w` (lz4 chunks), with the topics of
    /// the module docs. `flush_every`: seconds of simulated time between chunk closes (crash
    /// safety).
    pub fn new(w: W, flush_every: f64) -> Result<Self, LogError> {
        Self::open(w, flush_every, None)
    }

    /// A recorder of a fleet's mission of `drones` drones (1–64): one `/field` for the fleet,
    /// every other topic once per drone under the prefix `/drone<i>` (`/drone0/drone/pose`,
    /// `/drone0/tf`, `/drone0/map`, … `/drone0/aps/events`), the frame of drone i `drone<i>`,
    /// and its summary as the metadata record `aps.summary.drone<i>`. Foxglove shows the
    /// drones together in one 3D panel (one world frame). What [`MissionObserver::drone`]
    /// names is what the calls that follow record.
    pub fn fleet(w: W, flush_every: f64, drones: usize) -> Result<Self, LogError> {
        if !(1..=64).contains(&drones) {
            return Err(LogError::Encode {
                what: "fleet log",
                message: format!("a fleet's log records 1 to 64 drones, not {drones}"),
            });
        }
        Self::open(w, flush_every, Some(drones))
    }

    fn open(w: W, flush_every: f64, fleet: Option<usize>) -> Result<Self, LogError> {
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Lz4))
            .profile("")
            .library(concat!("aps-sim ", env!("CARGO_PKG_VERSION")))
            .create(w)?;
        let drones = match fleet {
            // The single drone's channels in the order they always had (a byte-identical file).
            None => vec![channels(&mut writer, "", None)?],
            Some(n) => {
                let field = fox(&mut writer, "/field", SceneUpdate::get_schema())?;
                (0..n)
                    .map(|i| channels(&mut writer, &format!("/drone{i}"), Some(field)))
                    .collect::<Result<_, _>>()?
            }
        };
        Ok(Self {
            writer,
            drones,
            fleet: fleet.is_some(),
            current: 0,
            judged: std::collections::BTreeSet::new(),
            seq: 0,
            buf: Vec::with_capacity(4096),
            error: None,
            flush_every: if flush_every.is_finite() && flush_every > 0.0 {
                flush_every
            } else {
                10.0
            },
            last_flush: 0.0,
            flowers: BTreeMap::new(),
            messages: 0,
        })
    }

    /// The channels of the drone being recorded.
    fn ch(&self) -> Channels {
        self.drones[self.current]
    }

    /// Attaches the configuration file the mission was run with.
    pub fn attach_config(&mut self, name: &str, media_type: &str, text: &str) {
        let a = mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: name.into(),
            media_type: media_type.into(),
            data: std::borrow::Cow::Borrowed(text.as_bytes()),
        };
        if let Err(e) = self.writer.attach(&a) {
            self.keep(e.into());
        }
    }

    /// Writes a metadata record `name` with `entries` (e.g. `aps.log_loss`, what a recorder
    /// lost of the stream).
    pub fn metadata(&mut self, name: &str, entries: &[(&str, String)]) {
        let metadata = entries
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect();
        if let Err(e) = self.writer.write_metadata(&mcap::records::Metadata {
            name: name.into(),
            metadata,
        }) {
            self.keep(e.into());
        }
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    fn keep(&mut self, e: LogError) {
        if self.error.is_none() {
            self.error = Some(e);
        }
    }

    fn write_raw(&mut self, channel: u16, t: f64) {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time: ns(t),
            publish_time: ns(t),
        };
        self.seq = self.seq.wrapping_add(1);
        self.messages += 1;
        if let Err(e) = self.writer.write_to_known_channel(&header, &self.buf) {
            self.keep(e.into());
        }
        if t - self.last_flush >= self.flush_every {
            self.last_flush = t;
            if let Err(e) = self.writer.flush() {
                self.keep(e.into());
            }
        }
    }

    fn write_proto<M: Encode>(&mut self, channel: u16, t: f64, msg: &M, what: &'static str) {
        self.buf.clear();
        if let Err(e) = msg.encode(&mut self.buf) {
            self.keep(LogError::Encode {
                what,
                message: e.to_string(),
            });
            return;
        }
        self.write_raw(channel, t);
    }

    fn write_json(&mut self, channel: u16, t: f64, value: &serde_json::Value) {
        self.buf.clear();
        if let Err(e) = serde_json::to_writer(&mut self.buf, value) {
            self.keep(LogError::Encode {
                what: "json",
                message: e.to_string(),
            });
            return;
        }
        self.write_raw(channel, t);
    }

    fn text(&mut self, t: f64, level: foxglove::messages::log::Level, message: String) {
        let msg = Log {
            timestamp: stamp(t),
            level: level as i32,
            message,
            name: "aps.mission".into(),
            file: String::new(),
            line: 0,
        };
        self.write_proto(self.ch().log, t, &msg, "Log");
    }

    /// Writes the summary and footer; returns the first error met while recording, if any.
    pub fn finish(mut self) -> Result<W, LogError> {
        if let Some(e) = self.error.take() {
            let _ = self.writer.finish();
            return Err(e);
        }
        self.writer.finish()?;
        Ok(self.writer.into_inner())
    }
}

impl<W: Write + Seek> MissionObserver for McapLogger<W> {
    fn drone(&mut self, vehicle: usize) {
        if vehicle < self.drones.len() {
            self.current = vehicle;
        } else {
            self.keep(LogError::Encode {
                what: "drone",
                message: format!(
                    "vehicle {vehicle} of a log made for {} drone(s): make it with McapLogger::fleet",
                    self.drones.len()
                ),
            });
        }
    }

    fn start(&mut self, detector: &Detector, settings: &MissionSettings, field: &FieldBounds) {
        let mut md = BTreeMap::new();
        md.insert("settings".to_string(), format!("{settings:#?}"));
        md.insert(
            "field".to_string(),
            format!(
                "x {}..{}, y {}..{}",
                field.x_min, field.x_max, field.y_min, field.y_max
            ),
        );
        md.insert("seed".to_string(), settings.seed.to_string());
        if let Err(e) = self.writer.write_metadata(&mcap::records::Metadata {
            name: "aps.config".into(),
            metadata: md,
        }) {
            self.keep(e.into());
        }
        let mut entities = Vec::new();
        for (p, source) in detector.objects() {
            match source {
                Source::Flower(id) => {
                    self.flowers.insert(*id, *p);
                    entities.push(flower_entity(0.0, *id, p, "pending"));
                }
                Source::Clutter(k) => entities.push(SceneEntity {
                    timestamp: stamp(0.0),
                    frame_id: "world".into(),
                    id: format!("clutter/{k}"),
                    lifetime: Some(FoxDuration::new(0, 0)),
                    cubes: vec![CubePrimitive {
                        pose: pose_at(p),
                        size: Some(FoxVector {
                            x: 0.12,
                            y: 0.12,
                            z: 0.12,
                        }),
                        color: color(0.5, 0.5, 0.5, 1.0),
                    }],
                    ..Default::default()
                }),
            }
        }
        // The field outline.
        let corners = [
            Point3::new(field.x_min, field.y_min, 0.0),
            Point3::new(field.x_max, field.y_min, 0.0),
            Point3::new(field.x_max, field.y_max, 0.0),
            Point3::new(field.x_min, field.y_max, 0.0),
            Point3::new(field.x_min, field.y_min, 0.0),
        ];
        entities.push(line_strip(
            0.0,
            "field/outline",
            &corners,
            0.05,
            color(0.3, 0.6, 0.3, 1.0),
        ));
        let msg = SceneUpdate {
            deletions: Vec::new(),
            entities,
        };
        self.write_proto(self.ch().field, 0.0, &msg, "SceneUpdate");
    }

    fn sample(&mut self, s: &Sample) {
        let x = &s.state;
        let q = UnitQuaternion::from_euler_angles(x[3], x[4], x[5]);
        let (qx, qy, qz, qw) = (q.i, q.j, q.k, q.w);
        let pose = PoseInFrame {
            timestamp: stamp(s.time),
            frame_id: "world".into(),
            pose: Some(Pose {
                position: Some(FoxVector {
                    x: x[0],
                    y: x[1],
                    z: x[2],
                }),
                orientation: Some(Quaternion {
                    x: qx,
                    y: qy,
                    z: qz,
                    w: qw,
                }),
            }),
        };
        self.write_proto(self.ch().pose, s.time, &pose, "PoseInFrame");
        let tf = FrameTransform {
            timestamp: stamp(s.time),
            parent_frame_id: "world".into(),
            child_frame_id: if self.fleet {
                format!("drone{}", self.current)
            } else {
                "drone".into()
            },
            translation: Some(FoxVector {
                x: x[0],
                y: x[1],
                z: x[2],
            }),
            rotation: Some(Quaternion {
                x: qx,
                y: qy,
                z: qz,
                w: qw,
            }),
        };
        self.write_proto(self.ch().tf, s.time, &tf, "FrameTransform");
        let v = |a: &[f64]| a.iter().map(|x| r6(*x)).collect::<Vec<f64>>();
        let state = json!({
            "t": r6(s.time),
            "position": v(&x.as_slice()[0..3]),
            "attitude": v(&x.as_slice()[3..6]),
            "velocity": v(&x.as_slice()[6..9]),
            "rates": v(&x.as_slice()[9..12]),
            "reference": v(s.reference.as_slice()),
            "wind": v(s.wind.as_slice()),
        });
        let mut state = state;
        if let (Some(soc), Some(m)) = (s.soc, state.as_object_mut()) {
            m.insert("soc".into(), json!(r6(soc)));
        }
        self.write_json(self.ch().state, s.time, &state);
        let control = json!({
            "t": r6(s.time),
            "controls": v(s.control.as_slice()),
            "motor_forces": v(s.motor_forces.as_slice()),
        });
        self.write_json(self.ch().control, s.time, &control);
    }

    fn detections(&mut self, time: f64, d: &[TrueDetection]) {
        let list: Vec<serde_json::Value> = d
            .iter()
            .map(|d| {
                json!({
                    "x": r6(d.position.x), "y": r6(d.position.y), "z": r6(d.position.z),
                    "source": match d.source {
                        Source::Flower(id) => format!("flower {id}"),
                        Source::Clutter(k) => format!("clutter {k}"),
                    },
                })
            })
            .collect();
        self.write_json(
            self.ch().detections,
            time,
            &json!({"t": time, "detections": list}),
        );
    }

    fn plan(&mut self, time: f64, candidates: &[(u32, Point3<f64>)], order: &[Point3<f64>]) {
        let cubes: Vec<CubePrimitive> = candidates
            .iter()
            .map(|(_, p)| CubePrimitive {
                pose: pose_at(p),
                size: Some(FoxVector {
                    x: 0.08,
                    y: 0.08,
                    z: 0.3,
                }),
                color: color(0.2, 0.4, 1.0, 0.8),
            })
            .collect();
        let m = SceneUpdate {
            deletions: Vec::new(),
            entities: vec![SceneEntity {
                timestamp: stamp(time),
                frame_id: "world".into(),
                id: "map/candidates".into(),
                lifetime: Some(FoxDuration::new(0, 0)),
                cubes,
                ..Default::default()
            }],
        };
        self.write_proto(self.ch().map, time, &m, "SceneUpdate");
        let p = SceneUpdate {
            deletions: Vec::new(),
            entities: vec![line_strip(
                time,
                "plan/order",
                order,
                0.04,
                color(0.2, 0.4, 1.0, 1.0),
            )],
        };
        self.write_proto(self.ch().plan, time, &p, "SceneUpdate");
    }

    fn finish(&mut self, summary: &MissionSummary) {
        let t = summary.mission_time;
        // Final colours: flowers never detected turn grey.
        let entities: Vec<SceneEntity> = summary
            .flowers
            .iter()
            .filter(|f| f.outcome == FlowerOutcome::Undetected)
            // (A fleet's flower another drone's visit was judged keeps its colour.)
            .filter(|f| !self.judged.contains(&f.id))
            .map(|f| {
                let p = Point3::new(f.position[0], f.position[1], f.position[2]);
                flower_entity(t, f.id, &p, "undetected")
            })
            .collect();
        if !entities.is_empty() {
            let u = SceneUpdate {
                deletions: Vec::new(),
                entities,
            };
            self.write_proto(self.ch().field, t, &u, "SceneUpdate");
        }
        let mut md = BTreeMap::new();
        md.insert(
            "json".to_string(),
            serde_json::to_string(summary).unwrap_or_default(),
        );
        let name = if self.fleet {
            format!("aps.summary.drone{}", self.current)
        } else {
            "aps.summary".into()
        };
        if let Err(e) = self
            .writer
            .write_metadata(&mcap::records::Metadata { name, metadata: md })
        {
            self.keep(e.into());
        }
    }

    fn solve(&mut self, time: f64, solver: Solver, seconds: f64, status: &str) {
        let v = json!({"t": time, "solver": solver, "seconds": seconds, "status": status});
        self.write_json(self.ch().timing, time, &v);
    }

    fn event(&mut self, time: f64, e: &Event) {
        let mut v = serde_json::to_value(e).unwrap_or_else(|_| json!({"kind": "unknown"}));
        if let Some(o) = v.as_object_mut() {
            o.insert("t".into(), json!(time));
        }
        self.write_json(self.ch().events, time, &v);
        use foxglove::messages::log::Level;
        let (level, text) = match e {
            Event::TakeOff => (Level::Info, "take-off".to_string()),
            Event::Survey { x } => (Level::Info, format!("survey over x = {x:.1} m")),
            Event::Detected { candidate } => {
                (Level::Debug, format!("candidate {candidate} confirmed"))
            }
            Event::Pollinated {
                flower,
                candidate,
                error,
            } => {
                self.judged.insert(*flower);
                if let Some(p) = self.flowers.get(flower).copied() {
                    let u = SceneUpdate {
                        deletions: Vec::new(),
                        entities: vec![flower_entity(time, *flower, &p, "pollinated")],
                    };
                    self.write_proto(self.ch().field, time, &u, "SceneUpdate");
                }
                (
                    Level::Info,
                    format!("flower {flower} pollinated (candidate {candidate}, {error:.3} m off)"),
                )
            }
            Event::Missed {
                flower,
                candidate,
                error,
            } => {
                if let Some(id) = flower {
                    self.judged.insert(*id);
                }
                if let Some(id) = flower
                    && let Some(p) = self.flowers.get(id).copied()
                {
                    let u = SceneUpdate {
                        deletions: Vec::new(),
                        entities: vec![flower_entity(time, *id, &p, "missed")],
                    };
                    self.write_proto(self.ch().field, time, &u, "SceneUpdate");
                }
                (
                    Level::Warning,
                    format!("candidate {candidate} missed ({error:.3} m off)"),
                )
            }
            Event::Recovery { reason } => (
                Level::Warning,
                format!(
                    "recovery: the hop {}; hovering to fly it again slower",
                    reason.as_str()
                ),
            ),
            Event::FalsePositive { candidate } => (
                Level::Info,
                format!("candidate {candidate} found empty (false positive)"),
            ),
            Event::Duplicate { flower, candidate } => (
                Level::Info,
                match flower {
                    Some(f) => format!("candidate {candidate} was flower {f}, already pollinated"),
                    None => format!("candidate {candidate} was flown to again"),
                },
            ),
            Event::Repeated { candidate } => (
                Level::Debug,
                match candidate {
                    Some(c) => format!("candidate {c}: a repeated report, taken once"),
                    None => "a repeated take-off report, taken once".to_string(),
                },
            ),
            Event::Failsafe {
                reason,
                reaction,
                hold,
            } => (
                Level::Error,
                format!(
                    "failsafe: {reason}; noticed {:.1} ms after; holding ({:.2}, {:.2}, {:.2})",
                    reaction * 1e3,
                    hold[0],
                    hold[1],
                    hold[2]
                ),
            ),
            Event::FailsafeLanding => (Level::Warning, "failsafe: hold over, landing".into()),
            Event::FailsafeReleased => (
                Level::Warning,
                "failsafe: an autopilot answered; it has the vehicle again".into(),
            ),
            Event::Wave {
                wave,
                from,
                to,
                takeover_of,
            } => (
                Level::Info,
                match takeover_of {
                    Some(j) => format!(
                        "wave {wave}: takes off to take over lost drone {j}'s part, x ∈ [{from:.2}, {to:.2}] m"
                    ),
                    None => format!("wave {wave}: takes off for x ∈ [{from:.2}, {to:.2}] m"),
                },
            ),
            Event::BatteryLow { soc } => (
                Level::Warning,
                format!("battery at {:.0}%: flying home to swap it", soc * 100.0),
            ),
            Event::Waiting { zone } => (
                Level::Info,
                format!("waiting for boundary zone {zone}: the neighbour is in it"),
            ),
            Event::BatterySwapped { swaps } => (
                Level::Info,
                format!("battery swapped (swap {swaps}); the mission goes on"),
            ),
            Event::Landed => (Level::Info, "landed".to_string()),
            Event::Ended { end } => (Level::Error, format!("mission ended: {end:?}")),
        };
        self.text(time, level, text);
    }
}
