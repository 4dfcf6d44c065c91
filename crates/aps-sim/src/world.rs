//! The simulated world of a mission: the rapier vehicles with their motors, the wind and the
//! ground ([`Airspace`]; one vehicle, or a fleet), the flower detector over the true scene
//! ([`Detector`]) and the noise of the state estimate.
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
use crate::airspace::{Airspace, Crash, SimSettings};
use crate::detector::{Detector, Source, TrueDetection};
use crate::ortho::{CameraSettings, FrameRenderer, Scene};
use crate::settings::{EstimateNoise, Hold, ImagesSettings};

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
    /// Each vehicle's battery (usable Wh), drained by the power its motors draw
    /// ([`aps_core::vehicle::power`]); `None`: no battery model.
    pub battery_wh: Option<f64>,
}

/// The simulated world (see the module docs). Its vehicles are numbered from 0, in the order
/// of their start states; each has its own estimate noise, camera frames, path and energy, and
/// they share the physics scene ([`Airspace`]), the wind, the true scene and its detector.
#[derive(Debug)]
pub struct World {
    air: Airspace,
    detector: Detector,
    perception: bool,
    noise: EstimateNoise,
    hold: Hold,
    /// Control period (s).
    period: f64,
    substeps: usize,
    frame_every: u64,
    tick: u64,
    /// What each vehicle senses and has flown.
    craft: Vec<Craft>,
    /// The commands of one physics step and the slopes of their first-order hold (buffers of
    /// [`Self::step`]).
    commands: Vec<Vector4<f64>>,
    slopes: Vec<Vector4<f64>>,
    sources: Vec<Source>,
    images: Option<Images>,
    /// A full battery's energy (J), if batteries are modelled.
    battery_j: Option<f64>,
    /// The rotors' radius (m), for their power.
    rotor_radius: f64,
}

/// One vehicle's sensing and record.
#[derive(Debug)]
struct Craft {
    noise_rng: ChaCha8Rng,
    last_forces: Option<Vector4<f64>>,
    frame: Vec<TrueDetection>,
    onboard: Vec<Detection>,
    frame_taken: bool,
    path_length: f64,
    /// Where it was when the step began.
    before: Point3<f64>,
    e_sq: f64,
    e_imp: f64,
    /// Electrical energy drawn (J): in all, and from the battery in it now.
    e_elec: f64,
    e_battery: f64,
    /// Batteries swapped in.
    swaps: u32,
    /// Its camera's last image, whether one was drawn in the last step, and how many so far.
    pixels: Vec<u8>,
    image_taken: bool,
    images_drawn: u64,
}

/// The camera's images: the scene drawn from where each camera is ([`World::take_images`]).
#[derive(Debug)]
struct Images {
    renderer: FrameRenderer,
    side: usize,
    every: u64,
    /// Height of the flowers' plane (m).
    plane: f64,
    seed: u64,
    /// Frames due so far (each seeds its sensor noise).
    due: u64,
}

/// Control periods of `period` s between frames at `hz` (at least one).
fn ticks_per_frame(hz: f64, period: f64) -> u64 {
    ((1.0 / hz) / period).round().max(1.0) as u64
}

