//! A learned flower detector: an ONNX model run by [tract](https://github.com/sonos/tract), a
//! pure-Rust inference engine — the model shipped with APS (*flowernet*, trained by
//! `scripts/train_detector.py` on rendered scenes) or a user's own, e.g. a YOLO-family export.
//!
//! A model sees the image in windows ([`ModelSettings::input_size`], or windows of up to
//! [`ModelSettings::max_window`] px for a model that takes any size) that overlap by twice
//! its reach ([`ModelSettings::context_px`]); each window's detections are kept in its core and
//! twins are merged, as [`crate::tiled`] does for a whole image. Pixels become the model's
//! input as `(pixel × scale − mean) / std` per channel, in the model's channel order, NCHW;
//! beyond the image's edge a window holds black (pixel 0).
//!
//! Outputs are decoded as [`Decoding`] says: APS's centre maps, or YOLO boxes (v5 or v8
//! layout); both end in a distance suppression (two detections closer than
//! [`ModelSettings::nms_distance`] × the larger diameter are one flower, the higher score kept).
//!
//! Settings of a model file `m.onnx` are read from `m.toml` beside it when there is one
//! ([`ModelDetector::from_path`]); the shipped model's are [`ModelSettings::default`].

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use tract_onnx::prelude::*;

use crate::{Detection, Detector, Tile, VisionError};

/// The shipped model: flowernet (see `scripts/train_detector.py` for its architecture, data
/// and training), about 100 kB.
pub const FLOWERNET: &[u8] = include_bytes!("../models/flowernet.onnx");

/// How a model's output is decoded into flowers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Decoding {
    /// APS's centre maps, `[1, 4, H/stride, W/stride]`: the probability that a flower's centre
    /// lies in the cell, the centre's x and y inside the cell (0–1), the diameter (px).
    CentreMap,
    /// YOLOv8 (and v9–v11) detection head, `[1, 4 + C, N]`: box centre x, y, width, height
    /// (input px) and `C` class scores.
    Yolov8,
    /// YOLOv5 (and v7) detection head, `[1, N, 5 + C]`: box centre x, y, width, height (input
    /// px), objectness and `C` class scores (score = objectness × class score).
    Yolov5,
}

/// The order of the colour channels a model takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ChannelOrder {
    /// Red, green, blue.
    Rgb,
    /// Blue, green, red (OpenCV-trained models).
    Bgr,
}

/// How a model is fed and read. [`Default`]: the shipped flowernet.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelSettings {
    /// A fixed input `[height, width]` (px) for models exported with one (YOLO exports: e.g.
    /// `[640, 640]`); `None` for a model that takes any size (flowernet).
    pub input_size: Option<[usize; 2]>,
    /// Largest window side (px) for a model that takes any size. Default 1024.
    pub max_window: usize,
    /// Channel order. Default RGB.
    pub channels: ChannelOrder,
    /// Pixel scale: an 8-bit level times this. Default 1/255.
    pub scale: f32,
    /// Mean subtracted per channel (after scaling, in the model's channel order). Default 0.5.
    pub mean: [f32; 3],
    /// Standard deviation divided per channel. Default 0.25.
    pub std: [f32; 3],
    /// Output decoding. Default centre maps.
    pub decoding: Decoding,
    /// Centre maps: input pixels per output cell. Default 4.
    pub stride: usize,
    /// YOLO: the index of the flower class. Default 0.
    pub class: usize,
    /// Least score of a detection (0–1). Default 0.5 (flowernet's, chosen on the false
    /// positives of distractor scenes: `cargo run --release --example detector_scores`).
    pub score_threshold: f64,
    /// Two detections closer than this × the larger diameter are one flower. Default 0.35
    /// (touching flowers, whose centres are about one diameter apart, stay two).
    pub nms_distance: f64,
    /// How far from a flower's centre the model looks (px): windows overlap by twice this
    /// plus 8 px. Default 24 (flowernet's receptive field is 31 px across).
    pub context_px: usize,
    /// The ground sampling distances (m/px) the model was trained for: a tile outside is
    /// refused. Default 0.0018–0.0055 (flowernet: trained at 2–5 mm/px).
    pub gsd_range: [f64; 2],
}

