//! Several drones from one launch point ([`plan_fleet`]): every flower visited once by one of
//! K drones, minimising the makespan — the longest drone's time — with a lower bound on it.
//!
//! Time model: a drone's time is its path length (launch → its flowers → the end point, or
//! its last flower when the end is free) over the cruise speed, plus the hover time at each
//! of its flowers. A drone with no flower does not fly (time 0).
//!
//! The method, a first version (issue 27 item 1):
//! 1. one path through every flower from the launch point (the single-drone planner's GA
//!    and iterated local search, [`crate::ga::Memetic`], on a budget of 20 generations and 4
//!    kicks per flower: deterministic given the seed);
//! 2. that path cut into K consecutive pieces, one per drone, so that the longest piece's time is
//!    least (exact for that order: a dynamic programme over the cut points);
//! 3. local search to a local optimum of the makespan: each drone's path by 2-opt and
//!    Or-opt, and flowers moved from the drone with the longest time to where another drone
//!    takes them cheapest, while that shortens the longest of the two.
//!
//! The lower bound is the larger of (a) the time to the farthest flower and its hover (and on
//! to the end point, when there is one) — some drone must fly there — and (b) the fleet's
//! least total work shared evenly: the K paths together connect the launch point to every
//! flower (and the end), so their total length is at least the minimum spanning tree of those
//! points; (tree / speed + hover × flowers) / K.
//! Not done yet: endurance per sortie with battery swaps (multi-trip), and comparison with
//! OR-Tools and PyVRP.

use nalgebra::Point3;

use crate::local::LocalSearch;
use crate::problem::check_point as check;
use crate::{PathProblem, PlanError, PlanSettings};

/// The fleet's problem: flowers, a launch point, an optional end point, K drones, the speed
/// and the hover time.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetProblem {
    launch: Point3<f64>,
    end: Option<Point3<f64>>,
    flowers: Vec<Point3<f64>>,
    ids: Vec<u32>,
    drones: usize,
    speed: f64,
    hover: f64,
}

/// The fleet's routes: per drone, its flowers in visiting order (indices into the problem's
/// flowers) and its time.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetPlan {
    /// Per drone, the flowers it visits in order (0-based indices as given).
    pub routes: Vec<Vec<usize>>,
    /// Per drone, its time (s).
    pub times: Vec<f64>,
    /// The longest time (s).
    pub makespan: f64,
    /// A proven lower bound on the least makespan (s).
    pub lower_bound: f64,
}

impl FleetPlan {
    /// How far the makespan may be above the optimum: (makespan − bound) / bound (0 when the
    /// bound is 0).
    pub fn gap(&self) -> f64 {
        if self.lower_bound > 0.0 {
            (self.makespan - self.lower_bound) / self.lower_bound
        } else {
            0.0
        }
    }
}

impl FleetProblem {
    /// `drones` drones from `launch` over `flowers` (ids 0, 1, …), ending at `end` or at their
    /// last flower, flying at `speed` (m/s) and hovering `hover` (s) at each flower.
    pub fn new(
        launch: Point3<f64>,
        flowers: &[Point3<f64>],
        end: Option<Point3<f64>>,
        drones: usize,
        speed: f64,
        hover: f64,
    ) -> Result<Self, PlanError> {
        if flowers.len() > crate::problem::MAX_WAYPOINTS {
            return Err(PlanError::TooLarge(flowers.len()));
        }
        check(&launch, || "launch point".into())?;
        if let Some(e) = &end {
            check(e, || "end point".into())?;
        }
        for (i, f) in flowers.iter().enumerate() {
            check(f, || format!("flower {i}"))?;
        }
        if !(1..=64).contains(&drones) {
            return Err(PlanError::Setting {
                setting: "drones",
                message: format!("must be 1 to 64, got {drones}"),
            });
        }
        if !(speed.is_finite() && speed > 0.0) {
            return Err(PlanError::Setting {
                setting: "speed",
                message: format!("must be a positive speed in m/s, got {speed}"),
            });
        }
        if !(hover.is_finite() && hover >= 0.0) {
            return Err(PlanError::Setting {
                setting: "hover",
                message: format!("must be a time ≥ 0 in s, got {hover}"),
            });
        }
        Ok(Self {
            launch,
            end,
            flowers: flowers.to_vec(),
            ids: (0..flowers.len() as u32).collect(),
            drones,
            speed,
            hover,
        })
    }

