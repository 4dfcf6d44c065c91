//! The downward camera and its detections: what the simulated world renders and what the
//! onboard side receives (formulation §1.1).
//!
//! A frame ([`CameraFrame`]) holds the camera's position when it was taken and its detections
//! (or its image, [`CameraImage`], for an onboard detector),
//! each an id (unique within a mission, in order of capture) and the measured offset of the
//! object from the camera. The camera is on a gimbal that keeps it looking straight down with
//! its axes aligned with the world's, so its position is its whole pose and an offset is in
//! world axes. What an object really was is known only to the world that rendered it. The settings describe the camera (field of view, rate, recall, precision, noise, focus)
//! and how the onboard map merges detections into candidates.

use nalgebra::{Point3, Vector3};

/// A setting out of range: which, and what is wrong and allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid setting `{setting}`: {message}")]
pub struct SettingError {
    /// The setting.
    pub setting: &'static str,
    /// What is wrong and what is allowed.
    pub message: String,
}

/// One detection of a camera frame, as the onboard side receives it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Detection {
    /// Unique within a mission (0, 1, 2, … in order of capture): the handle by which a judge
    /// can ask the world what was seen, without the onboard side knowing.
    pub id: u64,
    /// Measured offset of the object from the camera (m, in the camera's level, world-aligned
    /// axes: z is negative below the camera).
    pub offset: Vector3<f64>,
}

/// A camera frame: where the camera was and what it saw — detections, or the image itself
/// for the onboard detector to find them in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraFrame<'a> {
    /// The camera's position when the frame was taken (m), as the onboard estimate has it.
    pub camera: Point3<f64>,
    /// The detections (possibly none).
    pub detections: &'a [Detection],
    /// The image, when the camera hands over pixels rather than detections.
    pub image: Option<CameraImage<'a>>,
}

/// A camera image: square, 8-bit RGB, row-major, north (+y) up and east (+x) right (the camera
/// looks straight down, its axes the world's), `side × side × 3` bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraImage<'a> {
    /// Side (px).
    pub side: usize,
    /// The pixels.
    pub pixels: &'a [u8],
}

impl<'a> CameraFrame<'a> {
    /// A frame of `detections` taken at `camera`.
    pub fn of_detections(camera: Point3<f64>, detections: &'a [Detection]) -> Self {
        Self {
            camera,
            detections,
            image: None,
        }
    }
}

impl CameraFrame<'_> {
    /// The world position of a detection of this frame.
    pub fn position(&self, d: &Detection) -> Point3<f64> {
        self.camera + d.offset
    }
}

/// Settings of the detector and the detection map.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorSettings {
    /// Full field of view of the downward camera, square (rad). Default 90°.
    pub fov: f64,
    /// Frames per second. Default 10.
    pub rate_hz: f64,
    /// Probability that a flower in view is detected in a frame. Default 0.965 (formulation §1.1).
    pub recall: f64,
    /// Share of true detections among all detections; sets the clutter. Default 0.92 (formulation §1.1).
    pub precision: f64,
    /// Standard deviation of a detection's position error on each axis at zero range (m): the
    /// floor of [`Self::noise_at`]. Default 0.005.
    pub position_noise: f64,
    /// Growth of that standard deviation with the range from the camera (m per m): an angular
    /// error of the detector, so a flower 6 m below is placed six times less precisely than one
    /// 1 m below. Default 0.01 (σ = 6 cm from the paper row's survey altitude, 1.5 cm from 1 m).
    pub noise_growth: f64,
    /// Recall at the very edge of the frame, as a share of `recall`: detection falls off
    /// linearly from 80% of the half-width outwards (vignetting, objects cut by the frame's
    /// edge). Default 0.5; 1 detects the same everywhere.
    pub edge_recall: f64,
    /// Nothing closer than this below the camera is in focus (m). Default 0.2.
    pub min_range: f64,
    /// Largest horizontal distance at which a detection merges into a candidate (m). Default 0.3.
    pub merge_radius: f64,
    /// Gate of a merge in standard deviations of the detection–candidate difference. Default 4.
    pub merge_sigmas: f64,
    /// Detections needed to confirm a candidate. Default 2.
    pub confirmations: u32,
    /// Share of the detections the camera's views of a candidate predict (from the recall at
    /// each view) that it must have had to be confirmed: a real flower is seen in most frames
    /// that show it, a phantom of scattered far-away detections in few. A confirmed candidate
    /// whose share falls below half of this over at least 10 predicted detections is retracted.
    /// Default 0.5; 0 confirms on `confirmations` alone.
    pub confirm_ratio: f64,
}

