//! The fast exact solver: Held–Karp 1-tree bounds with subgradient optimisation inside a
//! depth-first branch and bound (cut branching where it applies, Volgenant–Jonker edge
//! branching otherwise), with reduced-cost edge elimination at the root and at every node, and
//! the best of a few runs of the default planner as the first incumbent.
//!
//! The open path S → … → E is a Hamiltonian cycle with the edge S–E forced at cost 0 (a free end
//! is a dummy E at zero cost from every waypoint). Asymmetric costs are solved on the standard
//! symmetric transformation with 2m nodes: each node becomes an in/out pair joined by a forced
//! edge.
//!
//! The bound is strengthened at the root with blossom (2-matching) inequalities
//! x(E(H)) + Σ x(teeth) ≤ |H| + (k − 1)/2, found in the average of the ascent's 1-trees (an
//! approximate LP solution) and relaxed into the Lagrangian with multipliers of their own. On
//! the paper's rows they close about a third of the 1-tree bound's gap (N = 100, fixed end,
//! seed 1: 237.19 → 239.31 against an optimum of 243.06) and cut the search nodes by 2–5×.
//!
//! Cut branching splits a node on a set S that its ascent's 1-trees cross about 3 times on
//! average: the tours that cross δ(S) exactly twice (the path passes the boundary once) and
//! those that cross it at least 4 times. Both are linear constraints on the subtree's tours,
//! relaxed with multipliers like the blossoms. The candidate sets are the prefixes of a sweep:
//! S and the waypoints by increasing cost from S (slices across a row); where none qualifies,
//! the prefixes of the first path's tour. On the paper's rows, where the LP's half-integral
//! "ladders" run along the row, it cut the search of the 150-flower fixed-end row of seed 1 from
//! 133 k nodes to 319 and proved all ten 150-flower rows, fixed and free end, in at most 11 s,
//! against five of ten in 60 s with edge branching alone.
//!
//! `Optimal` is returned only with a certificate (see [`HeldKarp::solve_with`]); the
//! formulation is in `docs/formulation.md` §2.3.
//!
//! Memory is O(m²) for the edge states plus, per level of the search, O(m) and the candidate
//! edges crossing the level's cut if it has one; the search depth is bounded by the number of
//! edges plus the 2m candidate sets.

use std::time::Duration;

use aps_core::clock::{Clock, Deadline, MonotonicClock};

use crate::ga::{Memetic, MemeticSettings, PaperGaSettings};
use crate::local::LocalSearch;
use crate::problem::{PathProblem, PathResult, PlanError, Stats, Status, secs};

const FREE: u8 = 0;
const FORCED: u8 = 1;
const EXCLUDED: u8 = 2;
/// Runs of the default planner whose best path is the first incumbent.
const HEURISTIC_RUNS: u64 = 4;
/// Cut branching takes a prefix set whose average crossing count is within this of 3.
const CUT_WINDOW: f64 = 0.75;

/// Settings of the exact solver.
#[derive(Debug, Clone, PartialEq)]
pub struct ExactSettings {
    /// Stop after this much time with the best path and the root bound. Default `None`.
    pub time_limit: Option<Duration>,
    /// Stop after this many branch-and-bound nodes. Default `None`.
    pub node_limit: Option<u64>,
    /// Seed of the heuristic that supplies the first incumbent. Default 0.
    pub seed: u64,
    /// Subgradient iterations at the root. Default 1000 (plus 10 per node).
    pub root_iterations: usize,
    /// Subgradient iterations at every other search node. Default 30.
    pub node_iterations: usize,
    /// Rounds of blossom (2-matching) inequalities added at the root: each round averages the
    /// ascent's 1-trees into an approximate LP solution, finds violated blossoms in it and
    /// relaxes them into the bound. Default 8; 0 is the plain Held–Karp bound.
    pub blossom_rounds: usize,
    /// Search nodes above this depth look for blossoms too (one round each). Default 6; 0: the
    /// root only.
    pub blossom_depth: usize,
    /// Branch on cuts as well as on edges: where the ascent's 1-trees cross the boundary of a
    /// prefix set (S and the waypoints nearest to it; else a prefix of the first path) about 3
    /// times on average, split the tours into those that cross it twice (one entry) and those
    /// that cross it at least 4 times. Default true.
    pub cut_branching: bool,
    /// Polish the first incumbent given to [`HeldKarp::solve_from`] with 2-opt and Or-opt
    /// before the search (never longer). Default true; false searches from the order as given.
    pub polish_start: bool,
}

impl Default for ExactSettings {
    fn default() -> Self {
        Self {
            time_limit: None,
            node_limit: None,
            seed: 0,
            root_iterations: 1000,
            node_iterations: 30,
            blossom_rounds: 8,
            blossom_depth: 6,
            cut_branching: true,
            polish_start: true,
        }
    }
}

