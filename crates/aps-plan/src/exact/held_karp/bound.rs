//! The Lagrangian bound: modified edge weights, the 1-tree (dense Prim, sparse Kruskal over
//! the candidate edges), the blossom and cut multipliers, and the subgradient ascent.

use super::{EXCLUDED, FORCED, Search, add_to_edges, find};

impl Search<'_> {
    /// The Lagrangian weight of edge (i, j): its cost, the node penalties and the multipliers
    /// of the blossoms it belongs to.
    #[inline(always)]
    pub(super) fn lw(&self, i: usize, j: usize, pi: &[f64]) -> f64 {
        let k = self.idx(i, j);
        self.w[k] + self.extra[k] + pi[i] + pi[j]
    }

    /// The modified cost that orders edges in the 1-tree: the Lagrangian weight for a free edge,
    /// −∞ for a forced one. (A finite offset such as −10¹² would lose to costs or penalties of
    /// that size and let a forced edge drop out of the tree; −∞ cannot. Values are always
    /// summed from [`Self::lw`], so the −∞ never enters arithmetic.)
    #[inline(always)]
    pub(super) fn wmod(&self, i: usize, j: usize, pi: &[f64]) -> f64 {
        if self.state[self.idx(i, j)] == FORCED {
            f64::NEG_INFINITY
        } else {
            self.lw(i, j, pi)
        }
    }

    /// Brings `extra` in line with the cut and blossom multipliers in `pi[n..]`.
    pub(super) fn sync_blossoms(&mut self, pi: &[f64]) {
        let n = self.n;
        let l = self.locals.len();
        for k in 0..l {
            let delta = pi[n + k] - self.local_applied[k];
            if delta != 0.0 {
                let d = delta * self.locals[k].coef;
                add_to_edges(&mut self.extra, n, &self.locals[k].edges, d);
                self.local_applied[k] = pi[n + k];
            }
        }
        for c in 0..self.blossoms.len() {
            // A multiplier `pi` does not hold yet (a blossom added in another subtree) is 0.
            let mu = pi.get(n + l + c).copied().unwrap_or(0.0);
            let delta = mu - self.applied[c];
            if delta != 0.0 {
                add_to_edges(&mut self.extra, n, &self.blossoms[c].edges, delta);
                self.applied[c] = mu;
            }
        }
    }

    /// The constant part of the Lagrangian: −2·Σπ − Σ μ·rhs over the cuts and blossoms.
    pub(super) fn constant(&self, pi: &[f64]) -> f64 {
        let n = self.n;
        let l = self.locals.len();
        let nodes: f64 = pi[..n].iter().sum();
        let cuts: f64 = self
            .locals
            .iter()
            .zip(&pi[n..])
            .map(|(c, mu)| mu * c.rhs)
            .sum();
        let blossoms: f64 = self
            .blossoms
            .iter()
            .zip(&pi[n + l..])
            .map(|(b, mu)| mu * b.rhs)
            .sum();
        -2.0 * nodes - cuts - blossoms
    }

    /// Per cut, then per blossom, lhs − rhs for the current tree (its subgradient), into `out`:
    /// one pass over the tree's edges and the blossoms each belongs to.
    pub(super) fn blossom_gaps(&mut self, out: &mut Vec<f64>) {
        let n = self.n;
        out.clear();
        for c in &self.locals {
            let crossing = self
                .tree
                .iter()
                .filter(|&&(a, b)| {
                    let pos = &self.orders[c.order];
                    (pos[a] < c.k) != (pos[b] < c.k)
                })
                .count();
            out.push(c.coef * crossing as f64 - c.rhs);
        }
        let l = out.len();
        out.extend(self.blossoms.iter().map(|b| -b.rhs));
        if out.len() == l {
            return;
        }
        for &(a, b) in &self.tree {
            for &c in &self.edge_blossoms[a.min(b) * n + a.max(b)] {
                out[l + c as usize] += 1.0;
            }
        }
    }

    /// Whether the current tree, with `gaps` from [`Self::blossom_gaps`], meets every cut
    /// constraint of the subtree (a tour that does not is outside it).
    pub(super) fn cuts_hold(&self, gaps: &[f64]) -> bool {
        gaps[..self.locals.len()].iter().all(|&g| g <= 0.0)
    }

    /// Σ μ·(rhs − x) over the blossoms, for `gaps` from [`Self::blossom_gaps`]: how far a tour's
    /// cost exceeds its Lagrangian value (a tour with zero slack is optimal for its subproblem).
    pub(super) fn slack(&self, gaps: &[f64], pi: &[f64]) -> f64 {
        gaps.iter().zip(&pi[self.n..]).map(|(g, mu)| -g * mu).sum()
    }

    /// One round of blossom separation from `pi`: a short, gentle ascent whose 1-trees average
    /// to an approximate LP solution, then separation on that average unless the ascent's bound
    /// already reached `enough`. Returns the ascent's bound and whether blossoms were added
    /// (then `pi` holds a zero multiplier for each).
    pub(super) fn blossom_round(&mut self, pi: &mut Vec<f64>, enough: f64) -> (Option<f64>, bool) {
        let n = self.n;
        self.average = Some((vec![0.0; n * n], 0));
        let again = self.ascent(pi, 300, 0.05, 50);
        let added = match self.average.take() {
            Some((sum, count)) => {
                count > 0
                    && again.unwrap_or(f64::INFINITY) < enough
                    && self.separate(&sum, f64::from(count)) > 0
            }
            None => false,
        };
        if added {
            pi.resize(n + self.locals.len() + self.blossoms.len(), 0.0);
        }
        (again, added)
    }

    /// Rebuilds `edge_blossoms` from the blossoms' edge lists.
    pub(super) fn index_blossoms(&mut self) {
        self.edge_blossoms.iter_mut().for_each(Vec::clear);
        for (c, bl) in self.blossoms.iter().enumerate() {
            for &(i, j) in &bl.edges {
                self.edge_blossoms[i * self.n + j].push(c as u32);
            }
        }
    }

    /// Minimum 1-tree under penalties `pi`: returns its Lagrangian value, or `None` when the
    /// allowed edges do not connect the graph. Fills `deg` and `tree`.
    pub(super) fn one_tree(&mut self, pi: &[f64]) -> Option<f64> {
        self.sync_blossoms(pi);
        if self.sparse {
            return self.one_tree_sparse(pi);
        }
        let n = self.n;
        self.tree.clear();
        for v in 0..n {
            self.key[v] = f64::INFINITY;
            self.in_tree[v] = false;
            self.deg[v] = 0;
        }
        // Prim over nodes 1..n, from node 1.
        self.key[1] = 0.0;
        self.parent[1] = usize::MAX;
        let mut value = 0.0;
        for _ in 1..n {
            let mut u = usize::MAX;
            let mut best = f64::INFINITY;
            for v in 1..n {
                if !self.in_tree[v] && self.key[v] < best {
                    best = self.key[v];
                    u = v;
                }
            }
            if u == usize::MAX {
                return None;
            }
            self.in_tree[u] = true;
            if self.parent[u] != usize::MAX {
                let p = self.parent[u];
                self.tree.push((p, u));
                value += self.lw(p, u, pi);
                self.deg[p] += 1;
                self.deg[u] += 1;
            }
            for v in 1..n {
                if !self.in_tree[v] && self.allowed(u, v) {
                    let c = self.wmod(u, v, pi);
                    if c < self.key[v] {
                        self.key[v] = c;
                        self.parent[v] = u;
                    }
                }
            }
        }
        self.close_one_tree(pi, value, false)
    }

    /// Adds node 0's two cheapest allowed edges (its candidates in sparse mode, every node
    /// otherwise) to the spanning tree of weight `value` and returns the Lagrangian value.
    pub(super) fn close_one_tree(
        &mut self,
        pi: &[f64],
        mut value: f64,
        sparse: bool,
    ) -> Option<f64> {
        let (mut e1, mut c1, mut e2, mut c2) =
            (usize::MAX, f64::INFINITY, usize::MAX, f64::INFINITY);
        let count = if sparse { self.zero.len() } else { self.n - 1 };
        for t in 0..count {
            let v = if sparse { self.zero[t] as usize } else { t + 1 };
            if self.allowed(0, v) {
                let c = self.wmod(0, v, pi);
                if c < c1 {
                    (e2, c2) = (e1, c1);
                    (e1, c1) = (v, c);
                } else if c < c2 {
                    (e2, c2) = (v, c);
                }
            }
        }
        if e2 == usize::MAX {
            return None;
        }
        for e in [e1, e2] {
            self.tree.push((0, e));
            value += self.lw(0, e, pi);
            self.deg[0] += 1;
            self.deg[e] += 1;
        }
        if let Some((sum, count)) = &mut self.average {
            for &(a, b) in &self.tree {
                sum[a.min(b) * self.n + a.max(b)] += 1.0;
            }
            *count += 1;
        }
        if self.profiling {
            // Edge (a, b) crosses S_k for pos[a] < k ≤ pos[b] (a before b).
            for (o, pos) in self.orders.iter().enumerate() {
                let profile = &mut self.profile[o * (self.n + 1)..(o + 1) * (self.n + 1)];
                for &(a, b) in &self.tree {
                    let (lo, hi) = (pos[a].min(pos[b]), pos[a].max(pos[b]));
                    profile[lo + 1] += 1.0;
                    profile[hi + 1] -= 1.0;
                }
            }
            self.profile_count += 1;
        }
        Some(value + self.constant(pi))
    }

    /// Switches to Kruskal over the edges that survived elimination.
    pub(super) fn go_sparse(&mut self) {
        let n = self.n;
        self.cand.clear();
        self.zero.clear();
        for i in 0..n {
            for j in i + 1..n {
                let st = self.state[self.idx(i, j)];
                if st == EXCLUDED || !self.w[self.idx(i, j)].is_finite() {
                    continue;
                }
                if i == 0 {
                    self.zero.push(j as u32);
                } else {
                    self.cand.push((i as u32, j as u32));
                }
            }
        }
        self.sorted = Vec::with_capacity(self.cand.len());
        self.uf = (0..n as u32).collect();
        self.sparse = true;
        // Blossoms keep only the edges that can still be in a 1-tree (their multipliers' effect
        // on the others no longer matters); this keeps large handles cheap.
        self.candidate = vec![false; n * n];
        for &(a, b) in &self.cand {
            self.candidate[a as usize * n + b as usize] = true;
        }
        for &b in &self.zero {
            self.candidate[b as usize] = true;
        }
        let candidate = &self.candidate;
        for bl in &mut self.blossoms {
            bl.edges.retain(|&(i, j)| candidate[i * n + j]);
        }
        self.index_blossoms();
    }

    pub(super) fn one_tree_sparse(&mut self, pi: &[f64]) -> Option<f64> {
        let n = self.n;
        self.tree.clear();
        self.deg.iter_mut().for_each(|d| *d = 0);
        // `sorted` keeps every candidate in the order of the previous call: the weights move
        // little between subgradient steps, so an insertion sort is nearly linear. If the order
        // has changed a lot (a jump between subtrees), a full sort takes over.
        if self.sorted.len() != self.cand.len() {
            self.sorted = (0..self.cand.len() as u32).map(|k| (0.0, k)).collect();
        }
        for t in 0..self.sorted.len() {
            let k = self.sorted[t].1 as usize;
            let (a, b) = self.cand[k];
            let (a, b) = (a as usize, b as usize);
            self.sorted[t].0 = if self.allowed(a, b) {
                self.wmod(a, b, pi)
            } else {
                f64::INFINITY
            };
        }
        let budget = 8 * self.sorted.len();
        let mut moves = 0;
        for t in 1..self.sorted.len() {
            let item = self.sorted[t];
            let mut u = t;
            while u > 0 && self.sorted[u - 1].0 > item.0 {
                self.sorted[u] = self.sorted[u - 1];
                u -= 1;
                moves += 1;
            }
            self.sorted[u] = item;
            if moves > budget {
                self.sorted.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
                break;
            }
        }
        for v in 0..n as u32 {
            self.uf[v as usize] = v;
        }
        let mut value = 0.0;
        let mut joined = 0;
        for t in 0..self.sorted.len() {
            if self.sorted[t].0 == f64::INFINITY {
                break; // the rest are not allowed
            }
            let (a, b) = self.cand[self.sorted[t].1 as usize];
            let (ra, rb) = (find(&mut self.uf, a), find(&mut self.uf, b));
            if ra != rb {
                self.uf[ra as usize] = rb;
                let (a, b) = (a as usize, b as usize);
                self.tree.push((a, b));
                value += self.lw(a, b, pi);
                self.deg[a] += 1;
                self.deg[b] += 1;
                joined += 1;
                if joined == n - 2 {
                    break;
                }
            }
        }
        if joined < n - 2 {
            return None;
        }
        self.close_one_tree(pi, value, true)
    }

    pub(super) fn tol(&self) -> f64 {
        1e-9 * self.ub.abs().max(1.0)
    }

    /// Subgradient ascent from `pi` (updated in place to the best penalties found). Returns the
    /// best bound, or `None` if the subproblem is infeasible; records a tour it finds.
    pub(super) fn ascent(
        &mut self,
        pi: &mut [f64],
        iterations: usize,
        mut lambda: f64,
        patience: usize,
    ) -> Option<f64> {
        let mut best = f64::NEG_INFINITY;
        let mut best_pi = pi.to_vec();
        let mut since = 0;
        let mut gaps = Vec::with_capacity(self.blossoms.len());
        let n = self.n;
        for _ in 0..iterations {
            self.iterations += 1;
            let l = self.one_tree(pi)?;
            if l > best + 1e-12 {
                best = l;
                best_pi.copy_from_slice(pi);
                since = 0;
            } else {
                since += 1;
                if since >= patience {
                    lambda *= 0.5;
                    since = 0;
                }
            }
            self.blossom_gaps(&mut gaps);
            if self.deg.iter().all(|&d| d == 2) {
                let cost: f64 = self.tree.iter().map(|&(a, b)| self.w[self.idx(a, b)]).sum();
                if cost < self.ub - self.tol() {
                    self.ub = cost;
                    self.best_tour.clear();
                    self.best_tour.extend_from_slice(&self.tree);
                }
                // A tour is optimal for this subproblem when no blossom multiplier is slack
                // (its Lagrangian value is then its cost); otherwise only `l` is proven.
                if self.cuts_hold(&gaps) && self.slack(&gaps, pi) <= self.tol() {
                    pi.copy_from_slice(&best_pi);
                    return Some(cost.max(best));
                }
            }
            if best >= self.ub - self.tol() || lambda < 1e-7 {
                break;
            }
            // Projected subgradient: a blossom multiplier at 0 with a satisfied inequality stays.
            let mut norm2: f64 = self.deg.iter().map(|&d| ((d - 2) * (d - 2)) as f64).sum();
            for (g, mu) in gaps.iter().zip(&pi[n..]) {
                if *g > 0.0 || *mu > 0.0 {
                    norm2 += g * g;
                }
            }
            if norm2 == 0.0 {
                break;
            }
            let step = lambda * (self.ub - l) / norm2;
            for (p, &d) in pi[..n].iter_mut().zip(&self.deg) {
                *p += step * (d - 2) as f64;
            }
            for (mu, g) in pi[n..].iter_mut().zip(&gaps) {
                *mu = (*mu + step * g).max(0.0);
            }
        }
        pi.copy_from_slice(&best_pi);
        Some(best)
    }
}
