//! A preview of a mapped orthoimage: the image scaled down (box filter) as its bands are read,
//! the detections drawn on it as rings, written as a PNG — to see at a glance what the
//! detector found and where it looked.

use std::path::Path;

use crate::Detection;
use crate::ortho_io::OrthoIoError;

/// A preview being built (see the module docs).
#[derive(Debug, Clone)]
pub struct Preview {
    width: usize,
    height: usize,
    /// Source pixels per preview pixel (each axis).
    factor: usize,
    sums: Vec<u32>,
    counts: Vec<u32>,
}

impl Preview {
    /// A preview of a `width × height` image at most `max_side` px on its longer side.
    pub fn new(width: usize, height: usize, max_side: usize) -> Self {
        let factor = width.max(height).div_ceil(max_side.max(1)).max(1);
        let (pw, ph) = (width.div_ceil(factor), height.div_ceil(factor));
        Self {
            width: pw,
            height: ph,
            factor,
            sums: vec![0; pw * ph * 3],
            counts: vec![0; pw * ph],
        }
    }

    /// Its size (px).
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Adds rows `y0 ..` of the image (`rgb`, full width, 3 bytes a pixel; `width` as given to
    /// [`Self::new`]).
    pub fn add_rows(&mut self, y0: usize, width: usize, rgb: &[u8]) {
        if width == 0 {
            return;
        }
        for (r, row) in rgb.chunks_exact(width * 3).enumerate() {
            let py = (y0 + r) / self.factor;
            if py >= self.height {
                break;
            }
            for (x, p) in row.chunks_exact(3).enumerate() {
                let px = (x / self.factor).min(self.width - 1);
                let i = py * self.width + px;
                self.counts[i] += 1;
                for (sum, v) in self.sums[3 * i..3 * i + 3].iter_mut().zip(p) {
                    *sum += u32::from(*v);
                }
            }
        }
    }

    /// The preview's pixels with `detections` (in the image's pixels) drawn as rings of their
    /// diameter (at least 5 preview px), magenta.
    pub fn render(&self, detections: &[Detection]) -> Vec<u8> {
        let mut out: Vec<u8> = (0..self.width * self.height)
            .flat_map(|i| {
                let n = self.counts[i].max(1);
                [0, 1, 2].map(|c| (self.sums[3 * i + c] / n) as u8)
            })
            .collect();
        let f = self.factor as f64;
        for d in detections {
            let (cx, cy) = (d.x / f, d.y / f);
            let r = (0.5 * d.diameter / f).max(2.5) + 1.0;
            let steps = (r * 8.0).ceil().max(16.0) as usize;
            for k in 0..steps {
                let a = k as f64 * std::f64::consts::TAU / steps as f64;
                for dr in [0.0, 0.7] {
                    let (x, y) = (cx + (r + dr) * a.cos(), cy + (r + dr) * a.sin());
                    if x >= 0.0
                        && y >= 0.0
                        && (x as usize) < self.width
                        && (y as usize) < self.height
                    {
                        let i = 3 * ((y as usize) * self.width + x as usize);
                        out[i..i + 3].copy_from_slice(&[255, 0, 255]);
                    }
                }
            }
        }
        out
    }

    /// Writes [`Self::render`] to `path` as a PNG.
    pub fn write_png(&self, path: &Path, detections: &[Detection]) -> Result<(), OrthoIoError> {
        let rgb = self.render(detections);
        image::save_buffer_with_format(
            path,
            &rgb,
            self.width as u32,
            self.height as u32,
            image::ExtendedColorType::Rgb8,
            image::ImageFormat::Png,
        )
        .map_err(|e| OrthoIoError::Image {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_preview_averages_blocks_and_draws_rings() {
        let (w, h) = (40, 20);
        let mut rgb = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                rgb[3 * (y * w + x)] = if x < 20 { 100 } else { 200 };
            }
        }
        let mut p = Preview::new(w, h, 10);
        assert_eq!(p.size(), (10, 5));
        // In two bands.
        p.add_rows(0, w, &rgb[..7 * w * 3]);
        p.add_rows(7, w, &rgb[7 * w * 3..]);
        let out = p.render(&[]);
        assert_eq!(out[0], 100);
        assert_eq!(out[3 * 9], 200);
        let ringed = p.render(&[Detection {
            x: 20.0,
            y: 10.0,
            diameter: 8.0,
            score: 1.0,
        }]);
        assert!(ringed.chunks_exact(3).any(|c| c == [255, 0, 255]));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.png");
        p.write_png(&path, &[]).unwrap();
        let back = image::open(&path).unwrap().into_rgb8();
        assert_eq!((back.width(), back.height()), (10, 5));
        assert_eq!(back.into_raw(), out);
    }
}
