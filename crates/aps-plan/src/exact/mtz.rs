//! The paper's exact baseline: the Miller–Tucker–Zemlin mixed-integer program (formulation §2.2), solved
//! with the pure-Rust `microlp` branch and bound.
//!
//! Binary x_ij = 1 when the path goes from node i to node j (arcs out of S, between waypoints,
//! and into E; none into S or out of E). Every waypoint has one incoming and one outgoing arc, S
//! one outgoing and E one incoming. Subtours among waypoints are cut by
//! u_i − u_j + n·x_ij ≤ n − 1 with 1 ≤ u_i ≤ n. A free end is the dummy E at zero cost.
//! MTZ's LP relaxation is weak: expect proofs to about 15 waypoints in a second and a stall
//! beyond 20 — that is the point of the comparison.

use std::time::Duration;

use microlp::{
    ComparisonOp, OptimizationDirection, Problem, SolveOptions, TerminationReason, Variable,
};

use aps_core::clock::{Clock, MonotonicClock};

use crate::ga::{Memetic, MemeticSettings};
use crate::problem::{PathProblem, PathResult, PlanError, Stats, Status, secs};

/// Settings of the MTZ solver.
#[derive(Debug, Clone, PartialEq)]
pub struct MtzSettings {
    /// Stop after this much time with the best path and bound. Default 60 s.
    pub time_limit: Option<Duration>,
    /// Stop after this many branch-and-bound nodes. Default `None`.
    pub node_limit: Option<u64>,
    /// Seed the search with the default planner's path. Default false (the paper's plain MTZ).
    pub warm_start: bool,
}

impl Default for MtzSettings {
    fn default() -> Self {
        Self {
            time_limit: Some(Duration::from_secs(60)),
            node_limit: None,
            warm_start: false,
        }
    }
}

/// Largest problem the MTZ model is built for (its size grows as n²).
pub const MTZ_MAX: usize = 200;

/// The MTZ model's structure for n waypoints, whatever the MILP backend: nodes 0 = S,
/// 1..=n waypoints, n + 1 = E; one binary per allowed arc (none into S, out of E or S → E), one
/// order variable uᵢ ∈ [1, n] per waypoint.
pub(crate) struct MtzModel {
    n: usize,
    m: usize,
    /// Arc index of (i, j), or `None` when the arc is not in the model.
    index: Vec<Option<usize>>,
    /// The arcs, in variable order.
    pub(crate) arcs: Vec<(usize, usize)>,
}

impl MtzModel {
    pub(crate) fn new(n: usize) -> Self {
        let m = n + 2;
        let end = m - 1;
        let mut index = vec![None; m * m];
        let mut arcs = Vec::new();
        for i in 0..end {
            for j in 1..m {
                if i != j && !(i == 0 && j == end) {
                    index[i * m + j] = Some(arcs.len());
                    arcs.push((i, j));
                }
            }
        }
        Self { n, m, index, arcs }
    }

    /// The assignment rows, each a set of arcs whose sum is 1: out of S, into E, and into and
    /// out of every waypoint.
    pub(crate) fn degree_rows(&self) -> Vec<Vec<usize>> {
        let select = |pred: &dyn Fn(usize, usize) -> bool| -> Vec<usize> {
            (0..self.arcs.len())
                .filter(|&a| pred(self.arcs[a].0, self.arcs[a].1))
                .collect()
        };
        let end = self.m - 1;
        let mut rows = vec![select(&|i, _| i == 0), select(&|_, j| j == end)];
        for k in 1..=self.n {
            rows.push(select(&|_, j| j == k));
            rows.push(select(&|i, _| i == k));
        }
        rows
    }

    /// The subtour rows u_i − u_j + n·x_ij ≤ n − 1: (waypoint i, waypoint j, arc), 0-based
    /// waypoints.
    pub(crate) fn mtz_rows(&self) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        (1..=self.n).flat_map(move |i| {
            (1..=self.n)
                .filter(move |&j| j != i)
                .filter_map(move |j| self.arc(i, j).map(|a| (i - 1, j - 1, a)))
        })
    }

    /// The arc (i, j), if it is in the model.
    pub(crate) fn arc(&self, i: usize, j: usize) -> Option<usize> {
        self.index[i * self.m + j]
    }

    /// The waypoint order read off the chosen arcs, following them from S.
    pub(crate) fn follow(&self, chosen: impl Fn(usize) -> bool) -> Vec<usize> {
        let mut order = Vec::with_capacity(self.n);
        let mut cur = 0;
        for _ in 0..self.n {
            let next = (1..=self.n).find(|&j| self.arc(cur, j).is_some_and(&chosen));
            match next {
                Some(j) => {
                    order.push(j - 1);
                    cur = j;
                }
                None => break,
            }
        }
        order
    }
}

