//! The open-path problem and its result types.
//!
//! Internally every problem has m = n + 2 nodes: node 0 is the start S, nodes 1..=n are the
//! waypoints and node n + 1 is the end E. A free end is a dummy E that every waypoint reaches at
//! zero cost, so every solver works on a path with both ends fixed.

use std::time::Duration;

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use aps_core::flowers::FlowerMap;

/// Largest number of waypoints accepted (the cost matrix is dense: 4096 waypoints is 134 MB).
pub const MAX_WAYPOINTS: usize = 4096;

/// Errors from building or solving a path problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A cost is NaN, infinite or negative.
    #[error("cost from node {from} to node {to} is {value}; costs must be finite and ≥ 0")]
    InvalidCost {
        /// Row (matrix index as given).
        from: usize,
        /// Column.
        to: usize,
        /// The value.
        value: f64,
    },
    /// A point has a non-finite coordinate.
    #[error("{what} has a non-finite coordinate ({x}, {y}, {z})")]
    InvalidPoint {
        /// Which point (`start`, `end`, `waypoint 3`).
        what: String,
        /// x.
        x: f64,
        /// y.
        y: f64,
        /// z.
        z: f64,
    },
    /// The cost matrix is not square or is too small for its start and end.
    #[error("cost matrix: {0}")]
    Matrix(String),
    /// Too many waypoints.
    #[error(
        "{0} waypoints exceed the limit of {MAX_WAYPOINTS}; plan over a receding horizon instead"
    )]
    TooLarge(usize),
    /// The ids do not match the waypoints.
    #[error("got {ids} ids for {waypoints} waypoints")]
    Ids {
        /// Number of ids.
        ids: usize,
        /// Number of waypoints.
        waypoints: usize,
    },
    /// A setting is out of range.
    #[error("invalid setting `{setting}`: {message}")]
    Setting {
        /// The setting.
        setting: &'static str,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// The problem is too large for this method.
    #[error("{method} handles at most {max} waypoints, got {n}; use another method")]
    MethodLimit {
        /// The method.
        method: &'static str,
        /// Its limit.
        max: usize,
        /// The problem's size.
        n: usize,
    },
    /// The MILP backend failed.
    #[error("MILP backend: {0}")]
    Backend(String),
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Proven optimal.
    Optimal,
    /// A valid path without a proof of optimality (heuristics end here).
    Feasible,
    /// The time limit stopped an exact search; the path is the best found.
    TimeLimit,
    /// The node limit stopped an exact search; the path is the best found.
    NodeLimit,
}

impl Status {
    /// The lower-case name used in JSON and text output.
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Optimal => "optimal",
            Status::Feasible => "feasible",
            Status::TimeLimit => "time_limit",
            Status::NodeLimit => "node_limit",
        }
    }
}

/// Work done by a solve.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Iterations (GA generations, local-search kicks, subgradient steps).
    pub iterations: u64,
    /// Branch-and-bound nodes.
    pub nodes: u64,
    /// Branch-and-bound nodes split on a cut rather than on edges (the exact solver).
    #[serde(default)]
    pub cuts: u64,
    /// Time taken (s), as measured by the injected clock.
    pub seconds: f64,
}

/// A solved path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathResult {
    /// Waypoint indices (0-based, in the order the problem was given) in visiting order.
    pub order: Vec<usize>,
    /// The waypoints' ids in visiting order.
    pub ids: Vec<u32>,
    /// Total cost of S → order → E (E's legs cost 0 with a free end).
    pub length: f64,
    /// How the solve ended.
    pub status: Status,
    /// A proven lower bound on the optimum, where the method gives one.
    pub lower_bound: Option<f64>,
    /// Work done.
    pub stats: Stats,
}

/// An open travelling-salesman path problem: visit every waypoint once from a fixed start,
/// ending at a fixed end or wherever the last waypoint is.
#[derive(Debug, Clone, PartialEq)]
pub struct PathProblem {
    n: usize,
    m: usize,
    cost: Vec<f64>,
    free_end: bool,
    symmetric: bool,
    ids: Vec<u32>,
}

