//! A whole image through a detector tile by tile, in bounded memory: the image is read one
//! band of rows at a time (from any source: an [`crate::ortho_io::OrthoReader`] decodes only
//! the strips or tiles a band crosses), each band is cut into overlapping tiles, and each
//! tile's detections are kept where the tile *owns* them — in its core, the tile less half the
//! overlap on every side it shares with a neighbour, widened by a small margin so that a flower
//! on a core's edge is never dropped by both tiles. A flower that two tiles both report (in
//! the margins) is merged: the detection of higher score is kept.
//!
//! The overlap must exceed a flower and the pixels the detector looks at around it
//! ([`Detector::context`]): then every flower lies whole inside the tile that owns it, and a
//! tiled run finds what a run over the whole image finds.

use crate::{Detection, Detector, RgbView, Tile, VisionError};

/// How an image is cut into tiles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TileSettings {
    /// Side of a tile (px). Default 2048.
    pub size: usize,
    /// Overlap of neighbouring tiles (px; `None`: from the detector's context and the GSD).
    pub overlap: Option<usize>,
}

impl Default for TileSettings {
    fn default() -> Self {
        Self {
            size: 2048,
            overlap: None,
        }
    }
}

/// A failure of a tiled run: reading the image, or the detector.
#[derive(Debug, thiserror::Error)]
pub enum TiledError<E: std::error::Error + 'static> {
    /// The image could not be read.
    #[error(transparent)]
    Read(E),
    /// The detector failed, or a setting is out of range.
    #[error(transparent)]
    Detect(#[from] VisionError),
}

/// What a tiled run did, for progress reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Tiles done.
    pub tiles: usize,
    /// Tiles in all.
    pub total: usize,
    /// Flowers kept so far (before the final merge).
    pub found: usize,
}

/// The starts of windows of `size` along `len` with neighbours overlapping by `overlap`: the
/// last window ends at `len`.
fn starts(len: usize, size: usize, overlap: usize) -> Vec<usize> {
    if len <= size {
        return vec![0];
    }
    let step = size - overlap;
    let mut v: Vec<usize> = (0..)
        .map(|k| k * step)
        .take_while(|&s| s + size < len)
        .collect();
    v.push(len - size);
    v.dedup();
    v
}

/// The owned interval `[lo, hi)` of window `k` of `starts` (each of `size`), widened by
/// `margin` where it meets a neighbour.
pub(crate) fn core(starts: &[usize], k: usize, size: usize, len: usize, margin: f64) -> (f64, f64) {
    let lo = if k == 0 {
        f64::NEG_INFINITY
    } else {
        // Midway through the overlap with the previous window.
        0.5 * ((starts[k - 1] + size) as f64 + starts[k] as f64) - margin
    };
    let hi = if k + 1 == starts.len() {
        f64::INFINITY
    } else {
        0.5 * ((starts[k] + size).min(len) as f64 + starts[k + 1] as f64) + margin
    };
    (lo, hi)
}

/// Runs `detector` over a `width × height` image at `gsd` (m/px) read band by band through
/// `read_rows(y0, rows, out)` (RGB, `width × rows × 3` bytes), tile by tile as `settings` say;
/// returns the detections in the whole image's pixels. `progress` is told after every tile.
/// Memory: one band (`width × size × 3` bytes), one tile and the detections.
pub fn detect_tiled<E: std::error::Error + 'static>(
    width: usize,
    height: usize,
    gsd: f64,
    detector: &mut dyn Detector,
    settings: &TileSettings,
    mut read_rows: impl FnMut(usize, usize, &mut Vec<u8>) -> Result<(), E>,
    mut progress: impl FnMut(Progress),
) -> Result<Vec<Detection>, TiledError<E>> {
    if !(gsd.is_finite() && gsd > 0.0) {
        return Err(VisionError::Invalid {
            what: "ground sampling distance",
            message: format!("must be a positive number of metres per pixel, got {gsd}"),
        }
        .into());
    }
    // A flower's reach (the pixels a detection depends on), both sides, and a margin.
    let reach = (detector.context() / gsd).ceil().max(1.0) as usize;
    let overlap = settings.overlap.unwrap_or(4 * reach + 8);
    if settings.size < 64 || overlap >= settings.size / 2 {
        return Err(VisionError::Invalid {
            what: "tiling",
            message: format!(
                "tiles of {} px with an overlap of {overlap} px: need at least 64 px and an overlap under half a tile (at {gsd} m/px, this detector needs {} px of overlap)",
                settings.size,
                4 * reach + 8
            ),
        }
        .into());
    }
    let size = settings.size;
    let margin = (reach as f64 * 0.5).max(2.0);
    let xs = starts(width, size, overlap);
    let ys = starts(height, size, overlap);
    let total = xs.len() * ys.len();
    let (mut band, mut tile) = (Vec::new(), Vec::new());
    let mut kept: Vec<(Detection, usize)> = Vec::new();
    let mut found = Vec::new();
    let mut done = 0;
    for (j, &y0) in ys.iter().enumerate() {
        let rows = size.min(height - y0);
        read_rows(y0, rows, &mut band).map_err(TiledError::Read)?;
        if band.len() != width * rows * 3 {
            return Err(VisionError::Buffer {
                width,
                height: rows,
                len: band.len(),
            }
            .into());
        }
        let (ylo, yhi) = core(&ys, j, size, height, margin);
        for (i, &x0) in xs.iter().enumerate() {
            let cols = size.min(width - x0);
            tile.clear();
            for y in 0..rows {
                tile.extend_from_slice(&band[(y * width + x0) * 3..][..cols * 3]);
            }
            found.clear();
            detector.detect(
                &Tile {
                    image: RgbView::new(cols, rows, &tile)?,
                    gsd,
                },
                &mut found,
            )?;
            let (xlo, xhi) = core(&xs, i, size, width, margin);
            kept.extend(found.iter().filter_map(|d| {
                let (x, y) = (d.x + x0 as f64, d.y + y0 as f64);
                (x >= xlo && x < xhi && y >= ylo && y < yhi)
                    .then_some((Detection { x, y, ..*d }, done))
            }));
            done += 1;
            progress(Progress {
                tiles: done,
                total,
                found: kept.len(),
            });
        }
    }
    Ok(merge(kept))
}

