//! A synthetic orthoimage of a flower field, with its truth (formulation §1.2): what a drone's
//! photos stitched to scale look like from 2–3 m, for the detectors' tests and training.
//!
//! The scene is drawn from the flower map and a seed, back to front: soil with straw; plastic
//! mulch over the beds (black, white or silver) with a planting hole under each plant; the
//! plants' trifoliate leaves around their flowers; the flowers (five white or pale pink petals
//! around a yellow centre, touching where they cluster); leaves over some flowers (a share hidden
//! entirely: not in the image, so not in the visible truth; others in part); distractors —
//! unripe white fruit, white debris, specular highlights on the mulch, pale dead leaves; then
//! the camera: sun (hard leaf shadows) or cloud, white balance, vignetting per photo footprint,
//! blur, sensor noise and, if asked, JPEG compression. Everything random comes from the seed. It is drawn 2 × 2
//! supersampled and averaged (flower centres are 1–3 px across at 4 mm/px).
//!
//! Pixel (column c, row r) covers x ∈ [x₀ + c·gsd, x₀ + (c + 1)·gsd] and
//! y ∈ [y₁ − (r + 1)·gsd, y₁ − r·gsd]: north (+y) up, as a GeoTIFF stores it.

use nalgebra::Point2;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use aps_core::flowers::{BedsSpec, FieldBounds, FlowerMap};

pub mod camera;
mod raster;
mod scene;

pub use camera::{CameraSettings, Frame, FrameRenderer};
pub use scene::Scene;

use raster::Canvas;

/// The mulch over the beds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mulch {
    /// Black plastic (the usual in Florida strawberry fields).
    Black,
    /// White plastic.
    White,
    /// Silver (reflective) plastic.
    Silver,
}

/// What the renderer draws. [`Default`]: 2.5 mm/px (2 m), black mulch, sun.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OrthoSettings {
    /// Ground sampling distance (m per pixel). Default 0.0025.
    pub gsd: f64,
    /// The mulch. Default black.
    pub mulch: Mulch,
    /// Sunlight in [0, 1]: 0 overcast (soft, dimmer), 1 full sun (hard shadows, highlights).
    /// Default 0.8.
    pub sun: f64,
    /// Share of flowers entirely hidden under leaves (the paper: 12–14%). Default 0.12.
    pub hidden: f64,
    /// Share of flowers partly covered by a leaf. Default 0.15.
    pub partly_covered: f64,
    /// Distractors per m² (white fruit, debris, highlights, dead leaves together). Default 6.
    pub distractors: f64,
    /// Standard deviation of the sensor noise (8-bit levels). Default 3.
    pub noise: f64,
    /// Blur (a 3 × 3 binomial kernel) applied. Default false.
    pub blur: bool,
    /// Vignetting: brightness lost at the corners of each photo footprint (0–1). Default 0.15.
    pub vignetting: f64,
    /// Size of one photo's footprint on the ground (m, along x and y). Default 1.6 × 1.1.
    pub footprint: (f64, f64),
    /// Largest white-balance error per channel (relative). Default 0.06.
    pub white_balance: f64,
    /// JPEG compression at this quality (1–100), as a camera or an orthomosaic export applies
    /// it: its 8 × 8 blocks and chroma subsampling. Default none.
    pub jpeg_quality: Option<u8>,
    /// Seed of everything random.
    pub seed: u64,
}

impl Default for OrthoSettings {
    fn default() -> Self {
        Self {
            gsd: 0.0025,
            mulch: Mulch::Black,
            sun: 0.8,
            hidden: 0.12,
            partly_covered: 0.15,
            distractors: 6.0,
            noise: 3.0,
            blur: false,
            vignetting: 0.15,
            footprint: (1.6, 1.1),
            white_balance: 0.06,
            jpeg_quality: None,
            seed: 0,
        }
    }
}

/// The largest image rendered (pixels): its 2 × 2 supersampled canvas takes 48 bytes a pixel.
pub const MAX_PIXELS: usize = 16_000_000;

/// A true flower of an orthoimage.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OrthoFlower {
    /// Its id in the map.
    pub id: u32,
    /// Position (m).
    pub x: f64,
    /// Position (m).
    pub y: f64,
    /// Whether any of it shows (false: hidden under leaves, not in the image at all).
    pub visible: bool,
    /// Outer diameter of its petals (m).
    pub diameter: f64,
}

/// A rendered orthoimage and its truth.
#[derive(Debug, Clone)]
pub struct Ortho {
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// RGB, row-major, 3 bytes a pixel.
    pub pixels: Vec<u8>,
    /// Ground sampling distance (m per pixel).
    pub gsd: f64,
    /// World x of the image's left edge (m).
    pub x0: f64,
    /// World y of the image's top edge (m).
    pub y1: f64,
    /// Every flower of the map, visible or not.
    pub truth: Vec<OrthoFlower>,
}