    /// The same problem with the flowers' ids (one per flower).
    pub fn with_ids(mut self, ids: Vec<u32>) -> Result<Self, PlanError> {
        if ids.len() != self.flowers.len() {
            return Err(PlanError::Ids {
                ids: ids.len(),
                waypoints: self.flowers.len(),
            });
        }
        self.ids = ids;
        Ok(self)
    }

    /// The flowers' ids.
    pub fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// How many drones.
    pub fn drones(&self) -> usize {
        self.drones
    }

    /// How many flowers.
    pub fn len(&self) -> usize {
        self.flowers.len()
    }

    /// Whether there is no flower.
    pub fn is_empty(&self) -> bool {
        self.flowers.is_empty()
    }

    /// The path length of `route` (flower indices): launch → flowers → end (if any).
    pub fn route_length(&self, route: &[usize]) -> f64 {
        let (Some(&first), Some(&last)) = (route.first(), route.last()) else {
            return 0.0;
        };
        let mut l = (self.flowers[first] - self.launch).norm();
        for w in route.windows(2) {
            l += (self.flowers[w[1]] - self.flowers[w[0]]).norm();
        }
        if let Some(e) = &self.end {
            l += (e - self.flowers[last]).norm();
        }
        l
    }

    /// The time of a drone flying `route` (s; 0 for no flower).
    pub fn route_time(&self, route: &[usize]) -> f64 {
        self.route_length(route) / self.speed + self.hover * route.len() as f64
    }

    /// A lower bound on the least makespan (see the module docs).
    pub fn lower_bound(&self) -> f64 {
        let far = self
            .flowers
            .iter()
            .map(|f| {
                let tail = self.end.map_or(0.0, |e| (e - f).norm());
                ((f - self.launch).norm() + tail) / self.speed + self.hover
            })
            .fold(0.0, f64::max);
        let mut points = Vec::with_capacity(self.flowers.len() + 2);
        points.push(self.launch);
        points.extend_from_slice(&self.flowers);
        if let Some(e) = self.end
            && !self.flowers.is_empty()
        {
            points.push(e);
        }
        let work = minimum_spanning_tree(&points) / self.speed + self.hover * self.len() as f64;
        far.max(work / self.drones as f64)
    }
}

/// The length of the minimum spanning tree of `points` (Prim, O(n²)).
fn minimum_spanning_tree(points: &[Point3<f64>]) -> f64 {
    let n = points.len();
    if n < 2 {
        return 0.0;
    }
    let mut best = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    let mut total = 0.0;
    let mut at = 0;
    done[0] = true;
    for _ in 1..n {
        let mut next = usize::MAX;
        let mut next_d = f64::INFINITY;
        for j in 0..n {
            if done[j] {
                continue;
            }
            let d = (points[j] - points[at]).norm();
            if d < best[j] {
                best[j] = d;
            }
            if best[j] < next_d {
                next_d = best[j];
                next = j;
            }
        }
        if next == usize::MAX {
            break;
        }
        done[next] = true;
        total += next_d;
        at = next;
    }
    total
}

/// Plans the fleet's routes (see the module docs); `settings` seed and limit the single-drone
/// planner of the first step.
pub fn plan_fleet(p: &FleetProblem, settings: &PlanSettings) -> Result<FleetPlan, PlanError> {
    let k = p.drones;
    let mut routes: Vec<Vec<usize>> = vec![Vec::new(); k];
    if !p.is_empty() {
        let order = single_path(p, settings)?;
        routes = split(p, &order, k);
        improve(p, &mut routes)?;
    }
    let times: Vec<f64> = routes.iter().map(|r| p.route_time(r)).collect();
    let makespan = times.iter().copied().fold(0.0, f64::max);
    Ok(FleetPlan {
        routes,
        times,
        makespan,
        lower_bound: p.lower_bound(),
    })
}

