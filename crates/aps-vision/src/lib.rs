//! # aps-vision — flower perception from pixels
//!
//! The paper's first module: an orthoimage (or a camera frame) of the field in, flowers out
//! (formulation §1.2). A [`Detector`] takes an RGB [`Tile`] — 8-bit pixels and the ground
//! sampling distance (GSD, metres per pixel) that sets every physical scale — and returns
//! [`Detection`]s: pixel centre, size and score. [`ClassicalDetector`] finds strawberry
//! flowers by colour and shape: a yellow centre of a flower's size with pale petals around it.
//! [`eval`] matches detections to the truth one to one within a radius and gives precision,
//! recall, F1 and the position error.
//!
//! Onboard-capable: no simulator, log, IPC or Python dependency; a detector is built once and
//! reuses its scratch buffers from tile to tile.

#![warn(missing_docs)]

pub mod classical;
pub mod eval;
pub mod frame;
pub mod model;
pub mod ortho_io;
pub mod preview;
pub mod tiled;

pub use classical::{ClassicalDetector, ClassicalSettings};
pub use frame::{FrameDetector, FrameFlower};
pub use model::{ModelDetector, ModelSettings};

/// A borrowed 8-bit RGB image, row-major, 3 bytes a pixel, no padding between rows.
#[derive(Debug, Clone, Copy)]
pub struct RgbView<'a> {
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// `width × height × 3` bytes.
    pub data: &'a [u8],
}

impl<'a> RgbView<'a> {
    /// A view of `data` as a `width × height` RGB image; the length must match.
    pub fn new(width: usize, height: usize, data: &'a [u8]) -> Result<Self, VisionError> {
        let want = width
            .checked_mul(height)
            .and_then(|n| n.checked_mul(3))
            .ok_or(VisionError::Size { width, height })?;
        if data.len() != want {
            return Err(VisionError::Buffer {
                width,
                height,
                len: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// The pixel at column `x`, row `y` (unchecked beyond the slice's own bounds check).
    #[inline]
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }
}

/// An RGB tile and its ground sampling distance.
#[derive(Debug, Clone, Copy)]
pub struct Tile<'a> {
    /// The pixels.
    pub image: RgbView<'a>,
    /// Ground sampling distance (m per pixel, > 0).
    pub gsd: f64,
}

/// One detected flower.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Detection {
    /// Centre, column (px, sub-pixel; 0.5 is the middle of the first column).
    pub x: f64,
    /// Centre, row (px, sub-pixel).
    pub y: f64,
    /// Diameter of the flower (px).
    pub diameter: f64,
    /// Confidence in [0, 1].
    pub score: f64,
}

/// A flower detector over RGB tiles (see the crate docs).
pub trait Detector {
    /// Appends the flowers found in `tile` to `out` (which it does not clear).
    fn detect(&mut self, tile: &Tile<'_>, out: &mut Vec<Detection>) -> Result<(), VisionError>;

    /// How far from a flower's centre the detector looks (m): tiles of a large image overlap
    /// by more than twice this ([`tiled`]), so that every flower is whole in one of them.
    fn context(&self) -> f64;

    /// The ground sampling distances it works at, `[finest, coarsest]` (m per pixel); a tile
    /// outside is refused. Default: any.
    fn gsd_range(&self) -> [f64; 2] {
        [0.0, f64::INFINITY]
    }
}

/// A detector by name: `classical` ([`ClassicalDetector`]), `model` (the shipped flowernet,
/// [`ModelDetector::flowernet`]) or the path of an ONNX file (with its settings from the
/// `.toml` beside it, [`ModelDetector::from_path`]).
pub fn detector_by_name(spec: &str) -> Result<Box<dyn Detector + Send>, VisionError> {
    match spec {
        "classical" => Ok(Box::new(ClassicalDetector::new(
            ClassicalSettings::default(),
        )?)),
        "model" => Ok(Box::new(ModelDetector::flowernet()?)),
        path if path.ends_with(".onnx") => Ok(Box::new(ModelDetector::from_path(
            std::path::Path::new(path),
        )?)),
        other => Err(VisionError::Invalid {
            what: "detector",
            message: format!(
                "`{other}`: expected `classical`, `model` (the shipped flowernet) or the path of an ONNX model (ending .onnx)"
            ),
        }),
    }
}

/// Errors of the vision crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisionError {
    /// An image too large to address.
    #[error("an image of {width} × {height} px is too large to address")]
    Size {
        /// Width (px).
        width: usize,
        /// Height (px).
        height: usize,
    },
    /// A buffer whose length is not width × height × 3.
    #[error(
        "an RGB buffer of {len} bytes is not a {width} × {height} image (which needs width × height × 3 bytes)"
    )]
    Buffer {
        /// Width (px).
        width: usize,
        /// Height (px).
        height: usize,
        /// Its length (bytes).
        len: usize,
    },
    /// A setting or an input out of range.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// What.
        what: &'static str,
        /// What is wrong.
        message: String,
    },
}
