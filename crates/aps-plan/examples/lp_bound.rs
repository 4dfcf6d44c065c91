//! Measures how strong an LP-based bound is on one of the paper's rows (pure Rust, microlp):
//! the subtour LP (exact separation: connected components, then Stoer–Wagner phase cuts), the
//! same with Padberg–Hong blossoms, then a node-limited depth-first branch and cut with both
//! cut families at every node. The LP is restricted to the k nearest neighbours of each node,
//! so its figures are for comparison with the Held–Karp bound, not a proof.
//!
//! ```sh
//! cargo run --release --example lp_bound -- 150 2 fixed 12 3000   # N seed fixed|free k nodes
//! ```
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::needless_range_loop,
    missing_docs
)]

use std::time::Instant;

use microlp::{ComparisonOp, OptimizationDirection, Problem, Solution, Variable};
use nalgebra::Point3;

use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_plan::prelude::*;

struct Lp {
    m: usize,
    edges: Vec<(usize, usize)>,
    vars: Vec<Variable>,
    sol: Solution,
}

fn stoer_wagner_cuts(m: usize, w: &[f64], limit: f64) -> Vec<Vec<usize>> {
    // Returns node sets of phase cuts below `limit`.
    let mut w = w.to_vec();
    let mut groups: Vec<Vec<usize>> = (0..m).map(|i| vec![i]).collect();
    let mut alive: Vec<usize> = (0..m).collect();
    let mut cuts = Vec::new();
    while alive.len() > 1 {
        let mut key = vec![0.0; m];
        let mut added = vec![false; m];
        let mut prev = alive[0];
        let mut last = alive[0];
        added[last] = true;
        for &v in &alive {
            key[v] = w[last * m + v];
        }
        for _ in 1..alive.len() {
            let &next = alive
                .iter()
                .filter(|&&v| !added[v])
                .max_by(|&&a, &&b| key[a].total_cmp(&key[b]))
                .unwrap();
            added[next] = true;
            prev = last;
            last = next;
            for &v in &alive {
                if !added[v] {
                    key[v] += w[next * m + v];
                }
            }
        }
        if key[last] < limit {
            cuts.push(groups[last].clone());
        }
        // merge last into prev
        let g = std::mem::take(&mut groups[last]);
        groups[prev].extend(g);
        for &v in &alive {
            w[prev * m + v] += w[last * m + v];
            w[v * m + prev] = w[prev * m + v];
        }
        w[prev * m + prev] = 0.0;
        alive.retain(|&v| v != last);
    }
    cuts
}

fn find(uf: &mut [usize], mut x: usize) -> usize {
    while uf[x] != x {
        uf[x] = uf[uf[x]];
        x = uf[x];
    }
    x
}

