//! Detections against the truth: one-to-one matching within a radius (the closest pairs
//! first), then precision, recall, F1 and the position error of the matched pairs.

/// How a set of detections compares with the truth.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Scores {
    /// True objects.
    pub truth: usize,
    /// Detections.
    pub detected: usize,
    /// Detections matched to a true object (each at most once).
    pub true_positives: usize,
    /// Matched / detected (1 when nothing was detected).
    pub precision: f64,
    /// Matched / true (1 when there was nothing to find).
    pub recall: f64,
    /// Harmonic mean of precision and recall.
    pub f1: f64,
    /// Root mean square distance of the matched pairs (the positions' unit).
    pub rmse: f64,
    /// Largest distance of a matched pair.
    pub max_error: f64,
}

/// Matches `detections` to `truth` one to one within `radius` (closest pairs first) and scores
/// them. Positions are in any one unit (metres, or pixels).
pub fn evaluate(truth: &[[f64; 2]], detections: &[[f64; 2]], radius: f64) -> Scores {
    // Candidate pairs within the radius: truth sorted by x, a window per detection.
    let mut by_x: Vec<usize> = (0..truth.len()).collect();
    by_x.sort_by(|&a, &b| truth[a][0].total_cmp(&truth[b][0]));
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (d, p) in detections.iter().enumerate() {
        let lo = by_x.partition_point(|&t| truth[t][0] < p[0] - radius);
        for &t in &by_x[lo..] {
            let q = truth[t];
            if q[0] > p[0] + radius {
                break;
            }
            let dist = (q[0] - p[0]).hypot(q[1] - p[1]);
            if dist <= radius {
                pairs.push((dist, t, d));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut t_used, mut d_used) = (vec![false; truth.len()], vec![false; detections.len()]);
    let (mut tp, mut sq, mut worst) = (0usize, 0.0, 0.0f64);
    for (dist, t, d) in pairs {
        if t_used[t] || d_used[d] {
            continue;
        }
        t_used[t] = true;
        d_used[d] = true;
        tp += 1;
        sq += dist * dist;
        worst = worst.max(dist);
    }
    let precision = if detections.is_empty() {
        1.0
    } else {
        tp as f64 / detections.len() as f64
    };
    let recall = if truth.is_empty() {
        1.0
    } else {
        tp as f64 / truth.len() as f64
    };
    let f1 = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    Scores {
        truth: truth.len(),
        detected: detections.len(),
        true_positives: tp,
        precision,
        recall,
        f1,
        rmse: if tp > 0 { (sq / tp as f64).sqrt() } else { 0.0 },
        max_error: worst,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn matching_is_one_to_one_and_closest_first() {
        let truth = [[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]];
        // Two detections near the first flower: one matches, the other is a false positive.
        let det = [[0.1, 0.0], [0.05, 0.0], [1.0, 0.2], [9.0, 9.0]];
        let s = evaluate(&truth, &det, 0.3);
        assert_eq!(s.true_positives, 2);
        assert_eq!((s.truth, s.detected), (3, 4));
        assert!((s.precision - 0.5).abs() < 1e-12);
        assert!((s.recall - 2.0 / 3.0).abs() < 1e-12);
        // The closest (0.05) took flower 0, then (1.0, 0.2) at 0.2.
        assert!((s.rmse - ((0.05f64.powi(2) + 0.2f64.powi(2)) / 2.0).sqrt()).abs() < 1e-12);
        assert!((s.max_error - 0.2).abs() < 1e-12);
    }

    #[test]
    fn empty_sets_score_as_perfect_where_nothing_was_missed() {
        let s = evaluate(&[], &[], 1.0);
        assert_eq!((s.precision, s.recall, s.f1), (1.0, 1.0, 1.0));
        let s = evaluate(&[[0.0, 0.0]], &[], 1.0);
        assert_eq!((s.precision, s.recall, s.f1), (1.0, 0.0, 0.0));
    }
}