impl Default for ModelSettings {
    fn default() -> Self {
        Self {
            input_size: None,
            max_window: 1024,
            channels: ChannelOrder::Rgb,
            scale: 1.0 / 255.0,
            mean: [0.5; 3],
            std: [0.25; 3],
            decoding: Decoding::CentreMap,
            stride: 4,
            class: 0,
            score_threshold: 0.5,
            nms_distance: 0.35,
            context_px: 24,
            gsd_range: [0.0018, 0.0055],
        }
    }
}

fn invalid(what: &'static str, message: impl Into<String>) -> VisionError {
    VisionError::Invalid {
        what,
        message: message.into(),
    }
}

impl ModelSettings {
    /// Checks every setting.
    pub fn validate(&self) -> Result<(), VisionError> {
        if let Some([h, w]) = self.input_size
            && !((16..=8192).contains(&h) && (16..=8192).contains(&w))
        {
            return Err(invalid(
                "model input_size",
                format!("must be 16–8192 px a side, got [{h}, {w}]"),
            ));
        }
        if !(64..=8192).contains(&self.max_window) {
            return Err(invalid(
                "model max_window",
                format!("must be 64–8192 px, got {}", self.max_window),
            ));
        }
        if !(self.scale.is_finite() && self.scale > 0.0) {
            return Err(invalid(
                "model scale",
                format!("must be positive, got {}", self.scale),
            ));
        }
        if self.mean.iter().any(|m| !m.is_finite())
            || self.std.iter().any(|s| !(s.is_finite() && *s > 0.0))
        {
            return Err(invalid(
                "model normalisation",
                format!(
                    "mean must be finite and std positive, got mean {:?}, std {:?}",
                    self.mean, self.std
                ),
            ));
        }
        if !(1..=64).contains(&self.stride) {
            return Err(invalid(
                "model stride",
                format!("must be 1–64 px, got {}", self.stride),
            ));
        }
        if !(0.0..=1.0).contains(&self.score_threshold) {
            return Err(invalid(
                "model score_threshold",
                format!("must be 0–1, got {}", self.score_threshold),
            ));
        }
        if !(self.nms_distance.is_finite() && (0.0..=2.0).contains(&self.nms_distance)) {
            return Err(invalid(
                "model nms_distance",
                format!("must be 0–2 diameters, got {}", self.nms_distance),
            ));
        }
        let window = self.input_size.map_or(self.max_window, |[h, w]| h.min(w));
        if 2 * self.context_px + 8 >= window / 2 {
            return Err(invalid(
                "model context_px",
                format!(
                    "{} px: windows of {window} px cannot overlap by {} px (twice the context and 8); give a smaller context or larger windows",
                    self.context_px,
                    2 * self.context_px + 8
                ),
            ));
        }
        let [lo, hi] = self.gsd_range;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi) {
            return Err(invalid(
                "model gsd_range",
                format!("must be [least, largest] m/px with 0 < least < largest, got [{lo}, {hi}]"),
            ));
        }
        Ok(())
    }

    /// Reads settings from a TOML file (every key optional; see the fields).
    pub fn from_toml(path: &Path) -> Result<Self, VisionError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            invalid(
                "model settings",
                format!("cannot read {}: {e}", path.display()),
            )
        })?;
        let s: Self = toml::from_str(&text).map_err(|e| {
            invalid(
                "model settings",
                format!("{}: {}", path.display(), e.message()),
            )
        })?;
        s.validate()?;
        Ok(s)
    }
}

/// A compiled model for one window shape.
type Plan = Arc<TypedRunnableModel>;

/// A detector running an ONNX model (see the module docs).
pub struct ModelDetector {
    model: InferenceModel,
    settings: ModelSettings,
    /// Compiled plans by window `(height, width)` (a few: interior and edge windows).
    plans: HashMap<(usize, usize), Plan>,
    input: Vec<f32>,
    found: Vec<Detection>,
    name: String,
}