impl ExactSettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), PlanError> {
        if self.root_iterations == 0 || self.node_iterations == 0 {
            return Err(PlanError::Setting {
                setting: "iterations",
                message: "root_iterations and node_iterations must be at least 1".into(),
            });
        }
        Ok(())
    }
}

/// The fast exact solver.
#[derive(Debug, Clone)]
pub struct HeldKarp {
    settings: ExactSettings,
}

/// Search state over the symmetric graph.
struct Search<'c> {
    n: usize,
    w: Vec<f64>,
    state: Vec<u8>,
    fdeg: Vec<u8>,
    end_of: Vec<usize>,
    forced_edges: usize,
    trail: Vec<Undo>,
    // 1-tree scratch
    key: Vec<f64>,
    parent: Vec<usize>,
    in_tree: Vec<bool>,
    deg: Vec<i32>,
    tree: Vec<(usize, usize)>,
    // incumbent
    ub: f64,
    best_tour: Vec<(usize, usize)>,
    nodes: u64,
    iterations: u64,
    node_limit: Option<u64>,
    deadline: Deadline,
    clock: &'c dyn Clock,
    stopped: Option<Status>,
    /// The smallest lower bound of any part of the search space that was closed without being
    /// searched to the end (pruned, eliminated, or left unexplored at a stop). With the
    /// incumbent it is the certificate: optimal when `proven ≥ ub − tol`.
    proven: f64,
    node_iterations: usize,
    blossom_depth: usize,
    pis: Vec<Vec<f64>>,
    // Sparse mode (after root elimination): candidate edges among nodes 1..n, node 0's
    // candidate neighbours, and Kruskal scratch.
    sparse: bool,
    cand: Vec<(u32, u32)>,
    zero: Vec<u32>,
    sorted: Vec<(f64, u32)>,
    uf: Vec<u32>,
    // Blossom inequalities x(E(H)) + Σ x(teeth) ≤ |H| + (k − 1)/2, relaxed into the Lagrangian:
    // multiplier c lives at pi[n + c]; `extra` holds, per edge, the sum of the multipliers of
    // the blossoms the edge belongs to (as applied: `applied`).
    blossoms: Vec<Blossom>,
    /// Edges (i < j) that survived the root's elimination, once sparse (empty before).
    candidate: Vec<bool>,
    extra: Vec<f64>,
    applied: Vec<f64>,
    /// Per edge (i < j, index i·n + j), the blossoms it belongs to.
    edge_blossoms: Vec<Vec<u32>>,
    // Primal average of the 1-trees of an ascent (an approximate LP solution), when recording.
    average: Option<(Vec<f64>, u32)>,
    /// Cut constraints of the current subtree (cut branching), innermost last: their
    /// multipliers live at pi[n..n + locals.len()], before the blossoms'.
    locals: Vec<Cut>,
    local_applied: Vec<f64>,
    cut_branching: bool,
    cut_branches: u64,
    /// Node positions in the orders whose prefix sets S_k = {v : pos[v] < k} are the
    /// cut-branching candidates: S, the waypoints by their cost from S, then E (a sweep along
    /// a row); and the first path's tour.
    orders: Vec<Vec<usize>>,
    /// While `profiling`, per order (n + 1 entries each), the sum over the ascent's 1-trees of
    /// their crossings of every S_k, as differences (prefix-sum to read), and how many 1-trees
    /// were summed.
    profile: Vec<f64>,
    profile_count: u32,
    profiling: bool,
}

/// A constraint coef·x(δ(S)) ≤ rhs valid for the tours of one subtree: (1, 2) for "S is
/// entered once", (−1, −4) for "S is entered at least twice". Every tour crosses δ(S) an even
/// number of times, at least 2, so the two split the subtree.
struct Cut {
    /// S = S_k of order `order`.
    order: usize,
    k: usize,
    /// Candidate edges (i < j) crossing δ(S).
    edges: Vec<(usize, usize)>,
    coef: f64,
    rhs: f64,
}

/// A blossom (2-matching) inequality over the symmetric graph: its edges (i < j) and its
/// right-hand side |H| + (k − 1)/2. Valid for every tour, so any multiplier ≥ 0 keeps the
/// Lagrangian bound valid.
struct Blossom {
    edges: Vec<(usize, usize)>,
    rhs: f64,
}

enum Undo {
    State(usize, u8),
    Forced {
        a: usize,
        b: usize,
        ea: usize,
        eb: usize,
        old_ea: usize,
        old_eb: usize,
    },
}

impl<'c> Search<'c> {
    #[inline(always)]
    fn idx(&self, i: usize, j: usize) -> usize {
        i * self.n + j
    }

    #[inline(always)]
    fn allowed(&self, i: usize, j: usize) -> bool {
        let s = self.state[self.idx(i, j)];
        s == FORCED
            || (s == FREE
                && self.w[self.idx(i, j)].is_finite()
                && self.fdeg[i] < 2
                && self.fdeg[j] < 2)
    }

