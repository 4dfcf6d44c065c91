//! The simulated flower detector and the map its detections build (formulation §1.1, issue 5).
//!
//! **The scene.** The true flowers plus *clutter*: flower-like objects (other blossoms, glare)
//! that the detector mistakes for flowers every time it sees them, which is how a detector's
//! false positives behave in practice. Their number is chosen so that, on average, the share of
//! false detections is 1 − precision: n_clutter = round(n_flowers · (1 − precision) / precision),
//! placed uniformly in the field at the mean flower height (seeded).
//!
//! **A frame.** A downward camera with a square field of view at the drone's position (the
//! footprint ignores the body's tilt, a gimbal is assumed): an object at height z is in view when
//! the drone is at least `min_range` above it and |dx|, |dy| ≤ (z_drone − z)·tan(fov / 2). Each
//! object in view is detected with probability `recall` (independently per frame), at its true
//! position plus Gaussian noise of standard deviation `position_noise` on each axis.
//!
//! **The map.** [`DetectionMap`] merges detections: one inside a candidate's gate updates that
//! candidate's running mean; otherwise it starts a new candidate. The gate is
//! `merge_sigmas` standard deviations of the difference between a detection and the candidate's
//! mean, σ·√(1 + 1/hits) horizontally, capped at `merge_radius`: a candidate seen once accepts
//! detections up to 0.28 m away, a well-seen one up to 0.2 m (σ = 5 cm, 4σ), so two flowers
//! 0.25 m apart stay two candidates while an outlier (beyond 4σ: 3 in 10 000 detections) rarely
//! starts a duplicate. A candidate is confirmed, and handed to the planner, after
//! `confirmations` detections.

use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use aps_core::flowers::{FieldBounds, Flower};
use aps_core::random::standard_normal;

use crate::SimError;

/// Settings of the detector and the detection map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorSettings {
    /// Full field of view of the downward camera, square (rad). Default 90°.
    pub fov: f64,
    /// Frames per second. Default 10.
    pub rate_hz: f64,
    /// Probability that a flower in view is detected in a frame. Default 0.965 (formulation §1.1).
    pub recall: f64,
    /// Share of true detections among all detections; sets the clutter. Default 0.92 (formulation §1.1).
    pub precision: f64,
    /// Standard deviation of a detection's position error on each axis (m). Default 0.05.
    pub position_noise: f64,
    /// Nothing closer than this below the camera is in focus (m). Default 0.2.
    pub min_range: f64,
    /// Largest horizontal distance at which a detection merges into a candidate (m). Default 0.3.
    pub merge_radius: f64,
    /// Gate of a merge in standard deviations of the detection–candidate difference. Default 4.
    pub merge_sigmas: f64,
    /// Detections needed to confirm a candidate. Default 2.
    pub confirmations: u32,
}

impl Default for DetectorSettings {
    fn default() -> Self {
        Self {
            fov: 90f64.to_radians(),
            rate_hz: 10.0,
            recall: 0.965,
            precision: 0.92,
            position_noise: 0.05,
            min_range: 0.2,
            merge_radius: 0.3,
            merge_sigmas: 4.0,
            confirmations: 2,
        }
    }
}

impl DetectorSettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad =
            |setting: &'static str, message: String| Err(SimError::Setting { setting, message });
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
        for (setting, v) in [
            ("detector.position_noise", self.position_noise),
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
        if self.confirmations == 0 {
            return bad("detector.confirmations", "must be at least 1".into());
        }
        Ok(())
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

/// What an object in the scene is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Source {
    /// A true flower (its id).
    Flower(u32),
    /// Clutter object k.
    Clutter(u32),
}

/// One detection in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Measured position (m).
    pub position: Point3<f64>,
    /// What was seen. The simulation knows; the planner is never told.
    pub source: Source,
}

/// The scene and the camera.
#[derive(Debug, Clone)]
pub struct Detector {
    settings: DetectorSettings,
    objects: Vec<(Point3<f64>, Source)>,
    rng: ChaCha8Rng,
}