/// The MTZ solver.
#[derive(Debug, Clone)]
pub struct Mtz {
    settings: MtzSettings,
}

impl MtzSettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), PlanError> {
        if self.node_limit == Some(0) {
            return Err(PlanError::Setting {
                setting: "node_limit",
                message: "must be at least 1 (or none)".into(),
            });
        }
        Ok(())
    }
}

impl Mtz {
    /// A solver with validated settings.
    pub fn new(settings: MtzSettings) -> Result<Self, PlanError> {
        settings.validate()?;
        Ok(Self { settings })
    }

    /// Solves with the system clock.
    pub fn solve(&self, p: &PathProblem) -> Result<PathResult, PlanError> {
        self.solve_with(p, &MonotonicClock::new())
    }

    /// Solves with an injected clock (used for the reported time; microlp keeps its own time
    /// limit).
    pub fn solve_with(&self, p: &PathProblem, clock: &dyn Clock) -> Result<PathResult, PlanError> {
        let t0 = clock.now();
        if let Some(r) = p.trivial() {
            return Ok(r);
        }
        let n = p.len();
        if n > MTZ_MAX {
            return Err(PlanError::MethodLimit {
                method: "MTZ",
                max: MTZ_MAX,
                n,
            });
        }
        let model = MtzModel::new(n);
        let mut lp = Problem::new(OptimizationDirection::Minimize);
        let x: Vec<Variable> = model
            .arcs
            .iter()
            .map(|&(i, j)| lp.add_binary_var(p.cost(i, j)))
            .collect();
        let u: Vec<Variable> = (0..n).map(|_| lp.add_var(0.0, (1.0, n as f64))).collect();
        for row in model.degree_rows() {
            let expr: Vec<(Variable, f64)> = row.iter().map(|&a| (x[a], 1.0)).collect();
            lp.add_constraint(expr, ComparisonOp::Eq, 1.0);
        }
        let nf = n as f64;
        for (i, j, a) in model.mtz_rows() {
            lp.add_constraint(
                [(u[i], 1.0), (u[j], -1.0), (x[a], nf)],
                ComparisonOp::Le,
                nf - 1.0,
            );
        }
        let mut opts = SolveOptions::default();
        opts.time_limit = self.settings.time_limit;
        opts.node_limit = self.settings.node_limit;
        if self.settings.warm_start {
            let order = Memetic::new(MemeticSettings::default())
                .and_then(|mut h| h.solve_with(p, clock))
                .map(|r| r.order)
                .unwrap_or_else(|_| (0..n).collect());
            let mut hint = Vec::new();
            let mut prev = 0;
            for (k, &w) in order.iter().enumerate() {
                if let Some(a) = model.arc(prev, w + 1) {
                    hint.push((x[a], 1.0));
                }
                hint.push((u[w], (k + 1) as f64));
                prev = w + 1;
            }
            if let Some(a) = model.arc(prev, n + 1) {
                hint.push((x[a], 1.0));
            }
            opts.warm_start = Some(hint);
        }
        let outcome = lp
            .solve_with(opts)
            .map_err(|e| PlanError::Backend(e.to_string()))?;
        let stats_ml = outcome.stats();
        let status = match outcome.termination_reason() {
            TerminationReason::ProvenOptimal => Status::Optimal,
            TerminationReason::TimeLimit => Status::TimeLimit,
            TerminationReason::NodeLimit => Status::NodeLimit,
            _ => Status::Feasible,
        };
        let stats = |t: Duration| Stats {
            iterations: stats_ml.lp_iterations,
            nodes: stats_ml.nodes_solved,
            cuts: 0,
            seconds: secs(t),
        };
        let Some(sol) = outcome.solution() else {
            // Interrupted before any incumbent: fall back to the identity order, flagged by status.
            let order: Vec<usize> = (0..n).collect();
            let r = p.result(
                order,
                status,
                stats_ml.best_bound,
                stats(clock.now().saturating_sub(t0)),
            );
            return Ok(r);
        };
        let order = model.follow(|a| sol.var_value(x[a]) > 0.5);
        if !p.is_valid_order(&order) {
            return Err(PlanError::Backend(format!(
                "microlp returned an assignment that is not a path ({} of {n} waypoints reached)",
                order.len()
            )));
        }
        // microlp's own bound; at a proven optimum it equals the objective (capped at the
        // recomputed length against rounding).
        let length = p.length(&order);
        let bound = match (status, stats_ml.best_bound) {
            (_, Some(b)) => Some(b.min(length)),
            (Status::Optimal, None) => Some(length),
            (_, None) => None,
        };
        Ok(p.result(order, status, bound, stats(clock.now().saturating_sub(t0))))
    }
}