impl Ortho {
    /// The world position (m) of a sub-pixel image position (column, row).
    pub fn world(&self, col: f64, row: f64) -> Point2<f64> {
        Point2::new(self.x0 + col * self.gsd, self.y1 - row * self.gsd)
    }

    /// What `detector` finds in the whole image (one tile), in world metres.
    pub fn detect(
        &self,
        detector: &mut dyn aps_vision::Detector,
    ) -> Result<Vec<[f64; 2]>, aps_vision::VisionError> {
        let tile = aps_vision::Tile {
            image: aps_vision::RgbView::new(self.width, self.height, &self.pixels)?,
            gsd: self.gsd,
        };
        let mut out = Vec::new();
        detector.detect(&tile, &mut out)?;
        Ok(out
            .iter()
            .map(|p| {
                let w = self.world(p.x, p.y);
                [w.x, w.y]
            })
            .collect())
    }

    /// The visible flowers' positions (m).
    pub fn visible(&self) -> Vec<[f64; 2]> {
        self.truth
            .iter()
            .filter(|f| f.visible)
            .map(|f| [f.x, f.y])
            .collect()
    }
}

/// An error of the renderer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OrthoError {
    /// A setting out of range.
    #[error("invalid orthoimage setting `{setting}`: {message}")]
    Setting {
        /// The setting.
        setting: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The image would be too large.
    #[error(
        "the orthoimage would be {width} × {height} px ({:.0} Mpx); render a smaller field or a coarser GSD (at most 16 Mpx, e.g. 10 m × 1.6 m at 2.5 mm/px: the renderer draws the whole image 2 × 2 supersampled in memory)",
        (*width as f64) * (*height as f64) / 1e6
    )]
    TooLarge {
        /// Width (px).
        width: usize,
        /// Height (px).
        height: usize,
    },
}

impl OrthoSettings {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), OrthoError> {
        let bad = |setting, message: String| Err(OrthoError::Setting { setting, message });
        if !(self.gsd.is_finite() && self.gsd >= 0.0005 && self.gsd <= 0.05) {
            return bad(
                "gsd",
                format!("must be 0.0005–0.05 m per pixel, got {}", self.gsd),
            );
        }
        for (setting, v) in [
            ("sun", self.sun),
            ("hidden", self.hidden),
            ("partly_covered", self.partly_covered),
            ("vignetting", self.vignetting),
            ("white_balance", self.white_balance),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return bad(setting, format!("must be in [0, 1], got {v}"));
            }
        }
        if !(self.distractors.is_finite() && self.distractors >= 0.0) {
            return bad(
                "distractors",
                format!("must be ≥ 0 per m², got {}", self.distractors),
            );
        }
        if !(self.noise.is_finite() && (0.0..=64.0).contains(&self.noise)) {
            return bad("noise", format!("must be 0–64 levels, got {}", self.noise));
        }
        if let Some(q) = self.jpeg_quality
            && !(1..=100).contains(&q)
        {
            return bad("jpeg_quality", format!("must be 1–100, got {q}"));
        }
        if !(self.footprint.0 > 0.0 && self.footprint.1 > 0.0) {
            return bad(
                "footprint",
                format!("must be positive, got {:?}", self.footprint),
            );
        }
        Ok(())
    }
}

/// `pixels` through a JPEG encoder at quality `q` and back: its artefacts.
fn jpeg_round_trip(
    pixels: Vec<u8>,
    width: usize,
    height: usize,
    q: u8,
) -> Result<Vec<u8>, OrthoError> {
    let failed = |e: image::ImageError| OrthoError::Setting {
        setting: "jpeg_quality",
        message: format!("the JPEG round trip failed: {e}"),
    };
    let img = image::RgbImage::from_raw(width as u32, height as u32, pixels).ok_or_else(|| {
        OrthoError::Setting {
            setting: "jpeg_quality",
            message: "the image does not fit a JPEG".into(),
        }
    })?;
    let mut buf = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, q)
        .encode_image(&img)
        .map_err(failed)?;
    let back = image::load_from_memory_with_format(&buf, image::ImageFormat::Jpeg)
        .map_err(failed)?
        .into_rgb8();
    Ok(back.into_raw())
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// A colour jittered by ±`by` per channel.
fn jitter(rng: &mut ChaCha8Rng, c: [f32; 3], by: f32) -> [f32; 3] {
    let mut j = |v: f32| (v * (1.0 + rng.random_range(-by..=by))).clamp(0.0, 1.0);
    [j(c[0]), j(c[1]), j(c[2])]
}