impl Default for DetectorSettings {
    fn default() -> Self {
        Self {
            fov: 90f64.to_radians(),
            rate_hz: 10.0,
            recall: 0.965,
            precision: 0.92,
            position_noise: 0.005,
            noise_growth: 0.01,
            edge_recall: 0.5,
            min_range: 0.2,
            merge_radius: 0.3,
            merge_sigmas: 4.0,
            confirmations: 2,
            confirm_ratio: 0.5,
        }
    }
}

impl DetectorSettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SettingError> {
        let bad = |setting: &'static str, message: String| Err(SettingError { setting, message });
        if !(self.fov.is_finite() && self.fov > 0.0 && self.fov < std::f64::consts::PI * 0.99) {
            return bad(
                "detector.fov",
                format!("must be between 0 and 178° (in rad), got {}", self.fov),
            );
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return bad(
                "detector.rate_hz",
                format!("must be in (0, 1000], got {}", self.rate_hz),
            );
        }
        if !(0.0..=1.0).contains(&self.recall) {
            return bad(
                "detector.recall",
                format!("must be a probability in [0, 1], got {}", self.recall),
            );
        }
        if !(self.precision > 0.0 && self.precision <= 1.0) {
            return bad(
                "detector.precision",
                format!("must be in (0, 1], got {}", self.precision),
            );
        }
        if !(0.0..=1.0).contains(&self.edge_recall) {
            return bad(
                "detector.edge_recall",
                format!("must be a share in [0, 1], got {}", self.edge_recall),
            );
        }
        for (setting, v) in [
            ("detector.position_noise", self.position_noise),
            ("detector.noise_growth", self.noise_growth),
            ("detector.min_range", self.min_range),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(setting, format!("must be ≥ 0 and finite, got {v}"));
            }
        }
        if !(self.merge_radius.is_finite() && self.merge_radius > 0.0) {
            return bad(
                "detector.merge_radius",
                format!("must be positive, got {}", self.merge_radius),
            );
        }
        if !(self.merge_sigmas.is_finite() && self.merge_sigmas > 0.0) {
            return bad(
                "detector.merge_sigmas",
                format!("must be positive, got {}", self.merge_sigmas),
            );
        }
        if !(0.0..=1.0).contains(&self.confirm_ratio) {
            return bad(
                "detector.confirm_ratio",
                format!("must be a share in [0, 1], got {}", self.confirm_ratio),
            );
        }
        if self.confirmations == 0 {
            return bad("detector.confirmations", "must be at least 1".into());
        }
        Ok(())
    }

    /// Standard deviation of a detection's position error on each axis at `range` metres from
    /// the camera (m): `position_noise + noise_growth · range`.
    pub fn noise_at(&self, range: f64) -> f64 {
        self.position_noise + self.noise_growth * range.abs()
    }

    /// Probability that an object in view is detected in one frame, at `edge` = max(|dx|, |dy|)
    /// over the footprint's half side (0 under the camera, 1 at the frame's edge).
    pub fn recall_at(&self, edge: f64) -> f64 {
        let fall = ((edge - 0.8) / 0.2).clamp(0.0, 1.0);
        self.recall * (1.0 - fall * (1.0 - self.edge_recall))
    }

    /// Where an object at `object` lies in the frame of a camera at `camera`: max(|dx|, |dy|)
    /// over the footprint's half side at the object's depth (0 under the camera, 1 at the
    /// edge), or `None` when it is out of view or closer than `min_range` below the camera.
    pub fn in_view(&self, camera: &Point3<f64>, object: &Point3<f64>) -> Option<f64> {
        let h = camera.z - object.z;
        if h < self.min_range {
            return None;
        }
        let half = h * (0.5 * self.fov).tan();
        let edge = (camera.x - object.x).abs().max((camera.y - object.y).abs());
        if edge > half {
            return None;
        }
        Some(if half > 0.0 { edge / half } else { 0.0 })
    }

    /// Half the side of the footprint at `height` above the ground plane of the objects (m).
    pub fn half_footprint(&self, height: f64) -> f64 {
        height.max(0.0) * (0.5 * self.fov).tan()
    }

    /// The height above the objects at which the footprint is `width` wide (m).
    pub fn height_for_width(&self, width: f64) -> f64 {
        0.5 * width / (0.5 * self.fov).tan()
    }
}