/// A seed for vehicle `i` from the world's `seed`: the seed itself for vehicle 0 (a world of one
/// vehicle draws as it always has), a different stream for each other vehicle.
fn vehicle_seed(seed: u64, i: usize) -> u64 {
    seed ^ (i as u64).wrapping_mul(0xd1b5_4a32_d192_ed03)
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
        Self::with_vehicles(vehicle, map, field, settings, std::slice::from_ref(x0))
    }

    /// The world of the true flowers of `map` in `field`, with one `vehicle` at rest in each
    /// of the states `starts` (at least one), all in one physics scene.
    pub fn with_vehicles(
        vehicle: &impl VehicleSpec,
        map: &FlowerMap,
        field: FieldBounds,
        settings: &WorldSettings,
        starts: &[State],
    ) -> Result<Self, SimError> {
        if !(settings.period.is_finite() && settings.period > 0.0) {
            return Err(SimError::Setting {
                setting: "period",
                message: format!("must be positive, got {}", settings.period),
            });
        }
        if starts.is_empty() {
            return Err(SimError::Input(
                "a world needs at least one vehicle: give one start state per vehicle".into(),
            ));
        }
        let vehicle = vehicle.checked()?;
        let mut air = Airspace::new(settings.sim)?;
        for x0 in starts {
            air.add(&*vehicle, x0)?;
        }
        let detector = Detector::new(
            settings.detector,
            map.flowers(),
            field,
            settings.detector_seed,
        )?;
        let period = settings.period;
        let craft = (0..starts.len())
            .map(|i| Craft {
                noise_rng: ChaCha8Rng::seed_from_u64(vehicle_seed(settings.noise_seed, i)),
                last_forces: None,
                frame: Vec::with_capacity(64),
                onboard: Vec::with_capacity(64),
                frame_taken: false,
                path_length: 0.0,
                before: Point3::origin(),
                e_sq: 0.0,
                e_imp: 0.0,
                e_elec: 0.0,
                e_battery: 0.0,
                swaps: 0,
                pixels: Vec::new(),
                image_taken: false,
                images_drawn: 0,
            })
            .collect();
        Ok(Self {
            substeps: (period / air.dt()).round().max(1.0) as usize,
            frame_every: ticks_per_frame(settings.detector.rate_hz, period),
            period,
            commands: vec![Vector4::zeros(); starts.len()],
            slopes: vec![Vector4::zeros(); starts.len()],
            air,
            detector,
            perception: settings.perception,
            noise: settings.estimate_noise,
            hold: settings.hold,
            tick: 0,
            craft,
            sources: Vec::new(),
            images: None,
            battery_j: settings.battery_wh.map(|wh| wh * 3600.0),
            rotor_radius: aps_core::vehicle::power::rotor_radius(&vehicle),
        })
    }

    /// From now on the cameras hand over images instead of detections (`perception =
    /// "images"`): the scene of the true flowers of `map` over `field` as `images` says, drawn
    /// from each camera's true position with the field of view `fov` (rad), none nearer than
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
            side: images.pixels,
            every: ticks_per_frame(images.rate_hz, self.period),
            plane: aps_core::flowers::mean_height(map.flowers()),
            seed,
            due: 0,
        });
        for c in &mut self.craft {
            c.pixels = Vec::with_capacity(3 * images.pixels * images.pixels);
        }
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

    /// Vehicles in the world.
    pub fn vehicles(&self) -> usize {
        self.craft.len()
    }

    /// The physics scene (every vehicle; its collisions).
    pub fn airspace(&self) -> &Airspace {
        &self.air
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.air.time()
    }

    /// Vehicle `i`'s true state.
    pub fn truth(&self, i: usize) -> State {
        self.air.state(i)
    }

    /// Vehicle `i`'s true position.
    pub fn position(&self, i: usize) -> Point3<f64> {
        self.air.position(i)
    }

    /// A state estimate of vehicle `i`: its true state plus the estimate noise (one draw per
    /// call).
    pub fn estimate(&mut self, i: usize) -> State {
        let mut x = self.air.state(i);
        let n = self.noise;
        if n.is_on()
            && let Some(c) = self.craft.get_mut(i)
        {
            for (k, sd) in [n.position, n.attitude, n.velocity, n.rate]
                .iter()
                .enumerate()
            {
                for j in 0..3 {
                    x[3 * k + j] += sd * standard_normal(&mut c.noise_rng);
                }
            }
        }
        x
    }

    /// The detections of vehicle `i`'s camera frame taken at the end of the last step, as the
    /// onboard side receives them (`None` when no frame was due). The frame's camera position
    /// is the onboard estimate's business: see [`CameraFrame`].
    pub fn frame(&self, i: usize) -> Option<&[Detection]> {
        self.craft
            .get(i)
            .and_then(|c| c.frame_taken.then_some(c.onboard.as_slice()))
    }

    /// The frame of [`Self::frame`] placed at `camera`, the estimated camera position.
    pub fn frame_at(&self, i: usize, camera: Point3<f64>) -> Option<CameraFrame<'_>> {
        if let Some(im) = &self.images {
            let c = self.craft.get(i)?;
            return c.image_taken.then(|| CameraFrame {
                camera,
                detections: &[],
                image: Some(CameraImage {
                    side: im.side,
                    pixels: &c.pixels,
                }),
            });
        }
        self.frame(i)
            .map(|detections| CameraFrame::of_detections(camera, detections))
    }

    /// Vehicle `i`'s last frame with what each detection really was.
    pub fn true_frame(&self, i: usize) -> &[TrueDetection] {
        match self.craft.get(i) {
            Some(c) if c.frame_taken => &c.frame,
            _ => &[],
        }
    }

    /// What detection `id` really was (ids are the world's, over every vehicle's frames).
    pub fn source(&self, id: u64) -> Option<Source> {
        usize::try_from(id)
            .ok()
            .and_then(|i| self.sources.get(i))
            .copied()
    }

    /// One control period with the motor commands `motors` (N; one per vehicle, in their
    /// order), held as the settings say; takes the camera frames at its end when they are due.
    /// A count that is not one per vehicle, or a command that is not finite, is an error and
    /// the period is not stepped.
    pub fn step(&mut self, motors: &[Vector4<f64>]) -> Result<(), SimError> {
        crate::airspace::check_commands(motors, self.craft.len())?;
        for (i, ((c, m), slope)) in self
            .craft
            .iter_mut()
            .zip(motors)
            .zip(self.slopes.iter_mut())
            .enumerate()
        {
            *slope = match (self.hold, c.last_forces) {
                (Hold::First, Some(prev)) => (m - prev) / self.substeps as f64,
                _ => Vector4::zeros(),
            };
            c.last_forces = Some(*m);
            c.before = self.air.position(i);
        }
        let dt = self.air.dt();
        for j in 0..self.substeps {
            for (((cmd, m), slope), c) in self
                .commands
                .iter_mut()
                .zip(motors)
                .zip(&self.slopes)
                .zip(&self.craft)
            {
                *cmd = m + slope * j as f64;
                if self.battery_j.is_some_and(|cap| c.e_battery >= cap) {
                    // An empty battery: the motors stop.
                    *cmd = Vector4::zeros();
                }
            }
            self.air.step(&self.commands)?;
            let r = self.rotor_radius;
            for (i, c) in self.craft.iter_mut().enumerate() {
                let forces = self.air.motor_forces(i);
                let f = forces.sum();
                c.e_sq += f * f * dt;
                c.e_imp += f * dt;
                let p: f64 = forces
                    .iter()
                    .map(|f| aps_core::vehicle::power::rotor_power(*f, r))
                    .sum();
                c.e_elec += p * dt;
                c.e_battery += p * dt;
            }
        }
        self.tick += 1;
        let frame_due = self.perception && self.tick.is_multiple_of(self.frame_every);
        let image_due = self
            .images
            .as_mut()
            .filter(|im| self.tick.is_multiple_of(im.every))
            .map(|im| {
                im.due += 1;
                im.seed ^ im.due.wrapping_mul(0x9e37_79b9_7f4a_7c15)
            });
        for (i, c) in self.craft.iter_mut().enumerate() {
            let after = self.air.position(i);
            c.path_length += (after - c.before).norm();
            c.frame_taken = frame_due;
            if frame_due {
                self.detector.frame(after, &mut c.frame);
                c.onboard.clear();
                for d in &c.frame {
                    c.onboard.push(d.detection);
                    // Detection ids are given in order from 0, so the id is the index.
                    self.sources.push(d.source);
                }
            }
            if let Some(im) = &mut self.images {
                c.image_taken = false;
                if let Some(seed) = image_due {
                    let seed = vehicle_seed(seed, i);
                    let drawn = im.renderer.render(&after, im.plane, seed, &mut c.pixels)?;
                    c.image_taken = drawn.is_some();
                    c.images_drawn += u64::from(c.image_taken);
                }
            }
        }
        Ok(())
    }

    /// Camera images vehicle `i` took so far (none while the camera is below its lowest
    /// height).
    pub fn images_taken(&self, i: usize) -> u64 {
        self.craft.get(i).map_or(0, |c| c.images_drawn)
    }

    /// `seconds` with every vehicle's motors off (physics only, no frames): a landed vehicle
    /// comes to rest.
    pub fn rest(&mut self, seconds: f64) -> Result<(), SimError> {
        for c in &mut self.craft {
            c.frame_taken = false;
            c.image_taken = false;
        }
        self.commands.fill(Vector4::zeros());
        for _ in 0..(seconds / self.air.dt()) as usize {
            self.air.step(&self.commands)?;
        }
        Ok(())
    }

    /// Control periods stepped.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// Physics steps taken.
    pub fn physics_steps(&self) -> u64 {
        self.air.steps()
    }

    /// Vehicle `i`'s motor forces (N).
    pub fn motor_forces(&self, i: usize) -> Vector4<f64> {
        self.air.motor_forces(i)
    }

    /// The wind (m/s; the same at every vehicle).
    pub fn wind(&self) -> Vector3<f64> {
        self.air.wind()
    }

    /// Moves vehicle `i` by `offset` (m) at once: an injected disturbance for tests.
    pub fn displace(&mut self, i: usize, offset: &Vector3<f64>) -> Result<(), SimError> {
        self.air.displace(i, offset)
    }

    /// Parks vehicle `i` on the ground where it rests, or frees it ([`Airspace::park`]).
    pub fn park(&mut self, i: usize, parked: bool) -> Result<(), SimError> {
        self.air.park(i, parked)
    }

    /// Whether and how vehicle `i` crashed.
    pub fn crash(&self, i: usize) -> Option<Crash> {
        self.air.crash(i)
    }

    /// The detector (the true scene: flowers and clutter).
    pub fn detector(&self) -> &Detector {
        &self.detector
    }

    /// Vehicle `i`'s battery's state of charge (0–1), if batteries are modelled.
    pub fn state_of_charge(&self, i: usize) -> Option<f64> {
        let cap = self.battery_j?;
        let c = self.craft.get(i)?;
        Some((1.0 - c.e_battery / cap).clamp(0.0, 1.0))
    }

    /// A full battery swapped into vehicle `i` (on the ground).
    pub fn swap_battery(&mut self, i: usize) -> Result<(), SimError> {
        let c = self.craft.get_mut(i).ok_or_else(|| {
            SimError::Input(format!("there is no vehicle {i} to swap a battery in"))
        })?;
        c.e_battery = 0.0;
        c.swaps += 1;
        Ok(())
    }

    /// Electrical energy vehicle `i`'s motors drew (J), over every battery, and the batteries
    /// swapped in.
    pub fn electric_energy(&self, i: usize) -> (f64, u32) {
        self.craft.get(i).map_or((0.0, 0), |c| (c.e_elec, c.swaps))
    }

    /// Distance vehicle `i` flew (m), summed per control period.
    pub fn path_length(&self, i: usize) -> f64 {
        self.craft.get(i).map_or(0.0, |c| c.path_length)
    }

    /// ∫ u1² dt of vehicle `i`'s thrust (N²·s) and ∫ ΣFᵢ dt (N·s).
    pub fn energy(&self, i: usize) -> (f64, f64) {
        self.craft.get(i).map_or((0.0, 0.0), |c| (c.e_sq, c.e_imp))
    }
}
