//! The single path cut into the drones' pieces, and a drone's flowers cut into sorties (step
//! 2 of the method; see the module docs of [`super`]).

use super::{Batteries, FleetProblem};

/// `order` cut into `k` consecutive pieces whose longest drone time is least, each a drone's
/// sorties (a drone with no flower has none); `bound` is the problem's lower bound.
pub(super) fn split(
    p: &FleetProblem,
    order: &[usize],
    k: usize,
    bound: f64,
) -> Vec<Vec<Vec<usize>>> {
    match p.batteries {
        None => one_sortie_each(p, order, k)
            .into_iter()
            .map(|r| if r.is_empty() { Vec::new() } else { vec![r] })
            .collect(),
        Some(b) => with_batteries(p, b, order, k, bound),
    }
}

/// Without batteries: a dynamic programme over the cut points.
fn one_sortie_each(p: &FleetProblem, order: &[usize], k: usize) -> Vec<Vec<usize>> {
    let n = order.len();
    // Prefix sums of the legs along the order: the path from order[i] to order[j - 1].
    let mut along = vec![0.0; n];
    for i in 1..n {
        along[i] = along[i - 1] + (p.flowers[order[i]] - p.flowers[order[i - 1]]).norm();
    }
    let piece = |i: usize, j: usize| -> f64 {
        // Flowers order[i..j], j > i.
        let head = (p.flowers[order[i]] - p.launch).norm();
        let tail = p.end.map_or(0.0, |e| (e - p.flowers[order[j - 1]]).norm());
        (head + along[j - 1] - along[i] + tail) / p.speed + p.hover * (j - i) as f64
    };
    // best[c][j]: the least longest time of the first j flowers in c pieces; cut[c][j] where
    // the last piece starts.
    let mut best = vec![vec![f64::INFINITY; n + 1]; k + 1];
    let mut cut = vec![vec![0usize; n + 1]; k + 1];
    best[0][0] = 0.0;
    for c in 1..=k {
        best[c][0] = 0.0;
        for j in 1..=n {
            // The last piece empty: as with one piece fewer.
            let (mut b, mut at) = (best[c - 1][j], j);
            for (i, &before) in best[c - 1][..j].iter().enumerate() {
                let v = before.max(piece(i, j));
                if v < b {
                    (b, at) = (v, i);
                }
            }
            best[c][j] = b;
            cut[c][j] = at;
        }
    }
    let mut routes = vec![Vec::new(); k];
    let mut j = n;
    for c in (1..=k).rev() {
        let i = cut[c][j];
        routes[c - 1] = order[i..j].to_vec();
        j = i;
    }
    routes
}

/// With batteries: the least makespan T for which taking, drone by drone, the longest piece
/// whose sorties fit in T covers the order with `k` drones (a bisection on T; a drone's time
/// never grows when a flower is taken off its piece, by the triangle inequality, so the
/// longest-piece test is exact for the order).
fn with_batteries(
    p: &FleetProblem,
    b: Batteries,
    order: &[usize],
    k: usize,
    bound: f64,
) -> Vec<Vec<Vec<usize>>> {
    let mut hi = {
        let mut dp = Sorties::new(p, b);
        order.iter().map(|&x| dp.push(x)).last().unwrap_or(0.0)
    };
    let mut lo = bound.min(hi);
    let mut pieces = cover(p, b, order, k, hi).unwrap_or_else(|| vec![(0, order.len())]);
    for _ in 0..100 {
        if hi - lo <= 1e-9 * hi.max(1.0) {
            break;
        }
        let mid = 0.5 * (lo + hi);
        match cover(p, b, order, k, mid) {
            Some(c) => (hi, pieces) = (mid, c),
            None => lo = mid,
        }
    }
    let mut drones: Vec<Vec<Vec<usize>>> = pieces
        .iter()
        .map(|&(i, j)| best_sorties(p, b, &order[i..j]).1)
        .collect();
    drones.resize(k, Vec::new());
    drones
}

