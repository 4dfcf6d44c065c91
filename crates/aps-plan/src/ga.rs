//! Genetic algorithms for the open path.
//!
//! [`PaperGa`] reproduces the MATLAB TSP GA the paper used (formulation §2.1): a population of
//! permutations in groups of 4; each group's best route b survives and yields three children from
//! one random pair I < J — flip (reverse `b[I..=J]`), swap (exchange `b[I]`, `b[J]`) and slide (rotate
//! `b[I..=J]` left by one). Children are evaluated in O(1) from their parent's length (O(J − I)
//! for a flip under asymmetric costs), and nothing allocates per generation.
//!
//! [`Memetic`] is the default planner: the paper GA with the same seed and budget, then an
//! iterated 2-opt/Or-opt local search from its best route. It is never worse than the paper GA
//! given the same seed and budget, because it starts from the GA's result and only accepts
//! improvements.

use std::time::Duration;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use aps_core::clock::{Clock, Deadline, MonotonicClock};

use crate::Effort;
use crate::local::LocalSearch;
use crate::problem::{PathProblem, PathResult, PlanError, Stats, Status, secs};

/// The paper's iteration budget: ceil(1.15 · (0.9·N² + 25)).
pub fn paper_budget(n: usize) -> u64 {
    let n = n as f64;
    (1.15 * (0.9 * n * n + 25.0)).ceil() as u64
}

/// Settings of the paper GA.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperGaSettings {
    /// Population size, a multiple of 4 and at least 4. Default 4 (the paper's recommendation).
    pub population: usize,
    /// Generations. Default `None`: the paper's budget [`paper_budget`].
    pub iterations: Option<u64>,
    /// Random seed. Default 0.
    pub seed: u64,
    /// Stop after this much time (measured by the injected clock). Default `None`.
    pub time_limit: Option<Duration>,
    /// Stop after this many generations without improving the best route. Default `None`.
    pub stall_limit: Option<u64>,
    /// Polish the final best route with 2-opt/Or-opt. Default false (the paper did not).
    pub polish: bool,
}

impl Default for PaperGaSettings {
    fn default() -> Self {
        Self {
            population: 4,
            iterations: None,
            seed: 0,
            time_limit: None,
            stall_limit: None,
            polish: false,
        }
    }
}

impl PaperGaSettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), PlanError> {
        if self.population < 4 || !self.population.is_multiple_of(4) || self.population > 1 << 16 {
            return Err(PlanError::Setting {
                setting: "population",
                message: format!(
                    "must be a multiple of 4 from 4 to 65536, got {}",
                    self.population
                ),
            });
        }
        if self.stall_limit == Some(0) {
            return Err(PlanError::Setting {
                setting: "stall_limit",
                message: "must be at least 1 generation".into(),
            });
        }
        Ok(())
    }
}

/// The paper's GA. Build once, solve many problems; buffers are reused.
#[derive(Debug, Clone)]
pub struct PaperGa {
    settings: PaperGaSettings,
    pop: Vec<u32>,
    next: Vec<u32>,
    len: Vec<f64>,
    next_len: Vec<f64>,
    shuffle: Vec<usize>,
    best: Vec<u32>,
}