impl Detector {
    /// The detector over `flowers` in `bounds`, clutter and noise drawn from `seed`.
    pub fn new(
        settings: DetectorSettings,
        flowers: &[Flower],
        bounds: FieldBounds,
        seed: u64,
    ) -> Result<Self, SimError> {
        settings.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut objects: Vec<(Point3<f64>, Source)> = flowers
            .iter()
            .map(|f| (f.position, Source::Flower(f.id)))
            .collect();
        let n_clutter =
            (flowers.len() as f64 * (1.0 - settings.precision) / settings.precision).round() as u32;
        let z = if flowers.is_empty() {
            aps_core::flowers::DEFAULT_FLOWER_HEIGHT
        } else {
            flowers.iter().map(|f| f.position.z).sum::<f64>() / flowers.len() as f64
        };
        for k in 0..n_clutter {
            use rand::RngExt;
            let x = rng.random_range(bounds.x_min..=bounds.x_max);
            let y = rng.random_range(bounds.y_min..=bounds.y_max);
            objects.push((Point3::new(x, y, z), Source::Clutter(k)));
        }
        Ok(Self {
            settings,
            objects,
            rng,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &DetectorSettings {
        &self.settings
    }

    /// Every object in the scene (flowers first, then clutter).
    pub fn objects(&self) -> &[(Point3<f64>, Source)] {
        &self.objects
    }

    /// Number of clutter objects.
    pub fn clutter(&self) -> usize {
        self.objects
            .iter()
            .filter(|o| matches!(o.1, Source::Clutter(_)))
            .count()
    }

    /// Takes one frame from the camera at `camera`; the detections replace `out`'s contents.
    pub fn frame(&mut self, camera: Point3<f64>, out: &mut Vec<Detection>) {
        use rand::RngExt;
        out.clear();
        let s = self.settings;
        let t = (0.5 * s.fov).tan();
        for (p, source) in &self.objects {
            let h = camera.z - p.z;
            if h < s.min_range {
                continue;
            }
            let half = h * t;
            if (camera.x - p.x).abs() > half || (camera.y - p.y).abs() > half {
                continue;
            }
            if self.rng.random::<f64>() >= s.recall {
                continue;
            }
            let noise = |rng: &mut ChaCha8Rng| s.position_noise * standard_normal(rng);
            let position = Point3::new(
                p.x + noise(&mut self.rng),
                p.y + noise(&mut self.rng),
                p.z + noise(&mut self.rng),
            );
            out.push(Detection {
                position,
                source: *source,
            });
        }
    }
}

/// A merged detection: a flower the drone believes is there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Its id in the planner's map (0, 1, 2, … in order of first detection).
    pub id: u32,
    /// Mean of its detections (m).
    pub position: Point3<f64>,
    /// Detections merged into it.
    pub hits: u32,
    /// What its first detection came from (bookkeeping for the summary only).
    pub source: Source,
    /// Confirmed and handed to the planner.
    pub confirmed: bool,
}

/// The map built from detections.
#[derive(Debug, Clone)]
pub struct DetectionMap {
    merge_radius: f64,
    merge_sigmas: f64,
    noise: f64,
    confirmations: u32,
    candidates: Vec<Candidate>,
}

impl DetectionMap {
    /// An empty map with the detector's merge radius and confirmation count.
    pub fn new(settings: &DetectorSettings) -> Self {
        Self {
            merge_radius: settings.merge_radius,
            merge_sigmas: settings.merge_sigmas,
            noise: settings.position_noise,
            confirmations: settings.confirmations,
            candidates: Vec::new(),
        }
    }

    /// A map that already knows `flowers` (the whole-map mode): each is a confirmed candidate
    /// with the flower's id.
    pub fn known(settings: &DetectorSettings, flowers: &[Flower]) -> Self {
        let mut m = Self::new(settings);
        m.candidates = flowers
            .iter()
            .map(|f| Candidate {
                id: f.id,
                position: f.position,
                hits: m.confirmations,
                source: Source::Flower(f.id),
                confirmed: true,
            })
            .collect();
        m
    }

    /// Merges a frame's detections; pushes the candidates confirmed by it onto `confirmed`.
    pub fn merge(&mut self, detections: &[Detection], confirmed: &mut Vec<Flower>) {
        let (cap, k, sigma) = (self.merge_radius, self.merge_sigmas, self.noise);
        for d in detections {
            let nearest = self
                .candidates
                .iter_mut()
                .filter_map(|c| {
                    let dx = c.position.x - d.position.x;
                    let dy = c.position.y - d.position.y;
                    let d2 = dx * dx + dy * dy;
                    let gate = (k * sigma * (1.0 + 1.0 / c.hits as f64).sqrt()).min(cap);
                    (d2 <= gate * gate).then_some((d2, c))
                })
                .min_by(|a, b| a.0.total_cmp(&b.0));
            match nearest {
                Some((_, c)) => {
                    c.hits += 1;
                    let w = 1.0 / c.hits as f64;
                    c.position += (d.position - c.position) * w;
                    if !c.confirmed && c.hits >= self.confirmations {
                        c.confirmed = true;
                        confirmed.push(Flower {
                            id: c.id,
                            position: c.position,
                        });
                    }
                }
                None => {
                    let id = self.candidates.len() as u32;
                    let confirmed_now = self.confirmations <= 1;
                    self.candidates.push(Candidate {
                        id,
                        position: d.position,
                        hits: 1,
                        source: d.source,
                        confirmed: confirmed_now,
                    });
                    if confirmed_now {
                        confirmed.push(Flower {
                            id,
                            position: d.position,
                        });
                    }
                }
            }
        }
    }

    /// Every candidate, confirmed or not.
    pub fn candidates(&self) -> &[Candidate] {
        &self.candidates
    }

    /// The candidate with planner id `id`.
    pub fn get(&self, id: u32) -> Option<&Candidate> {
        self.candidates.iter().find(|c| c.id == id)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;

    fn flowers(n: u32) -> Vec<Flower> {
        (0..n)
            .map(|i| Flower {
                id: i,
                position: Point3::new(i as f64, 5.0, 0.2),
            })
            .collect()
    }

    #[test]
    fn clutter_count_follows_precision() {
        let d = Detector::new(
            DetectorSettings::default(),
            &flowers(100),
            FieldBounds::new(100.0, 10.0),
            1,
        )
        .unwrap();
        // 100 · 0.08 / 0.92 = 8.7
        assert_eq!(d.clutter(), 9);
    }

    #[test]
    fn footprint_and_recall() {
        let s = DetectorSettings {
            precision: 1.0,
            ..DetectorSettings::default()
        };
        let mut d = Detector::new(s, &flowers(20), FieldBounds::new(20.0, 10.0), 3).unwrap();
        let mut out = Vec::new();
        // 2.5 m above flowers at z = 0.2, 90° fov: |dx| ≤ 2.5 around x = 10 → x = 8..12.
        let mut seen = 0;
        let frames = 2000;
        for _ in 0..frames {
            d.frame(Point3::new(10.0, 5.0, 2.7), &mut out);
            for det in &out {
                let Source::Flower(id) = det.source else {
                    panic!("no clutter expected")
                };
                assert!((8..=12).contains(&id), "flower {id} is out of view");
            }
            seen += out.len();
        }
        let recall = seen as f64 / (5 * frames) as f64;
        assert!((recall - 0.965).abs() < 0.01, "observed recall {recall}");
        // Too low: nothing.
        d.frame(Point3::new(10.0, 5.0, 0.3), &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn merging_averages_and_confirms_once() {
        let s = DetectorSettings::default();
        let mut map = DetectionMap::new(&s);
        let det = |x: f64, y: f64| Detection {
            position: Point3::new(x, y, 0.2),
            source: Source::Flower(7),
        };
        let mut confirmed = Vec::new();
        map.merge(&[det(1.0, 1.0)], &mut confirmed);
        assert!(confirmed.is_empty());
        map.merge(&[det(1.1, 1.0), det(5.0, 5.0)], &mut confirmed);
        assert_eq!(confirmed.len(), 1);
        assert!((confirmed[0].position.x - 1.05).abs() < 1e-12);
        map.merge(&[det(1.2, 1.0)], &mut confirmed);
        assert_eq!(confirmed.len(), 1, "confirmed only once");
        assert_eq!(map.candidates().len(), 2);
        assert!((map.get(0).unwrap().position.x - 1.1).abs() < 1e-12);
    }

    #[test]
    fn two_flowers_25_cm_apart_stay_two_candidates() {
        let s = DetectorSettings {
            precision: 1.0,
            ..DetectorSettings::default()
        };
        let pair = [
            Flower {
                id: 0,
                position: Point3::new(5.0, 5.0, 0.2),
            },
            Flower {
                id: 1,
                position: Point3::new(5.25, 5.0, 0.2),
            },
        ];
        let mut d = Detector::new(s, &pair, FieldBounds::new(10.0, 10.0), 9).unwrap();
        let mut map = DetectionMap::new(&s);
        let (mut frame, mut confirmed) = (Vec::new(), Vec::new());
        for _ in 0..50 {
            d.frame(Point3::new(5.125, 5.0, 3.0), &mut frame);
            map.merge(&frame, &mut confirmed);
        }
        // (An outlier may start a small extra candidate; the two flowers must not merge.)
        let best: Vec<f64> = map
            .candidates()
            .iter()
            .filter(|c| c.hits > 5)
            .map(|c| c.position.x)
            .collect();
        assert_eq!(best.len(), 2, "{:?}", map.candidates());
        assert!(best.iter().any(|x| (x - 5.0).abs() < 0.03));
        assert!(best.iter().any(|x| (x - 5.25).abs() < 0.03));
    }

    #[test]
    fn bad_settings_are_rejected() {
        for s in [
            DetectorSettings {
                recall: 1.5,
                ..DetectorSettings::default()
            },
            DetectorSettings {
                precision: 0.0,
                ..DetectorSettings::default()
            },
            DetectorSettings {
                fov: f64::NAN,
                ..DetectorSettings::default()
            },
            DetectorSettings {
                confirmations: 0,
                ..DetectorSettings::default()
            },
        ] {
            assert!(Detector::new(s, &flowers(3), FieldBounds::new(3.0, 1.0), 0).is_err());
        }
    }
}
