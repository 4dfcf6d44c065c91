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
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use aps_core::flowers::{BedsSpec, FieldBounds, FlowerMap};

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

/// The supersampled canvas: linear RGB in [0, 1].
struct Canvas {
    w: usize,
    h: usize,
    /// Metres per canvas pixel.
    step: f64,
    x0: f64,
    y1: f64,
    rgb: Vec<[f32; 3]>,
}

impl Canvas {
    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.x0) / self.step, (self.y1 - y) / self.step)
    }

    /// Blends `colour` with opacity `alpha` over the ellipse centred at (x, y) (m) with
    /// half-axes `a`, `b` (m) turned by `angle`; `shade` darkens towards its rim.
    #[allow(clippy::too_many_arguments)]
    fn ellipse(
        &mut self,
        x: f64,
        y: f64,
        a: f64,
        b: f64,
        angle: f64,
        colour: [f32; 3],
        alpha: f32,
        shade: f32,
    ) {
        self.fill(x, y, a, b, angle, |p, q| {
            let k = 1.0 - shade * (q as f32);
            for ch in 0..3 {
                p[ch] = p[ch] * (1.0 - alpha) + colour[ch] * k * alpha;
            }
        });
    }

    /// Darkens the ellipse by `by` (a shadow).
    fn shadow(&mut self, x: f64, y: f64, a: f64, b: f64, angle: f64, by: f32) {
        self.fill(x, y, a, b, angle, |p, _| {
            for ch in p.iter_mut() {
                *ch *= 1.0 - by;
            }
        });
    }

    /// Calls `paint` on every canvas pixel whose centre lies in the ellipse centred at (x, y)
    /// (m) with half-axes `a`, `b` (m) turned by `angle`, with its squared elliptic radius q ≤ 1.
    #[allow(clippy::too_many_arguments)]
    fn fill(
        &mut self,
        x: f64,
        y: f64,
        a: f64,
        b: f64,
        angle: f64,
        mut paint: impl FnMut(&mut [f32; 3], f64),
    ) {
        let (cx, cy) = self.px(x, y);
        let (ap, bp) = (a / self.step, b / self.step);
        let r = ap.max(bp) + 1.0;
        let (c, s) = (angle.cos(), angle.sin());
        let (i0, i1) = (
            (cx - r).floor().max(0.0) as usize,
            ((cx + r).ceil() as usize).min(self.w),
        );
        let (j0, j1) = (
            (cy - r).floor().max(0.0) as usize,
            ((cy + r).ceil() as usize).min(self.h),
        );
        for j in j0..j1 {
            for i in i0..i1 {
                let (dx, dy) = (i as f64 + 0.5 - cx, j as f64 + 0.5 - cy);
                // Image rows grow downwards: turn by -angle in image space.
                let u = dx * c - dy * s;
                let v = dx * s + dy * c;
                let q = (u / ap).powi(2) + (v / bp).powi(2);
                if q <= 1.0 {
                    paint(&mut self.rgb[j * self.w + i], q);
                }
            }
        }
    }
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
pub const HELD_OUT_SCENES: [(u64, Mulch, f64, bool, Option<u8>); 7] = [
    (1, Mulch::Black, 0.9, false, None),
    (2, Mulch::White, 0.2, false, None),
    (3, Mulch::Silver, 0.6, true, None),
    (6, Mulch::Black, 0.7, false, None),
    (6, Mulch::Black, 0.7, false, Some(90)),
    (6, Mulch::Black, 0.7, false, Some(70)),
    (7, Mulch::White, 0.5, true, Some(80)),
];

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
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed ^ 0x0e74_01a6);
    let ss = 2usize;
    let mut cv = Canvas {
        w: width * ss,
        h: height * ss,
        step: s.gsd / ss as f64,
        x0: field.x_min,
        y1: field.y_max,
        rgb: Vec::new(),
    };
    let soil = [0.42f32, 0.31, 0.22];
    let straw = [0.70f32, 0.60, 0.36];
    cv.rgb = vec![soil; cv.w * cv.h];
    // Soil texture: coarse blotches and straw stalks (yellowish, long and thin).
    let area = field.length() * field.width();
    let blobs = |rng: &mut ChaCha8Rng,
                 cv: &mut Canvas,
                 n: usize,
                 colour: [f32; 3],
                 size: (f64, f64),
                 thin: f64| {
        for _ in 0..n {
            let (x, y) = (
                rng.random_range(field.x_min..field.x_max),
                rng.random_range(field.y_min..field.y_max),
            );
            let a = rng.random_range(size.0..size.1);
            let c = jitter(rng, colour, 0.12);
            cv.ellipse(
                x,
                y,
                a,
                a * thin,
                rng.random_range(0.0..std::f64::consts::PI),
                c,
                0.8,
                0.0,
            );
        }
    };
    blobs(
        &mut rng,
        &mut cv,
        (area * 40.0) as usize,
        [0.36, 0.27, 0.19],
        (0.01, 0.05),
        0.7,
    );
    blobs(
        &mut rng,
        &mut cv,
        (area * 25.0) as usize,
        straw,
        (0.02, 0.06),
        0.06,
    );
    // Beds: bands of y where the flowers are, covered with mulch.
    let mut ys: Vec<f64> = map.flowers().iter().map(|f| f.position.y).collect();
    ys.sort_by(f64::total_cmp);
    let mut bands: Vec<(f64, f64)> = Vec::new();
    for y in ys {
        match bands.last_mut() {
            Some(b) if y - b.1 < 0.35 => b.1 = y,
            _ => bands.push((y, y)),
        }
    }
    let mulch = match s.mulch {
        Mulch::Black => [0.07f32, 0.07, 0.08],
        Mulch::White => [0.86, 0.86, 0.84],
        Mulch::Silver => [0.62, 0.63, 0.66],
    };
    for &(lo, hi) in &bands {
        let (lo, hi) = ((lo - 0.25).max(field.y_min), (hi + 0.25).min(field.y_max));
        let (_, r_hi) = cv.px(0.0, lo);
        let (_, r_lo) = cv.px(0.0, hi);
        for j in (r_lo.max(0.0) as usize)..(r_hi.min(cv.h as f64) as usize) {
            // Folds and wrinkles: a slow shading across the plastic.
            let t = ((j as f64 * cv.step * 37.0).sin() * 0.04) as f32;
            for i in 0..cv.w {
                cv.rgb[j * cv.w + i] = [mulch[0] + t, mulch[1] + t, mulch[2] + t];
            }
        }
    }
    // Plants: one per group of flowers within 12 cm, a planting hole and leaves.
    let flowers = map.flowers();
    let mut plant_of = vec![usize::MAX; flowers.len()];
    let mut plants: Vec<(f64, f64)> = Vec::new();
    for (k, f) in flowers.iter().enumerate() {
        let near = plants
            .iter()
            .position(|p| (p.0 - f.position.x).hypot(p.1 - f.position.y) < 0.12);
        plant_of[k] = near.unwrap_or_else(|| {
            plants.push((
                f.position.x + rng.random_range(-0.04..0.04),
                f.position.y + rng.random_range(-0.04..0.04),
            ));
            plants.len() - 1
        });
    }
    let sun_dir = rng.random_range(0.0..std::f64::consts::TAU);
    let shadow_len = 0.015 * s.sun;
    let leaf = [0.16f32, 0.42, 0.12];
    let draw_leaf =
        |rng: &mut ChaCha8Rng, cv: &mut Canvas, x: f64, y: f64, len: f64, angle: f64| {
            let t = rng.random_range(0.0..1.0);
            let c = jitter(rng, mix(leaf, [0.30, 0.50, 0.15], t), 0.10);
            if s.sun > 0.2 {
                cv.shadow(
                    x + shadow_len * sun_dir.cos(),
                    y + shadow_len * sun_dir.sin(),
                    len,
                    0.6 * len,
                    angle,
                    (0.45 * s.sun) as f32,
                );
            }
            cv.ellipse(x, y, len, 0.6 * len, angle, c, 1.0, 0.35);
        };
    for &(px_, py_) in &plants {
        cv.ellipse(px_, py_, 0.06, 0.06, 0.0, [0.30, 0.22, 0.16], 1.0, 0.2);
        for _ in 0..rng.random_range(3..6) {
            // A trifoliate leaf: three leaflets at the end of a stem.
            let a = rng.random_range(0.0..std::f64::consts::TAU);
            let d = rng.random_range(0.05..0.12);
            let (lx, ly) = (px_ + d * a.cos(), py_ + d * a.sin());
            for k in [-1.0, 0.0, 1.0] {
                let b = a + k * 0.9;
                let len = rng.random_range(0.025..0.04);
                draw_leaf(
                    &mut rng,
                    &mut cv,
                    lx + len * b.cos(),
                    ly + len * b.sin(),
                    len,
                    b,
                );
            }
        }
    }
    // Flowers, then the leaves over some of them.
    let mut truth = Vec::with_capacity(flowers.len());
    let petal_white = [0.95f32, 0.95, 0.93];
    for f in flowers {
        let (x, y) = (f.position.x, f.position.y);
        let r = rng.random_range(0.010..0.016);
        let pink = rng.random_range(0.0..0.5);
        let petal = jitter(&mut rng, mix(petal_white, [0.97, 0.86, 0.88], pink), 0.03);
        let turn = rng.random_range(0.0..std::f64::consts::TAU);
        if s.sun > 0.2 {
            cv.shadow(
                x + 0.6 * shadow_len * sun_dir.cos(),
                y + 0.6 * shadow_len * sun_dir.sin(),
                r,
                r,
                0.0,
                (0.35 * s.sun) as f32,
            );
        }
        for k in 0..5 {
            let a = turn + k as f64 * std::f64::consts::TAU / 5.0;
            cv.ellipse(
                x + 0.5 * r * a.cos(),
                y + 0.5 * r * a.sin(),
                0.55 * r,
                0.42 * r,
                a,
                petal,
                1.0,
                0.12,
            );
        }
        let rc = rng.random_range(0.0028..0.0048);
        let yellow = jitter(&mut rng, [0.95, 0.78, 0.12], 0.06);
        cv.ellipse(x, y, rc, rc, 0.0, yellow, 1.0, 0.25);
        // Stamens: a darker ring of dots.
        for k in 0..10 {
            let a = k as f64 * std::f64::consts::TAU / 10.0;
            cv.ellipse(
                x + 1.05 * rc * a.cos(),
                y + 1.05 * rc * a.sin(),
                0.18 * rc,
                0.18 * rc,
                0.0,
                [0.85, 0.62, 0.08],
                1.0,
                0.0,
            );
        }
        let u: f64 = rng.random_range(0.0..1.0);
        let visible = if u < s.hidden {
            // A leaf over the whole flower.
            let a = rng.random_range(0.0..std::f64::consts::PI);
            draw_leaf(&mut rng, &mut cv, x, y, 1.8 * r, a);
            false
        } else {
            if u < s.hidden + s.partly_covered {
                // A leaf over a part of the petals (not the centre).
                let a = rng.random_range(0.0..std::f64::consts::TAU);
                draw_leaf(
                    &mut rng,
                    &mut cv,
                    x + 1.6 * r * a.cos(),
                    y + 1.6 * r * a.sin(),
                    1.1 * r,
                    a,
                );
            }
            true
        };
        truth.push(OrthoFlower {
            id: f.id,
            x,
            y,
            visible,
            // Petals centred 0.5 r out, 0.55 r long.
            diameter: 2.1 * r,
        });
    }
    // Distractors.
    let n = (s.distractors * area).round() as usize;
    for _ in 0..n {
        let (x, y) = (
            rng.random_range(field.x_min..field.x_max),
            rng.random_range(field.y_min..field.y_max),
        );
        match rng.random_range(0..4u8) {
            0 => {
                // Unripe white fruit: a greenish-white cone with tiny yellow seeds.
                let r = rng.random_range(0.008..0.014);
                let a = rng.random_range(0.0..std::f64::consts::TAU);
                cv.ellipse(
                    x,
                    y,
                    1.3 * r,
                    r,
                    a,
                    jitter(&mut rng, [0.85, 0.90, 0.72], 0.04),
                    1.0,
                    0.3,
                );
                for _ in 0..12 {
                    let (dx, dy) = (rng.random_range(-r..r), rng.random_range(-0.7 * r..0.7 * r));
                    cv.ellipse(
                        x + dx,
                        y + dy,
                        0.0006,
                        0.0006,
                        0.0,
                        [0.85, 0.75, 0.25],
                        1.0,
                        0.0,
                    );
                }
            }
            1 => {
                // White debris: a torn scrap of paper or plastic.
                let a = rng.random_range(0.0..std::f64::consts::PI);
                let len = rng.random_range(0.01..0.05);
                cv.ellipse(
                    x,
                    y,
                    len,
                    rng.random_range(0.2..0.8) * len,
                    a,
                    jitter(&mut rng, [0.93, 0.93, 0.92], 0.03),
                    1.0,
                    0.05,
                );
            }
            2 => {
                // A specular highlight (on mulch or a leaf).
                let r = rng.random_range(0.003..0.012) * (0.3 + s.sun);
                cv.ellipse(
                    x,
                    y,
                    r,
                    0.6 * r,
                    rng.random_range(0.0..std::f64::consts::PI),
                    [1.0, 1.0, 1.0],
                    0.9,
                    0.3,
                );
            }
            _ => {
                // A pale dead leaf: tan, dull, larger than a flower.
                let len = rng.random_range(0.03..0.06);
                cv.ellipse(
                    x,
                    y,
                    len,
                    0.55 * len,
                    rng.random_range(0.0..std::f64::consts::PI),
                    jitter(&mut rng, [0.74, 0.64, 0.42], 0.06),
                    1.0,
                    0.2,
                );
            }
        }
    }
    // The camera: light, white balance, vignetting per photo footprint, then 2 × 2 averaging,
    // blur, noise and 8 bits.
    let gain = (0.75 + 0.35 * s.sun) as f32;
    let wb: [f32; 3] =
        [0, 1, 2].map(|_| 1.0 + rng.random_range(-s.white_balance..=s.white_balance) as f32);
    let (fw, fh) = s.footprint;
    let mut lin = vec![[0f32; 3]; width * height];
    for r in 0..height {
        for c in 0..width {
            let mut acc = [0f32; 3];
            for dj in 0..ss {
                for di in 0..ss {
                    let p = cv.rgb[(r * ss + dj) * cv.w + c * ss + di];
                    for ch in 0..3 {
                        acc[ch] += p[ch];
                    }
                }
            }
            let (x, y) = (c as f64 * s.gsd, r as f64 * s.gsd);
            let (u, v) = ((x % fw) / fw - 0.5, (y % fh) / fh - 0.5);
            let vig = 1.0 - s.vignetting * 2.0 * (u * u + v * v);
            let k = gain * vig as f32 / (ss * ss) as f32;
            lin[r * width + c] = [acc[0] * k * wb[0], acc[1] * k * wb[1], acc[2] * k * wb[2]];
        }
    }
    drop(cv);
    if s.blur {
        let src = lin.clone();
        for r in 1..height.saturating_sub(1) {
            for c in 1..width.saturating_sub(1) {
                let mut acc = [0f32; 3];
                for (dj, wj) in [(0usize, 1f32), (1, 2.0), (2, 1.0)] {
                    for (di, wi) in [(0usize, 1f32), (1, 2.0), (2, 1.0)] {
                        let p = src[(r + dj - 1) * width + c + di - 1];
                        for ch in 0..3 {
                            acc[ch] += p[ch] * wj * wi / 16.0;
                        }
                    }
                }
                lin[r * width + c] = acc;
            }
        }
    }
    let mut pixels = Vec::with_capacity(3 * width * height);
    for p in lin {
        for v in p {
            // Box–Muller on two uniforms: the sensor's noise.
            let (a, b): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
            let n = (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos() * s.noise;
            pixels.push((f64::from(v) * 255.0 + n).round().clamp(0.0, 255.0) as u8);
        }
    }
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
        truth,
    })
}