/// Merges the detections of neighbouring tiles: of two from *different* tiles whose centres
/// are closer than a quarter of the smaller diameter (at least 1 px) — the same flower, seen
/// in both tiles' margins — the one of higher score is kept. Two flowers of one tile are never
/// merged (the detector told them apart: touching flowers stay two). The order is by row, then
/// column. `d` holds each detection with the index of its tile.
pub fn merge(mut d: Vec<(Detection, usize)>) -> Vec<Detection> {
    // Highest score first: each kept detection suppresses its lower-scored twins.
    d.sort_by(|(a, _), (b, _)| {
        b.score
            .total_cmp(&a.score)
            .then(a.y.total_cmp(&b.y))
            .then(a.x.total_cmp(&b.x))
    });
    let radius = |a: &Detection, b: &Detection| (0.25 * a.diameter.min(b.diameter)).max(1.0);
    // A grid of cells as large as the largest radius: twins are in neighbouring cells.
    let cell = d.iter().map(|(x, _)| radius(x, x)).fold(1.0f64, f64::max);
    let mut grid: std::collections::HashMap<(i64, i64), Vec<usize>> =
        std::collections::HashMap::new();
    let mut out: Vec<(Detection, usize)> = Vec::with_capacity(d.len());
    for (det, tile) in d {
        let (cx, cy) = ((det.x / cell).floor() as i64, (det.y / cell).floor() as i64);
        let twin = (-1..=1).any(|dy| {
            (-1..=1).any(|dx| {
                grid.get(&(cx + dx, cy + dy)).is_some_and(|v| {
                    v.iter().any(|&k| {
                        let (o, t) = &out[k];
                        *t != tile && (o.x - det.x).hypot(o.y - det.y) < radius(o, &det)
                    })
                })
            })
        });
        if !twin {
            grid.entry((cx, cy)).or_default().push(out.len());
            out.push((det, tile));
        }
    }
    let mut out: Vec<Detection> = out.into_iter().map(|(d, _)| d).collect();
    out.sort_by(|a, b| a.y.total_cmp(&b.y).then(a.x.total_cmp(&b.x)));
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn windows_cover_the_image_and_cores_partition_it() {
        for (len, size, overlap) in [(100, 100, 10), (101, 100, 10), (1000, 256, 40), (5, 64, 8)] {
            let s = starts(len, size, overlap);
            assert_eq!(s[0], 0);
            assert!(s.last().unwrap() + size >= len);
            for w in s.windows(2) {
                assert!(w[1] > w[0] && w[0] + size >= w[1] + overlap, "{s:?}");
            }
            // Without a margin the cores tile the line: every position owned exactly once.
            for p in 0..len {
                let x = p as f64 + 0.5;
                let owners = (0..s.len())
                    .filter(|&k| {
                        let (lo, hi) = core(&s, k, size, len, 0.0);
                        x >= lo && x < hi
                    })
                    .count();
                assert_eq!(owners, 1, "{len} {size} {overlap} at {p}: {s:?}");
            }
        }
    }

    #[test]
    fn merge_keeps_the_best_of_neighbours_only() {
        let d = |x, y, score| Detection {
            x,
            y,
            diameter: 8.0,
            score,
        };
        // A twin from another tile merges (the better kept); a neighbour of the same tile,
        // as close, stays; one farther than a quarter of a diameter stays.
        let out = merge(vec![
            (d(10.0, 10.0, 0.5), 0),
            (d(11.0, 10.5, 0.9), 1),
            (d(12.0, 11.0, 0.3), 1),
            (d(30.0, 10.0, 0.4), 0),
            (d(33.0, 10.0, 0.6), 1),
        ]);
        assert_eq!(
            out,
            vec![
                d(30.0, 10.0, 0.4),
                d(33.0, 10.0, 0.6),
                d(11.0, 10.5, 0.9),
                d(12.0, 11.0, 0.3)
            ]
        );
    }
}
