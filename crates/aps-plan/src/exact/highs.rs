//! Exact solvers on the HiGHS MILP solver (cargo feature `highs`, off by default: it compiles
//! HiGHS from C++, about 10 minutes on 2 cores, and needs libclang-dev).
//!
//! - [`HighsMtz`]: the paper's MTZ model (formulation §2.2) on HiGHS instead of microlp.
//! - [`HighsDfj`]: the Dantzig–Fulkerson–Johnson model for symmetric costs with subtour cuts
//!   added lazily: solve the degree-constrained MILP, cut every subtour of its solution with
//!   x(E(C)) ≤ |C| − 1, and re-solve until the solution is one path. Its LP relaxation is the
//!   subtour LP, far stronger than MTZ's.

use std::num::NonZeroU32;
use std::time::Duration;

use highs::{Col, HighsModelStatus, Model, RowProblem, Sense};

use aps_core::clock::{Clock, MonotonicClock};

use crate::exact::mtz::MtzModel;
use crate::ga::{Memetic, MemeticSettings};
use crate::problem::{PathProblem, PathResult, PlanError, Stats, Status, secs};

/// Settings of the HiGHS solvers.
#[derive(Debug, Clone, PartialEq)]
pub struct HighsSettings {
    /// Stop after this much time with the best path and bound. Default 60 s.
    pub time_limit: Option<Duration>,
    /// Threads HiGHS may use. Default 1 (deterministic, and what an onboard computer spares).
    pub threads: u32,
}

impl Default for HighsSettings {
    fn default() -> Self {
        Self {
            time_limit: Some(Duration::from_secs(60)),
            threads: 1,
        }
    }
}

impl HighsSettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), PlanError> {
        if self.threads == 0 {
            return Err(PlanError::Setting {
                setting: "threads",
                message: "must be at least 1".into(),
            });
        }
        Ok(())
    }
}

fn err(what: &str, e: impl std::fmt::Debug) -> PlanError {
    PlanError::Backend(format!("HiGHS: {what}: {e:?}"))
}

fn configure(model: &mut Model, s: &HighsSettings, left: Option<f64>) -> Result<(), PlanError> {
    model.make_quiet();
    if let Some(t) = left {
        model
            .try_set_option("time_limit", t.max(0.01))
            .map_err(|e| err("time_limit", e))?;
    }
    model.set_threads(NonZeroU32::new(s.threads.max(1)).unwrap_or(NonZeroU32::MIN));
    Ok(())
}

fn status_of(s: HighsModelStatus) -> Status {
    match s {
        HighsModelStatus::Optimal => Status::Optimal,
        HighsModelStatus::ReachedTimeLimit => Status::TimeLimit,
        _ => Status::Feasible,
    }
}

/// DFJ with lazy subtour elimination on HiGHS, for symmetric costs.
#[derive(Debug, Clone, Default)]
pub struct HighsDfj {
    settings: HighsSettings,
}

impl HighsDfj {
    /// A solver with validated settings.
    pub fn new(settings: HighsSettings) -> Result<Self, PlanError> {
        settings.validate()?;
        Ok(Self { settings })
    }

    /// Solves with the system clock.
    pub fn solve(&self, p: &PathProblem) -> Result<PathResult, PlanError> {
        self.solve_with(p, &MonotonicClock::new())
    }

