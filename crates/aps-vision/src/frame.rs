//! Flowers in a downward camera's frame, as offsets from the camera ([`FrameDetector`]).
//!
//! The camera looks straight down, gimballed level with its axes the world's (east right,
//! north up), with a square field of view `fov`; from `height` above the flowers' plane a
//! frame of `side` pixels covers 2·height·tan(fov/2) metres, so its ground sampling distance is
//! that over `side`. A frame finer than the detector's target GSD (taken from low down) is
//! binned to it first — averaging k × k blocks — so that the detector sees flowers at the
//! scale it is made for, and a low frame costs a fraction of a high one. The binning also
//! brings a frame into the detector's own range of GSDs ([`Detector::gsd_range`]: a learned
//! model's training range); a frame too coarse for it (from too high up) is skipped — nothing
//! found, counted in [`FrameDetector::skipped`] — rather than refused.

use crate::{Detection, Detector, RgbView, Tile, VisionError};

/// A flower found in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameFlower {
    /// Offset east of the camera (m).
    pub east: f64,
    /// Offset north of the camera (m).
    pub north: f64,
    /// Diameter (m).
    pub diameter: f64,
    /// The detector's confidence in [0, 1].
    pub score: f64,
}

/// A detector over camera frames (see the module docs), reusing its buffers from frame to
/// frame.
pub struct FrameDetector {
    detector: Box<dyn Detector + Send>,
    target_gsd: f64,
    binned: Vec<u8>,
    sums: Vec<u32>,
    found: Vec<Detection>,
    skipped: u64,
}

impl std::fmt::Debug for FrameDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameDetector")
            .field("target_gsd", &self.target_gsd)
            .finish_non_exhaustive()
    }
}

impl FrameDetector {
    /// `detector` over frames binned to no finer than `target_gsd` (m per pixel).
    pub fn new(detector: Box<dyn Detector + Send>, target_gsd: f64) -> Result<Self, VisionError> {
        if !(target_gsd.is_finite() && target_gsd > 0.0) {
            return Err(VisionError::Invalid {
                what: "target_gsd",
                message: format!("must be a positive m per pixel, got {target_gsd}"),
            });
        }
        Ok(Self {
            detector,
            target_gsd,
            binned: Vec::new(),
            sums: Vec::new(),
            found: Vec::new(),
            skipped: 0,
        })
    }

    /// The ground sampling distance of a `side` px frame taken from `height` above the
    /// flowers' plane with the full field of view `fov` (rad).
    pub fn gsd(side: usize, height: f64, fov: f64) -> f64 {
        2.0 * height * (0.5 * fov).tan() / side as f64
    }

    /// Frames too coarse for the detector, skipped with nothing found (see the module docs).
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Appends the flowers in the square `image` taken from `height` (m) above the flowers'
    /// plane with the full field of view `fov` (rad) to `out`, as offsets from the camera.
    pub fn detect(
        &mut self,
        image: &RgbView<'_>,
        height: f64,
        fov: f64,
        out: &mut Vec<FrameFlower>,
    ) -> Result<(), VisionError> {
        if image.width != image.height {
            return Err(VisionError::Invalid {
                what: "frame",
                message: format!(
                    "a camera frame must be square, got {} × {} px",
                    image.width, image.height
                ),
            });
        }
        if !(height.is_finite() && height > 0.0 && fov.is_finite() && fov > 0.0 && fov < 3.1) {
            return Err(VisionError::Invalid {
                what: "frame geometry",
                message: format!(
                    "the height above the flowers must be positive and the field of view in (0, π) rad, got {height} m and {fov} rad"
                ),
            });
        }
        let side = image.width;
        let gsd = Self::gsd(side, height, fov);
        let [finest, coarsest] = self.detector.gsd_range();
        let mut k = ((self.target_gsd / gsd).floor() as usize).clamp(1, side.max(1));
        if gsd * (k as f64) < finest {
            // Finer than the detector works at: binned into its range.
            k = ((finest / gsd).ceil() as usize).clamp(1, side.max(1));
        }
        if gsd * (k as f64) > coarsest {
            self.skipped += 1;
            return Ok(());
        }
        let (view, tile_gsd) = if k >= 2 {
            let n = side / k;
            bin(image, k, n, &mut self.sums, &mut self.binned);
            (RgbView::new(n, n, &self.binned)?, gsd * k as f64)
        } else {
            (*image, gsd)
        };
        self.found.clear();
        self.detector.detect(
            &Tile {
                image: view,
                gsd: tile_gsd,
            },
            &mut self.found,
        )?;
        let half = 0.5 * side as f64;
        let scale = k as f64;
        out.extend(self.found.iter().map(|d| FrameFlower {
            east: (d.x * scale - half) * gsd,
            north: (half - d.y * scale) * gsd,
            diameter: d.diameter * tile_gsd,
            score: d.score,
        }));
        Ok(())
    }
}

