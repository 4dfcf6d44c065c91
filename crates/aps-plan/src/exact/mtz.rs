//! The paper's exact baseline: the Miller–Tucker–Zemlin mixed-integer program (SPEC 2.2), solved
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

/// The MTZ solver.
#[derive(Debug, Clone)]
pub struct Mtz {
    settings: MtzSettings,
}

impl Mtz {
    /// A solver with the given settings.
    pub fn new(settings: MtzSettings) -> Self {
        Self { settings }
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
        let m = n + 2;
        let end = m - 1;
        let mut lp = Problem::new(OptimizationDirection::Minimize);
        // x[i][j] for allowed arcs.
        let mut x: Vec<Option<Variable>> = vec![None; m * m];
        for i in 0..end {
            for j in 1..m {
                if i != j && !(i == 0 && j == end) {
                    x[i * m + j] = Some(lp.add_binary_var(p.cost(i, j)));
                }
            }
        }
        let u: Vec<Variable> = (0..n).map(|_| lp.add_var(0.0, (1.0, n as f64))).collect();
        let arcs = |pred: &dyn Fn(usize, usize) -> bool| -> Vec<(Variable, f64)> {
            (0..m)
                .flat_map(|i| (0..m).map(move |j| (i, j)))
                .filter(|&(i, j)| pred(i, j))
                .filter_map(|(i, j)| x[i * m + j].map(|v| (v, 1.0)))
                .collect()
        };
        lp.add_constraint(arcs(&|i, _| i == 0), ComparisonOp::Eq, 1.0);
        lp.add_constraint(arcs(&|_, j| j == end), ComparisonOp::Eq, 1.0);
        for k in 1..=n {
            lp.add_constraint(arcs(&|_, j| j == k), ComparisonOp::Eq, 1.0);
            lp.add_constraint(arcs(&|i, _| i == k), ComparisonOp::Eq, 1.0);
        }
        let nf = n as f64;
        for i in 1..=n {
            for j in 1..=n {
                if let (true, Some(v)) = (i != j, x[i * m + j]) {
                    lp.add_constraint(
                        [(u[i - 1], 1.0), (u[j - 1], -1.0), (v, nf)],
                        ComparisonOp::Le,
                        nf - 1.0,
                    );
                }
            }
        }
        let mut opts = SolveOptions::default();
        opts.time_limit = self.settings.time_limit;
        opts.node_limit = self.settings.node_limit;
        if self.settings.warm_start {
            let order = Memetic::new(MemeticSettings::default())
                .map(|mut h| h.solve_with(p, clock).order)
                .unwrap_or_else(|_| (0..n).collect());
            let mut hint = Vec::new();
            let mut prev = 0;
            for (k, &w) in order.iter().enumerate() {
                if let Some(v) = x[prev * m + w + 1] {
                    hint.push((v, 1.0));
                }
                hint.push((u[w], (k + 1) as f64));
                prev = w + 1;
            }
            if let Some(v) = x[prev * m + end] {
                hint.push((v, 1.0));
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
        // Follow the arcs from S.
        let mut order = Vec::with_capacity(n);
        let mut cur = 0;
        for _ in 0..n {
            let next = (1..=n).find(|&j| x[cur * m + j].is_some_and(|v| sol.var_value(v) > 0.5));
            match next {
                Some(j) => {
                    order.push(j - 1);
                    cur = j;
                }
                None => break,
            }
        }
        if !p.is_valid_order(&order) {
            return Err(PlanError::Backend(format!(
                "microlp returned an assignment that is not a path ({} of {n} waypoints reached)",
                order.len()
            )));
        }
        let bound = if status == Status::Optimal {
            Some(p.length(&order))
        } else {
            stats_ml.best_bound
        };
        Ok(p.result(order, status, bound, stats(clock.now().saturating_sub(t0))))
    }
}
