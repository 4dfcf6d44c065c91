//! The classical detector: colour and shape, no model file.
//!
//! A strawberry flower seen from above is a yellow disc (the receptacle and stamens, 5–12 mm
//! across) inside a ring of white or pale pink petals (the flower 20–35 mm across). The
//! detector (1) marks the yellow pixels (hue 36–72°, saturated, not dark), (2) groups them into
//! 4-connected blobs, (3) keeps the blobs whose size, at the tile's GSD, is a flower centre's and
//! whose shape is compact (not a stalk of straw or the edge of a dead leaf), and (4) keeps those
//! with pale, unsaturated petals around them on enough of a ring (a leaf may hide part of it).
//! White mulch, debris, highlights and unripe white fruit have no yellow centre; dead leaves and
//! straw are yellowish but larger, elongated or dull. Every scale comes from the GSD, so one
//! setting serves 2.5 mm/px (2 m) and 4 mm/px (3 m) images. Sub-pixel centres are the blobs'
//! centroids.

use crate::{Detection, Detector, Tile, VisionError};

/// Settings of [`ClassicalDetector`]. [`Default`] is tuned for strawberry flowers.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClassicalSettings {
    /// Smallest flower centre (diameter, m). Default 0.004.
    pub min_centre: f64,
    /// Largest flower centre (diameter, m). Default 0.016.
    pub max_centre: f64,
    /// Hue range of the centre (degrees). Default 36–72.
    pub hue: (f64, f64),
    /// Least saturation of a centre pixel. Default 0.38.
    pub min_saturation: f64,
    /// Least value (brightness) of a centre pixel. Default 0.35.
    pub min_value: f64,
    /// Most saturation of a petal pixel. Default 0.32.
    pub petal_saturation: f64,
    /// Least value of a petal pixel. Default 0.50.
    pub petal_value: f64,
    /// Least share of the ring around the centre that must be petal. Default 0.60.
    pub min_ring: f64,
    /// Least compactness of a centre (its area over its bounding box's; a disc is 0.785).
    /// Default 0.45.
    pub min_compactness: f64,
}

impl Default for ClassicalSettings {
    fn default() -> Self {
        Self {
            min_centre: 0.004,
            max_centre: 0.016,
            hue: (36.0, 72.0),
            min_saturation: 0.38,
            min_value: 0.35,
            petal_saturation: 0.32,
            petal_value: 0.50,
            min_ring: 0.60,
            min_compactness: 0.45,
        }
    }
}

impl ClassicalSettings {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), VisionError> {
        let bad = |what, message: String| Err(VisionError::Invalid { what, message });
        let unit = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        if !(self.min_centre.is_finite()
            && self.min_centre > 0.0
            && self.max_centre > self.min_centre)
        {
            return bad(
                "centre size",
                format!(
                    "need 0 < min_centre < max_centre (m), got {} and {}",
                    self.min_centre, self.max_centre
                ),
            );
        }
        if !(self.hue.0.is_finite() && self.hue.1.is_finite() && self.hue.0 < self.hue.1) {
            return bad("hue range", format!("need low < high, got {:?}", self.hue));
        }
        for (what, v) in [
            ("min_saturation", self.min_saturation),
            ("min_value", self.min_value),
            ("petal_saturation", self.petal_saturation),
            ("petal_value", self.petal_value),
            ("min_ring", self.min_ring),
            ("min_compactness", self.min_compactness),
        ] {
            if !unit(v) {
                return bad(
                    "classical setting",
                    format!("{what} must be in [0, 1], got {v}"),
                );
            }
        }
        Ok(())
    }
}

/// A blob of yellow pixels.
#[derive(Debug, Clone, Copy, Default)]
struct Blob {
    area: u32,
    sx: f64,
    sy: f64,
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
}

/// The classical detector (see the module docs). Its buffers grow to the largest tile seen and
/// are reused.
#[derive(Debug, Clone)]
pub struct ClassicalDetector {
    s: ClassicalSettings,
    mask: Vec<u8>,
    stack: Vec<u32>,
}