    /// Solves with an injected clock. Asymmetric costs are an error (use [`HighsMtz`]).
    pub fn solve_with(&self, p: &PathProblem, clock: &dyn Clock) -> Result<PathResult, PlanError> {
        let t0 = clock.now();
        if let Some(r) = p.trivial() {
            return Ok(r);
        }
        if !p.is_symmetric() {
            return Err(PlanError::Setting {
                setting: "method",
                message:
                    "the DFJ model needs symmetric costs; use the MTZ model for asymmetric ones"
                        .into(),
            });
        }
        let m = p.nodes();
        let end = m - 1;
        let mut pb = RowProblem::default();
        // x_e for every edge i < j; the closing edge S–E is fixed to 1.
        let mut edges: Vec<(usize, usize, Col)> = Vec::with_capacity(m * (m - 1) / 2);
        for i in 0..m {
            for j in i + 1..m {
                let c = if (i, j) == (0, end) {
                    pb.add_integer_column(0.0, 1.0..=1.0)
                } else {
                    pb.add_integer_column(p.cost(i, j), 0.0..=1.0)
                };
                edges.push((i, j, c));
            }
        }
        for v in 0..m {
            let row: Vec<(Col, f64)> = edges
                .iter()
                .filter(|(i, j, _)| *i == v || *j == v)
                .map(|e| (e.2, 1.0))
                .collect();
            pb.add_row(2.0..=2.0, row);
        }
        // The default planner's path: a MIP start every round (it satisfies every subtour cut)
        // and the answer if time runs out.
        let incumbent = Memetic::new(MemeticSettings::default())
            .and_then(|mut h| h.solve_with(p, clock))
            .map(|r| r.order)
            .unwrap_or_else(|_| (0..p.len()).collect());
        let mut start = vec![0.0; edges.len()];
        {
            let mut on = vec![false; m * m];
            let mut mark = |a: usize, b: usize| on[a.min(b) * m + a.max(b)] = true;
            let mut prev = 0;
            for &w in &incumbent {
                mark(prev, w + 1);
                prev = w + 1;
            }
            mark(prev, end);
            mark(0, end);
            for (k, e) in edges.iter().enumerate() {
                if on[e.0 * m + e.1] {
                    start[k] = 1.0;
                }
            }
        }
        let mut model = pb.optimise(Sense::Minimise);
        let limit = self.settings.time_limit.map(|d| d.as_secs_f64());
        let mut rounds = 0u64;
        let mut cuts = 0u64;
        loop {
            rounds += 1;
            let left = limit.map(|l| l - secs(clock.now().saturating_sub(t0)));
            configure(&mut model, &self.settings, left)?;
            // A rejected start only costs speed.
            let _ = model.try_set_solution(Some(&start), None, None, None);
            let solved = model.try_solve().map_err(|e| err("solve", e))?;
            let status = status_of(solved.status());
            let x = solved.get_solution();
            let cols = x.columns();
            let chosen: Vec<(usize, usize)> = edges
                .iter()
                .filter(|e| cols.get(e.2.index()).is_some_and(|&v| v > 0.5))
                .map(|e| (e.0, e.1))
                .collect();
            let comps = components(m, &chosen);
            let stats = |nodes| Stats {
                iterations: cuts,
                nodes,
                cuts: 0,
                seconds: secs(clock.now().saturating_sub(t0)),
            };
            if status != Status::Optimal {
                // Out of time mid-round: the solution may have subtours; report the bound only.
                let bound = solved
                    .double_info_value(c"mip_dual_bound")
                    .ok()
                    .filter(|b| b.is_finite());
                return Ok(p.result(incumbent, Status::TimeLimit, bound, stats(rounds)));
            }
            if comps.len() == 1 {
                let order = walk(m, &chosen);
                if !p.is_valid_order(&order) {
                    return Err(PlanError::Backend(format!(
                        "HiGHS returned edges that are not a path ({} of {} waypoints)",
                        order.len(),
                        p.len()
                    )));
                }
                let len = p.length(&order);
                return Ok(p.result(order, Status::Optimal, Some(len), stats(rounds)));
            }
            model = Model::from(solved);
            for comp in &comps {
                let mut inside = vec![false; m];
                for &v in comp {
                    inside[v] = true;
                }
                let row: Vec<(Col, f64)> = edges
                    .iter()
                    .filter(|(i, j, _)| inside[*i] && inside[*j])
                    .map(|e| (e.2, 1.0))
                    .collect();
                model
                    .try_add_row(..=(comp.len() as f64 - 1.0), row)
                    .map_err(|e| err("add_row", e))?;
                cuts += 1;
            }
        }
    }
}