impl std::fmt::Debug for ModelDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModelDetector")
            .field("model", &self.name)
            .field("settings", &self.settings)
            .finish_non_exhaustive()
    }
}

fn model_error(name: &str, e: impl std::fmt::Display) -> VisionError {
    invalid(
        "model",
        format!(
            "{name}: {e:#} (is it an ONNX model with one NCHW float input and the output the decoding names?)"
        ),
    )
}

impl ModelDetector {
    /// The shipped flowernet with its settings.
    pub fn flowernet() -> Result<Self, VisionError> {
        Self::from_bytes(FLOWERNET, ModelSettings::default(), "flowernet")
    }

    /// A model from ONNX bytes; `name` names it in errors.
    pub fn from_bytes(
        bytes: &[u8],
        settings: ModelSettings,
        name: &str,
    ) -> Result<Self, VisionError> {
        settings.validate()?;
        let mut reader = bytes;
        let model = tract_onnx::onnx()
            .model_for_read(&mut reader)
            .map_err(|e| model_error(name, e))?;
        let mut d = Self {
            model,
            settings,
            plans: HashMap::new(),
            input: Vec::new(),
            found: Vec::new(),
            name: name.to_string(),
        };
        // Compile the first window now, so that a model that cannot run fails here, not
        // in the middle of an image.
        let (h, w) = match d.settings.input_size {
            Some([h, w]) => (h, w),
            None => (256, 256),
        };
        d.plan(h, w)?;
        Ok(d)
    }

    /// A model file, with its settings from the `.toml` beside it (same stem) if there is one,
    /// else [`ModelSettings::default`].
    pub fn from_path(path: &Path) -> Result<Self, VisionError> {
        let bytes = std::fs::read(path)
            .map_err(|e| invalid("model", format!("cannot read {}: {e}", path.display())))?;
        let sidecar = path.with_extension("toml");
        let settings = if sidecar.is_file() {
            ModelSettings::from_toml(&sidecar)?
        } else {
            ModelSettings::default()
        };
        Self::from_bytes(&bytes, settings, &path.display().to_string())
    }

    /// Its settings.
    pub fn settings(&self) -> &ModelSettings {
        &self.settings
    }

    /// The compiled plan for a window of `h × w`, compiled on first use.
    fn plan(&mut self, h: usize, w: usize) -> Result<Plan, VisionError> {
        if let Some(p) = self.plans.get(&(h, w)) {
            return Ok(p.clone());
        }
        let name = self.name.clone();
        let plan = self
            .model
            .clone()
            .with_input_fact(0, f32::fact([1, 3, h, w]).into())
            .and_then(|m| m.into_optimized())
            .and_then(|m| m.into_runnable())
            .map_err(|e| model_error(&name, e))?;
        // Check the output's layout once per shape.
        let out = plan
            .model()
            .output_fact(0)
            .map_err(|e| model_error(&name, e))?
            .shape
            .as_concrete()
            .map(|s| s.to_vec());
        self.check_output(out.as_deref(), h, w)?;
        if self.plans.len() >= 8 {
            self.plans.clear();
        }
        self.plans.insert((h, w), plan.clone());
        Ok(plan)
    }

    fn check_output(&self, shape: Option<&[usize]>, h: usize, w: usize) -> Result<(), VisionError> {
        let s = &self.settings;
        let ok = match (s.decoding, shape) {
            (_, None) => false,
            (Decoding::CentreMap, Some(d)) => {
                d.len() == 4
                    && d[0] == 1
                    && d[1] == 4
                    && d[2] == h.div_ceil(s.stride)
                    && d[3] == w.div_ceil(s.stride)
            }
            (Decoding::Yolov8, Some(d)) => d.len() == 3 && d[0] == 1 && d[1] > 4 + s.class,
            (Decoding::Yolov5, Some(d)) => d.len() == 3 && d[0] == 1 && d[2] > 5 + s.class,
        };
        if ok {
            return Ok(());
        }
        let want = match s.decoding {
            Decoding::CentreMap => format!(
                "[1, 4, {}, {}] (centre maps at stride {})",
                h.div_ceil(s.stride),
                w.div_ceil(s.stride),
                s.stride
            ),
            Decoding::Yolov8 => format!("[1, 4 + classes, boxes] with class {} (YOLOv8)", s.class),
            Decoding::Yolov5 => format!("[1, boxes, 5 + classes] with class {} (YOLOv5)", s.class),
        };
        Err(invalid(
            "model",
            format!(
                "{}: for a {h} × {w} input its output is {}, but the decoding {:?} needs {want}; set `decoding` (and `stride`, `class`) in the model's .toml",
                self.name,
                shape.map_or("of unknown shape".to_string(), |d| format!("{d:?}")),
                s.decoding
            ),
        ))
    }