/// Hue (degrees), saturation and value of an RGB pixel.
#[inline]
fn hsv(p: [u8; 3]) -> (f64, f64, f64) {
    let (r, g, b) = (f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let v = max / 255.0;
    if max <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let c = max - min;
    let s = c / max;
    if c <= 0.0 {
        return (0.0, s, v);
    }
    let h = if max == r {
        60.0 * ((g - b) / c)
    } else if max == g {
        60.0 * ((b - r) / c + 2.0)
    } else {
        60.0 * ((r - g) / c + 4.0)
    };
    (if h < 0.0 { h + 360.0 } else { h }, s, v)
}

impl ClassicalDetector {
    /// A detector with `settings` (checked).
    pub fn new(settings: ClassicalSettings) -> Result<Self, VisionError> {
        settings.validate()?;
        Ok(Self {
            s: settings,
            mask: Vec::new(),
            stack: Vec::new(),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &ClassicalSettings {
        &self.s
    }

    fn is_centre(&self, p: [u8; 3]) -> bool {
        let (h, s, v) = hsv(p);
        h >= self.s.hue.0
            && h <= self.s.hue.1
            && s >= self.s.min_saturation
            && v >= self.s.min_value
    }

    fn is_petal(&self, p: [u8; 3]) -> bool {
        let (_, s, v) = hsv(p);
        s <= self.s.petal_saturation && v >= self.s.petal_value
    }
}

impl Detector for ClassicalDetector {
    /// The petals' extent is followed out to six centre radii.
    fn context(&self) -> f64 {
        3.0 * self.s.max_centre
    }

    fn detect(&mut self, tile: &Tile<'_>, out: &mut Vec<Detection>) -> Result<(), VisionError> {
        if !(tile.gsd.is_finite() && tile.gsd > 0.0) {
            return Err(VisionError::Invalid {
                what: "ground sampling distance",
                message: format!(
                    "must be a positive number of metres per pixel, got {}",
                    tile.gsd
                ),
            });
        }
        let img = tile.image;
        let (w, h) = (img.width, img.height);
        if w == 0 || h == 0 {
            return Ok(());
        }
        if u32::try_from(w * h).is_err() {
            return Err(VisionError::Size {
                width: w,
                height: h,
            });
        }
        // 1. Yellow pixels (1), not yet grouped.
        self.mask.clear();
        self.mask.reserve(w * h);
        for i in 0..w * h {
            let p = [img.data[3 * i], img.data[3 * i + 1], img.data[3 * i + 2]];
            let yes = self.is_centre(p);
            self.mask.push(u8::from(yes));
        }
        // Blob sizes from the GSD (areas of discs of the least and largest diameter).
        let px = |m: f64| m / tile.gsd;
        let min_area = (std::f64::consts::FRAC_PI_4 * px(self.s.min_centre).powi(2)).max(2.0);
        let max_area = std::f64::consts::FRAC_PI_4 * px(self.s.max_centre).powi(2);
        // 2. 4-connected blobs by flood fill (mask 1 → 2 once taken).
        for start in 0..w * h {
            if self.mask[start] != 1 {
                continue;
            }
            let mut b = Blob {
                x0: u32::MAX,
                y0: u32::MAX,
                ..Blob::default()
            };
            self.stack.clear();
            self.stack.push(start as u32);
            self.mask[start] = 2;
            while let Some(i) = self.stack.pop() {
                let i = i as usize;
                let (x, y) = (i % w, i / w);
                b.area += 1;
                b.sx += x as f64 + 0.5;
                b.sy += y as f64 + 0.5;
                b.x0 = b.x0.min(x as u32);
                b.y0 = b.y0.min(y as u32);
                b.x1 = b.x1.max(x as u32);
                b.y1 = b.y1.max(y as u32);
                let push = |j: usize, mask: &mut Vec<u8>, stack: &mut Vec<u32>| {
                    if mask[j] == 1 {
                        mask[j] = 2;
                        stack.push(j as u32);
                    }
                };
                if x > 0 {
                    push(i - 1, &mut self.mask, &mut self.stack);
                }
                if x + 1 < w {
                    push(i + 1, &mut self.mask, &mut self.stack);
                }
                if y > 0 {
                    push(i - w, &mut self.mask, &mut self.stack);
                }
                if y + 1 < h {
                    push(i + w, &mut self.mask, &mut self.stack);
                }
            }
            // 3. A centre's size and shape.
            let area = f64::from(b.area);
            if area < min_area || area > max_area {
                continue;
            }
            let (bw, bh) = (f64::from(b.x1 - b.x0 + 1), f64::from(b.y1 - b.y0 + 1));
            let compact = area / (bw * bh);
            if compact < self.s.min_compactness || bw.max(bh) > 2.0 * bw.min(bh) {
                continue;
            }
            // 4. Petals around it: a ring at 1.45–2.05 centre radii, 32 directions.
            let (cx, cy) = (b.sx / area, b.sy / area);
            let rc = (area / std::f64::consts::PI).sqrt();
            let (mut petal, mut seen) = (0u32, 0u32);
            let mut reach = [0.0f64; 32];
            for (k, reach_k) in reach.iter_mut().enumerate() {
                let a = k as f64 * std::f64::consts::TAU / 32.0;
                let (dx, dy) = (a.cos(), a.sin());
                for f in [1.45, 1.75, 2.05] {
                    let (x, y) = (cx + dx * f * rc, cy + dy * f * rc);
                    if x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64 {
                        continue;
                    }
                    seen += 1;
                    if self.is_petal(img.pixel(x as usize, y as usize)) {
                        petal += 1;
                    }
                }
                // How far the petals reach in this direction (for the flower's size).
                let mut r = 1.2 * rc;
                while r < 6.0 * rc {
                    let (x, y) = (cx + dx * r, cy + dy * r);
                    if x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64 {
                        break;
                    }
                    let p = img.pixel(x as usize, y as usize);
                    if !(self.is_petal(p) || self.is_centre(p)) {
                        break;
                    }
                    r += 0.5;
                }
                *reach_k = r;
            }
            if seen == 0 {
                continue;
            }
            let ring = f64::from(petal) / f64::from(seen);
            if ring < self.s.min_ring {
                continue;
            }
            reach.sort_by(f64::total_cmp);
            let diameter = 2.0 * reach[16];
            let score = (0.5 * ring + 0.5 * (compact / std::f64::consts::FRAC_PI_4).min(1.0))
                .clamp(0.0, 1.0);
            out.push(Detection {
                x: cx,
                y: cy,
                diameter,
                score,
            });
        }
        Ok(())
    }
}
