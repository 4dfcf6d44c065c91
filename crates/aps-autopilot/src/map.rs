//! The onboard flower map built from detections (formulation §1.1).
//!
//! **Candidates with a covariance.** The camera places a detection less precisely the further
//! it is ([`DetectorSettings::noise_at`]: about 6 cm from 5.5 m, 1 cm from 0.5 m), and the map
//! knows its camera. A candidate is the inverse-variance weighted mean of its detections, with
//! the standard deviation of that mean, σ_c = max((Σ 1/σᵢ²)^(−1/2), σ_best / 2), per axis: no
//! better than half its most precise detection, because many distant detections average out
//! their noise but not the pull of a neighbouring flower merged into them. A detection of
//! standard deviation σ_d merges into the nearest candidate whose gate it falls in:
//! d ≤ `merge_sigmas`·√(σ_d² + σ_c²) horizontally, and never beyond `merge_radius`; otherwise it
//! starts a new candidate.
//!
//! **Splitting.** Two flowers a few centimetres apart seen from the survey altitude merge into
//! one candidate, as they must at that precision. Seen from close by (a closer look, or the
//! pollination pose), the precise detections outweigh the distant ones a hundredfold: the
//! candidate moves onto the flower seen first, its gate shrinks to a few centimetres, and the
//! other flower's detections fall outside it and start a candidate of their own.
//!
//! **Confirmation.** Every frame also counts, for each candidate in its footprint, the
//! detection it predicts there (the recall at that spot of the frame). A candidate is
//! confirmed, and handed to the planner, after `confirmations` detections that are at least
//! `confirm_ratio` of those predicted: scattered far-away detections that happen to start a
//! candidate are not seen again from close by and never reach it. A confirmed candidate whose
//! share falls below half the ratio, over at least 10 predicted detections, is retracted
//! ([`DetectionMap::take_retracted`]); a retracted candidate stays retracted.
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
    /// Inverse-variance weighted mean of its detections (m).
    pub position: Point3<f64>,
    /// Standard deviation of that mean per axis (m): max(`info`^(−1/2), `best` / 2).
    pub sigma: f64,
    /// Σ 1/σᵢ² over its detections (1/m²; infinite for a flower known up front).
    pub info: f64,
    /// Standard deviation of its most precise detection (m).
    pub best: f64,
    /// Detections merged into it.
    pub hits: u32,
    /// Detections the camera's views of it predicted (the recall summed over the frames that
    /// showed it).
    pub expected: f64,
    /// Retracted after being confirmed, or absorbed into another candidate (see the module
    /// docs).
    pub retracted: bool,
    /// The candidate it was absorbed into: the same flower, placed more precisely.
    pub absorbed_into: Option<u32>,
    /// The detection that started it (`None` for a flower known up front).
    pub first_detection: Option<u64>,
    /// Confirmed and handed to the planner.
    pub confirmed: bool,
}

/// A detection placed in the world, with its standard deviation.
struct Sighting {
    id: u64,
    position: Point3<f64>,
    sigma: f64,
}

/// The map built from detections.
#[derive(Debug, Clone)]
pub struct DetectionMap {
    merge_radius: f64,
    merge_sigmas: f64,
    camera: DetectorSettings,
    confirmations: u32,
    capacity: usize,
    dropped: u64,
    candidates: Vec<Candidate>,
    retracted: Vec<(u32, Option<u32>)>,
    /// Indices of the candidates a frame updated (scratch, reserved).
    touched: Vec<usize>,
}

impl DetectionMap {
    /// An empty map with the camera's merge settings, holding at most `capacity` candidates
    /// (reserved now).
    pub fn new(settings: &DetectorSettings, capacity: usize) -> Self {
        Self {
            merge_radius: settings.merge_radius,
            merge_sigmas: settings.merge_sigmas,
            camera: *settings,
            confirmations: settings.confirmations,
            capacity,
            dropped: 0,
            candidates: Vec::with_capacity(capacity),
            retracted: Vec::with_capacity(64),
            touched: Vec::with_capacity(256),
        }
    }