/// MTZ (formulation §2.2) on HiGHS.
#[derive(Debug, Clone, Default)]
pub struct HighsMtz {
    settings: HighsSettings,
}

impl HighsMtz {
    /// A solver with validated settings.
    pub fn new(settings: HighsSettings) -> Result<Self, PlanError> {
        settings.validate()?;
        Ok(Self { settings })
    }

    /// Solves with the system clock.
    pub fn solve(&self, p: &PathProblem) -> Result<PathResult, PlanError> {
        self.solve_with(p, &MonotonicClock::new())
    }

    /// Solves with an injected clock (for the reported time; HiGHS keeps its own time limit).
    pub fn solve_with(&self, p: &PathProblem, clock: &dyn Clock) -> Result<PathResult, PlanError> {
        let t0 = clock.now();
        if let Some(r) = p.trivial() {
            return Ok(r);
        }
        let n = p.len();
        let mtz = MtzModel::new(n);
        let mut pb = RowProblem::default();
        let x: Vec<Col> = mtz
            .arcs
            .iter()
            .map(|&(i, j)| pb.add_integer_column(p.cost(i, j), 0.0..=1.0))
            .collect();
        let u: Vec<Col> = (0..n).map(|_| pb.add_column(0.0, 1.0..=n as f64)).collect();
        for row in mtz.degree_rows() {
            pb.add_row(1.0..=1.0, row.iter().map(|&a| (x[a], 1.0)));
        }
        let nf = n as f64;
        for (i, j, a) in mtz.mtz_rows() {
            pb.add_row(..=nf - 1.0, [(u[i], 1.0), (u[j], -1.0), (x[a], nf)]);
        }
        let mut model = pb.optimise(Sense::Minimise);
        configure(
            &mut model,
            &self.settings,
            self.settings.time_limit.map(|d| d.as_secs_f64()),
        )?;
        let solved = model.try_solve().map_err(|e| err("solve", e))?;
        let status = status_of(solved.status());
        let sol = solved.get_solution();
        let cols = sol.columns();
        let order = mtz.follow(|a| cols.get(x[a].index()).is_some_and(|&c| c > 0.5));
        let stats = Stats {
            iterations: u64::try_from(solved.simplex_iteration_count()).unwrap_or(0),
            nodes: 0,
            cuts: 0,
            seconds: secs(clock.now().saturating_sub(t0)),
        };
        if !p.is_valid_order(&order) {
            // Stopped before an incumbent: the identity order, flagged by the status.
            let bound = solved.double_info_value(c"mip_dual_bound").ok();
            return Ok(p.result((0..n).collect(), Status::TimeLimit, bound, stats));
        }
        let bound = if status == Status::Optimal {
            Some(p.length(&order))
        } else {
            solved.double_info_value(c"mip_dual_bound").ok()
        };
        Ok(p.result(order, status, bound, stats))
    }
}

/// Connected components of the graph on `m` nodes with `edges`.
fn components(m: usize, edges: &[(usize, usize)]) -> Vec<Vec<usize>> {
    let mut parent: Vec<usize> = (0..m).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for &(a, b) in edges {
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra != rb {
            parent[ra] = rb;
        }
    }
    let mut by_root: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for v in 0..m {
        let r = find(&mut parent, v);
        by_root.entry(r).or_default().push(v);
    }
    by_root.into_values().collect()
}

/// The waypoint order of a Hamiltonian cycle S → … → E → S given as edges.
fn walk(m: usize, edges: &[(usize, usize)]) -> Vec<usize> {
    let end = m - 1;
    let mut adj = vec![Vec::with_capacity(2); m];
    for &(a, b) in edges {
        adj[a].push(b);
        adj[b].push(a);
    }
    let mut order = Vec::with_capacity(m - 2);
    let (mut prev, mut cur) = (0, adj[0].iter().copied().find(|&v| v != end).unwrap_or(end));
    while cur != end && order.len() < m {
        order.push(cur - 1);
        let next = adj[cur].iter().copied().find(|&v| v != prev).unwrap_or(end);
        prev = cur;
        cur = next;
    }
    order
}
