//! The simulated flower detector: the world's camera over the true scene (formulation §1.1).
//! The onboard map its detections build is [`aps_autopilot::DetectionMap`].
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
//! object in view is detected independently per frame with probability `recall`, falling off
//! towards the frame's edge to `edge_recall · recall` ([`DetectorSettings::recall_at`]), at its
//! true position plus Gaussian noise on each axis whose standard deviation grows with the range
//! from the camera ([`DetectorSettings::noise_at`]: 6 cm from 5.5 m, 0.8 cm from 0.3 m).
//!
//! Each detection gets an id (0, 1, 2, … in order of capture) that is all the onboard side
//! learns besides the position; [`TrueDetection`] keeps what it really was, for the referee.

use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

pub use aps_core::camera::{Detection, DetectorSettings};
use aps_core::flowers::{FieldBounds, Flower};
use aps_core::random::standard_normal;

use crate::SimError;

/// What an object in the scene is.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Source {
    /// A true flower (its id).
    Flower(u32),
    /// Clutter object k.
    Clutter(u32),
}

/// One detection in a frame with what it really was: the world's record. The onboard side gets
/// only [`Self::detection`]; the source is for the judge and the log.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrueDetection {
    /// What the onboard side receives (id and measured offset from the camera).
    pub detection: Detection,
    /// The measured position (m): the true camera position + the offset.
    pub position: Point3<f64>,
    /// What was seen.
    pub source: Source,
}

/// The scene and the camera.
#[derive(Debug, Clone)]
pub struct Detector {
    settings: DetectorSettings,
    objects: Vec<(Point3<f64>, Source)>,
    rng: ChaCha8Rng,
    next_id: u64,
}

impl Detector {
    /// The detector over `flowers` in `bounds`, clutter and noise drawn from `seed`.
    pub fn new(
        settings: DetectorSettings,
        flowers: &[Flower],
        bounds: FieldBounds,
        seed: u64,
    ) -> Result<Self, SimError> {
        settings.validate().map_err(SimError::from)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut objects: Vec<(Point3<f64>, Source)> = flowers
            .iter()
            .map(|f| (f.position, Source::Flower(f.id)))
            .collect();
        let n_clutter =
            (flowers.len() as f64 * (1.0 - settings.precision) / settings.precision).round() as u32;
        let z = aps_core::flowers::mean_height(flowers);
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
            next_id: 0,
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
    pub fn frame(&mut self, camera: Point3<f64>, out: &mut Vec<TrueDetection>) {
        use rand::RngExt;
        out.clear();
        let s = self.settings;
        for (p, source) in &self.objects {
            let Some(edge) = s.in_view(&camera, p) else {
                continue;
            };
            if self.rng.random::<f64>() >= s.recall_at(edge) {
                continue;
            }
            let sigma = s.noise_at((camera - p).norm());
            let noise = |rng: &mut ChaCha8Rng| sigma * standard_normal(rng);
            let position = Point3::new(
                p.x + noise(&mut self.rng),
                p.y + noise(&mut self.rng),
                p.z + noise(&mut self.rng),
            );
            out.push(TrueDetection {
                detection: Detection {
                    id: self.next_id,
                    offset: position - camera,
                },
                position,
                source: *source,
            });
            self.next_id += 1;
        }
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
    fn noise_grows_with_range_and_recall_falls_at_the_frame_edge() {
        let s = DetectorSettings {
            precision: 1.0,
            ..DetectorSettings::default()
        };
        let one = [Flower {
            id: 0,
            position: Point3::new(5.0, 5.0, 0.2),
        }];
        let mut d = Detector::new(s, &one, FieldBounds::new(10.0, 10.0), 4).unwrap();
        let mut out = Vec::new();
        // Standard deviation of x from 1 m and from 6 m above (σ = 0.005 + 0.01·range).
        let mut spread = |z: f64, d: &mut Detector| {
            let xs: Vec<f64> = (0..4000)
                .filter_map(|_| {
                    d.frame(Point3::new(5.0, 5.0, 0.2 + z), &mut out);
                    out.first().map(|t| t.position.x - 5.0)
                })
                .collect();
            (xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64).sqrt()
        };
        let (near, far) = (spread(1.0, &mut d), spread(6.0, &mut d));
        assert!((near - 0.015).abs() < 0.0015, "σ from 1 m: {near}");
        assert!((far - 0.065).abs() < 0.0065, "σ from 6 m: {far}");
        // At 95% of the half-width the recall is 0.965 · (1 − 0.75 · 0.5) ≈ 0.60.
        let half = 2.0; // 2 m above: the footprint's half side is 2 m
        let mut seen = 0;
        for _ in 0..4000 {
            d.frame(Point3::new(5.0 + 0.95 * half, 5.0, 2.2), &mut out);
            seen += out.len();
        }
        let recall = seen as f64 / 4000.0;
        assert!(
            (recall - 0.965 * 0.625).abs() < 0.03,
            "edge recall {recall}"
        );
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
        let mut map = aps_autopilot::DetectionMap::new(&s, 64);
        let (mut frame, mut confirmed) = (Vec::new(), Vec::new());
        for _ in 0..50 {
            d.frame(Point3::new(5.125, 5.0, 3.0), &mut frame);
            let onboard: Vec<Detection> = frame.iter().map(|t| t.detection).collect();
            let frame = aps_core::camera::CameraFrame::of_detections(
                Point3::new(5.125, 5.0, 3.0),
                &onboard,
            );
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