/// The top-left `n·k × n·k` pixels of `image` averaged in `k × k` blocks into `out` (`n × n`);
/// `acc` is scratch.
fn bin(image: &RgbView<'_>, k: usize, n: usize, acc: &mut Vec<u32>, out: &mut Vec<u8>) {
    out.clear();
    out.resize(3 * n * n, 0);
    acc.clear();
    acc.resize(3 * n, 0);
    let area = (k * k) as u32;
    for row in 0..n {
        acc.iter_mut().for_each(|a| *a = 0);
        for dy in 0..k {
            let line = &image.data[3 * (row * k + dy) * image.width..][..3 * n * k];
            for (col, block) in line.chunks_exact(3 * k).enumerate() {
                for px in block.chunks_exact(3) {
                    for ch in 0..3 {
                        acc[3 * col + ch] += u32::from(px[ch]);
                    }
                }
            }
        }
        for (o, a) in out[3 * row * n..3 * (row + 1) * n]
            .iter_mut()
            .zip(acc.iter())
        {
            *o = ((a + area / 2) / area) as u8;
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// A detector that reports the brightest pixel of a tile, and the GSD it was given.
    struct Brightest(std::sync::Arc<std::sync::Mutex<Vec<f64>>>);

    impl Detector for Brightest {
        fn detect(&mut self, tile: &Tile<'_>, out: &mut Vec<Detection>) -> Result<(), VisionError> {
            self.0.lock().unwrap().push(tile.gsd);
            let img = &tile.image;
            let (mut best, mut at) = (0u32, (0, 0));
            for y in 0..img.height {
                for x in 0..img.width {
                    let p = img.pixel(x, y);
                    let v = p.iter().map(|&c| u32::from(c)).sum();
                    if v > best {
                        (best, at) = (v, (x, y));
                    }
                }
            }
            out.push(Detection {
                x: at.0 as f64 + 0.5,
                y: at.1 as f64 + 0.5,
                diameter: 1.0,
                score: 1.0,
            });
            Ok(())
        }
        fn context(&self) -> f64 {
            0.0
        }
    }

    #[test]
    fn offsets_are_east_and_north_of_the_camera_and_fine_frames_are_binned() {
        // 400 px from 1 m with 90°: 5 mm/px, the centre at 200 px. A bright 4 × 4 block at
        // columns 300..304, rows 100..104. Unbinned, the test detector reports its first
        // pixel's centre (300.5, 100.5): 100.5 px east (0.5025 m), 99.5 px north (0.4975 m);
        // binned by 4 (target 20 mm/px), the block is one pixel whose centre is (302, 102) in
        // the frame: 0.51 m east, 0.49 m north.
        let side = 400;
        let mut px = vec![0u8; 3 * side * side];
        for y in 100..104 {
            for x in 300..304 {
                px[3 * (y * side + x)..][..3].copy_from_slice(&[255, 255, 255]);
            }
        }
        let img = RgbView::new(side, side, &px).unwrap();
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let fov = std::f64::consts::FRAC_PI_2;
        for (target, want_gsd, east, north) in
            [(0.005, 0.005, 0.5025, 0.4975), (0.02, 0.02, 0.51, 0.49)]
        {
            let mut d = FrameDetector::new(Box::new(Brightest(seen.clone())), target).unwrap();
            let mut out = Vec::new();
            d.detect(&img, 1.0, fov, &mut out).unwrap();
            let f = out[0];
            assert!(
                (f.east - east).abs() < 1e-9 && (f.north - north).abs() < 1e-9,
                "{f:?}"
            );
            let g = *seen.lock().unwrap().last().unwrap();
            assert!(
                (g - want_gsd).abs() < 1e-12,
                "tile GSD {g}, want {want_gsd}"
            );
        }
        let mut d = FrameDetector::new(Box::new(Brightest(seen)), 0.005).unwrap();
        let wide = RgbView::new(4, 2, &[0; 24]).unwrap();
        assert!(d.detect(&wide, 1.0, fov, &mut Vec::new()).is_err());
        assert!(d.detect(&img, 0.0, fov, &mut Vec::new()).is_err());
        assert!(d.detect(&img, 1.0, f64::NAN, &mut Vec::new()).is_err());
        assert!(FrameDetector::new(Box::new(Brightest(Default::default())), 0.0).is_err());
    }

    /// [`Brightest`] that works at 1.8–5.5 mm/px only (flowernet's training range).
    struct Ranged(Brightest);

    impl Detector for Ranged {
        fn detect(&mut self, tile: &Tile<'_>, out: &mut Vec<Detection>) -> Result<(), VisionError> {
            assert!(
                (0.0018..=0.0055).contains(&tile.gsd),
                "tile at {} m/px",
                tile.gsd
            );
            self.0.detect(tile, out)
        }
        fn context(&self) -> f64 {
            0.0
        }
        fn gsd_range(&self) -> [f64; 2] {
            [0.0018, 0.0055]
        }
    }

    #[test]
    fn frames_are_binned_into_the_detectors_range_and_too_coarse_ones_skipped() {
        // 1000 px with 90°: from 0.8 m 1.6 mm/px, which the target of 2.5 mm/px leaves
        // unbinned (k = 1) but the detector's range needs binned 2 × 2 (3.2 mm/px); from 0.95 m
        // 1.9 mm/px, in range as it is; from 3 m 6 mm/px, too coarse: skipped.
        let side = 1000;
        let px = vec![90u8; 3 * side * side];
        let img = RgbView::new(side, side, &px).unwrap();
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let fov = std::f64::consts::FRAC_PI_2;
        let mut d = FrameDetector::new(Box::new(Ranged(Brightest(seen.clone()))), 0.0025).unwrap();
        for (height, want) in [(0.8, Some(0.0032)), (0.95, Some(0.0019)), (3.0, None)] {
            let mut out = Vec::new();
            let before = seen.lock().unwrap().len();
            d.detect(&img, height, fov, &mut out).unwrap();
            let got = seen.lock().unwrap()[before..].first().copied();
            match want {
                Some(g) => {
                    let got = got.unwrap();
                    assert!(
                        (got - g).abs() < 1e-12,
                        "{height} m: tile at {got}, want {g}"
                    );
                    assert_eq!(out.len(), 1);
                }
                None => assert!(got.is_none() && out.is_empty(), "{height} m: {got:?}"),
            }
        }
        assert_eq!(d.skipped(), 1);
    }
}
