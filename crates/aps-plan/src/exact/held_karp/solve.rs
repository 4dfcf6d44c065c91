//! The solver's entry points: the first incumbent (the default planner's runs, polished), the
//! search's set-up, and the certified result.

use std::time::Duration;

use aps_core::clock::{Clock, Deadline, MonotonicClock};

use super::{EXCLUDED, ExactSettings, FREE, HEURISTIC_RUNS, HeldKarp, Search};
use crate::ga::{Memetic, MemeticSettings, PaperGaSettings};
use crate::local::LocalSearch;
use crate::problem::{PathProblem, PathResult, PlanError, Stats, Status, secs};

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
                effort: crate::Effort::Quick,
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
