//! The rig shared by the autopilot's test binaries: the paper's rigid-body model integrated
//! with RK4 as the "world" and a scripted camera that sees every flower in its footprint
//! exactly (no simulator).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    missing_docs,
    dead_code
)]

use aps_autopilot::{Autopilot, AutopilotError, AutopilotSettings, Event, MissionArea, Tick};
use aps_control::qfcp::rest_state;
use aps_core::camera::{CameraFrame, Detection, DetectorSettings};
use aps_core::clock::MonotonicClock;
use aps_core::flowers::{FieldBounds, Flower};
use aps_core::model::{QuadModel, State};
use aps_core::vehicle::VehicleParams;
use nalgebra::{Point3, Vector3, Vector4};

/// One recorded tick: the inputs and what came out.
#[derive(Debug, Clone)]
pub struct Logged {
    pub time: f64,
    pub estimate: State,
    pub frame: Option<(Point3<f64>, Vec<Detection>)>,
    pub motors: Vector4<f64>,
    pub events: Vec<Event>,
}

/// The model, the scripted camera and an autopilot.
pub struct Rig {
    pub vehicle: VehicleParams,
    pub model: QuadModel,
    pub autopilot: Autopilot,
    pub flowers: Vec<Point3<f64>>,
    /// Objects the camera reports only from farther than [`GHOST_RANGE`] (none by default):
    /// distant, biased detections with nothing there to see from close by.
    pub ghosts: Vec<Point3<f64>>,
    pub camera: DetectorSettings,
    pub x: State,
    pub ticks: u64,
    pub next_id: u64,
    pub log: Vec<Logged>,
    /// The autopilot's answer buffer, handed to every tick.
    pub tick: Tick,
}

/// The least height from which the rig's camera reports a ghost (m).
pub const GHOST_RANGE: f64 = 1.5;

pub fn field() -> FieldBounds {
    FieldBounds::new(6.0, 4.0)
}

pub fn flowers() -> Vec<Point3<f64>> {
    vec![
        Point3::new(1.5, 1.0, 0.2),
        Point3::new(3.0, 3.0, 0.2),
        Point3::new(4.5, 1.5, 0.2),
    ]
}

pub fn start_state() -> State {
    rest_state([0.0, 2.0, 0.05])
}

pub fn new_autopilot(perception: bool, known: &[Flower]) -> Autopilot {
    let settings = AutopilotSettings {
        perception: perception.into(),
        ..AutopilotSettings::default()
    };
    Autopilot::new(
        &VehicleParams::paper(),
        settings,
        &DetectorSettings::default(),
        MissionArea::new(field(), None, None),
        known,
        &start_state(),
    )
    .unwrap()
}

impl Rig {
    pub fn new(perception: bool) -> Self {
        Self::with_flowers(perception, flowers())
    }

    pub fn with_flowers(perception: bool, flowers: Vec<Point3<f64>>) -> Self {
        let vehicle = VehicleParams::paper();
        let known: Vec<Flower> = if perception {
            Vec::new()
        } else {
            flowers
                .iter()
                .enumerate()
                .map(|(i, p)| Flower {
                    id: i as u32,
                    position: *p,
                })
                .collect()
        };
        let autopilot = new_autopilot(perception, &known);
        Self {
            model: QuadModel::from_vehicle(&vehicle),
            tick: autopilot.new_tick(),
            autopilot,
            vehicle,
            flowers,
            ghosts: Vec::new(),
            camera: DetectorSettings::default(),
            x: start_state(),
            ticks: 0,
            next_id: 0,
            log: Vec::new(),
        }
    }

    /// The exact camera: every flower in the footprint, 10 frames a second.
    pub fn frame(&mut self) -> Option<(Point3<f64>, Vec<Detection>)> {
        let frame_every = (200.0 / self.camera.rate_hz).round() as u64;
        if self.ticks == 0 || !self.ticks.is_multiple_of(frame_every) {
            return None;
        }
        let cam = Point3::new(self.x[0], self.x[1], self.x[2]);
        let t = (0.5 * self.camera.fov).tan();
        let mut seen = Vec::new();
        let ghosts = self.ghosts.iter().filter(|g| cam.z - g.z >= GHOST_RANGE);
        for p in self.flowers.iter().chain(ghosts) {
            let h = cam.z - p.z;
            if h >= self.camera.min_range
                && (cam.x - p.x).abs() <= h * t
                && (cam.y - p.y).abs() <= h * t
            {
                seen.push(Detection {
                    id: self.next_id,
                    offset: p - cam,
                });
                self.next_id += 1;
            }
        }
        Some((cam, seen))
    }

    /// One tick: the autopilot on the true state (a perfect estimate), then the model.
    pub fn step(&mut self) -> Result<Tick, AutopilotError> {
        self.step_with(|autopilot, time, estimate, frame, out| {
            autopilot.tick(time, estimate, frame, &MonotonicClock::new(), out)
        })
    }

    /// [`Self::step`] with the tick itself made by `tick(autopilot, time, estimate, frame,
    /// out)` (e.g. to count what it allocates). Returns a copy of the tick's answer.
    pub fn step_with(
        &mut self,
        tick: impl FnOnce(
            &mut Autopilot,
            f64,
            &State,
            Option<&CameraFrame<'_>>,
            &mut Tick,
        ) -> Result<(), AutopilotError>,
    ) -> Result<Tick, AutopilotError> {
        let h = self.autopilot.period();
        let time = self.ticks as f64 * h;
        let estimate = self.x;
        let frame = self.frame();
        let cf = frame
            .as_ref()
            .map(|(camera, d)| CameraFrame::of_detections(*camera, d));
        tick(
            &mut self.autopilot,
            time,
            &estimate,
            cf.as_ref(),
            &mut self.tick,
        )?;
        let out = self.tick.clone();
        self.log.push(Logged {
            time,
            estimate,
            frame,
            motors: out.motors,
            events: out.events().to_vec(),
        });
        self.x = self
            .model
            .rk4_step(&self.x, &out.control, &out.control, h, &Vector3::zeros());
        self.ticks += 1;
        Ok(out)
    }

    pub fn position(&self) -> Point3<f64> {
        Point3::new(self.x[0], self.x[1], self.x[2])
    }

    /// Ticks until the mission is over (at most `limit` ticks).
    pub fn fly(&mut self, limit: u64) {
        for _ in 0..limit {
            let out = self.step().unwrap();
            for f in out.motors.iter() {
                assert!(
                    (0.0..=self.vehicle.f_max + 1e-9).contains(f),
                    "motor command {f} N out of [0, {}]",
                    self.vehicle.f_max
                );
            }
            if out.done {
                return;
            }
        }
        panic!("the mission did not end in {limit} ticks");
    }

    pub fn events(&self) -> Vec<Event> {
        self.log.iter().flat_map(|t| t.events.clone()).collect()
    }
}

pub fn count(events: &[Event], f: impl Fn(&Event) -> bool) -> usize {
    events.iter().filter(|e| f(e)).count()
}

/// Where the mission reported a flower done: the positions of the candidates flown to.
pub fn done_at(rig: &Rig) -> Vec<Point3<f64>> {
    rig.events()
        .iter()
        .filter_map(|e| match e {
            Event::FlowerDone { candidate, .. } => {
                Some(rig.autopilot.map().get(*candidate).unwrap().position)
            }
            _ => None,
        })
        .collect()
}
