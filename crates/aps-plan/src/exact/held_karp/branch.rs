//! The depth-first branch and bound: budgets, closing a subtree with its bound, cut branching
//! on a sweep prefix set, and Volgenant–Jonker edge branching.

use super::{CUT_WINDOW, Cut, EXCLUDED, FREE, Search, add_to_edges};
use crate::problem::Status;

impl Search<'_> {
    pub(super) fn out_of_budget(&mut self) -> bool {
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
    pub(super) fn close(&mut self, bound: f64) {
        self.proven = self.proven.min(bound);
    }

    /// Depth-first branch and bound below the current edge states, starting from penalties at
    /// `depth`. `parent_bound` is a lower bound on every tour below (the parent's bound).
    pub(super) fn branch(&mut self, depth: usize, parent_bound: f64) {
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
    pub(super) fn pick_cut(&mut self) -> Option<(usize, usize)> {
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
    pub(super) fn cut_children(
        &mut self,
        depth: usize,
        pi: &[f64],
        bound: f64,
        (order, k): (usize, usize),
    ) {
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
    pub(super) fn children(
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