    /// Runs the model on the window of `tile` at `(x0, y0)` of `h × w` and appends its
    /// detections (tile px) to `self.found`.
    fn run_window(
        &mut self,
        tile: &Tile<'_>,
        x0: usize,
        y0: usize,
        h: usize,
        w: usize,
    ) -> Result<(), VisionError> {
        let plan = self.plan(h, w)?;
        let s = &self.settings;
        let img = &tile.image;
        let plane = h * w;
        self.input.clear();
        self.input.resize(3 * plane, 0.0);
        let order: [usize; 3] = match s.channels {
            ChannelOrder::Rgb => [0, 1, 2],
            ChannelOrder::Bgr => [2, 1, 0],
        };
        for (c, &src) in order.iter().enumerate() {
            let (m, sd) = (s.mean[c], s.std[c]);
            let pad = (0.0 - m) / sd;
            let dst = &mut self.input[c * plane..(c + 1) * plane];
            for r in 0..h {
                let row = &mut dst[r * w..(r + 1) * w];
                let y = y0 + r;
                if y >= img.height {
                    row.fill(pad);
                    continue;
                }
                let n = w.min(img.width.saturating_sub(x0));
                let base = 3 * (y * img.width + x0);
                for (k, v) in row[..n].iter_mut().enumerate() {
                    *v = (f32::from(img.data[base + 3 * k + src]) * s.scale - m) / sd;
                }
                row[n..].fill(pad);
            }
        }
        let input = Tensor::from_shape(&[1, 3, h, w], &self.input)
            .map_err(|e| model_error(&self.name, e))?;
        let out = plan
            .run(tvec!(input.into_tvalue()))
            .map_err(|e| model_error(&self.name, e))?;
        let t = out
            .first()
            .ok_or_else(|| model_error(&self.name, "no output"))?;
        let shape = t.shape().to_vec();
        let view = t
            .try_as_plain_ram()
            .map_err(|e| model_error(&self.name, e))?;
        let data: &[f32] = view
            .as_slice::<f32>()
            .map_err(|e| model_error(&self.name, e))?;
        decode(s, &shape, data, x0 as f64, y0 as f64, &mut self.found);
        Ok(())
    }
}

