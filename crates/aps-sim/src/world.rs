//! The simulated world of a mission: the rapier vehicle with its motors, the wind and the
//! ground ([`QuadSim`]), the flower detector over the true scene ([`Detector`]) and the noise of
//! the state estimate.
//!
//! It is stepped by motor commands, one control period at a time ([`World::step`]), and
//! produces what the onboard side may see — a state estimate ([`World::estimate`]) and the
//! camera frames ([`World::frame`]) — and, separately, the truth that only a judge may use
//! ([`World::truth`], [`World::source`], [`World::true_frame`], the odometry).

use nalgebra::{Point3, Vector3, Vector4};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use aps_core::camera::{CameraFrame, CameraImage, Detection, DetectorSettings};
use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_core::model::State;
use aps_core::random::standard_normal;
use aps_core::vehicle::VehicleSpec;

use crate::SimError;
use crate::detector::{Detector, Source, TrueDetection};
use crate::ortho::{CameraSettings, FrameRenderer, Scene};
use crate::settings::{EstimateNoise, Hold, ImagesSettings};
use crate::vehicle::{Crash, QuadSim, SimSettings};

/// Settings of the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldSettings {
    /// The vehicle simulation (wind included).
    pub sim: SimSettings,
    /// The camera.
    pub detector: DetectorSettings,
    /// Take camera frames (false: the camera is off).
    pub perception: bool,
    /// Noise of the state estimate.
    pub estimate_noise: EstimateNoise,
    /// How motor commands are held between control updates.
    pub hold: Hold,
    /// Control period (s): the length of one [`World::step`].
    pub period: f64,
    /// Seed of the detector (clutter, recall, noise).
    pub detector_seed: u64,
    /// Seed of the estimate noise.
    pub noise_seed: u64,
}

/// The simulated world (see the module docs).
#[derive(Debug)]
pub struct World {
    sim: QuadSim,
    detector: Detector,
    perception: bool,
    noise: EstimateNoise,
    noise_rng: ChaCha8Rng,
    hold: Hold,
    /// Control period (s).
    period: f64,
    substeps: usize,
    frame_every: u64,
    tick: u64,
    last_forces: Option<Vector4<f64>>,
    frame: Vec<TrueDetection>,
    onboard: Vec<Detection>,
    frame_taken: bool,
    sources: Vec<Source>,
    path_length: f64,
    e_sq: f64,
    e_imp: f64,
    images: Option<Images>,
}

/// The camera's images: the scene drawn from where the camera is ([`World::take_images`]).
#[derive(Debug)]
struct Images {
    renderer: FrameRenderer,
    pixels: Vec<u8>,
    side: usize,
    every: u64,
    taken: bool,
    /// Height of the flowers' plane (m).
    plane: f64,
    seed: u64,
    /// Frames due so far (each seeds its sensor noise), and those drawn (the camera high
    /// enough).
    due: u64,
    drawn: u64,
}

/// Control periods of `period` s between frames at `hz` (at least one).
fn ticks_per_frame(hz: f64, period: f64) -> u64 {
    ((1.0 / hz) / period).round().max(1.0) as u64
}

impl World {
    /// The world of the true flowers of `map` in `field`, with `vehicle` at rest in state `x0`.
    pub fn new(
        vehicle: &impl VehicleSpec,
        map: &FlowerMap,
        field: FieldBounds,
        settings: &WorldSettings,
        x0: &State,
    ) -> Result<Self, SimError> {
        if !(settings.period.is_finite() && settings.period > 0.0) {
            return Err(SimError::Setting {
                setting: "period",
                message: format!("must be positive, got {}", settings.period),
            });
        }
        let sim = QuadSim::new(vehicle, settings.sim, x0)?;
        let detector = Detector::new(
            settings.detector,
            map.flowers(),
            field,
            settings.detector_seed,
        )?;
        let period = settings.period;
        Ok(Self {
            substeps: (period / sim.dt()).round().max(1.0) as usize,
            frame_every: ticks_per_frame(settings.detector.rate_hz, period),
            period,
            sim,
            detector,
            perception: settings.perception,
            noise: settings.estimate_noise,
            noise_rng: ChaCha8Rng::seed_from_u64(settings.noise_seed),
            hold: settings.hold,
            tick: 0,
            last_forces: None,
            frame: Vec::with_capacity(64),
            onboard: Vec::with_capacity(64),
            frame_taken: false,
            sources: Vec::new(),
            path_length: 0.0,
            e_sq: 0.0,
            e_imp: 0.0,
            images: None,
        })
    }