    fn set_state(&mut self, i: usize, j: usize, s: u8) {
        let (a, b) = (self.idx(i, j), self.idx(j, i));
        self.trail.push(Undo::State(a, self.state[a]));
        self.trail.push(Undo::State(b, self.state[b]));
        self.state[a] = s;
        self.state[b] = s;
    }

    /// Forces edge (a, b); false if that is impossible (degree 3 or a premature cycle).
    fn force(&mut self, a: usize, b: usize) -> bool {
        if self.state[self.idx(a, b)] == FORCED {
            return true;
        }
        if self.state[self.idx(a, b)] == EXCLUDED
            || self.fdeg[a] >= 2
            || self.fdeg[b] >= 2
            || !self.w[self.idx(a, b)].is_finite()
        {
            return false;
        }
        let (ea, eb) = (self.end_of[a], self.end_of[b]);
        if ea == b && self.forced_edges + 1 < self.n {
            return false; // would close a cycle short of a tour
        }
        self.set_state(a, b, FORCED);
        self.trail.push(Undo::Forced {
            a,
            b,
            ea,
            eb,
            old_ea: self.end_of[ea],
            old_eb: self.end_of[eb],
        });
        self.fdeg[a] += 1;
        self.fdeg[b] += 1;
        self.end_of[ea] = eb;
        self.end_of[eb] = ea;
        self.forced_edges += 1;
        true
    }

    fn undo_to(&mut self, mark: usize) {
        while self.trail.len() > mark {
            match self.trail.pop() {
                Some(Undo::State(k, s)) => self.state[k] = s,
                Some(Undo::Forced {
                    a,
                    b,
                    ea,
                    eb,
                    old_ea,
                    old_eb,
                }) => {
                    self.end_of[eb] = old_eb;
                    self.end_of[ea] = old_ea;
                    self.fdeg[a] -= 1;
                    self.fdeg[b] -= 1;
                    self.forced_edges -= 1;
                }
                None => break,
            }
        }
    }

    /// The Lagrangian weight of edge (i, j): its cost, the node penalties and the multipliers
    /// of the blossoms it belongs to.
    #[inline(always)]
    fn lw(&self, i: usize, j: usize, pi: &[f64]) -> f64 {
        let k = self.idx(i, j);
        self.w[k] + self.extra[k] + pi[i] + pi[j]
    }

    /// The modified cost that orders edges in the 1-tree: the Lagrangian weight for a free edge,
    /// −∞ for a forced one. (A finite offset such as −10¹² would lose to costs or penalties of
    /// that size and let a forced edge drop out of the tree; −∞ cannot. Values are always
    /// summed from [`Self::lw`], so the −∞ never enters arithmetic.)
    #[inline(always)]
    fn wmod(&self, i: usize, j: usize, pi: &[f64]) -> f64 {
        if self.state[self.idx(i, j)] == FORCED {
            f64::NEG_INFINITY
        } else {
            self.lw(i, j, pi)
        }
    }