/// One path through every flower from the launch point (the first step; see the module docs).
fn single_path(p: &FleetProblem, settings: &PlanSettings) -> Result<Vec<usize>, PlanError> {
    let single = PathProblem::from_points(p.launch, &p.flowers, p.end)?;
    let n = p.len() as u64;
    let mut planner = crate::ga::Memetic::new(crate::ga::MemeticSettings {
        ga: crate::ga::PaperGaSettings {
            seed: settings.seed,
            iterations: Some(GA_PER_FLOWER * n),
            ..crate::ga::PaperGaSettings::default()
        },
        kicks: Some(KICKS_PER_FLOWER * n),
        time_limit: settings.time_limit,
    })?;
    Ok(planner.solve(&single)?.order)
}

/// `order` cut into `k` consecutive pieces whose longest time is least (some may be empty).
fn split(p: &FleetProblem, order: &[usize], k: usize) -> Vec<Vec<usize>> {
    let n = order.len();
    // Prefix sums of the legs along the order: the path from order[i] to order[j - 1].
    let mut along = vec![0.0; n];
    for i in 1..n {
        along[i] = along[i - 1] + (p.flowers[order[i]] - p.flowers[order[i - 1]]).norm();
    }
    let piece = |i: usize, j: usize| -> f64 {
        // Flowers order[i..j], j > i.
        let head = (p.flowers[order[i]] - p.launch).norm();
        let tail = p.end.map_or(0.0, |e| (e - p.flowers[order[j - 1]]).norm());
        (head + along[j - 1] - along[i] + tail) / p.speed + p.hover * (j - i) as f64
    };
    // best[c][j]: the least longest time of the first j flowers in c pieces; cut[c][j] where
    // the last piece starts.
    let mut best = vec![vec![f64::INFINITY; n + 1]; k + 1];
    let mut cut = vec![vec![0usize; n + 1]; k + 1];
    best[0][0] = 0.0;
    for c in 1..=k {
        best[c][0] = 0.0;
        for j in 1..=n {
            // The last piece empty: as with one piece fewer.
            let (mut b, mut at) = (best[c - 1][j], j);
            for (i, &before) in best[c - 1][..j].iter().enumerate() {
                let v = before.max(piece(i, j));
                if v < b {
                    (b, at) = (v, i);
                }
            }
            best[c][j] = b;
            cut[c][j] = at;
        }
    }
    let mut routes = vec![Vec::new(); k];
    let mut j = n;
    for c in (1..=k).rev() {
        let i = cut[c][j];
        routes[c - 1] = order[i..j].to_vec();
        j = i;
    }
    routes
}

/// The single path's GA generations per flower (the paper's budget, 0.9·N², is for a single
/// drone's best path; here the moves after the cut matter more, and 1 000 flowers must plan in
/// about a second).
const GA_PER_FLOWER: u64 = 20;
/// Its local-search kicks per flower.
const KICKS_PER_FLOWER: u64 = 4;

/// An improvement must beat this (s) to count: no cycling on rounding noise.
const EPS: f64 = 1e-9;

/// Local search on the makespan (see the module docs).
fn improve(p: &FleetProblem, routes: &mut [Vec<usize>]) -> Result<(), PlanError> {
    for r in routes.iter_mut() {
        polish(p, r)?;
    }
    let mut times: Vec<f64> = routes.iter().map(|r| p.route_time(r)).collect();
    // Each pass moves one flower off the longest drone; bounded so that it always ends.
    for _ in 0..(4 * p.len() + 16) {
        let Some(long) = (0..routes.len()).max_by(|&a, &b| times[a].total_cmp(&times[b])) else {
            break;
        };
        let Some((f, to, pos)) = best_move(p, routes, &times, long) else {
            break;
        };
        let flower = routes[long].remove(f);
        routes[to].insert(pos, flower);
        // Re-optimise the two paths the move changed, and time them.
        for r in [long, to] {
            polish(p, &mut routes[r])?;
            times[r] = p.route_time(&routes[r]);
        }
    }
    Ok(())
}