impl PaperGa {
    /// A GA with validated settings.
    pub fn new(settings: PaperGaSettings) -> Result<Self, PlanError> {
        settings.validate()?;
        Ok(Self {
            settings,
            pop: Vec::new(),
            next: Vec::new(),
            len: Vec::new(),
            next_len: Vec::new(),
            shuffle: Vec::new(),
            best: Vec::new(),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &PaperGaSettings {
        &self.settings
    }

    /// Solves with the system clock.
    pub fn solve(&mut self, p: &PathProblem) -> Result<PathResult, PlanError> {
        self.solve_with(p, &MonotonicClock::new())
    }

    /// Solves with an injected clock.
    pub fn solve_with(
        &mut self,
        p: &PathProblem,
        clock: &dyn Clock,
    ) -> Result<PathResult, PlanError> {
        Ok(self.run(p, clock, &mut |_, _| {}))
    }

    /// [`Self::solve_with`], calling `on_improve(generation, best_length)` each time the global
    /// best improves (generation 0 is the initial population).
    pub fn solve_observed(
        &mut self,
        p: &PathProblem,
        clock: &dyn Clock,
        on_improve: &mut dyn FnMut(u64, f64),
    ) -> Result<PathResult, PlanError> {
        Ok(self.run(p, clock, on_improve))
    }

    fn run(
        &mut self,
        p: &PathProblem,
        clock: &dyn Clock,
        on_improve: &mut dyn FnMut(u64, f64),
    ) -> PathResult {
        let t0 = clock.now();
        if let Some(r) = p.trivial() {
            return PathResult {
                status: Status::Optimal,
                ..r
            };
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.settings.seed);
        let (generations, best_len) = self.evolve(p, &mut rng, clock, on_improve);
        let mut order: Vec<usize> = self.best.iter().map(|&v| v as usize - 1).collect();
        if self.settings.polish {
            let mut ls = LocalSearch::new(p);
            ls.load(&order);
            ls.polish();
            ls.order_into(&mut order);
        }
        let _ = best_len;
        let stats = Stats {
            iterations: generations,
            nodes: 0,
            cuts: 0,
            seconds: secs(clock.now().saturating_sub(t0)),
        };
        p.result(order, Status::Feasible, None, stats)
    }

    /// Runs the generations; leaves the best route (node numbers 1..=n) in `self.best`.
    /// Returns the generations run and the best length.
    pub(crate) fn evolve(
        &mut self,
        p: &PathProblem,
        rng: &mut ChaCha8Rng,
        clock: &dyn Clock,
        on_improve: &mut dyn FnMut(u64, f64),
    ) -> (u64, f64) {
        let n = p.len();
        let pop_n = self.settings.population;
        let budget = self.settings.iterations.unwrap_or_else(|| paper_budget(n));
        let deadline = Deadline::after(clock, self.settings.time_limit);
        let end = (p.nodes() - 1) as u32;

        // Set-up: the only allocations of a solve.
        self.pop.clear();
        self.pop.resize(pop_n * n, 0);
        self.next.clear();
        self.next.resize(pop_n * n, 0);
        self.len.clear();
        self.len.resize(pop_n, 0.0);
        self.next_len.clear();
        self.next_len.resize(pop_n, 0.0);
        self.shuffle.clear();
        self.shuffle.extend(0..pop_n);
        self.best.clear();
        self.best.resize(n, 0);

        // Random initial permutations (Fisher–Yates).
        for r in 0..pop_n {
            let route = &mut self.pop[r * n..(r + 1) * n];
            for (i, v) in route.iter_mut().enumerate() {
                *v = (i + 1) as u32;
            }
            for i in (1..n).rev() {
                let j = rng.random_range(0..=i);
                route.swap(i, j);
            }
            self.len[r] = route_length(p, route, end);
        }
        let mut best_len = f64::INFINITY;
        let mut stall = 0u64;
        let mut generation = 0u64;
        loop {
            // Keep the global best.
            let (arg, &l) = self
                .len
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(b.1))
                .unwrap_or((0, &f64::INFINITY));
            if l < best_len {
                best_len = l;
                self.best.copy_from_slice(&self.pop[arg * n..(arg + 1) * n]);
                on_improve(generation, best_len);
                stall = 0;
            } else {
                stall += 1;
            }
            if generation >= budget
                || self.settings.stall_limit.is_some_and(|s| stall >= s)
                || (generation.is_multiple_of(64) && deadline.passed(clock))
            {
                break;
            }
            generation += 1;

            // Shuffle the population into groups of 4.
            for i in (1..pop_n).rev() {
                let j = rng.random_range(0..=i);
                self.shuffle.swap(i, j);
            }
            for g in 0..pop_n / 4 {
                let group = &self.shuffle[4 * g..4 * g + 4];
                let mut b = group[0];
                for &r in &group[1..] {
                    if self.len[r] < self.len[b] {
                        b = r;
                    }
                }
                let (a, c) = {
                    let a = rng.random_range(0..n);
                    let mut c = rng.random_range(0..n - 1);
                    if c >= a {
                        c += 1;
                    }
                    (a.min(c), a.max(c))
                };
                let parent = &self.pop[b * n..(b + 1) * n];
                let base = self.len[b];
                let (flip, swap, slide) = child_deltas(p, parent, a, c, end);
                let out = 4 * g;
                for (k, delta) in [(0, 0.0), (1, flip), (2, swap), (3, slide)] {
                    self.next[(out + k) * n..(out + k + 1) * n].copy_from_slice(parent);
                    self.next_len[out + k] = base + delta;
                }
                self.next[(out + 1) * n + a..=(out + 1) * n + c].reverse();
                self.next.swap((out + 2) * n + a, (out + 2) * n + c);
                self.next[(out + 3) * n + a..=(out + 3) * n + c].rotate_left(1);
            }
            std::mem::swap(&mut self.pop, &mut self.next);
            std::mem::swap(&mut self.len, &mut self.next_len);
        }
        (generation, best_len)
    }

    /// The best route of the last solve, as node numbers 1..=n.
    pub(crate) fn best_nodes(&self) -> &[u32] {
        &self.best
    }
}

/// Length of S → route → E for a route of node numbers.
fn route_length(p: &PathProblem, route: &[u32], end: u32) -> f64 {
    let mut prev = 0usize;
    let mut total = 0.0;
    for &v in route {
        total += p.cost(prev, v as usize);
        prev = v as usize;
    }
    total + p.cost(prev, end as usize)
}

/// Length changes of the flip, swap and slide children of `b` for positions i < j.
#[inline]
fn child_deltas(p: &PathProblem, b: &[u32], i: usize, j: usize, end: u32) -> (f64, f64, f64) {
    let n = b.len();
    let c = |x: u32, y: u32| p.cost(x as usize, y as usize);
    let prev = if i == 0 { 0 } else { b[i - 1] };
    let next = if j + 1 == n { end } else { b[j + 1] };
    let (bi, bj) = (b[i], b[j]);

    let mut flip = c(prev, bj) + c(bi, next) - c(prev, bi) - c(bj, next);
    if !p.is_symmetric() {
        for k in i..j {
            flip += c(b[k + 1], b[k]) - c(b[k], b[k + 1]);
        }
    }

    let swap = if j == i + 1 {
        c(prev, bj) + c(bj, bi) + c(bi, next) - (c(prev, bi) + c(bi, bj) + c(bj, next))
    } else {
        let (ni, pj) = (b[i + 1], b[j - 1]);
        c(prev, bj) + c(bj, ni) + c(pj, bi) + c(bi, next)
            - (c(prev, bi) + c(bi, ni) + c(pj, bj) + c(bj, next))
    };

    // Slide: b[i+1..=j] moves left by one and b[i] lands at j.
    let bi1 = b[i + 1];
    let slide = c(prev, bi1) + c(bj, bi) + c(bi, next) - (c(prev, bi) + c(bi, bi1) + c(bj, next));
    (flip, swap, slide)
}

/// Settings of the default planner.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MemeticSettings {
    /// The GA phase (same meaning as for the paper GA). Default: the paper GA's defaults.
    pub ga: PaperGaSettings,
    /// How hard the local search works after the GA. Default [`Effort::Thorough`].
    pub effort: Effort,
    /// Local-search kicks per start, instead of the effort's per-waypoint count. Default `None`.
    pub kicks: Option<u64>,
    /// Limit on the whole solve (GA and kicks). Default `None`.
    pub time_limit: Option<Duration>,
}

/// A second start for the local search: the waypoints in the order of their projection on the
/// axis from the start S to the far end F (the end, or with a free end the waypoint farthest
/// from S), from costs only: key(w) = c(S, w) − c(w, F), which grows along the axis for
/// Euclidean costs. It turns a path that goes out and comes back, which no local move or kick
/// mends, into a single pass (measured: `ga_tuning -- 150 --timing-set`, free seed 6).
fn sweep_order(p: &PathProblem, out: &mut Vec<usize>) {
    let n = p.len();
    let end = p.nodes() - 1;
    let far = if p.free_end() {
        (1..=n)
            .max_by(|&a, &b| p.cost(0, a).total_cmp(&p.cost(0, b)).then(b.cmp(&a)))
            .unwrap_or(end)
    } else {
        end
    };
    out.clear();
    out.extend(0..n);
    out.sort_by(|&a, &b| {
        let key = |w: usize| p.cost(0, w + 1) - p.cost(w + 1, far);
        key(a).total_cmp(&key(b)).then(a.cmp(&b))
    });
}

/// A sweep's path replaces the GA's only when shorter by more than this (rounding noise).
const SWEEP_EPS: f64 = 1e-9;

/// The default planner: the paper GA followed by iterated 2-opt/Or-opt local search; with
/// [`Effort::Thorough`] a second iterated local search from a sweep along the start–end axis, the
/// shorter path kept.
#[derive(Debug, Clone)]
pub struct Memetic {
    settings: MemeticSettings,
    ga: PaperGa,
}

impl Memetic {
    /// A planner with validated settings.
    pub fn new(settings: MemeticSettings) -> Result<Self, PlanError> {
        let mut ga_settings = settings.ga.clone();
        ga_settings.polish = false;
        ga_settings.time_limit = match (ga_settings.time_limit, settings.time_limit) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        Ok(Self {
            ga: PaperGa::new(ga_settings)?,
            settings,
        })
    }