/// The held-out scenes of the detector figures (issue 26; the learned detector is trained on
/// seeds from 1000): (seed, mulch, sun, blur, JPEG quality), each rendered at 2.5 and 4 mm/px
/// over [`reference_field`]. `crates/aps-sim/tests/ortho.rs` holds them,
/// `examples/detector_scores.rs` prints them.
pub const HELD_OUT_SCENES: [HeldOutScene; 7] = [
    (1, Mulch::Black, 0.9, false, None),
    (2, Mulch::White, 0.2, false, None),
    (3, Mulch::Silver, 0.6, true, None),
    (6, Mulch::Black, 0.7, false, None),
    (6, Mulch::Black, 0.7, false, Some(90)),
    (6, Mulch::Black, 0.7, false, Some(70)),
    (7, Mulch::White, 0.5, true, Some(80)),
];

/// A scene of the detector figures: (seed, mulch, sun, blur, JPEG quality).
pub type HeldOutScene = (u64, Mulch, f64, bool, Option<u8>);

/// The renderer's settings of a scene at `gsd` (m/px), the rest default.
pub fn scene_settings(scene: HeldOutScene, gsd: f64) -> OrthoSettings {
    let (seed, mulch, sun, blur, jpeg_quality) = scene;
    OrthoSettings {
        gsd,
        mulch,
        sun,
        seed,
        blur,
        jpeg_quality,
        ..OrthoSettings::default()
    }
}

/// Scene `seed`'s reference field with every flower hidden — leaves, mulch and 30
/// distractors per m² only — and its area (m²): what a detector's false positives are
/// counted on.
pub fn distractors_only(seed: u64, mulch: Mulch) -> Result<(Ortho, f64), OrthoError> {
    let (map, bounds) = reference_field(seed).map_err(|e| OrthoError::Setting {
        setting: "seed",
        message: e.to_string(),
    })?;
    let s = OrthoSettings {
        hidden: 1.0,
        distractors: 30.0,
        mulch,
        seed,
        ..OrthoSettings::default()
    };
    Ok((render(&map, &bounds, &s)?, bounds.length() * bounds.width()))
}

/// The field of the reference scenes: two beds of 80 flowers over 4 m × 1.6 m, by seed.
pub fn reference_field(seed: u64) -> Result<(FlowerMap, FieldBounds), aps_core::MapError> {
    let bounds = FieldBounds::new(4.0, 1.6);
    let spec = BedsSpec {
        bounds,
        beds: 2,
        ..BedsSpec::default()
    };
    Ok((FlowerMap::beds(80, &spec, seed)?, bounds))
}

/// Renders `map` over `field` as an orthoimage (see the module docs).
pub fn render(
    map: &FlowerMap,
    field: &FieldBounds,
    s: &OrthoSettings,
) -> Result<Ortho, OrthoError> {
    s.validate()?;
    let width = (field.length() / s.gsd).ceil() as usize;
    let height = (field.width() / s.gsd).ceil() as usize;
    if width.saturating_mul(height) > MAX_PIXELS || width == 0 || height == 0 {
        return Err(OrthoError::TooLarge { width, height });
    }
    let (scene, mut rng) = Scene::generate(map, field, s);
    let ss = 2usize;
    let mut cv = Canvas::new(
        field.x_min,
        field.y_max,
        (width * ss, height * ss),
        s.gsd / ss as f64,
        scene.soil,
        Vec::new(),
    );
    for op in &scene.ops {
        cv.paint(op, field.y_max);
    }
    // The camera: light, white balance, vignetting per photo footprint, then 2 × 2 averaging,
    // blur, noise and 8 bits.
    let (fw, fh) = s.footprint;
    let mut lin = vec![[0f32; 3]; width * height];
    cv.develop(ss, &mut lin, width, 0, (scene.gain, scene.wb), |c, r| {
        let (x, y) = (c as f64 * s.gsd, r as f64 * s.gsd);
        let (u, v) = ((x % fw) / fw - 0.5, (y % fh) / fh - 0.5);
        1.0 - s.vignetting * 2.0 * (u * u + v * v)
    });
    drop(cv);
    if s.blur {
        raster::blur(&mut lin, width, height, &mut Vec::new());
    }
    let mut pixels = Vec::new();
    raster::quantise(&lin, s.noise, &mut rng, &mut pixels);
    if let Some(q) = s.jpeg_quality {
        pixels = jpeg_round_trip(pixels, width, height, q)?;
    }
    Ok(Ortho {
        width,
        height,
        pixels,
        gsd: s.gsd,
        x0: field.x_min,
        y1: field.y_max,
        truth: scene.truth,
    })
}
