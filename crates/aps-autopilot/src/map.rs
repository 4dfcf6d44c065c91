//! The onboard flower map built from detections (formulation §1.1).
//!
//! A detection inside a candidate's gate updates that candidate's running mean; otherwise it
//! starts a new candidate. The gate is `merge_sigmas` standard deviations of the difference
//! between a detection and the candidate's mean, σ·√(1 + 1/hits) horizontally, capped at
//! `merge_radius`: a candidate seen once accepts detections up to 0.28 m away, a well-seen one
//! up to 0.2 m (σ = 5 cm, 4σ), so two flowers 0.25 m apart stay two candidates while an outlier
//! (beyond 4σ: 3 in 10 000 detections) rarely starts a duplicate. A candidate is confirmed, and
//! handed to the planner, after `confirmations` detections.
//!
//! The map holds at most a fixed number of candidates, reserved at set-up: a detection that
//! would start one more is dropped and counted ([`DetectionMap::dropped`]), so that memory stays
//! bounded onboard.

use aps_core::camera::{CameraFrame, DetectorSettings};
use aps_core::flowers::Flower;
use nalgebra::Point3;

/// A merged detection: a flower the drone believes is there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Its id in the planner's map (0, 1, 2, … in order of first detection).
    pub id: u32,
    /// Mean of its detections (m).
    pub position: Point3<f64>,
    /// Detections merged into it.
    pub hits: u32,
    /// The detection that started it (`None` for a flower known up front).
    pub first_detection: Option<u64>,
    /// Confirmed and handed to the planner.
    pub confirmed: bool,
}

/// A detection placed in the world.
struct Sighting {
    id: u64,
    position: Point3<f64>,
}

/// The map built from detections.
#[derive(Debug, Clone)]
pub struct DetectionMap {
    merge_radius: f64,
    merge_sigmas: f64,
    noise: f64,
    confirmations: u32,
    capacity: usize,
    dropped: u64,
    candidates: Vec<Candidate>,
}

impl DetectionMap {
    /// An empty map with the camera's merge settings, holding at most `capacity` candidates
    /// (reserved now).
    pub fn new(settings: &DetectorSettings, capacity: usize) -> Self {
        Self {
            merge_radius: settings.merge_radius,
            merge_sigmas: settings.merge_sigmas,
            noise: settings.position_noise,
            confirmations: settings.confirmations,
            capacity,
            dropped: 0,
            candidates: Vec::with_capacity(capacity),
        }
    }

    /// A map that already knows `flowers` (the whole-map mode): each is a confirmed candidate
    /// with the flower's id. Its capacity is at least their number.
    pub fn known(settings: &DetectorSettings, capacity: usize, flowers: &[Flower]) -> Self {
        let mut m = Self::new(settings, capacity.max(flowers.len()));
        m.candidates.extend(flowers.iter().map(|f| Candidate {
            id: f.id,
            position: f.position,
            hits: m.confirmations,
            first_detection: None,
            confirmed: true,
        }));
        m
    }