    /// From now on the camera hands over images instead of detections (`perception =
    /// "images"`): the scene of the true flowers of `map` over `field` as `images` says, drawn
    /// from the camera's true position with the field of view `fov` (rad), none nearer than
    /// `min_range` (m) to the flowers; `seed` seeds the scene and the sensor noise. The
    /// statistical detector is not used, and its clutter is gone from the true objects.
    pub fn take_images(
        &mut self,
        map: &FlowerMap,
        field: FieldBounds,
        images: &ImagesSettings,
        (fov, min_range): (f64, f64),
        seed: u64,
    ) -> Result<(), SimError> {
        images.validate()?;
        let mut scene_settings = images.scene.clone();
        scene_settings.seed = seed;
        let scene = Scene::new(map, &field, &scene_settings)?;
        let camera = CameraSettings {
            pixels: images.pixels,
            fov,
            min_height: min_range,
        };
        self.images = Some(Images {
            renderer: FrameRenderer::new(scene, camera)?,
            pixels: Vec::with_capacity(3 * images.pixels * images.pixels),
            side: images.pixels,
            every: ticks_per_frame(images.rate_hz, self.period),
            taken: false,
            plane: aps_core::flowers::mean_height(map.flowers()),
            seed,
            due: 0,
            drawn: 0,
        });
        self.perception = false;
        // The true objects are the scene's flowers alone: the statistical model's clutter
        // stands for what a detector mistakes, which the scene's distractors now are.
        let truth = DetectorSettings {
            precision: 1.0,
            ..*self.detector.settings()
        };
        self.detector = Detector::new(truth, map.flowers(), field, seed)?;
        Ok(())
    }

    /// Whether the camera hands over images ([`Self::take_images`]).
    pub fn takes_images(&self) -> bool {
        self.images.is_some()
    }

    /// The size of the camera's images in bytes (`side × side × 3`), when it takes them.
    pub fn image_bytes(&self) -> Option<usize> {
        self.images.as_ref().map(|i| 3 * i.side * i.side)
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.sim.time()
    }

    /// The true state.
    pub fn truth(&self) -> State {
        self.sim.state()
    }

    /// The true position.
    pub fn position(&self) -> Point3<f64> {
        self.sim.position()
    }

    /// A state estimate: the true state plus the estimate noise (one draw per call).
    pub fn estimate(&mut self) -> State {
        let mut x = self.sim.state();
        let n = self.noise;
        if n.is_on() {
            for (i, sd) in [n.position, n.attitude, n.velocity, n.rate]
                .iter()
                .enumerate()
            {
                for j in 0..3 {
                    x[3 * i + j] += sd * standard_normal(&mut self.noise_rng);
                }
            }
        }
        x
    }

    /// The detections of the camera frame taken at the end of the last step, as the onboard
    /// side receives them (`None` when no frame was due). The frame's camera position is the
    /// onboard estimate's business: see [`CameraFrame`].
    pub fn frame(&self) -> Option<&[Detection]> {
        self.frame_taken.then_some(self.onboard.as_slice())
    }