/// Decodes one window's output into detections (tile px), appended to `out`.
fn decode(
    s: &ModelSettings,
    shape: &[usize],
    data: &[f32],
    x0: f64,
    y0: f64,
    out: &mut Vec<Detection>,
) {
    let thr = s.score_threshold as f32;
    let mut push = |x: f32, y: f32, d: f32, score: f32| {
        if x.is_finite() && y.is_finite() && d.is_finite() && d > 0.0 && score.is_finite() {
            out.push(Detection {
                x: x0 + f64::from(x),
                y: y0 + f64::from(y),
                diameter: f64::from(d),
                score: f64::from(score.clamp(0.0, 1.0)),
            });
        }
    };
    match s.decoding {
        Decoding::CentreMap => {
            let &[_, _, rows, cols] = shape else {
                return;
            };
            let plane = rows * cols;
            if data.len() < 4 * plane {
                return;
            }
            let (heat, ox, oy, dia) = (
                &data[..plane],
                &data[plane..2 * plane],
                &data[2 * plane..3 * plane],
                &data[3 * plane..4 * plane],
            );
            let st = s.stride as f32;
            for j in 0..rows {
                for i in 0..cols {
                    let k = j * cols + i;
                    let p = heat[k];
                    if p.is_nan() || p < thr {
                        continue;
                    }
                    // Every cell at the threshold is a candidate (a flower's neighbours score
                    // far below its own cell); the distance suppression keeps the best.
                    push(
                        (i as f32 + ox[k].clamp(0.0, 1.0)) * st,
                        (j as f32 + oy[k].clamp(0.0, 1.0)) * st,
                        dia[k],
                        p,
                    );
                }
            }
        }
        Decoding::Yolov8 => {
            let &[_, ch, n] = shape else {
                return;
            };
            if data.len() < ch * n || ch <= 4 + s.class {
                return;
            }
            let at = |c: usize, b: usize| data[c * n + b];
            for b in 0..n {
                let score = at(4 + s.class, b);
                if score >= thr {
                    push(at(0, b), at(1, b), 0.5 * (at(2, b) + at(3, b)), score);
                }
            }
        }
        Decoding::Yolov5 => {
            let &[_, n, ch] = shape else {
                return;
            };
            if data.len() < ch * n || ch <= 5 + s.class {
                return;
            }
            for b in 0..n {
                let r = &data[b * ch..(b + 1) * ch];
                let score = r[4] * r[5 + s.class];
                if score >= thr {
                    push(r[0], r[1], 0.5 * (r[2] + r[3]), score);
                }
            }
        }
    }
}

/// Suppresses detections closer than `factor` × the larger diameter to one of higher score.
pub(crate) fn suppress(found: &mut Vec<Detection>, factor: f64) {
    found.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.x.total_cmp(&b.x)));
    let mut kept: Vec<Detection> = Vec::with_capacity(found.len());
    for d in found.drain(..) {
        let twin = kept.iter().any(|k| {
            let r = factor * k.diameter.max(d.diameter);
            (k.x - d.x).powi(2) + (k.y - d.y).powi(2) < r * r
        });
        if !twin {
            kept.push(d);
        }
    }
    *found = kept;
}

/// Window starts and their common size along an axis of `len` px, overlapping by at least
/// `overlap`: windows of exactly `max` px when `fixed` (a model's fixed input; past the
/// image they are padded), else of at most `max` px, as equal as they can be. Every start is a
/// multiple of `align` (the model's stride), so that each window samples the image in the same
/// phase and a flower scores the same whichever window sees it.
fn windows(
    len: usize,
    max: usize,
    overlap: usize,
    align: usize,
    fixed: bool,
) -> (Vec<usize>, usize) {
    let align = align.max(1);
    let up = |v: usize| v.div_ceil(align) * align;
    let down = |v: usize| v / align * align;
    if len <= max {
        return (vec![0], if fixed { max } else { up(len) });
    }
    let size = if fixed {
        max
    } else {
        let n = (len - overlap).div_ceil(max - overlap);
        up((len + (n - 1) * overlap).div_ceil(n)).min(down(max))
    };
    let step = down(size - overlap).max(align);
    let mut v = vec![0];
    while v[v.len() - 1] + size < len {
        let next = v[v.len() - 1] + step;
        v.push(next.min(down(len.saturating_sub(size).max(1)).max(v[v.len() - 1] + align)));
        if v.len() > len {
            break;
        }
    }
    v.dedup();
    (v, size)
}

