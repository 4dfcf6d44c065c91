//! What a downward camera over a field sees ([`FrameRenderer`]): the [`Scene`] of the
//! orthoimage renderer drawn from the camera's position, at its field of view and resolution.
//!
//! The camera is the statistical detector's (`aps_core::camera::DetectorSettings`): it looks
//! straight down, gimballed level and aligned with the world's axes, with a square field of
//! view. The scene is flat (drawn at the flowers' height), so a frame is a square window of the
//! ground centred under the camera, 2·h·tan(fov/2) wide at height h above that plane — a
//! pinhole's exact image of a plane parallel to its sensor. Each frame is drawn in strips of
//! rows (2 × 2 supersampled, or once a pixel finer than 1.5 mm/px), then developed as the
//! orthoimage is: light and white balance of the scene, vignetting over the frame, blur,
//! sensor noise (from a seed per frame), JPEG if the settings ask for it.

use nalgebra::{Point2, Point3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::raster::{self, Canvas};
use super::{OrthoError, Scene, jpeg_round_trip};

/// The downward camera (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraSettings {
    /// Side of a square frame (px). Default 3000 (9 Mpx, the square crop of a 12 MP 4:3
    /// sensor): 3.8 mm/px from 5.7 m, the survey height over a 10 m wide field.
    pub pixels: usize,
    /// Full field of view (rad), square. Default 90°, the statistical detector's.
    pub fov: f64,
    /// Lowest height above the flowers' plane at which a frame is drawn (m): nearer, the camera
    /// sees nothing in focus. Default 0.1.
    pub min_height: f64,
}

impl Default for CameraSettings {
    fn default() -> Self {
        Self {
            pixels: 3000,
            fov: std::f64::consts::FRAC_PI_2,
            min_height: 0.1,
        }
    }
}

impl CameraSettings {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), OrthoError> {
        let bad = |setting, message: String| Err(OrthoError::Setting { setting, message });
        if !(16..=8192).contains(&self.pixels) {
            return bad(
                "camera.pixels",
                format!("must be 16–8192 px, got {}", self.pixels),
            );
        }
        if !(self.fov.is_finite() && self.fov > 0.01 && self.fov < 3.0) {
            return bad(
                "camera.fov",
                format!("must be in (0.01, 3) rad, got {}", self.fov),
            );
        }
        if !(self.min_height.is_finite() && self.min_height > 0.0) {
            return bad(
                "camera.min_height",
                format!("must be positive (m), got {}", self.min_height),
            );
        }
        Ok(())
    }

    /// The ground sampling distance at `height` above the flowers' plane (m per pixel).
    pub fn gsd_at(&self, height: f64) -> f64 {
        2.0 * height * (0.5 * self.fov).tan() / self.pixels as f64
    }
}

/// Where a frame's pixels lie on the ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Side (px).
    pub side: usize,
    /// Ground sampling distance (m per pixel).
    pub gsd: f64,
    /// World x of the frame's left edge (m).
    pub x0: f64,
    /// World y of the frame's top edge (m): north up, as in the orthoimage.
    pub y1: f64,
}

impl Frame {
    /// The world position (m) of a sub-pixel frame position (column, row).
    pub fn world(&self, col: f64, row: f64) -> Point2<f64> {
        Point2::new(self.x0 + col * self.gsd, self.y1 - row * self.gsd)
    }
}

/// Rows of a frame drawn at once.
const STRIP: usize = 64;

/// Standard normal values a renderer draws its frames' sensor noise from (more than three
/// rows of the largest frame).
const NOISE_TABLE: usize = 1 << 16;

/// Draws camera frames of one scene (see the module docs), reusing its buffers from frame to
/// frame.
#[derive(Debug)]
pub struct FrameRenderer {
    scene: Scene,
    camera: CameraSettings,
    picked: Vec<u32>,
    canvas: Vec<[f32; 3]>,
    lin: Vec<[f32; 3]>,
    scratch: Vec<[f32; 3]>,
    noise: Vec<f32>,
}