    /// A map that already knows `flowers` (the whole-map mode): each is a confirmed candidate
    /// with the flower's id. Its capacity is at least their number.
    pub fn known(settings: &DetectorSettings, capacity: usize, flowers: &[Flower]) -> Self {
        let mut m = Self::new(settings, capacity.max(flowers.len()));
        m.candidates.extend(flowers.iter().map(|f| Candidate {
            id: f.id,
            position: f.position,
            sigma: 0.0,
            info: f64::INFINITY,
            best: 0.0,
            hits: m.confirmations,
            expected: 0.0,
            retracted: false,
            absorbed_into: None,
            first_detection: None,
            confirmed: true,
        }));
        m
    }

    /// Merges a frame's detections; pushes the candidates confirmed by it onto `confirmed`.
    pub fn merge(&mut self, frame: &CameraFrame<'_>, confirmed: &mut Vec<Flower>) {
        // The detections this frame predicts for the candidates it shows.
        for c in &mut self.candidates {
            if let Some(edge) = self.camera.in_view(&frame.camera, &c.position) {
                c.expected += self.camera.recall_at(edge);
            }
        }
        let ratio = self.camera.confirm_ratio;
        let (cap, k) = (self.merge_radius, self.merge_sigmas);
        self.touched.clear();
        let full = |n: usize| n >= self.capacity;
        for det in frame.detections {
            let n = self.candidates.len();
            let d = Sighting {
                id: det.id,
                position: frame.position(det),
                // Never zero: a weight must stay finite.
                sigma: self.camera.noise_at(det.offset.norm()).max(1e-4),
            };
            let nearest = self
                .candidates
                .iter_mut()
                .filter(|c| !c.retracted)
                .filter_map(|c| {
                    let dx = c.position.x - d.position.x;
                    let dy = c.position.y - d.position.y;
                    let d2 = dx * dx + dy * dy;
                    let gate = (k * k * (d.sigma * d.sigma + c.sigma * c.sigma)).min(cap * cap);
                    (d2 <= gate).then_some((d2, c))
                })
                .min_by(|a, b| a.0.total_cmp(&b.0));
            match nearest {
                Some((_, c)) => {
                    if self.touched.len() < self.touched.capacity() {
                        self.touched.push(c.id as usize);
                    }
                    c.hits += 1;
                    // Inverse-variance update: weights 1/σ_c² (so far) and 1/σ_d² (this one).
                    let (wc, wd) = (1.0 / (c.sigma * c.sigma), 1.0 / (d.sigma * d.sigma));
                    if c.info.is_finite() {
                        c.position += (d.position - c.position) * (wd / (wc + wd));
                        c.info += wd;
                        c.best = c.best.min(d.sigma);
                        c.sigma = (1.0 / c.info).sqrt().max(0.5 * c.best);
                    }
                    if !c.confirmed
                        && !c.retracted
                        && c.hits >= self.confirmations
                        && f64::from(c.hits) >= ratio * c.expected
                    {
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
                        sigma: d.sigma,
                        info: 1.0 / (d.sigma * d.sigma),
                        best: d.sigma,
                        hits: 1,
                        // This frame showed it: one detection predicted, at most.
                        expected: 1.0,
                        retracted: false,
                        absorbed_into: None,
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
        self.absorb(confirmed);
        // Confirmed candidates no longer seen where the camera keeps predicting them.
        for c in &mut self.candidates {
            if c.confirmed
                && c.first_detection.is_some()
                && c.expected >= 10.0
                && f64::from(c.hits) < 0.5 * ratio * c.expected
            {
                c.confirmed = false;
                c.retracted = true;
                if self.retracted.len() < self.retracted.capacity() {
                    self.retracted.push((c.id, None));
                }
            }
        }
    }

    /// Two candidates of this frame's updates that have come within each other's gates, one
    /// placed at least twice as precisely as the other, are one flower: the less precise is
    /// absorbed into the more precise (which is confirmed if the other was) and retracted,
    /// pointing to it. (Distant detections of a flower can keep a
    /// second, biased candidate alive beside the precise one its close-by detections made.)
    fn absorb(&mut self, confirmed: &mut Vec<Flower>) {
        let (cap, k) = (self.merge_radius, self.merge_sigmas);
        for t in 0..self.touched.len() {
            let a = self.touched[t];
            if a >= self.candidates.len() || self.candidates[a].retracted {
                continue;
            }
            let ca = self.candidates[a];
            let other = self
                .candidates
                .iter()
                .enumerate()
                .filter(|(b, o)| {
                    *b != a
                        && !o.retracted
                        && o.first_detection.is_some()
                        && ca.first_detection.is_some()
                })
                .map(|(b, o)| {
                    let d2 = (o.position.x - ca.position.x).powi(2)
                        + (o.position.y - ca.position.y).powi(2);
                    let gate = (k * k * (o.sigma * o.sigma + ca.sigma * ca.sigma)).min(cap * cap);
                    (b, d2, gate)
                })
                .filter(|&(_, d2, gate)| d2 <= gate)
                .min_by(|x, y| x.1.total_cmp(&y.1));
            let Some((b, _, _)) = other else {
                continue;
            };
            let (keep, lose) = if self.candidates[a].sigma <= self.candidates[b].sigma {
                (a, b)
            } else {
                (b, a)
            };
            // Only a clearly better placed candidate absorbs: two placed alike (both seen only
            // from afar, say) may well be two flowers. A pinned one is never absorbed.
            if self.candidates[keep].sigma > 0.5 * self.candidates[lose].sigma
                || !self.candidates[lose].info.is_finite()
            {
                continue;
            }
            let was_confirmed = self.candidates[lose].confirmed;
            let into = self.candidates[keep].id;
            {
                let l = &mut self.candidates[lose];
                l.retracted = true;
                l.confirmed = false;
                l.absorbed_into = Some(into);
            }
            if self.retracted.len() < self.retracted.capacity() {
                self.retracted.push((self.candidates[lose].id, Some(into)));
            }
            let kept = &mut self.candidates[keep];
            if was_confirmed && !kept.confirmed {
                kept.confirmed = true;
                confirmed.push(Flower {
                    id: kept.id,
                    position: kept.position,
                });
            }
        }
    }

    /// Pins candidate `id` where its flower was pollinated (`at`'s x and y): its position no
    /// longer follows its detections (which still count as its hits), and it is never
    /// absorbed into another; its information becomes infinite, as a flower known up front's
    /// (the checkpoint keeps it so). Close-by detections of a neighbouring flower can then
    /// not pull a visited candidate onto that flower (and leave the neighbour unvisited).
    pub fn pin(&mut self, id: u32, at: Point3<f64>) {
        if let Some(c) = self.candidates.iter_mut().find(|c| c.id == id) {
            c.position.x = at.x;
            c.position.y = at.y;
            c.info = f64::INFINITY;
        }
    }

    /// Rejects candidate `id`: retracted (not reported by [`Self::take_retracted`]: the caller
    /// has taken it off its plan), confirmed no more.
    pub fn reject(&mut self, id: u32) {
        if let Some(c) = self.candidates.iter_mut().find(|c| c.id == id) {
            c.retracted = true;
            c.confirmed = false;
        }
    }

    /// Moves the candidates retracted since the last call into `out`: each id, and the
    /// candidate it was absorbed into, if it was.
    pub fn take_retracted(&mut self, out: &mut Vec<(u32, Option<u32>)>) {
        out.append(&mut self.retracted);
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
        let sound = |c: &Candidate| {
            c.position.iter().all(|v| v.is_finite())
                && c.hits > 0
                && c.sigma.is_finite()
                && c.sigma >= 0.0
                && c.best.is_finite()
                && c.best >= 0.0
                && c.info > 0.0
        };
        if let Some(c) = candidates.iter().find(|c| !sound(c)) {
            return Err(format!(
                "candidate {} has a non-finite position or standard deviation, or no detection",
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
        CameraFrame::of_detections(Point3::new(0.0, 0.0, 3.0), d)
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
        // Nearly equal weights (ranges 3.14 and 3.18 m): close to the plain mean.
        assert!((confirmed[0].position.x - 1.05).abs() < 2e-3);
        let c = map.get(0).unwrap();
        assert!(c.sigma < DetectorSettings::default().noise_at(3.0), "{c:?}");
        map.merge(&frame(&[det(3, 1.2, 1.0)]), &mut confirmed);
        assert_eq!(confirmed.len(), 1, "confirmed only once");
        assert_eq!(map.candidates().len(), 2);
        assert!((map.get(0).unwrap().position.x - 1.1).abs() < 3e-3);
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

    #[test]
    fn close_flowers_merged_from_afar_split_when_seen_from_close_by() {
        let s = DetectorSettings::default();
        let mut map = DetectionMap::new(&s, 16);
        let mut confirmed = Vec::new();
        // From 6 m (σ ≈ 6.5 cm) two flowers 6 cm apart are one candidate.
        let far = |id: u64, x: f64| Detection {
            id,
            offset: Vector3::new(x, 0.0, -6.0),
        };
        let from = |z: f64, d: &[Detection], map: &mut DetectionMap, c: &mut Vec<Flower>| {
            map.merge(&CameraFrame::of_detections(Point3::new(0.0, 0.0, z), d), c);
        };
        for i in 0..10 {
            from(
                6.2,
                &[far(2 * i, 0.0), far(2 * i + 1, 0.06)],
                &mut map,
                &mut confirmed,
            );
        }
        assert_eq!(map.candidates().len(), 1, "{:?}", map.candidates());
        // From 0.5 m (σ ≈ 1 cm) they are two.
        let near = |id: u64, x: f64| Detection {
            id,
            offset: Vector3::new(x, 0.0, -0.3),
        };
        for i in 0..6 {
            from(
                0.5,
                &[near(100 + 2 * i, 0.0), near(101 + 2 * i, 0.06)],
                &mut map,
                &mut confirmed,
            );
        }
        let seen: Vec<&Candidate> = map.candidates().iter().filter(|c| c.hits >= 3).collect();
        assert_eq!(seen.len(), 2, "{:?}", map.candidates());
        for x in [0.0, 0.06] {
            assert!(
                seen.iter()
                    .any(|c| (c.position.x - x).abs() < 0.015 && c.sigma < 0.01),
                "no precise candidate at {x}: {seen:?}"
            );
        }
    }

    #[test]
    fn a_pinned_candidate_stays_where_it_was_pinned_and_is_never_absorbed() {
        let s = DetectorSettings::default();
        let mut map = DetectionMap::new(&s, 16);
        let mut confirmed = Vec::new();
        // A candidate seen from 0.5 m (as every candidate is before it is pinned at its pose),
        // pinned 2 cm beside its estimate.
        // (The camera 0.3 m above the flower at (1, 1, 0.2); `near` places a detection at x.)
        let near = |id: u64, x: f64| Detection {
            id,
            offset: Vector3::new(x - 1.0, 0.0, -0.3),
        };
        let close = |map: &mut DetectionMap, d: &[Detection], c: &mut Vec<Flower>| {
            map.merge(
                &CameraFrame::of_detections(Point3::new(1.0, 1.0, 0.5), d),
                c,
            );
        };
        for i in 0..3 {
            close(&mut map, &[near(i, 1.0)], &mut confirmed);
        }
        let at = Point3::new(1.02, 1.0, 0.2);
        map.pin(0, at);
        let c = *map.get(0).unwrap();
        assert_eq!((c.position.x, c.position.y), (1.02, 1.0));
        assert!(c.info.is_infinite());
        // Precise detections a centimetre off: counted, not followed.
        for i in 0..5 {
            close(&mut map, &[near(10 + i, 1.03)], &mut confirmed);
        }
        let c = *map.get(0).unwrap();
        assert_eq!((c.position.x, c.position.y), (1.02, 1.0), "{c:?}");
        assert_eq!(c.hits, 8);
        // Precise detections 5 cm off start a candidate of their own, which never absorbs
        // the pinned one however precise it is.
        for i in 0..8 {
            close(&mut map, &[near(20 + i, 1.07)], &mut confirmed);
        }
        assert_eq!(map.candidates().len(), 2, "{:?}", map.candidates());
        assert!(!map.get(0).unwrap().retracted);
        let mut out = Vec::new();
        map.take_retracted(&mut out);
        assert!(out.is_empty(), "{out:?}");
        // Rejected: retracted, not confirmed, not reported (the caller took it off its plan).
        map.reject(1);
        let r = map.get(1).unwrap();
        assert!(r.retracted && !r.confirmed);
        map.take_retracted(&mut out);
        assert!(out.is_empty());
        // Rejecting or pinning an unknown id changes nothing.
        map.reject(99);
        map.pin(99, at);
        assert_eq!(map.candidates().len(), 2);
    }
}
