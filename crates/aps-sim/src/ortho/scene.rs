//! The scene of a synthetic field ([`Scene`]): everything the renderer draws, recorded once
//! from the flower map and the seed as a list of painting operations in drawing order, so that
//! any window of it can be drawn at any scale — the whole orthoimage ([`super::render`]) or
//! what a camera overhead sees ([`super::camera`]) — and two views of one scene agree.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use aps_core::flowers::{FieldBounds, FlowerMap};

use super::{Mulch, OrthoFlower, OrthoSettings, jitter, mix};

/// One painting operation of a scene (positions and sizes in metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Op {
    /// `colour` with opacity `alpha` over an ellipse centred at (x, y) with half-axes `a`, `b`
    /// turned by `angle`; `shade` darkens towards its rim.
    Ellipse {
        x: f64,
        y: f64,
        a: f64,
        b: f64,
        angle: f64,
        colour: [f32; 3],
        alpha: f32,
        shade: f32,
    },
    /// The ellipse darkened by `by` (a shadow).
    Shadow {
        x: f64,
        y: f64,
        a: f64,
        b: f64,
        angle: f64,
        by: f32,
    },
    /// Mulch over the band lo ≤ y ≤ hi across the whole field, with a slow shading across it
    /// (folds and wrinkles).
    Band { lo: f64, hi: f64, colour: [f32; 3] },
}

impl Op {
    /// Its extent: (x_min, x_max, y_min, y_max) (m); a band spans every x.
    pub(super) fn extent(&self) -> (f64, f64, f64, f64) {
        match *self {
            Op::Ellipse { x, y, a, b, .. } | Op::Shadow { x, y, a, b, .. } => {
                let r = a.max(b);
                (x - r, x + r, y - r, y + r)
            }
            Op::Band { lo, hi, .. } => (f64::NEG_INFINITY, f64::INFINITY, lo, hi),
        }
    }
}

/// The operations being recorded.
#[derive(Debug, Default)]
pub(super) struct Drawing {
    pub(super) ops: Vec<Op>,
}

impl Drawing {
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
        self.ops.push(Op::Ellipse {
            x,
            y,
            a,
            b,
            angle,
            colour,
            alpha,
            shade,
        });
    }

    fn shadow(&mut self, x: f64, y: f64, a: f64, b: f64, angle: f64, by: f32) {
        self.ops.push(Op::Shadow {
            x,
            y,
            a,
            b,
            angle,
            by,
        });
    }
}

/// A synthetic field's scene (see the module docs): its painting operations, its light and
/// its truth.
#[derive(Debug, Clone)]
pub struct Scene {
    pub(super) ops: Vec<Op>,
    /// The ground colour under everything.
    pub(super) soil: [f32; 3],
    /// The field drawn.
    pub(super) field: FieldBounds,
    /// Brightness of the light.
    pub(super) gain: f32,
    /// The camera's white-balance error per channel (a factor).
    pub(super) wb: [f32; 3],
    /// What it was drawn with.
    pub(super) settings: OrthoSettings,
    /// Every flower of the map, visible or not.
    pub(super) truth: Vec<OrthoFlower>,
}

impl Scene {
    /// The scene of `map` over `field` with the renderer's settings `s` (their GSD, blur,
    /// noise, vignetting and JPEG quality are the camera's: they do not change the scene).
    /// Checks the settings.
    pub fn new(
        map: &FlowerMap,
        field: &FieldBounds,
        s: &OrthoSettings,
    ) -> Result<Self, super::OrthoError> {
        s.validate()?;
        Ok(Self::generate(map, field, s).0)
    }

    /// Every flower of the map, visible or not.
    pub fn truth(&self) -> &[OrthoFlower] {
        &self.truth
    }

    /// The field it covers.
    pub fn field(&self) -> FieldBounds {
        self.field
    }

    /// Painting operations recorded (a measure of its cost to draw).
    pub fn len(&self) -> usize {
        self.ops.len()
    }

    /// Whether nothing is drawn over the soil.
    pub fn is_empty(&self) -> bool {
        self.ops.is_empty()
    }

    /// The scene, and the random stream after it (the whole orthoimage draws its sensor noise
    /// from it, as it always has).
    pub(super) fn generate(
        map: &FlowerMap,
        field: &FieldBounds,
        s: &OrthoSettings,
    ) -> (Self, ChaCha8Rng) {
        let mut rng = ChaCha8Rng::seed_from_u64(s.seed ^ 0x0e74_01a6);
        let soil = [0.42f32, 0.31, 0.22];
        let straw = [0.70f32, 0.60, 0.36];
        let mut dr = Drawing::default();
        // Soil texture: coarse blotches and straw stalks (yellowish, long and thin).
        let area = field.length() * field.width();
        let blobs = |rng: &mut ChaCha8Rng,
                     dr: &mut Drawing,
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
                dr.ellipse(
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
            &mut dr,
            (area * 40.0) as usize,
            [0.36, 0.27, 0.19],
            (0.01, 0.05),
            0.7,
        );
        blobs(
            &mut rng,
            &mut dr,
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
            dr.ops.push(Op::Band {
                lo,
                hi,
                colour: mulch,
            });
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
            |rng: &mut ChaCha8Rng, dr: &mut Drawing, x: f64, y: f64, len: f64, angle: f64| {
                let t = rng.random_range(0.0..1.0);
                let c = jitter(rng, mix(leaf, [0.30, 0.50, 0.15], t), 0.10);
                if s.sun > 0.2 {
                    dr.shadow(
                        x + shadow_len * sun_dir.cos(),
                        y + shadow_len * sun_dir.sin(),
                        len,
                        0.6 * len,
                        angle,
                        (0.45 * s.sun) as f32,
                    );
                }
                dr.ellipse(x, y, len, 0.6 * len, angle, c, 1.0, 0.35);
            };
        for &(px_, py_) in &plants {
            dr.ellipse(px_, py_, 0.06, 0.06, 0.0, [0.30, 0.22, 0.16], 1.0, 0.2);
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
                        &mut dr,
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
                dr.shadow(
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
                dr.ellipse(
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
            dr.ellipse(x, y, rc, rc, 0.0, yellow, 1.0, 0.25);
            // Stamens: a darker ring of dots.
            for k in 0..10 {
                let a = k as f64 * std::f64::consts::TAU / 10.0;
                dr.ellipse(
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
                draw_leaf(&mut rng, &mut dr, x, y, 1.8 * r, a);
                false
            } else {
                if u < s.hidden + s.partly_covered {
                    // A leaf over a part of the petals (not the centre).
                    let a = rng.random_range(0.0..std::f64::consts::TAU);
                    draw_leaf(
                        &mut rng,
                        &mut dr,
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
                    dr.ellipse(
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
                        let (dx, dy) =
                            (rng.random_range(-r..r), rng.random_range(-0.7 * r..0.7 * r));
                        dr.ellipse(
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
                    dr.ellipse(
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
                    dr.ellipse(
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
                    dr.ellipse(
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
        } // The camera's light and white balance (the sensor noise is drawn per image).
        let gain = (0.75 + 0.35 * s.sun) as f32;
        let wb: [f32; 3] =
            [0, 1, 2].map(|_| 1.0 + rng.random_range(-s.white_balance..=s.white_balance) as f32);
        let scene = Self {
            ops: dr.ops,
            soil,
            field: *field,
            gain,
            wb,
            settings: s.clone(),
            truth,
        };
        (scene, rng)
    }
}