/// `Ok` for a point with finite coordinates, else the error naming it (`what`).
pub(crate) fn check_point(p: &Point3<f64>, what: impl FnOnce() -> String) -> Result<(), PlanError> {
    if p.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(PlanError::InvalidPoint {
            what: what(),
            x: p.x,
            y: p.y,
            z: p.z,
        })
    }
}

impl PathProblem {
    /// A Euclidean problem over 3-D points.
    pub fn from_points(
        start: Point3<f64>,
        waypoints: &[Point3<f64>],
        end: Option<Point3<f64>>,
    ) -> Result<Self, PlanError> {
        let n = waypoints.len();
        if n > MAX_WAYPOINTS {
            return Err(PlanError::TooLarge(n));
        }
        check_point(&start, || "start".into())?;
        if let Some(e) = &end {
            check_point(e, || "end".into())?;
        }
        for (i, w) in waypoints.iter().enumerate() {
            check_point(w, || format!("waypoint {i}"))?;
        }
        let m = n + 2;
        let node = |k: usize| -> Option<&Point3<f64>> {
            if k == 0 {
                Some(&start)
            } else if k <= n {
                Some(&waypoints[k - 1])
            } else {
                end.as_ref()
            }
        };
        let mut cost = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                if let (true, Some(a), Some(b)) = (i != j, node(i), node(j)) {
                    cost[i * m + j] = (a - b).norm();
                }
            }
        }
        // A free end: every leg into or out of the dummy end costs 0.
        let free_end = end.is_none();
        Ok(Self {
            n,
            m,
            cost,
            free_end,
            symmetric: true,
            ids: (0..n as u32).collect(),
        })
    }

    /// A Euclidean problem over 2-D points.
    pub fn from_points_2d(
        start: [f64; 2],
        waypoints: &[[f64; 2]],
        end: Option<[f64; 2]>,
    ) -> Result<Self, PlanError> {
        let p = |q: [f64; 2]| Point3::new(q[0], q[1], 0.0);
        let w: Vec<Point3<f64>> = waypoints.iter().map(|q| p(*q)).collect();
        Self::from_points(p(start), &w, end.map(p))
    }

    /// A Euclidean problem over a flower map's positions, with the flowers' ids.
    pub fn from_map(
        map: &FlowerMap,
        start: Point3<f64>,
        end: Option<Point3<f64>>,
    ) -> Result<Self, PlanError> {
        let mut p = Self::from_points(start, &map.positions(), end)?;
        p.ids = map.flowers().iter().map(|f| f.id).collect();
        Ok(p)
    }

    /// A problem from any cost matrix (`matrix[i][j]` = cost of going from node i to node j;
    /// symmetric or not). Node `start` is S, `end` (if any) is E, every other node is a waypoint,
    /// in index order; waypoint ids are their matrix indices.
    pub fn from_cost_matrix(
        matrix: &[Vec<f64>],
        start: usize,
        end: Option<usize>,
    ) -> Result<Self, PlanError> {
        let k = matrix.len();
        if let Some((r, row)) = matrix.iter().enumerate().find(|(_, row)| row.len() != k) {
            return Err(PlanError::Matrix(format!(
                "row {r} has {} entries; the matrix must be {k} × {k}",
                row.len()
            )));
        }
        if start >= k {
            return Err(PlanError::Matrix(format!(
                "start index {start} is outside the {k} × {k} matrix"
            )));
        }
        if let Some(e) = end {
            if e >= k {
                return Err(PlanError::Matrix(format!(
                    "end index {e} is outside the {k} × {k} matrix"
                )));
            }
            if e == start {
                return Err(PlanError::Matrix(
                    "start and end are the same node; for a round trip give the end as its own node (a copy of the start)".into(),
                ));
            }
        }
        for (i, row) in matrix.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                if i != j && !(v.is_finite() && v >= 0.0) {
                    return Err(PlanError::InvalidCost {
                        from: i,
                        to: j,
                        value: v,
                    });
                }
            }
        }
        let waypoints: Vec<usize> = (0..k).filter(|&i| i != start && Some(i) != end).collect();
        let n = waypoints.len();
        if n > MAX_WAYPOINTS {
            return Err(PlanError::TooLarge(n));
        }
        let m = n + 2;
        let original = |node: usize| -> Option<usize> {
            if node == 0 {
                Some(start)
            } else if node <= n {
                Some(waypoints[node - 1])
            } else {
                end
            }
        };
        let mut cost = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                if let (true, Some(a), Some(b)) = (i != j, original(i), original(j)) {
                    cost[i * m + j] = matrix[a][b];
                }
            }
        }
        let symmetric = (0..m).all(|i| (0..i).all(|j| cost[i * m + j] == cost[j * m + i]));
        Ok(Self {
            n,
            m,
            cost,
            free_end: end.is_none(),
            symmetric,
            ids: waypoints.iter().map(|&w| w as u32).collect(),
        })
    }

    /// Replaces the waypoint ids (one per waypoint, in order).
    pub fn with_ids(mut self, ids: Vec<u32>) -> Result<Self, PlanError> {
        if ids.len() != self.n {
            return Err(PlanError::Ids {
                ids: ids.len(),
                waypoints: self.n,
            });
        }
        self.ids = ids;
        Ok(self)
    }

    /// Number of waypoints n.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether there are no waypoints.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Number of internal nodes m = n + 2 (S, waypoints, E).
    pub fn nodes(&self) -> usize {
        self.m
    }

    /// Whether the path ends at the last waypoint (no fixed end).
    pub fn free_end(&self) -> bool {
        self.free_end
    }

    /// Whether the cost matrix is symmetric.
    pub fn is_symmetric(&self) -> bool {
        self.symmetric
    }

    /// Waypoint ids, in waypoint order.
    pub fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// Cost between internal nodes (0 = S, 1..=n waypoints, n + 1 = E).
    #[inline(always)]
    pub fn cost(&self, from: usize, to: usize) -> f64 {
        self.cost[from * self.m + to]
    }

    /// The length of S → waypoints in `order` (0-based waypoint indices) → E.
    pub fn length(&self, order: &[usize]) -> f64 {
        let mut prev = 0;
        let mut total = 0.0;
        for &w in order {
            total += self.cost(prev, w + 1);
            prev = w + 1;
        }
        total + self.cost(prev, self.m - 1)
    }

    /// Checks that `order` visits every waypoint exactly once.
    pub fn is_valid_order(&self, order: &[usize]) -> bool {
        if order.len() != self.n {
            return false;
        }
        let mut seen = vec![false; self.n];
        order
            .iter()
            .all(|&w| w < self.n && !std::mem::replace(&mut seen[w], true))
    }

    /// Builds a result for `order`, computing its length exactly.
    pub(crate) fn result(
        &self,
        order: Vec<usize>,
        status: Status,
        lower_bound: Option<f64>,
        stats: Stats,
    ) -> PathResult {
        let length = self.length(&order);
        let ids = order.iter().map(|&w| self.ids[w]).collect();
        PathResult {
            order,
            ids,
            length,
            status,
            lower_bound,
            stats,
        }
    }

    /// The optimum of a problem with at most 2 waypoints, by enumeration.
    pub(crate) fn trivial(&self) -> Option<PathResult> {
        let order = match self.n {
            0 => vec![],
            1 => vec![0],
            2 => {
                if self.length(&[0, 1]) <= self.length(&[1, 0]) {
                    vec![0, 1]
                } else {
                    vec![1, 0]
                }
            }
            _ => return None,
        };
        let r = self.result(order, Status::Optimal, None, Stats::default());
        let bound = r.length;
        Some(PathResult {
            lower_bound: Some(bound),
            ..r
        })
    }
}

/// Seconds of a duration as f64.
pub(crate) fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}
