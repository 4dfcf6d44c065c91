//! Local search on a path with fixed ends: 2-opt and Or-opt over nearest-neighbour candidate
//! lists with a work queue ("don't-look bits"), and an iterated local search that kicks the path
//! with a segment swap (a double bridge) and keeps the result when it is shorter.
//!
//! All buffers are allocated when the [`LocalSearch`] is built; searching allocates nothing.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use aps_core::clock::{Clock, Deadline};

use crate::problem::PathProblem;

/// Candidate neighbours per node.
const NEIGHBOURS: usize = 10;
/// An improvement must beat this to count (guards against cycling on rounding noise).
const EPS: f64 = 1e-10;

/// Local-search state for one problem: the full path S, waypoints…, E as node numbers.
pub(crate) struct LocalSearch<'p> {
    p: &'p PathProblem,
    m: usize,
    route: Vec<u32>,
    pos: Vec<u32>,
    neigh: Vec<u32>,
    k: usize,
    stack: Vec<u32>,
    queued: Vec<bool>,
    fwd: Vec<f64>,
    bwd: Vec<f64>,
    best: Vec<u32>,
}

impl<'p> LocalSearch<'p> {
    /// Builds candidate lists (K nearest by round-trip cost) and buffers for `p`.
    pub(crate) fn new(p: &'p PathProblem) -> Self {
        let m = p.nodes();
        let k = NEIGHBOURS.min(m - 1);
        let mut neigh = Vec::with_capacity(m * k);
        let mut cand: Vec<(f64, u32)> = Vec::with_capacity(m);
        for a in 0..m {
            cand.clear();
            cand.extend(
                (0..m)
                    .filter(|&b| b != a)
                    .map(|b| (p.cost(a, b) + p.cost(b, a), b as u32)),
            );
            let kk = k.min(cand.len());
            if kk < cand.len() {
                cand.select_nth_unstable_by(kk, |x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            }
            cand[..kk].sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            neigh.extend(cand[..kk].iter().map(|c| c.1));
        }
        Self {
            p,
            m,
            route: (0..m as u32).collect(),
            pos: (0..m as u32).collect(),
            neigh,
            k,
            stack: Vec::with_capacity(m),
            queued: vec![false; m],
            fwd: vec![0.0; m],
            bwd: vec![0.0; m],
            best: vec![0; m],
        }
    }

    /// Loads a waypoint order (0-based waypoint indices).
    pub(crate) fn load(&mut self, order: &[usize]) {
        self.route[0] = 0;
        for (i, &w) in order.iter().enumerate() {
            self.route[i + 1] = (w + 1) as u32;
        }
        self.route[self.m - 1] = (self.m - 1) as u32;
        self.refresh(0, self.m - 1);
    }

    /// Writes the current order (0-based waypoint indices) into `out`.
    pub(crate) fn order_into(&self, out: &mut Vec<usize>) {
        out.clear();
        out.extend(self.route[1..self.m - 1].iter().map(|&v| v as usize - 1));
    }

    /// Length of the current path.
    pub(crate) fn length(&self) -> f64 {
        self.route.windows(2).map(|w| self.c(w[0], w[1])).sum()
    }

    #[inline(always)]
    fn c(&self, a: u32, b: u32) -> f64 {
        self.p.cost(a as usize, b as usize)
    }

    #[inline(always)]
    fn at(&self, i: usize) -> u32 {
        self.route[i]
    }

    /// Updates positions in `lo..=hi` and, for asymmetric costs, the prefix sums.
    fn refresh(&mut self, lo: usize, hi: usize) {
        for i in lo..=hi {
            self.pos[self.route[i] as usize] = i as u32;
        }
        if !self.p.is_symmetric() {
            self.fwd[0] = 0.0;
            self.bwd[0] = 0.0;
            for t in 0..self.m - 1 {
                let (a, b) = (self.route[t], self.route[t + 1]);
                self.fwd[t + 1] = self.fwd[t] + self.c(a, b);
                self.bwd[t + 1] = self.bwd[t] + self.c(b, a);
            }
        }
    }

    /// Cost change of the internal edges when `route[s..=e]` is reversed (0 when symmetric).
    #[inline(always)]
    fn reversal(&self, s: usize, e: usize) -> f64 {
        if self.p.is_symmetric() {
            0.0
        } else {
            (self.bwd[e] - self.bwd[s]) - (self.fwd[e] - self.fwd[s])
        }
    }

    fn push(&mut self, v: u32) {
        if !self.queued[v as usize] {
            self.queued[v as usize] = true;
            self.stack.push(v);
        }
    }

    fn reverse(&mut self, s: usize, e: usize) {
        self.route[s..=e].reverse();
        self.refresh(s, e);
    }

    /// Tries the 2-opt moves that make `a` adjacent to one of its candidates; applies the first
    /// improving one.
    fn two_opt(&mut self, a: u32) -> bool {
        let m = self.m;
        let i = self.pos[a as usize] as usize;
        for t in 0..self.k {
            let c = self.neigh[a as usize * self.k + t];
            let j = self.pos[c as usize] as usize;
            // Family 1: remove a's successor edge.
            if i + 1 < m {
                let an = self.at(i + 1);
                if j > i + 1 && j < m - 1 {
                    let cn = self.at(j + 1);
                    let d = self.c(a, c) + self.c(an, cn) - self.c(a, an) - self.c(c, cn)
                        + self.reversal(i + 1, j);
                    if d < -EPS {
                        self.reverse(i + 1, j);
                        for v in [a, c, an, cn] {
                            self.push(v);
                        }
                        return true;
                    }
                }
                if j + 1 < i {
                    let cn = self.at(j + 1);
                    let d = self.c(c, a) + self.c(cn, an) - self.c(c, cn) - self.c(a, an)
                        + self.reversal(j + 1, i);
                    if d < -EPS {
                        self.reverse(j + 1, i);
                        for v in [a, c, an, cn] {
                            self.push(v);
                        }
                        return true;
                    }
                }
            }
            // Family 2: remove a's predecessor edge.
            if i >= 1 {
                let ap = self.at(i - 1);
                if j + 1 < i && j >= 1 {
                    let cp = self.at(j - 1);
                    let d = self.c(cp, ap) + self.c(c, a) - self.c(cp, c) - self.c(ap, a)
                        + self.reversal(j, i - 1);
                    if d < -EPS {
                        self.reverse(j, i - 1);
                        for v in [a, c, ap, cp] {
                            self.push(v);
                        }
                        return true;
                    }
                }
                if j > i + 1 {
                    let cp = self.at(j - 1);
                    let d = self.c(ap, cp) + self.c(a, c) - self.c(ap, a) - self.c(cp, c)
                        + self.reversal(i, j - 1);
                    if d < -EPS {
                        self.reverse(i, j - 1);
                        for v in [a, c, ap, cp] {
                            self.push(v);
                        }
                        return true;
                    }
                }
            }
        }
        false
    }

    /// Cost change of moving `route[s..=e]` between positions k and k + 1 (optionally reversed).
    #[inline(always)]
    fn or_delta(&self, s: usize, e: usize, k: usize, reversed: bool) -> f64 {
        let (ps, ss, se, ne) = (self.at(s - 1), self.at(s), self.at(e), self.at(e + 1));
        let (pk, nk) = (self.at(k), self.at(k + 1));
        let removed = self.c(ps, ss) + self.c(se, ne) + self.c(pk, nk);
        let added = self.c(ps, ne)
            + if reversed {
                self.c(pk, se) + self.c(ss, nk) + self.reversal(s, e)
            } else {
                self.c(pk, ss) + self.c(se, nk)
            };
        added - removed
    }

    fn apply_or(&mut self, s: usize, e: usize, k: usize, reversed: bool) {
        let len = e - s + 1;
        let touched = [
            self.at(s - 1),
            self.at(s),
            self.at(e),
            self.at(e + 1),
            self.at(k),
            self.at(k + 1),
        ];
        if k > e {
            self.route[s..=k].rotate_left(len);
            if reversed {
                self.route[k + 1 - len..=k].reverse();
            }
            self.refresh(s, k);
        } else {
            self.route[k + 1..=e].rotate_right(len);
            if reversed {
                self.route[k + 1..k + 1 + len].reverse();
            }
            self.refresh(k + 1, e);
        }
        for v in touched {
            self.push(v);
        }
    }

    /// Tries moving a segment of 1–3 nodes that ends at `a` next to one of `a`'s candidates.
    fn or_opt(&mut self, a: u32) -> bool {
        let m = self.m;
        let i = self.pos[a as usize] as usize;
        if i == 0 || i == m - 1 {
            return false;
        }
        for len in 1..=3usize {
            for (s, e) in [(i, i + len - 1), (i.saturating_sub(len - 1), i)] {
                if s < 1 || e > m - 2 || e + 1 - s != len {
                    continue;
                }
                for t in 0..self.k {
                    let c = self.neigh[a as usize * self.k + t];
                    let j = self.pos[c as usize] as usize;
                    for k in [j, j.wrapping_sub(1)] {
                        if k >= m - 1 || (k + 1 >= s && k <= e) {
                            continue; // the insertion edge must lie outside the segment
                        }
                        for reversed in [false, true] {
                            if len == 1 && reversed {
                                continue;
                            }
                            if self.or_delta(s, e, k, reversed) < -EPS {
                                self.apply_or(s, e, k, reversed);
                                return true;
                            }
                        }
                    }
                }
            }
        }
        false
    }

    /// Runs 2-opt and Or-opt until no queued node has an improving move.
    pub(crate) fn descend(&mut self) {
        while let Some(a) = self.stack.pop() {
            self.queued[a as usize] = false;
            if self.two_opt(a) || self.or_opt(a) {
                self.push(a);
            }
        }
    }

    /// Local search from the loaded path with every node queued.
    pub(crate) fn polish(&mut self) {
        for v in 0..self.m as u32 {
            self.push(v);
        }
        self.descend();
    }

    /// Iterated local search: up to `kicks` segment-swap kicks, each followed by local search,
    /// keeping a kicked path only when it is shorter. Returns the number of kicks made.
    pub(crate) fn iterate(
        &mut self,
        kicks: u64,
        rng: &mut ChaCha8Rng,
        clock: &dyn Clock,
        deadline: Deadline,
    ) -> u64 {
        let m = self.m;
        self.polish();
        if m < 5 {
            return 0; // fewer than 3 waypoints: local search is already exhaustive
        }
        let mut best_len = self.length();
        self.best.copy_from_slice(&self.route);
        let mut done = 0;
        while done < kicks {
            if done.is_multiple_of(16) && deadline.passed(clock) {
                break;
            }
            done += 1;
            // Swap two adjacent segments route[p1..p2] and route[p2..p3] (1 ≤ p1 < p2 < p3 ≤ m − 1),
            // each at most 50 nodes long so the kick stays local on large problems.
            let n = m - 2;
            let p1 = rng.random_range(1..n);
            let l1 = rng.random_range(1..=(n - p1).min(50));
            let p2 = p1 + l1;
            let room = (m - 1 - p2).min(50);
            if room == 0 {
                continue;
            }
            let p3 = p2 + rng.random_range(1..=room);
            self.route[p1..p3].rotate_left(l1);
            self.refresh(p1, p3 - 1);
            for q in [
                p1 - 1,
                p1,
                p1 + (p3 - p2) - 1,
                p1 + (p3 - p2),
                p3 - 1,
                p3.min(m - 1),
            ] {
                let v = self.route[q];
                self.push(v);
            }
            self.descend();
            let len = self.length();
            if len < best_len - EPS {
                best_len = len;
                self.best.copy_from_slice(&self.route);
            } else {
                self.route.copy_from_slice(&self.best);
                self.refresh(0, m - 1);
            }
        }
        done
    }
}
