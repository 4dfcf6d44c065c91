//! Drawing a [`super::scene::Scene`]'s operations onto a supersampled canvas, and developing
//! the canvas into 8-bit RGB as the camera would: light, white balance, vignetting, 2 × 2
//! averaging, blur, sensor noise.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::scene::Op;

/// The supersampled canvas: linear RGB in [0, 1] over a window of the ground.
pub(super) struct Canvas {
    pub(super) w: usize,
    pub(super) h: usize,
    /// Metres per canvas pixel.
    pub(super) step: f64,
    /// World x of the left edge (m).
    pub(super) x0: f64,
    /// World y of the top edge (m).
    pub(super) y1: f64,
    pub(super) rgb: Vec<[f32; 3]>,
}

impl Canvas {
    /// A `w × h` canvas of `step` m a pixel whose top-left corner is at (x0, y1), reusing
    /// `rgb`'s memory, filled with `ground`.
    pub(super) fn new(
        x0: f64,
        y1: f64,
        (w, h): (usize, usize),
        step: f64,
        ground: [f32; 3],
        mut rgb: Vec<[f32; 3]>,
    ) -> Self {
        rgb.clear();
        rgb.resize(w * h, ground);
        Self {
            w,
            h,
            step,
            x0,
            y1,
            rgb,
        }
    }

    /// The window of a `w × h` canvas with no pixels: for [`Self::touches`] alone.
    pub(super) fn window(x0: f64, y1: f64, (w, h): (usize, usize), step: f64) -> Self {
        Self {
            w,
            h,
            step,
            x0,
            y1,
            rgb: Vec::new(),
        }
    }

    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.x0) / self.step, (self.y1 - y) / self.step)
    }

    /// Whether an operation of extent `e` may touch the canvas (one pixel of margin).
    pub(super) fn touches(&self, e: (f64, f64, f64, f64)) -> bool {
        let m = 2.0 * self.step;
        let (x1, y0) = (
            self.x0 + self.w as f64 * self.step,
            self.y1 - self.h as f64 * self.step,
        );
        e.1 >= self.x0 - m && e.0 <= x1 + m && e.3 >= y0 - m && e.2 <= self.y1 + m
    }

    /// Paints `op`; `top` is the y from which a band's shading is counted (the field's
    /// northern edge, so that every window of a scene shades its mulch alike).
    pub(super) fn paint(&mut self, op: &Op, top: f64) {
        match *op {
            Op::Ellipse {
                x,
                y,
                a,
                b,
                angle,
                colour,
                alpha,
                shade,
            } => self.fill(x, y, a, b, angle, |p, q| {
                let k = 1.0 - shade * (q as f32);
                for ch in 0..3 {
                    p[ch] = p[ch] * (1.0 - alpha) + colour[ch] * k * alpha;
                }
            }),
            Op::Shadow {
                x,
                y,
                a,
                b,
                angle,
                by,
            } => self.fill(x, y, a, b, angle, |p, _| {
                for ch in p.iter_mut() {
                    *ch *= 1.0 - by;
                }
            }),
            Op::Band { lo, hi, colour } => {
                let (_, r_hi) = self.px(0.0, lo);
                let (_, r_lo) = self.px(0.0, hi);
                let from_top = top - self.y1;
                for j in (r_lo.max(0.0) as usize)..(r_hi.min(self.h as f64) as usize) {
                    // Folds and wrinkles: a slow shading across the plastic.
                    let t = (((from_top + j as f64 * self.step) * 37.0).sin() * 0.04) as f32;
                    for i in 0..self.w {
                        self.rgb[j * self.w + i] = [colour[0] + t, colour[1] + t, colour[2] + t];
                    }
                }
            }
        }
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

    /// Averages each `ss × ss` block of the canvas into one pixel of `out` (its rows `width`
    /// wide), times the light's gain and white balance (`light`) and `vignette(column, row)`, the
    /// brightness kept at a pixel (rows counted from `row0`).
    pub(super) fn develop(
        &self,
        ss: usize,
        out: &mut [[f32; 3]],
        width: usize,
        row0: usize,
        (gain, wb): (f32, [f32; 3]),
        vignette: impl Fn(usize, usize) -> f64,
    ) {
        for (r, line) in out.chunks_exact_mut(width).enumerate() {
            for (c, o) in line.iter_mut().enumerate() {
                let mut acc = [0f32; 3];
                for dj in 0..ss {
                    for di in 0..ss {
                        let p = self.rgb[(r * ss + dj) * self.w + c * ss + di];
                        for ch in 0..3 {
                            acc[ch] += p[ch];
                        }
                    }
                }
                let vig = vignette(c, row0 + r);
                let k = gain * vig as f32 / (ss * ss) as f32;
                *o = [acc[0] * k * wb[0], acc[1] * k * wb[1], acc[2] * k * wb[2]];
            }
        }
    }
}

/// A 3 × 3 binomial blur of the `width × height` image `lin` (its border rows and columns
/// kept); `scratch` is reused.
pub(super) fn blur(lin: &mut [[f32; 3]], width: usize, height: usize, scratch: &mut Vec<[f32; 3]>) {
    scratch.clear();
    scratch.extend_from_slice(lin);
    let src = &scratch[..];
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

/// `lin` in 8 bits with the sensor's noise (standard deviation `noise` levels) from `rng`,
/// appended to `out`.
pub(super) fn quantise(lin: &[[f32; 3]], noise: f64, rng: &mut ChaCha8Rng, out: &mut Vec<u8>) {
    out.reserve(3 * lin.len());
    for p in lin {
        for &v in p {
            // Box–Muller on two uniforms: the sensor's noise.
            let (a, b): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
            let n = (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos() * noise;
            out.push((f64::from(v) * 255.0 + n).round().clamp(0.0, 255.0) as u8);
        }
    }
}