impl Detector for ModelDetector {
    fn detect(&mut self, tile: &Tile<'_>, out: &mut Vec<Detection>) -> Result<(), VisionError> {
        let [lo, hi] = self.settings.gsd_range;
        if !(tile.gsd.is_finite() && tile.gsd >= lo && tile.gsd <= hi) {
            return Err(invalid(
                "ground sampling distance",
                format!(
                    "{} m/px is outside {lo}–{hi} m/px, the range model {} was trained for (its settings' gsd_range)",
                    tile.gsd, self.name
                ),
            ));
        }
        let (w, h) = (tile.image.width, tile.image.height);
        if w == 0 || h == 0 {
            return Ok(());
        }
        let overlap = 2 * self.settings.context_px + 8;
        let a = self.settings.stride;
        let ((xs, ws), (ys, hs)) = match self.settings.input_size {
            Some([ih, iw]) => (
                windows(w, iw, overlap, a, true),
                windows(h, ih, overlap, a, true),
            ),
            None => {
                let m = self.settings.max_window;
                (
                    windows(w, m, overlap, a, false),
                    windows(h, m, overlap, a, false),
                )
            }
        };
        let mut all = std::mem::take(&mut self.found);
        all.clear();
        for (ky, &y0) in ys.iter().enumerate() {
            for (kx, &x0) in xs.iter().enumerate() {
                self.found.clear();
                self.run_window(tile, x0, y0, hs, ws)?;
                // Each window's core as tiled runs own them, with a margin of a few px: a
                // flower on a core's edge is kept by both windows, then merged.
                let (xl, xh) = crate::tiled::core(&xs, kx, ws, w, 4.0);
                let (yl, yh) = crate::tiled::core(&ys, ky, hs, h, 4.0);
                all.extend(self.found.iter().filter(|d| {
                    d.x >= xl
                        && d.x < xh
                        && d.y >= yl
                        && d.y < yh
                        && d.x >= 0.0
                        && d.y >= 0.0
                        && d.x <= w as f64
                        && d.y <= h as f64
                }));
            }
        }
        suppress(&mut all, self.settings.nms_distance);
        out.extend_from_slice(&all);
        self.found = all;
        Ok(())
    }

    fn context(&self) -> f64 {
        // The model works in pixels: its reach in metres is largest at the coarsest GSD.
        self.settings.context_px as f64 * self.settings.gsd_range[1]
    }

    fn gsd_range(&self) -> [f64; 2] {
        self.settings.gsd_range
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn windows_cover_the_axis_and_overlap() {
        for fixed in [false, true] {
            for len in [
                1usize, 50, 255, 256, 639, 640, 641, 1023, 1024, 1025, 1600, 2048, 5000,
            ] {
                let max = if fixed { 640 } else { 1024 };
                let (starts, size) = windows(len, max, 56, 4, fixed);
                assert_eq!(size % 4, 0);
                assert!(size <= max && (!fixed || size == max));
                assert_eq!(starts[0], 0);
                assert!(starts.iter().all(|s| s % 4 == 0), "{len}: {starts:?}");
                assert!(
                    starts.last().unwrap() + size >= len,
                    "{len}: {starts:?} {size}"
                );
                for p in starts.windows(2) {
                    assert!(p[0] + size >= p[1] + 56, "{len}: {starts:?} {size}");
                }
            }
        }
    }

    #[test]
    fn suppression_keeps_the_best_of_twins_and_both_of_neighbours() {
        let d = |x: f64, score: f64| Detection {
            x,
            y: 0.0,
            diameter: 10.0,
            score,
        };
        let mut v = vec![d(0.0, 0.5), d(3.0, 0.9), d(20.0, 0.6)];
        suppress(&mut v, 0.5);
        assert_eq!(v, vec![d(3.0, 0.9), d(20.0, 0.6)]);
    }

    #[test]
    fn bad_settings_are_refused_with_the_key() {
        for (s, key) in [
            (
                ModelSettings {
                    score_threshold: 1.5,
                    ..ModelSettings::default()
                },
                "score_threshold",
            ),
            (
                ModelSettings {
                    std: [1.0, 0.0, 1.0],
                    ..ModelSettings::default()
                },
                "normalisation",
            ),
            (
                ModelSettings {
                    input_size: Some([64, 64]),
                    ..ModelSettings::default()
                },
                "context_px",
            ),
            (
                ModelSettings {
                    gsd_range: [0.004, 0.002],
                    ..ModelSettings::default()
                },
                "gsd_range",
            ),
        ] {
            let e = s.validate().unwrap_err().to_string();
            assert!(e.contains(key), "{e}");
        }
    }

    #[test]
    fn garbage_is_not_a_model() {
        let e = ModelDetector::from_bytes(b"not an onnx file", ModelSettings::default(), "junk")
            .unwrap_err()
            .to_string();
        assert!(e.contains("junk"), "{e}");
    }
}