    /// The frame of [`Self::frame`] placed at `camera`, the estimated camera position.
    pub fn frame_at(&self, camera: Point3<f64>) -> Option<CameraFrame<'_>> {
        if let Some(im) = &self.images {
            return im.taken.then(|| CameraFrame {
                camera,
                detections: &[],
                image: Some(CameraImage {
                    side: im.side,
                    pixels: &im.pixels,
                }),
            });
        }
        self.frame()
            .map(|detections| CameraFrame::of_detections(camera, detections))
    }

    /// The last frame with what each detection really was.
    pub fn true_frame(&self) -> &[TrueDetection] {
        if self.frame_taken { &self.frame } else { &[] }
    }

    /// What detection `id` really was.
    pub fn source(&self, id: u64) -> Option<Source> {
        usize::try_from(id)
            .ok()
            .and_then(|i| self.sources.get(i))
            .copied()
    }

    /// One control period with the motor commands `motors` (N), held as the settings say;
    /// takes a camera frame at its end when one is due.
    pub fn step(&mut self, motors: &Vector4<f64>) -> Result<(), SimError> {
        let slope = match (self.hold, self.last_forces) {
            (Hold::First, Some(prev)) => (motors - prev) / self.substeps as f64,
            _ => Vector4::zeros(),
        };
        self.last_forces = Some(*motors);
        let before = self.position();
        let dt = self.sim.dt();
        for j in 0..self.substeps {
            self.sim.step(&(motors + slope * j as f64))?;
            let f = self.sim.motor_forces().sum();
            self.e_sq += f * f * dt;
            self.e_imp += f * dt;
        }
        let after = self.position();
        self.path_length += (after - before).norm();
        self.tick += 1;
        self.frame_taken = self.perception && self.tick.is_multiple_of(self.frame_every);
        if self.frame_taken {
            self.detector.frame(after, &mut self.frame);
            self.onboard.clear();
            for d in &self.frame {
                self.onboard.push(d.detection);
                // Detection ids are given in order from 0, so the id is the index.
                self.sources.push(d.source);
            }
        }
        if let Some(im) = &mut self.images {
            im.taken = false;
            if self.tick.is_multiple_of(im.every) {
                im.due += 1;
                let seed = im.seed ^ im.due.wrapping_mul(0x9e37_79b9_7f4a_7c15);
                let drawn = im.renderer.render(&after, im.plane, seed, &mut im.pixels)?;
                im.taken = drawn.is_some();
                im.drawn += u64::from(im.taken);
            }
        }
        Ok(())
    }

    /// Camera images drawn so far (none while the camera is below its lowest height).
    pub fn images_taken(&self) -> u64 {
        self.images.as_ref().map_or(0, |im| im.drawn)
    }

    /// `seconds` with the motors off (physics only, no frames): a landed vehicle comes to rest.
    pub fn rest(&mut self, seconds: f64) -> Result<(), SimError> {
        self.frame_taken = false;
        if let Some(im) = &mut self.images {
            im.taken = false;
        }
        for _ in 0..(seconds / self.sim.dt()) as usize {
            self.sim.step(&Vector4::zeros())?;
        }
        Ok(())
    }

    /// Control periods stepped.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// Physics steps taken.
    pub fn physics_steps(&self) -> u64 {
        self.sim.steps()
    }

    /// The motor forces produced (N).
    pub fn motor_forces(&self) -> Vector4<f64> {
        self.sim.motor_forces()
    }

    /// The wind at the vehicle (m/s).
    pub fn wind(&self) -> Vector3<f64> {
        self.sim.wind()
    }

    /// Moves the vehicle by `offset` (m) at once: an injected disturbance for tests.
    pub fn displace(&mut self, offset: &Vector3<f64>) -> Result<(), SimError> {
        self.sim.displace(offset)
    }

    /// Whether and how the vehicle crashed.
    pub fn crash(&self) -> Option<Crash> {
        self.sim.crash()
    }

    /// The detector (the true scene: flowers and clutter).
    pub fn detector(&self) -> &Detector {
        &self.detector
    }

    /// Distance flown (m), summed per control period.
    pub fn path_length(&self) -> f64 {
        self.path_length
    }

    /// ∫ u1² dt of the thrust produced (N²·s) and ∫ ΣFᵢ dt (N·s).
    pub fn energy(&self) -> (f64, f64) {
        (self.e_sq, self.e_imp)
    }
}