impl Lp {
    fn x(&self) -> Vec<f64> {
        let mut x = vec![0.0; self.m * self.m];
        for (k, &(i, j)) in self.edges.iter().enumerate() {
            let v = self.sol.var_value(self.vars[k]);
            x[i * self.m + j] = v;
            x[j * self.m + i] = v;
        }
        x
    }
    fn add(&mut self, expr: Vec<(Variable, f64)>, op: ComparisonOp, rhs: f64) {
        let s = self.sol.clone();
        self.sol = s
            .add_constraint(expr, op, rhs)
            .unwrap()
            .into_solution()
            .unwrap();
    }
    fn subtour(&mut self, set: &[usize]) {
        let mut inside = vec![false; self.m];
        set.iter().for_each(|&v| inside[v] = true);
        let expr: Vec<(Variable, f64)> = self
            .edges
            .iter()
            .zip(&self.vars)
            .filter(|((i, j), _)| inside[*i] != inside[*j])
            .map(|(_, &v)| (v, 1.0))
            .collect();
        self.add(expr, ComparisonOp::Ge, 2.0);
    }
    fn separate_subtours(&mut self) -> usize {
        let x = self.x();
        let m = self.m;
        let mut uf: Vec<usize> = (0..m).collect();
        for i in 0..m {
            for j in i + 1..m {
                if x[i * m + j] > 1e-6 {
                    let (a, b) = (find(&mut uf, i), find(&mut uf, j));
                    uf[a] = b;
                }
            }
        }
        let mut comps: Vec<Vec<usize>> = vec![Vec::new(); m];
        for v in 0..m {
            let r = find(&mut uf, v);
            comps[r].push(v);
        }
        let comps: Vec<Vec<usize>> = comps.into_iter().filter(|c| !c.is_empty()).collect();
        if comps.len() > 1 {
            let k = comps.len();
            for c in comps {
                self.subtour(&c);
            }
            return k;
        }
        let cuts = stoer_wagner_cuts(m, &x, 2.0 - 1e-6);
        let k = cuts.len();
        for c in cuts {
            let c = if c.len() * 2 > m {
                let mut inside = vec![false; m];
                c.iter().for_each(|&v| inside[v] = true);
                (0..m).filter(|&v| !inside[v]).collect()
            } else {
                c
            };
            self.subtour(&c);
        }
        k
    }
    fn separate_blossoms(&mut self, eps: f64) -> usize {
        let x = self.x();
        let m = self.m;
        let mut uf: Vec<usize> = (0..m).collect();
        let mut frac = vec![false; m];
        for i in 0..m {
            for j in i + 1..m {
                let v = x[i * m + j];
                if v > eps && v < 1.0 - eps {
                    let (a, b) = (find(&mut uf, i), find(&mut uf, j));
                    uf[a] = b;
                    frac[i] = true;
                    frac[j] = true;
                }
            }
        }
        let mut groups: Vec<Vec<usize>> = vec![Vec::new(); m];
        for v in 0..m {
            if frac[v] {
                let r = find(&mut uf, v);
                groups[r].push(v);
            }
        }
        let mut added = 0;
        for h in groups.into_iter().filter(|g| g.len() >= 2) {
            let mut inside = vec![false; m];
            h.iter().for_each(|&v| inside[v] = true);
            let mut teeth = Vec::new();
            for &v in &h {
                for o in 0..m {
                    if !inside[o] && x[v * m + o] >= 1.0 - eps {
                        teeth.push((v.min(o), v.max(o)));
                    }
                }
            }
            let k = teeth.len();
            let mut ends: Vec<usize> = teeth.iter().flat_map(|&(a, b)| [a, b]).collect();
            ends.sort_unstable();
            let disjoint = ends.windows(2).all(|w| w[0] != w[1]);
            if k >= 3 && k % 2 == 1 && disjoint {
                let mut lhs = 0.0;
                let mut expr = Vec::new();
                for (e, &(i, j)) in self.edges.iter().enumerate() {
                    let inh = inside[i] && inside[j];
                    let tooth = teeth.contains(&(i, j));
                    if inh || tooth {
                        lhs += x[i * m + j];
                        expr.push((self.vars[e], 1.0));
                    }
                }
                let rhs = h.len() as f64 + (k as f64 - 1.0) / 2.0;
                if lhs > rhs + 1e-4 {
                    self.add(expr, ComparisonOp::Le, rhs);
                    added += 1;
                }
            }
        }
        added
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args.first().map(|s| s.parse().unwrap()).unwrap_or(150);
    let seed: u64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(2);
    let fixed = args.get(2).map(|s| s == "fixed").unwrap_or(true);
    let knn: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(12);
    let limit: usize = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(3000);
    let map = FlowerMap::uniform(n, FieldBounds::PAPER_ROW, 0.2, seed).unwrap();
    let end = fixed.then(|| Point3::new(100.0, 5.0, 0.2));
    let p = PathProblem::from_map(&map, Point3::new(0.0, 5.0, 0.2), end).unwrap();
    let best = (0..4)
        .map(|s| {
            solve(
                &p,
                Method::Ga,
                &PlanSettings {
                    seed: s,
                    time_limit: None,
                    effort: None,
                },
            )
            .unwrap()
            .length
        })
        .fold(f64::INFINITY, f64::min);
    let m = p.nodes();
    let e = m - 1;
    let c = |i: usize, j: usize| if i == 0 && j == e { 0.0 } else { p.cost(i, j) };
    let t0 = Instant::now();
    let mut edges = Vec::new();
    let mut keep = vec![false; m * m];
    for i in 0..m {
        let mut o: Vec<usize> = (0..m)
            .filter(|&j| j != i && c(i.min(j), i.max(j)).is_finite())
            .collect();
        o.sort_by(|&a, &b| c(i.min(a), i.max(a)).total_cmp(&c(i.min(b), i.max(b))));
        for &j in o.iter().take(knn) {
            keep[i.min(j) * m + i.max(j)] = true;
        }
    }
    keep[e] = true;
    for i in 0..m {
        for j in i + 1..m {
            if keep[i * m + j] {
                edges.push((i, j));
            }
        }
    }
    let mut pr = Problem::new(OptimizationDirection::Minimize);
    let vars: Vec<Variable> = edges
        .iter()
        .map(|&(i, j)| {
            if i == 0 && j == e {
                pr.add_var(0.0, (1.0, 1.0))
            } else {
                pr.add_var(c(i, j), (0.0, 1.0))
            }
        })
        .collect();
    for v in 0..m {
        let expr: Vec<(Variable, f64)> = edges
            .iter()
            .zip(&vars)
            .filter(|((i, j), _)| *i == v || *j == v)
            .map(|(_, &x)| (x, 1.0))
            .collect();
        pr.add_constraint(expr, ComparisonOp::Eq, 2.0);
    }
    let sol = pr.solve().unwrap().into_solution().unwrap();
    let mut lp = Lp {
        m,
        edges,
        vars,
        sol,
    };
    println!(
        "N={n} seed={seed} fixed={fixed} knn={knn}: {} edges, best ga {best:.4}",
        lp.edges.len()
    );
    println!(
        "degree LP {:.4} ({:.3} s)",
        lp.sol.objective(),
        t0.elapsed().as_secs_f64()
    );
    let gap = |v: f64| 100.0 * (best - v) / best;
    for round in 0..200 {
        let s = lp.separate_subtours();
        if s == 0 {
            break;
        }
        if round % 5 == 0 {
            println!(
                "  round {round}: {s} subtours, LP {:.4}",
                lp.sol.objective()
            );
        }
    }
    let sub = lp.sol.objective();
    println!(
        "subtour LP {:.4} gap {:.3}% ({:.3} s)",
        sub,
        gap(sub),
        t0.elapsed().as_secs_f64()
    );
    for round in 0..100 {
        let mut b = lp.separate_blossoms(1e-6);
        if b == 0 {
            b += lp.separate_blossoms(0.1);
        }
        let s = lp.separate_subtours();
        if b + s == 0 {
            break;
        }
        println!(
            "  blossom round {round}: {b} blossoms {s} subtours, LP {:.4} gap {:.3}%",
            lp.sol.objective(),
            gap(lp.sol.objective())
        );
    }
    let bl = lp.sol.objective();
    println!(
        "subtour+blossom LP {:.4} gap {:.3}% ({:.3} s)",
        bl,
        gap(bl),
        t0.elapsed().as_secs_f64()
    );
    let x = lp.x();
    let nf = (0..m * m)
        .filter(|&k| x[k] > 1e-6 && x[k] < 1.0 - 1e-6)
        .count()
        / 2;
    println!("fractional edges: {nf}");
    let mut bb = Bb {
        limit,
        ub: best + 1e-9,
        nodes: 0,
        best_found: f64::INFINITY,
    };
    let root = lp.sol.clone();
    bb.run(&mut lp, root, 0);
    println!(
        "branch and cut: {} nodes, best {:.4} (ga {best:.4}), {:.3} s",
        bb.nodes,
        bb.best_found,
        t0.elapsed().as_secs_f64()
    );
}

struct Bb {
    limit: usize,
    ub: f64,
    nodes: usize,
    best_found: f64,
}

impl Bb {
    fn run(&mut self, lp: &mut Lp, sol: Solution, depth: usize) {
        self.nodes += 1;
        if self.nodes > self.limit {
            return;
        }
        lp.sol = sol;
        if self.nodes.is_multiple_of(100) {
            println!(
                "  node {} depth {depth} lp {:.4}",
                self.nodes,
                lp.sol.objective()
            );
        }
        loop {
            if lp.sol.objective() >= self.ub - 1e-6 {
                return;
            }
            let s = lp.separate_subtours();
            if s > 0 {
                continue;
            }
            let b = lp.separate_blossoms(1e-6) + lp.separate_blossoms(0.1);
            if b == 0 {
                break;
            }
        }
        if lp.sol.objective() >= self.ub - 1e-6 {
            return;
        }
        let x: Vec<f64> = lp.vars.iter().map(|&v| lp.sol.var_value(v)).collect();
        let pick = (0..x.len())
            .filter(|&k| x[k] > 1e-6 && x[k] < 1.0 - 1e-6)
            .min_by(|&a, &b| (x[a] - 0.5).abs().total_cmp(&(x[b] - 0.5).abs()));
        let Some(k) = pick else {
            self.ub = lp.sol.objective();
            self.best_found = self.ub;
            println!("  tour {:.4} at node {} depth {depth}", self.ub, self.nodes);
            return;
        };
        let here = lp.sol.clone();
        for val in [1.0, 0.0] {
            if let Ok(o) = here.clone().fix_var(lp.vars[k], val)
                && let Ok(s) = o.into_solution()
            {
                self.run(lp, s, depth + 1);
            }
        }
    }
}
