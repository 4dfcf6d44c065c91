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

mod bound;
mod branch;
mod eliminate;
mod solve;
mod state;

use std::time::Duration;

use aps_core::clock::{Clock, Deadline};

use crate::problem::{PlanError, Status};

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