    /// Brings `extra` in line with the cut and blossom multipliers in `pi[n..]`.
    fn sync_blossoms(&mut self, pi: &[f64]) {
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
    fn constant(&self, pi: &[f64]) -> f64 {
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
    fn blossom_gaps(&mut self, out: &mut Vec<f64>) {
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
    fn cuts_hold(&self, gaps: &[f64]) -> bool {
        gaps[..self.locals.len()].iter().all(|&g| g <= 0.0)
    }

    /// Σ μ·(rhs − x) over the blossoms, for `gaps` from [`Self::blossom_gaps`]: how far a tour's
    /// cost exceeds its Lagrangian value (a tour with zero slack is optimal for its subproblem).
    fn slack(&self, gaps: &[f64], pi: &[f64]) -> f64 {
        gaps.iter().zip(&pi[self.n..]).map(|(g, mu)| -g * mu).sum()
    }

    /// One round of blossom separation from `pi`: a short, gentle ascent whose 1-trees average
    /// to an approximate LP solution, then separation on that average unless the ascent's bound
    /// already reached `enough`. Returns the ascent's bound and whether blossoms were added
    /// (then `pi` holds a zero multiplier for each).
    fn blossom_round(&mut self, pi: &mut Vec<f64>, enough: f64) -> (Option<f64>, bool) {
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
    fn index_blossoms(&mut self) {
        self.edge_blossoms.iter_mut().for_each(Vec::clear);
        for (c, bl) in self.blossoms.iter().enumerate() {
            for &(i, j) in &bl.edges {
                self.edge_blossoms[i * self.n + j].push(c as u32);
            }
        }
    }

    /// Minimum 1-tree under penalties `pi`: returns its Lagrangian value, or `None` when the
    /// allowed edges do not connect the graph. Fills `deg` and `tree`.
    fn one_tree(&mut self, pi: &[f64]) -> Option<f64> {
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
    fn close_one_tree(&mut self, pi: &[f64], mut value: f64, sparse: bool) -> Option<f64> {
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
    fn go_sparse(&mut self) {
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

    fn one_tree_sparse(&mut self, pi: &[f64]) -> Option<f64> {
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

    fn tol(&self) -> f64 {
        1e-9 * self.ub.abs().max(1.0)
    }

    /// Subgradient ascent from `pi` (updated in place to the best penalties found). Returns the
    /// best bound, or `None` if the subproblem is infeasible; records a tour it finds.
    fn ascent(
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

    /// Adds the blossom inequalities violated by the averaged 1-trees `sum / count` (Padberg
    /// and Hong's heuristic: a handle is a connected component of the fractional edges, its
    /// teeth the integral edges leaving it; an odd number ≥ 3 of disjoint teeth makes a
    /// blossom). Returns how many were added.
    fn separate(&mut self, sum: &[f64], count: f64) -> usize {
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
    fn eliminate(&mut self, pi: &[f64], record: bool) {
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

    fn exclude(&mut self, i: usize, j: usize, record: bool) {
        if record {
            self.set_state(i, j, EXCLUDED);
        } else {
            let (k, k2) = (self.idx(i, j), self.idx(j, i));
            self.state[k] = EXCLUDED;
            self.state[k2] = EXCLUDED;
        }
    }

    fn out_of_budget(&mut self) -> bool {
        if self.stopped.is_some() {
            return true;
        }
        if self.node_limit.is_some_and(|l| self.nodes >= l) {
            self.stopped = Some(Status::NodeLimit);
        } else if self.nodes.is_multiple_of(8) && self.deadline.passed(self.clock) {
            self.stopped = Some(Status::TimeLimit);
        }
        self.stopped.is_some()
    }

    /// Closes a part of the search space whose tours all cost at least `bound`.
    fn close(&mut self, bound: f64) {
        self.proven = self.proven.min(bound);
    }

    /// Depth-first branch and bound below the current edge states, starting from penalties at
    /// `depth`. `parent_bound` is a lower bound on every tour below (the parent's bound).
    fn branch(&mut self, depth: usize, parent_bound: f64) {
        if self.out_of_budget() {
            // Left unexplored: only the parent's bound is known for it.
            self.close(parent_bound);
            return;
        }
        self.nodes += 1;
        let mut pi = std::mem::take(&mut self.pis[depth]);
        let iters = self.node_iterations;
        // A bold first step matters: measured on the paper's row at N = 100, λ = 2 needs about
        // a tenth of the search nodes that λ = 0.5 needs.
        let n = self.n;
        pi.resize(n + self.locals.len() + self.blossoms.len(), 0.0);
        self.profiling = self.cut_branching;
        if self.profiling {
            self.profile.iter_mut().for_each(|x| *x = 0.0);
            self.profile_count = 0;
        }
        let bound = self.ascent(&mut pi, iters, 2.0, 5);
        self.profiling = false;
        let Some(mut bound) = bound else {
            // No 1-tree exists under these edge states: no tour either.
            self.pis[depth] = pi;
            return;
        };
        // Near the root, where a stronger bound saves the most, look for blossoms violated
        // under this node's edge states (they are valid for every tour, so they join the list).
        if depth < self.blossom_depth && bound < self.ub - self.tol() {
            let (again, added) = self.blossom_round(&mut pi, self.ub - self.tol());
            bound = bound.max(again.unwrap_or(f64::INFINITY));
            if added {
                let stronger = self.ascent(&mut pi, 3 * iters, 1.0, 10);
                bound = bound.max(stronger.unwrap_or(f64::INFINITY));
            }
        }
        // The child's penalties start at the parent's, so its bound is at least the parent's;
        // the max only guards against rounding.
        let bound = bound.max(parent_bound);
        let mut gaps = Vec::new();
        let tour = self.one_tree(&pi).is_some() && self.deg.iter().all(|&d| d == 2);
        self.blossom_gaps(&mut gaps);
        let slack = self.slack(&gaps, &pi);
        if bound >= self.ub - self.tol() || (tour && self.cuts_hold(&gaps) && slack <= self.tol()) {
            // Pruned by its bound, or its 1-tree is a tour with no slack blossom multiplier
            // (then the tour is this subtree's optimum and `bound` is its cost).
            self.close(bound);
            self.pis[depth] = pi;
            return;
        }
        if tour {
            // A tour whose blossom multipliers are slack: it is not proven optimal here, so
            // branch on its free edge with the largest blossom weight (exclude it / force it).
            let pick = self
                .tree
                .iter()
                .filter(|&&(a, b)| self.state[self.idx(a, b)] == FREE)
                .max_by(|x, y| {
                    self.extra[self.idx(x.0, x.1)].total_cmp(&self.extra[self.idx(y.0, y.1)])
                })
                .copied();
            let Some((a, b)) = pick else {
                // Every edge of the tour is forced: the tour is this subtree's only one.
                self.close(bound);
                self.pis[depth] = pi;
                return;
            };
            self.children(
                depth,
                &pi,
                bound,
                a,
                vec![(vec![], vec![b]), (vec![b], vec![])],
            );
            self.pis[depth] = pi;
            return;
        }
        // Reduced-cost fixing for this subtree (undone on backtrack); leaves the tree in place.
        let fixed = self.trail.len();
        self.eliminate(&pi, true);
        if let Some(cut) = self.pick_cut() {
            self.cut_branches += 1;
            self.cut_children(depth, &pi, bound, cut);
            self.undo_to(fixed);
            self.pis[depth] = pi;
            return;
        }
        // Branch on the node of highest degree and two of its free tree edges.
        let Some(v) = (0..self.n)
            .filter(|&v| self.deg[v] > 2)
            .max_by_key(|&v| self.deg[v])
        else {
            // Unreachable (a 1-tree that is not a tour has a node of degree > 2); closing the
            // subtree with its bound keeps the certificate honest if it ever happens.
            self.close(bound);
            self.undo_to(fixed);
            self.pis[depth] = pi;
            return;
        };
        let mut free: Vec<(f64, usize)> = self
            .tree
            .iter()
            .filter_map(|&(a, b)| {
                let o = if a == v {
                    b
                } else if b == v {
                    a
                } else {
                    return None;
                };
                (self.state[self.idx(v, o)] == FREE).then(|| (self.wmod(v, o, &pi), o))
            })
            .collect();
        free.sort_by(|a, b| b.0.total_cmp(&a.0));
        let children: Vec<(Vec<usize>, Vec<usize>)> = match free.as_slice() {
            // Unreachable (v has degree > 2 but at most 2 forced edges); see above.
            [] => {
                self.close(bound);
                Vec::new()
            }
            [(_, e1)] => vec![(vec![], vec![*e1]), (vec![*e1], vec![])],
            [(_, e1), (_, e2), ..] if self.fdeg[v] == 0 => vec![
                (vec![], vec![*e1]),
                (vec![*e1], vec![*e2]),
                (vec![*e1, *e2], vec![]),
            ],
            [(_, e1), ..] => vec![(vec![], vec![*e1]), (vec![*e1], vec![])],
        };
        self.children(depth, &pi, bound, v, children);
        self.undo_to(fixed);
        self.pis[depth] = pi;
    }

    /// The prefix set S_k (of which order, and k) to branch on: the one whose crossings by the
    /// last ascent's 1-trees average closest to 3 (within `CUT_WINDOW`), and not already
    /// constrained here; from the sweep by cost from S if it has one, else from the first
    /// path's tour.
    fn pick_cut(&mut self) -> Option<(usize, usize)> {
        if !self.cut_branching || self.profile_count == 0 {
            return None;
        }
        let count = f64::from(self.profile_count);
        let mut best: Option<(f64, usize, usize)> = None;
        for o in 0..self.orders.len() {
            if best.is_some() {
                break; // an earlier order is preferred
            }
            let mut run = 0.0;
            for k in 1..self.n {
                run += self.profile[o * (self.n + 1) + k];
                let off = (run / count - 3.0).abs();
                if off < CUT_WINDOW
                    && best.is_none_or(|(b, _, _)| off < b)
                    && !self.locals.iter().any(|c| c.order == o && c.k == k)
                {
                    best = Some((off, o, k));
                }
            }
        }
        best.map(|(_, o, k)| (o, k))
    }

    /// Searches the two children of a cut branch on S_k of order `order`: crossed exactly
    /// twice, then at least four times.
    fn cut_children(&mut self, depth: usize, pi: &[f64], bound: f64, (order, k): (usize, usize)) {
        if self.pis.len() <= depth + 1 {
            self.pis.push(Vec::new());
        }
        let n = self.n;
        let pos = &self.orders[order];
        let crosses = |a: u32, b: u32| (pos[a as usize] < k) != (pos[b as usize] < k);
        let mut edges: Vec<(usize, usize)> = self
            .cand
            .iter()
            .filter(|&&(a, b)| crosses(a, b))
            .map(|&(a, b)| (a as usize, b as usize))
            .collect();
        edges.extend(
            self.zero
                .iter()
                .filter(|&&b| crosses(0, b))
                .map(|&b| (0, b as usize)),
        );
        let l = self.locals.len();
        for (coef, rhs) in [(1.0, 2.0), (-1.0, -4.0)] {
            self.locals.push(Cut {
                order,
                k,
                edges: edges.clone(),
                coef,
                rhs,
            });
            self.local_applied.push(0.0);
            let child = &mut self.pis[depth + 1];
            child.clear();
            child.extend_from_slice(&pi[..n + l]);
            child.push(0.0);
            child.extend_from_slice(&pi[n + l..]);
            self.branch(depth + 1, bound);
            // Take the cut's multiplier out of the edge weights before dropping it.
            if let (Some(c), Some(mu)) = (self.locals.pop(), self.local_applied.pop()) {
                let d = mu * c.coef;
                if d != 0.0 {
                    add_to_edges(&mut self.extra, n, &c.edges, -d);
                }
            }
            if self.stopped.is_some() {
                self.close(bound);
                break;
            }
        }
    }

    /// Searches the children of a node with bound `bound` and penalties `pi`: each child forces
    /// the edges from `v` to its first list and excludes those to its second.
    fn children(
        &mut self,
        depth: usize,
        pi: &[f64],
        bound: f64,
        v: usize,
        children: Vec<(Vec<usize>, Vec<usize>)>,
    ) {
        if self.pis.len() <= depth + 1 {
            self.pis.push(Vec::new());
        }
        for (force, exclude) in children {
            let mark = self.trail.len();
            let mut ok = true;
            for &o in &force {
                ok &= self.force(v, o);
            }
            for &o in &exclude {
                if ok && self.state[self.idx(v, o)] == FREE {
                    self.set_state(v, o, EXCLUDED);
                }
            }
            if ok {
                self.pis[depth + 1].clear();
                self.pis[depth + 1].extend_from_slice(pi);
                self.branch(depth + 1, bound);
            }
            self.undo_to(mark);
            if self.stopped.is_some() {
                // The children not yet searched keep this node's bound.
                self.close(bound);
                break;
            }
        }
    }
}

impl HeldKarp {
    /// A solver with validated settings.
    pub fn new(settings: ExactSettings) -> Result<Self, PlanError> {
        settings.validate()?;
        Ok(Self { settings })
    }

    /// Solves with the system clock.
    pub fn solve(&self, p: &PathProblem) -> Result<PathResult, PlanError> {
        self.solve_with(p, &MonotonicClock::new())
    }

    /// Solves with an injected clock.
    ///
    /// The status is `Optimal` only with a certificate: every part of the search space was
    /// closed with a lower bound no smaller than the path's length (to a relative 10⁻⁹), and
    /// `lower_bound` is the smallest of those bounds (at most the length). A time or node limit
    /// returns the best path found with the bound proven so far.
    pub fn solve_with(&self, p: &PathProblem, clock: &dyn Clock) -> Result<PathResult, PlanError> {
        let t0 = clock.now();
        if let Some(r) = p.trivial() {
            return Ok(r);
        }
        let deadline = Deadline::after(clock, self.settings.time_limit);
        // Incumbent: the default planner's path. When the root does not prove it, a few more
        // runs (seeds seed + 1, …) try for a better one before the search (see `search`).
        let start = self
            .heuristic(p, 0..1, clock)
            .unwrap_or_else(|| (0..p.len()).collect());
        Ok(self.search(p, start, true, clock, t0, deadline))
    }

    /// The best path of the default planner over the seeds `seed + k` for `k` in `runs`, each
    /// with a sixteenth of the time limit (a quarter in all).
    fn heuristic(
        &self,
        p: &PathProblem,
        runs: std::ops::Range<u64>,
        clock: &dyn Clock,
    ) -> Option<Vec<usize>> {
        let mut best: Option<(f64, Vec<usize>)> = None;
        for k in runs {
            let Ok(mut h) = Memetic::new(MemeticSettings {
                ga: PaperGaSettings {
                    seed: self.settings.seed.wrapping_add(k),
                    ..PaperGaSettings::default()
                },
                kicks: None,
                time_limit: self
                    .settings
                    .time_limit
                    .map(|l| l / (4 * HEURISTIC_RUNS as u32)),
            }) else {
                break;
            };
            let Ok(r) = h.solve_with(p, clock) else {
                break;
            };
            let order = r.order;
            let length = p.length(&order);
            if best.as_ref().is_none_or(|(l, _)| length < *l) {
                best = Some((length, order));
            }
        }
        best.map(|(_, o)| o)
    }

    /// Solves from a given first incumbent (a 0-based waypoint order, e.g. the previous plan)
    /// instead of the heuristic's, on an injected clock; the order is first polished by 2-opt
    /// and Or-opt ([`ExactSettings::polish_start`]; never made longer: a poor first incumbent
    /// prunes little — from a reversed row of 57 flowers, 8× the optimum, 50 000 nodes did not
    /// improve on it). Rejects an order that is not a permutation of the waypoints.
    pub fn solve_from(
        &self,
        p: &PathProblem,
        initial: &[usize],
        clock: &dyn Clock,
    ) -> Result<PathResult, PlanError> {
        if !p.is_valid_order(initial) {
            return Err(PlanError::Setting {
                setting: "initial order",
                message: format!(
                    "must list each of the {} waypoints (0-based) exactly once, got {} entries",
                    p.len(),
                    initial.len()
                ),
            });
        }
        let t0 = clock.now();
        if let Some(r) = p.trivial() {
            return Ok(r);
        }
        let deadline = Deadline::after(clock, self.settings.time_limit);
        let mut start = initial.to_vec();
        if self.settings.polish_start {
            let mut ls = LocalSearch::new(p);
            ls.load(initial);
            ls.polish();
            ls.order_into(&mut start);
            if p.length(&start) >= p.length(initial) {
                start.clear();
                start.extend_from_slice(initial);
            }
        }
        Ok(self.search(p, start, false, clock, t0, deadline))
    }

    /// The branch and bound from the incumbent `start`; with `more_heuristics`, more runs of the
    /// default planner when the root bound does not prove `start`.
    fn search(
        &self,
        p: &PathProblem,
        mut start: Vec<usize>,
        more_heuristics: bool,
        clock: &dyn Clock,
        t0: Duration,
        deadline: Deadline,
    ) -> PathResult {
        let m = p.nodes();
        let sym = p.is_symmetric();
        let n = if sym { m } else { 2 * m };
        let mut w = vec![f64::INFINITY; n * n];
        let mut forced = Vec::new();
        if sym {
            for i in 0..m {
                for j in 0..m {
                    if i != j {
                        w[i * n + j] = p.cost(i, j);
                    }
                }
            }
            // The closing edge E–S is forced and costs nothing: the path never travels it, so a
            // tour's cost is exactly its path's length. (With its real length d(S, E) every
            // bound would be too high by d(S, E) and "prove" any path.)
            w[m - 1] = 0.0;
            w[(m - 1) * n] = 0.0;
            forced.push((0, m - 1));
        } else {
            // In-node i, out-node i + m; arc i → j becomes edge (i + m, j).
            for i in 0..m {
                forced.push((i, i + m));
                w[i * n + i + m] = 0.0;
                w[(i + m) * n + i] = 0.0;
                for j in 0..m {
                    let allowed = i != j && j != 0 && i != m - 1;
                    if allowed {
                        w[(i + m) * n + j] = p.cost(i, j);
                        w[j * n + i + m] = p.cost(i, j);
                    }
                }
            }
            // The closing arc E → S.
            w[(2 * m - 1) * n] = 0.0;
            w[2 * m - 1] = 0.0;
            forced.push((2 * m - 1, 0));
        }
        // The waypoints by their cost from S: on a row, its prefix sets are slices across it.
        let mut by_cost: Vec<usize> = (0..p.len()).collect();
        by_cost.sort_by(|&a, &b| p.cost(0, a + 1).total_cmp(&p.cost(0, b + 1)));
        let sweep = first_tour_positions(&by_cost, m, sym);
        let mut s = Search {
            n,
            w,
            state: vec![FREE; n * n],
            fdeg: vec![0; n],
            end_of: (0..n).collect(),
            forced_edges: 0,
            trail: Vec::new(),
            key: vec![0.0; n],
            parent: vec![0; n],
            in_tree: vec![false; n],
            deg: vec![0; n],
            tree: Vec::with_capacity(n),
            ub: p.length(&start) + 1e-9 * p.length(&start).abs().max(1.0),
            best_tour: Vec::new(),
            nodes: 0,
            iterations: 0,
            node_limit: self.settings.node_limit,
            deadline,
            clock,
            stopped: None,
            proven: f64::INFINITY,
            node_iterations: self.settings.node_iterations,
            blossom_depth: self.settings.blossom_depth,
            pis: vec![vec![0.0; n]],
            sparse: false,
            cand: Vec::new(),
            zero: Vec::new(),
            sorted: Vec::new(),
            uf: Vec::new(),
            blossoms: Vec::new(),
            candidate: Vec::new(),
            extra: vec![0.0; n * n],
            applied: Vec::new(),
            edge_blossoms: vec![Vec::new(); n * n],
            average: None,
            locals: Vec::new(),
            local_applied: Vec::new(),
            cut_branching: self.settings.cut_branching,
            cut_branches: 0,
            orders: vec![sweep, first_tour_positions(&start, m, sym)],
            profile: vec![0.0; 2 * (n + 1)],
            profile_count: 0,
            profiling: false,
        };
        for (a, b) in forced {
            let ok = s.force(a, b);
            debug_assert!(ok);
        }
        for i in 0..n {
            s.state[i * n + i] = EXCLUDED;
        }
        // Root: long ascent, then reduced-cost elimination, then search.
        let mut pi = vec![0.0; n];
        let iterations = self.settings.root_iterations + 10 * n;
        let mut root_bound = s.ascent(&mut pi, iterations, 2.0, 20);
        if more_heuristics
            && root_bound.is_some_and(|b| b < s.ub - s.tol())
            && let Some(alt) = self.heuristic(p, 1..HEURISTIC_RUNS, clock)
        {
            // A better first path prunes more: on the paper's rows one seed is often 0.1–0.5 %
            // off the optimum.
            let length = p.length(&alt);
            if length < s.ub - s.tol() {
                s.ub = length + 1e-9 * length.abs().max(1.0);
                s.best_tour.clear();
                start = alt;
                s.orders[1] = first_tour_positions(&start, m, sym);
            }
        }
        for _ in 0..self.settings.blossom_rounds {
            let Some(b) = root_bound.filter(|&b| b < s.ub - s.tol()) else {
                break;
            };
            let (again, added) = s.blossom_round(&mut pi, f64::INFINITY);
            if !added {
                root_bound = again.map(|a| a.max(b));
                break;
            }
            root_bound = s.ascent(&mut pi, iterations, 1.0, 20).map(|a| a.max(b));
        }
        s.pis = vec![vec![0.0; pi.len()]];
        match root_bound {
            // Complete graphs with finite costs always have a 1-tree; if not, prove nothing.
            None => s.close(f64::NEG_INFINITY),
            Some(b) if b >= s.ub - s.tol() => s.close(b),
            Some(b) => {
                s.eliminate(&pi, false);
                s.go_sparse();
                s.pis[0].copy_from_slice(&pi);
                s.branch(0, b);
            }
        }
        let order = match tour_to_order(&s.best_tour, m, sym) {
            Some(o) if p.is_valid_order(&o) => o,
            _ => start,
        };
        let stats = Stats {
            iterations: s.iterations,
            nodes: s.nodes,
            cuts: s.cut_branches,
            seconds: secs(clock.now().saturating_sub(t0)),
        };
        let mut r = p.result(order, Status::Feasible, None, stats);
        // Every bound is a valid lower bound; the best of the root's and the search's holds.
        let lower = root_bound
            .unwrap_or(f64::NEG_INFINITY)
            .max(s.proven)
            .min(r.length);
        r.status = match s.stopped {
            Some(limit) => limit,
            None if lower >= r.length - 1e-9 * r.length.abs().max(1.0) => Status::Optimal,
            // The search ended without closing every part above the path (cannot happen when the
            // bookkeeping is right): the path stands, unproven.
            None => Status::Feasible,
        };
        r.lower_bound = lower.is_finite().then_some(lower);
        r
    }
}

/// The position of every node of the symmetric graph on the tour of the path `order` (S first,
/// then the waypoints, E last; in-node before out-node when asymmetric).
fn first_tour_positions(order: &[usize], m: usize, sym: bool) -> Vec<usize> {
    let nodes = std::iter::once(0)
        .chain(order.iter().map(|&o| o + 1))
        .chain(std::iter::once(m - 1));
    let n = if sym { m } else { 2 * m };
    let mut pos = vec![0; n];
    let mut at = 0;
    for v in nodes {
        pos[v] = at;
        at += 1;
        if !sym {
            pos[v + m] = at;
            at += 1;
        }
    }
    pos
}

/// Adds `d` to both entries (i, j) and (j, i) of the n × n matrix `extra` for every edge of
/// `edges`: a constraint's multiplier change, on the edges it covers.
fn add_to_edges(extra: &mut [f64], n: usize, edges: &[(usize, usize)], d: f64) {
    for &(i, j) in edges {
        extra[i * n + j] += d;
        extra[j * n + i] += d;
    }
}

/// The root of `x` in the union–find forest `uf`, halving the path on the way.
fn find(uf: &mut [u32], mut x: u32) -> u32 {
    while uf[x as usize] != x {
        let p = uf[x as usize];
        uf[x as usize] = uf[p as usize];
        x = p;
    }
    x
}

/// Reads the waypoint order off a tour of the symmetric graph (`None` for no tour).
fn tour_to_order(tour: &[(usize, usize)], m: usize, sym: bool) -> Option<Vec<usize>> {
    if tour.is_empty() {
        return None;
    }
    let n = if sym { m } else { 2 * m };
    let mut adj = vec![[usize::MAX; 2]; n];
    for &(a, b) in tour {
        for (x, y) in [(a, b), (b, a)] {
            if adj[x][0] == usize::MAX {
                adj[x][0] = y;
            } else {
                adj[x][1] = y;
            }
        }
    }
    // Walk from S (node 0) away from E.
    let end = if sym { m - 1 } else { 2 * m - 1 };
    let mut prev = 0;
    let mut cur = if adj[0][0] == end {
        adj[0][1]
    } else {
        adj[0][0]
    };
    let mut order = Vec::with_capacity(m - 2);
    for _ in 0..n {
        if cur == end || cur == usize::MAX || cur == 0 {
            break;
        }
        // Symmetric: every node met is a waypoint. Asymmetric: only in-nodes 1..m−1 are.
        if sym || (cur < m && cur != 0 && cur != m - 1) {
            order.push(cur - 1);
        }
        let next = if adj[cur][0] == prev {
            adj[cur][1]
        } else {
            adj[cur][0]
        };
        prev = cur;
        cur = next;
    }
    Some(order)
}