/// The best move of one flower off route `long` into another route at its cheapest place,
/// if one shortens the longer of the two: (index in `long`, target route, position there).
/// Removal and insertion are priced by their change of length
/// (O(1) each), so a pass costs O(flowers of `long` × all flowers).
fn best_move(
    p: &FleetProblem,
    routes: &[Vec<usize>],
    times: &[f64],
    long: usize,
) -> Option<(usize, usize, usize)> {
    let d = |a: &Point3<f64>, b: &Point3<f64>| (a - b).norm();
    // The point before position `i` of route `r` (the launch point before the first) and
    // the one at it (the end point, if any, after the last).
    let before = |r: &[usize], i: usize| -> Point3<f64> {
        if i == 0 {
            p.launch
        } else {
            p.flowers[r[i - 1]]
        }
    };
    let at = |r: &[usize], i: usize| -> Option<Point3<f64>> {
        if i < r.len() {
            Some(p.flowers[r[i]])
        } else {
            p.end
        }
    };
    let r = &routes[long];
    let current = times[long];
    let mut best: Option<(usize, usize, usize)> = None;
    let mut best_max = current - EPS;
    for f in 0..r.len() {
        let x = p.flowers[r[f]];
        let a = before(r, f);
        let saved = match at(r, f + 1) {
            Some(b) => d(&a, &x) + d(&x, &b) - d(&a, &b),
            None => d(&a, &x),
        };
        let t_long = if r.len() == 1 {
            0.0
        } else {
            current - saved / p.speed - p.hover
        };
        if t_long >= best_max {
            continue;
        }
        for (to, q) in routes.iter().enumerate() {
            if to == long {
                continue;
            }
            for pos in 0..=q.len() {
                let a = before(q, pos);
                let added = match at(q, pos) {
                    Some(b) if !q.is_empty() => d(&a, &x) + d(&x, &b) - d(&a, &b),
                    // An empty route: launch → x (→ end).
                    Some(b) => d(&a, &x) + d(&x, &b),
                    None => d(&a, &x),
                };
                let t_to = times[to] + added / p.speed + p.hover;
                let m = t_long.max(t_to);
                if m < best_max {
                    best_max = m;
                    best = Some((f, to, pos));
                }
            }
        }
    }
    best
}