impl FrameRenderer {
    /// The camera `camera` over `scene`.
    pub fn new(scene: Scene, camera: CameraSettings) -> Result<Self, OrthoError> {
        camera.validate()?;
        Ok(Self {
            scene,
            camera,
            picked: Vec::new(),
            canvas: Vec::new(),
            lin: Vec::new(),
            scratch: Vec::new(),
            noise: Vec::new(),
        })
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The camera.
    pub fn camera(&self) -> &CameraSettings {
        &self.camera
    }

    /// Draws what the camera at `camera` (its true position) sees of the plane z = `plane`
    /// (the flowers' height) into `out` (cleared first; side² × 3 bytes of RGB), its sensor
    /// noise drawn from `seed`. `None` (and `out` empty) when the camera is less than its
    /// `min_height` above the plane.
    pub fn render(
        &mut self,
        camera: &Point3<f64>,
        plane: f64,
        seed: u64,
        out: &mut Vec<u8>,
    ) -> Result<Option<Frame>, OrthoError> {
        out.clear();
        let height = camera.z - plane;
        if !(camera.iter().all(|v| v.is_finite()) && plane.is_finite()) {
            return Err(OrthoError::Setting {
                setting: "camera position",
                message: format!("must be finite, got {camera:?} over the plane z = {plane}"),
            });
        }
        if height < self.camera.min_height {
            return Ok(None);
        }
        let n = self.camera.pixels;
        let gsd = self.camera.gsd_at(height);
        let half = 0.5 * n as f64 * gsd;
        let frame = Frame {
            side: n,
            gsd,
            x0: camera.x - half,
            y1: camera.y + half,
        };
        let s = &self.scene.settings;
        // 2 × 2 supersampled where a flower's centre is a few pixels across; finer, one
        // sample a pixel is enough (and four times cheaper).
        let ss = if gsd > 0.0015 { 2 } else { 1 };
        // The operations that can touch the frame, in drawing order.
        let whole = Canvas::window(frame.x0, frame.y1, (n * ss, n * ss), gsd / ss as f64);
        self.picked.clear();
        for (k, op) in self.scene.ops.iter().enumerate() {
            if whole.touches(op.extent()) {
                self.picked.push(k as u32);
            }
        }
        self.lin.clear();
        self.lin.resize(n * n, [0.0; 3]);
        let top = self.scene.field.y_max;
        let mut buffer = std::mem::take(&mut self.canvas);
        for row0 in (0..n).step_by(STRIP) {
            let rows = STRIP.min(n - row0);
            let mut cv = Canvas::new(
                frame.x0,
                frame.y1 - row0 as f64 * gsd,
                (n * ss, rows * ss),
                gsd / ss as f64,
                self.scene.soil,
                buffer,
            );
            for &k in &self.picked {
                let op = &self.scene.ops[k as usize];
                if cv.touches(op.extent()) {
                    cv.paint(op, top);
                }
            }
            let v = s.vignetting;
            let nf = n as f64;
            cv.develop(
                ss,
                &mut self.lin[row0 * n..(row0 + rows) * n],
                n,
                row0,
                (self.scene.gain, self.scene.wb),
                |c, r| {
                    let (u, w) = ((c as f64 + 0.5) / nf - 0.5, (r as f64 + 0.5) / nf - 0.5);
                    1.0 - v * 2.0 * (u * u + w * w)
                },
            );
            buffer = cv.rgb;
        }
        self.canvas = buffer;
        if s.blur {
            raster::blur(&mut self.lin, n, n, &mut self.scratch);
        }
        if self.noise.is_empty() {
            // Standard normal draws, once: a frame's noise is read from them at a random
            // place per row (the Box–Muller of the orthoimage, per value, took 70% of a frame).
            let mut rng = ChaCha8Rng::seed_from_u64(s.seed ^ 0x7ab1_e000);
            self.noise = (0..NOISE_TABLE)
                .map(|_| {
                    let (a, b): (f64, f64) =
                        (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
                    ((-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()) as f32
                })
                .collect();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xca3e_7a00);
        out.reserve(3 * n * n);
        let sd = s.noise as f32;
        for line in self.lin.chunks_exact(n) {
            let start = rng.random_range(0..NOISE_TABLE - 3 * n);
            let noise = &self.noise[start..start + 3 * n];
            for (p, z) in line.iter().zip(noise.chunks_exact(3)) {
                for ch in 0..3 {
                    out.push((p[ch] * 255.0 + z[ch] * sd).round().clamp(0.0, 255.0) as u8);
                }
            }
        }
        if let Some(q) = s.jpeg_quality {
            *out = jpeg_round_trip(std::mem::take(out), n, n, q)?;
        }
        Ok(Some(frame))
    }
}
