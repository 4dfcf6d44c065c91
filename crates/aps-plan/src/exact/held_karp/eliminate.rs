//! Blossom separation in the ascent's average 1-tree, and reduced-cost edge elimination.

use super::{Blossom, EXCLUDED, FORCED, FREE, Search, find};

impl Search<'_> {
    /// Adds the blossom inequalities violated by the averaged 1-trees `sum / count` (Padberg
    /// and Hong's heuristic: a handle is a connected component of the fractional edges, its
    /// teeth the integral edges leaving it; an odd number ≥ 3 of disjoint teeth makes a
    /// blossom). Returns how many were added.
    pub(super) fn separate(&mut self, sum: &[f64], count: f64) -> usize {
        // Edges below EPS count as absent, above 1 − EPS as integral.
        const EPS: f64 = 0.05;
        const MAX_BLOSSOMS: usize = 400;
        let n = self.n;
        let x = |i: usize, j: usize| sum[i.min(j) * n + i.max(j)] / count;
        let mut uf: Vec<u32> = (0..n as u32).collect();
        let mut fractional = vec![false; n];
        for i in 0..n {
            for j in i + 1..n {
                let v = x(i, j);
                if v > EPS && v < 1.0 - EPS {
                    let (a, b) = (find(&mut uf, i as u32), find(&mut uf, j as u32));
                    uf[a as usize] = b;
                    fractional[i] = true;
                    fractional[j] = true;
                }
            }
        }
        let mut groups: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (v, &f) in fractional.iter().enumerate() {
            if f {
                let r = find(&mut uf, v as u32);
                groups[r as usize].push(v);
            }
        }
        let before = self.blossoms.len();
        let mut inside = vec![false; n];
        for h in groups.into_iter().filter(|g| g.len() >= 2) {
            if self.blossoms.len() >= MAX_BLOSSOMS {
                break;
            }
            h.iter().for_each(|&v| inside[v] = true);
            let mut teeth = Vec::new();
            for &v in &h {
                for (o, &within) in inside.iter().enumerate() {
                    if !within && x(v, o) >= 1.0 - EPS {
                        teeth.push((v.min(o), v.max(o)));
                    }
                }
            }
            let k = teeth.len();
            let mut ends: Vec<usize> = teeth.iter().flat_map(|&(a, b)| [a, b]).collect();
            ends.sort_unstable();
            let disjoint = ends.windows(2).all(|w| w[0] != w[1]);
            if k >= 3 && k % 2 == 1 && disjoint {
                let mut edges = teeth.clone();
                for (a, &i) in h.iter().enumerate() {
                    for &j in &h[a + 1..] {
                        edges.push((i.min(j), i.max(j)));
                    }
                }
                let lhs: f64 = edges.iter().map(|&(i, j)| x(i, j)).sum();
                let rhs = h.len() as f64 + (k as f64 - 1.0) / 2.0;
                // Edges eliminated for good can never be in a 1-tree again: leave them out.
                edges.retain(|&(i, j)| self.candidate.is_empty() || self.candidate[i * n + j]);
                edges.sort_unstable();
                if lhs > rhs + 0.1 && !self.blossoms.iter().any(|b| b.edges == edges) {
                    let id = self.blossoms.len() as u32;
                    for &(i, j) in &edges {
                        self.edge_blossoms[i * n + j].push(id);
                    }
                    self.blossoms.push(Blossom { edges, rhs });
                    self.applied.push(0.0);
                }
            }
            h.iter().for_each(|&v| inside[v] = false);
        }
        self.blossoms.len() - before
    }

    /// Excludes every edge whose inclusion provably raises the 1-tree above the incumbent.
    /// With `record`, exclusions go on the undo trail (valid for the current subtree only).
    pub(super) fn eliminate(&mut self, pi: &[f64], record: bool) {
        let n = self.n;
        // The reduced-cost argument needs the 1-tree's own Lagrangian value at `pi` (not a
        // bound inherited from elsewhere).
        let Some(bound) = self.one_tree(pi) else {
            return;
        };
        // Tree adjacency of nodes 1..n (without node 0's edges).
        let mut adj: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
        let mut zero_edges = Vec::new();
        // Forced edges can never leave the tree, so they count as −∞ on a path.
        for &(a, b) in &self.tree {
            let c = if self.state[self.idx(a, b)] == FORCED {
                f64::NEG_INFINITY
            } else {
                self.wmod(a, b, pi)
            };
            if a == 0 {
                zero_edges.push(c);
            } else {
                adj[a].push((b, c));
                adj[b].push((a, c));
            }
        }
        // Adding an edge at node 0 displaces the dearer of its two free tree edges.
        let second = zero_edges.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let limit = self.ub - self.tol();
        let mut maxe = vec![f64::NEG_INFINITY; n];
        let mut stack = Vec::with_capacity(n);
        let mut seen = vec![false; n];
        for i in 1..n {
            // Largest modified edge on the tree path from i to every node.
            maxe.iter_mut().for_each(|x| *x = f64::NEG_INFINITY);
            seen.iter_mut().for_each(|x| *x = false);
            seen[i] = true;
            stack.clear();
            stack.push(i);
            while let Some(u) = stack.pop() {
                for &(v, c) in &adj[u] {
                    if !seen[v] {
                        seen[v] = true;
                        maxe[v] = maxe[u].max(c);
                        stack.push(v);
                    }
                }
            }
            for (j, &mx) in maxe.iter().enumerate().skip(i + 1) {
                if self.state[self.idx(i, j)] == FREE && self.w[self.idx(i, j)].is_finite() {
                    let c = self.wmod(i, j, pi);
                    if mx > f64::NEG_INFINITY && bound + c - mx > limit {
                        self.exclude(i, j, record);
                        self.proven = self.proven.min(bound + c - mx);
                    }
                }
            }
        }
        for j in 1..n {
            if self.state[self.idx(0, j)] == FREE && self.w[self.idx(0, j)].is_finite() {
                let c = self.wmod(0, j, pi);
                if second > f64::NEG_INFINITY && bound + c - second > limit {
                    self.exclude(0, j, record);
                    self.proven = self.proven.min(bound + c - second);
                }
            }
        }
    }

    pub(super) fn exclude(&mut self, i: usize, j: usize, record: bool) {
        if record {
            self.set_state(i, j, EXCLUDED);
        } else {
            let (k, k2) = (self.idx(i, j), self.idx(j, i));
            self.state[k] = EXCLUDED;
            self.state[k2] = EXCLUDED;
        }
    }
}