    /// Merges a frame's detections; pushes the candidates confirmed by it onto `confirmed`.
    pub fn merge(&mut self, frame: &CameraFrame<'_>, confirmed: &mut Vec<Flower>) {
        let (cap, k, sigma) = (self.merge_radius, self.merge_sigmas, self.noise);
        let full = |n: usize| n >= self.capacity;
        for det in frame.detections {
            let n = self.candidates.len();
            let d = Sighting {
                id: det.id,
                position: frame.position(det),
            };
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
                None if full(n) => self.dropped += 1,
                None => {
                    let id = self.candidates.len() as u32;
                    let confirmed_now = self.confirmations <= 1;
                    self.candidates.push(Candidate {
                        id,
                        position: d.position,
                        hits: 1,
                        first_detection: Some(d.id),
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

    /// The confirmed candidates as (id, position), in order of first detection.
    pub fn confirmed(&self) -> impl Iterator<Item = (u32, Point3<f64>)> + '_ {
        self.candidates
            .iter()
            .filter(|c| c.confirmed)
            .map(|c| (c.id, c.position))
    }

    /// The candidate with planner id `id`.
    pub fn get(&self, id: u32) -> Option<&Candidate> {
        self.candidates.iter().find(|c| c.id == id)
    }

    /// Replaces the map's contents with `candidates` and the count of dropped detections (a
    /// restored checkpoint). The candidates must have the ids 0, 1, 2, … in order (as
    /// [`Self::merge`] gives them) unless the map was made with [`Self::known`], and fit the
    /// capacity; returns what is wrong otherwise.
    pub fn restore(&mut self, candidates: &[Candidate], dropped: u64) -> Result<(), String> {
        if candidates.len() > self.capacity {
            return Err(format!(
                "{} candidates, more than the map's capacity {}",
                candidates.len(),
                self.capacity
            ));
        }
        if let Some(c) = candidates
            .iter()
            .find(|c| !c.position.iter().all(|v| v.is_finite()) || c.hits == 0)
        {
            return Err(format!(
                "candidate {} has a non-finite position or no detection",
                c.id
            ));
        }
        let discovered = self.candidates.iter().all(|c| c.first_detection.is_some());
        if discovered
            && let Some((k, c)) = candidates
                .iter()
                .enumerate()
                .find(|(k, c)| c.id as usize != *k)
        {
            return Err(format!(
                "candidate number {k} has id {}; detected candidates are numbered 0, 1, 2, …",
                c.id
            ));
        }
        self.candidates.clear();
        self.candidates.extend_from_slice(candidates);
        self.dropped = dropped;
        Ok(())
    }

    /// Most candidates the map holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Detections dropped because the map was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    use aps_core::camera::Detection;
    use nalgebra::Vector3;

    /// A detection at (x, y, 0.2) seen from a camera 3 m above the origin.
    fn det(id: u64, x: f64, y: f64) -> Detection {
        Detection {
            id,
            offset: Vector3::new(x, y, 0.2 - 3.0),
        }
    }

    fn frame(d: &[Detection]) -> CameraFrame<'_> {
        CameraFrame {
            camera: Point3::new(0.0, 0.0, 3.0),
            detections: d,
        }
    }

    #[test]
    fn merging_averages_and_confirms_once() {
        let s = DetectorSettings::default();
        let mut map = DetectionMap::new(&s, 16);
        let mut confirmed = Vec::new();
        map.merge(&frame(&[det(0, 1.0, 1.0)]), &mut confirmed);
        assert!(confirmed.is_empty());
        map.merge(
            &frame(&[det(1, 1.1, 1.0), det(2, 5.0, 5.0)]),
            &mut confirmed,
        );
        assert_eq!(confirmed.len(), 1);
        assert!((confirmed[0].position.x - 1.05).abs() < 1e-12);
        map.merge(&frame(&[det(3, 1.2, 1.0)]), &mut confirmed);
        assert_eq!(confirmed.len(), 1, "confirmed only once");
        assert_eq!(map.candidates().len(), 2);
        assert!((map.get(0).unwrap().position.x - 1.1).abs() < 1e-12);
        assert_eq!(map.get(0).unwrap().first_detection, Some(0));
        assert_eq!(map.get(1).unwrap().first_detection, Some(2));
    }

    #[test]
    fn a_full_map_drops_new_candidates_and_counts_them() {
        let s = DetectorSettings::default();
        let mut map = DetectionMap::new(&s, 2);
        let mut confirmed = Vec::new();
        let dets: Vec<Detection> = (0..5).map(|i| det(i, i as f64, 0.0)).collect();
        map.merge(&frame(&dets), &mut confirmed);
        assert_eq!(map.candidates().len(), 2);
        assert_eq!(map.dropped(), 3);
        assert_eq!(map.capacity(), 2);
        // Detections of known candidates still merge.
        map.merge(&frame(&[det(9, 0.01, 0.0)]), &mut confirmed);
        assert_eq!(confirmed.len(), 1);
    }
}