    /// Solves with the system clock.
    pub fn solve(&mut self, p: &PathProblem) -> Result<PathResult, PlanError> {
        self.solve_with(p, &MonotonicClock::new())
    }

    /// Solves with an injected clock.
    pub fn solve_with(
        &mut self,
        p: &PathProblem,
        clock: &dyn Clock,
    ) -> Result<PathResult, PlanError> {
        Ok(self.run(p, clock))
    }

    fn run(&mut self, p: &PathProblem, clock: &dyn Clock) -> PathResult {
        let t0 = clock.now();
        if let Some(r) = p.trivial() {
            return r;
        }
        let deadline = Deadline::after(clock, self.settings.time_limit);
        let mut rng = ChaCha8Rng::seed_from_u64(self.ga.settings().seed);
        let (generations, _) = self.ga.evolve(p, &mut rng, clock, &mut |_, _| {});
        let mut order: Vec<usize> = self
            .ga
            .best_nodes()
            .iter()
            .map(|&v| v as usize - 1)
            .collect();
        let mut ls = LocalSearch::new(p);
        ls.load(&order);
        let kicks = self
            .settings
            .kicks
            .unwrap_or(self.settings.effort.kicks_per_waypoint() * p.len() as u64);
        let mut done = ls.iterate(kicks, &mut rng, clock, deadline);
        ls.order_into(&mut order);
        if self.settings.effort == Effort::Thorough && !deadline.passed(clock) {
            let from_ga = ls.length();
            let mut sweep = Vec::with_capacity(p.len());
            sweep_order(p, &mut sweep);
            ls.load(&sweep);
            done += ls.iterate(kicks, &mut rng, clock, deadline);
            if ls.length() < from_ga - SWEEP_EPS {
                ls.order_into(&mut order);
            }
        }
        let stats = Stats {
            iterations: generations + done,
            nodes: 0,
            cuts: 0,
            seconds: secs(clock.now().saturating_sub(t0)),
        };
        p.result(order, Status::Feasible, None, stats)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use rand::RngExt;

    fn random_problem(n: usize, symmetric: bool, seed: u64) -> PathProblem {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let k = n + 2;
        let m: Vec<Vec<f64>> = (0..k)
            .map(|_| (0..k).map(|_| rng.random_range(0.0..10.0)).collect())
            .collect();
        let m = if symmetric {
            (0..k)
                .map(|i| (0..k).map(|j| m[i.min(j)][i.max(j)]).collect())
                .collect()
        } else {
            m
        };
        PathProblem::from_cost_matrix(&m, 0, Some(k - 1)).unwrap()
    }

    /// The O(1) child evaluations agree with re-summing every edge.
    #[test]
    fn child_deltas_match_recomputation() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for symmetric in [true, false] {
            for n in 3..12 {
                let p = random_problem(n, symmetric, n as u64);
                let end = (p.nodes() - 1) as u32;
                for _ in 0..50 {
                    let mut b: Vec<u32> = (1..=n as u32).collect();
                    for i in (1..n).rev() {
                        b.swap(i, rng.random_range(0..=i));
                    }
                    let i = rng.random_range(0..n - 1);
                    let j = rng.random_range(i + 1..n);
                    let base = route_length(&p, &b, end);
                    let (flip, swap, slide) = child_deltas(&p, &b, i, j, end);
                    let mut c = b.clone();
                    c[i..=j].reverse();
                    assert!((route_length(&p, &c, end) - base - flip).abs() < 1e-9);
                    let mut c = b.clone();
                    c.swap(i, j);
                    assert!((route_length(&p, &c, end) - base - swap).abs() < 1e-9);
                    let mut c = b.clone();
                    c[i..=j].rotate_left(1);
                    assert!((route_length(&p, &c, end) - base - slide).abs() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn paper_budget_formula() {
        assert_eq!(paper_budget(10), (1.15f64 * 115.0).ceil() as u64);
        assert_eq!(paper_budget(100), 10379);
    }
}