/// Pieces `(start, end)` of `order` for at most `k` drones, each the longest from its start
/// whose least drone time is at most `t`; `None` if `k` drones do not suffice.
fn cover(
    p: &FleetProblem,
    b: Batteries,
    order: &[usize],
    k: usize,
    t: f64,
) -> Option<Vec<(usize, usize)>> {
    let n = order.len();
    let mut pieces = Vec::with_capacity(k);
    let mut a = 0;
    while a < n {
        if pieces.len() == k {
            return None;
        }
        let mut dp = Sorties::new(p, b);
        let mut j = a;
        while j < n && dp.push(order[j]) <= t {
            j += 1;
        }
        if j == a {
            return None;
        }
        pieces.push((a, j));
        a = j;
    }
    Some(pieces)
}

/// The least time of a drone flying `seq` in this order, and its sorties.
pub(super) fn best_sorties(
    p: &FleetProblem,
    b: Batteries,
    seq: &[usize],
) -> (f64, Vec<Vec<usize>>) {
    let mut dp = Sorties::new(p, b);
    let mut t = 0.0;
    for &x in seq {
        t = dp.push(x);
    }
    (t, dp.sorties())
}

/// The optimal cut of a growing sequence of flowers into sorties (a dynamic programme over the
/// sortie breaks): after each [`Sorties::push`], the least time of a drone flying the sequence
/// in order.
struct Sorties<'a> {
    p: &'a FleetProblem,
    b: Batteries,
    seq: Vec<usize>,
    /// `along[j]`: the path length from `seq[0]` to `seq[j]` along the sequence.
    along: Vec<f64>,
    /// `back[j]`: the least time of `seq[..j]` flown as sorties that all return to the launch
    /// point, each followed by a swap (`back[0]` = 0).
    back: Vec<f64>,
    /// Where the last of those sorties starts.
    back_from: Vec<usize>,
    /// Where the last sortie starts in the best drone time of the whole sequence.
    last_from: usize,
}

impl<'a> Sorties<'a> {
    fn new(p: &'a FleetProblem, b: Batteries) -> Self {
        Self {
            p,
            b,
            seq: Vec::new(),
            along: Vec::new(),
            back: vec![0.0],
            back_from: vec![0],
            last_from: 0,
        }
    }

    /// Appends flower `x`; the least drone time of the sequence so far (s; infinite if no cut
    /// fits the endurance, which a problem made by [`FleetProblem::with_batteries`] rules out).
    fn push(&mut self, x: usize) -> f64 {
        let p = self.p;
        let here = p.flowers[x];
        let step = self
            .seq
            .last()
            .map_or(0.0, |&prev| (here - p.flowers[prev]).norm());
        self.along.push(self.along.last().map_or(0.0, |a| a + step));
        self.seq.push(x);
        let j = self.seq.len();
        let home = (here - p.launch).norm();
        let tail = p.end.map_or(0.0, |e| (e - here).norm());
        let (mut back, mut back_from) = (f64::INFINITY, 0);
        let (mut best, mut last_from) = (f64::INFINITY, 0);
        // Sorties seq[i..j], i from j − 1 down: their times only grow as i falls.
        for i in (0..j).rev() {
            let inner =
                (p.flowers[self.seq[i]] - p.launch).norm() + self.along[j - 1] - self.along[i];
            let hovers = p.hover * (j - i) as f64;
            let returning = (inner + home) / p.speed + hovers;
            let last = (inner + tail) / p.speed + hovers;
            if returning > self.b.endurance && last > self.b.endurance {
                break;
            }
            if returning <= self.b.endurance && self.back[i] + returning + self.b.swap < back {
                (back, back_from) = (self.back[i] + returning + self.b.swap, i);
            }
            if last <= self.b.endurance && self.back[i] + last < best {
                (best, last_from) = (self.back[i] + last, i);
            }
        }
        self.back.push(back);
        self.back_from.push(back_from);
        self.last_from = last_from;
        best
    }

    /// The sorties of the best drone time of the sequence so far.
    fn sorties(&self) -> Vec<Vec<usize>> {
        let j = self.seq.len();
        if j == 0 {
            return Vec::new();
        }
        let mut out = vec![self.seq[self.last_from..j].to_vec()];
        let mut end = self.last_from;
        while end > 0 {
            let start = self.back_from[end];
            out.push(self.seq[start..end].to_vec());
            end = start;
        }
        out.reverse();
        out
    }
}