/// `route` by 2-opt and Or-opt to a local optimum of its length (the single-drone local search).
fn polish(p: &FleetProblem, route: &mut Vec<usize>) -> Result<(), PlanError> {
    if route.len() < 3 {
        return Ok(());
    }
    let pts: Vec<Point3<f64>> = route.iter().map(|&i| p.flowers[i]).collect();
    let sub = PathProblem::from_points(p.launch, &pts, p.end)?;
    let mut ls = LocalSearch::new(&sub);
    let identity: Vec<usize> = (0..route.len()).collect();
    ls.load(&identity);
    ls.polish();
    let mut order = Vec::with_capacity(route.len());
    ls.order_into(&mut order);
    let mapped: Vec<usize> = order.iter().map(|&i| route[i]).collect();
    *route = mapped;
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn row(n: usize) -> Vec<Point3<f64>> {
        (0..n)
            .map(|i| Point3::new(1.0 + (i % 25) as f64 * 2.0, (i / 25) as f64 * 1.5, 0.2))
            .collect()
    }

    #[test]
    fn every_flower_is_visited_once_and_the_bound_holds() {
        let flowers = row(100);
        for k in [1, 2, 3, 5] {
            let p = FleetProblem::new(Point3::origin(), &flowers, None, k, 2.0, 3.0).unwrap();
            let plan = plan_fleet(&p, &PlanSettings::default()).unwrap();
            let mut seen: Vec<usize> = plan.routes.iter().flatten().copied().collect();
            seen.sort_unstable();
            assert_eq!(seen, (0..100).collect::<Vec<_>>(), "K = {k}");
            assert_eq!(plan.routes.len(), k);
            assert!(
                plan.makespan + 1e-9 >= plan.lower_bound,
                "K = {k}: {plan:?}"
            );
            let longest = plan.times.iter().copied().fold(0.0, f64::max);
            assert!((longest - plan.makespan).abs() < 1e-12);
            for (r, t) in plan.routes.iter().zip(&plan.times) {
                assert!((p.route_time(r) - t).abs() < 1e-9);
            }
            eprintln!(
                "K = {k}: makespan {:.1} s, bound {:.1} s, gap {:.1}%",
                plan.makespan,
                plan.lower_bound,
                100.0 * plan.gap()
            );
        }
    }

    #[test]
    fn two_clusters_two_drones_each_takes_one() {
        // Two tight clusters far apart on either side of the launch point: the best split is
        // one cluster each, and the bound (the farthest flower) is then nearly tight.
        let mut flowers = Vec::new();
        for i in 0..10 {
            flowers.push(Point3::new(50.0 + 0.1 * i as f64, 0.0, 0.0));
            flowers.push(Point3::new(-50.0 - 0.1 * i as f64, 0.0, 0.0));
        }
        let p = FleetProblem::new(Point3::origin(), &flowers, None, 2, 5.0, 1.0).unwrap();
        let plan = plan_fleet(&p, &PlanSettings::default()).unwrap();
        for r in &plan.routes {
            let east = r.iter().filter(|&&i| flowers[i].x > 0.0).count();
            assert!(east == 0 || east == r.len(), "{r:?} mixes the clusters");
            assert_eq!(r.len(), 10);
        }
        assert!(plan.gap() < 0.05, "{plan:?}");
    }

    #[test]
    fn the_routes_never_take_longer_than_the_single_path_cut_and_bad_input_is_refused() {
        // With an end point (back to launch). The cut of the single path is where the search
        // starts, and it only improves: every K's makespan is at most the single path's time.
        let flowers = row(60);
        let o = Point3::origin();
        for k in 1..=4 {
            let p = FleetProblem::new(o, &flowers, Some(o), k, 2.0, 3.0).unwrap();
            let order = single_path(&p, &PlanSettings::default()).unwrap();
            let plan = plan_fleet(&p, &PlanSettings::default()).unwrap();
            assert!(plan.makespan <= p.route_time(&order) + 1e-9, "K = {k}");
            assert!(plan.makespan + 1e-9 >= plan.lower_bound, "K = {k}");
        }
        let o = Point3::origin();
        assert!(FleetProblem::new(o, &flowers, None, 0, 2.0, 3.0).is_err());
        assert!(FleetProblem::new(o, &flowers, None, 2, 0.0, 3.0).is_err());
        assert!(FleetProblem::new(o, &flowers, None, 2, 2.0, -1.0).is_err());
        assert!(
            FleetProblem::new(Point3::new(f64::NAN, 0.0, 0.0), &flowers, None, 2, 2.0, 3.0)
                .is_err()
        );
        assert!(
            FleetProblem::new(o, &flowers, None, 2, 2.0, 3.0)
                .unwrap()
                .with_ids(vec![1])
                .is_err()
        );
        // No flower: nobody flies.
        let p = FleetProblem::new(o, &[], None, 3, 2.0, 3.0).unwrap();
        let plan = plan_fleet(&p, &PlanSettings::default()).unwrap();
        assert_eq!(plan.makespan, 0.0);
        assert!(plan.routes.iter().all(Vec::is_empty));
    }
}
