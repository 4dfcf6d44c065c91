//! Several drones from one launch point ([`plan_fleet`]): every flower visited once by one of
//! K drones, minimising the makespan — the longest drone's time — with a lower bound on it;
//! optionally with batteries: an endurance per sortie and battery swaps at the launch point
//! (multi-trip, [`FleetProblem::with_batteries`]).
//!
//! Time model: a sortie's time is its path length over the cruise speed plus the hover time at
//! each of its flowers. A sortie starts at the launch point; every sortie but a drone's last
//! returns there (for its battery swap), and the last ends at the end point, or at its last
//! flower when the end is free. A drone's time is the sum of its sorties' times and a swap
//! time between each two; with batteries, no sortie's time exceeds the endurance. A drone with
//! no flower does not fly (time 0). Without batteries every drone flies one sortie.
//!
//! The method (issue 27 item 1):
//! 1. one path through every flower from the launch point (the single-drone planner's GA
//!    and iterated local search, [`crate::ga::Memetic`], on a budget of 20 generations and 4
//!    kicks per flower: deterministic given the seed);
//! 2. that path cut into K consecutive pieces, one per drone, so that the longest drone's time
//!    is least — exact for that order: without batteries a dynamic programme over the cut
//!    points; with them, a bisection on the makespan whose test takes for each drone the
//!    longest piece that fits, each piece cut into sorties optimally (a dynamic programme over
//!    its sortie breaks, the "route first, cluster second" split of vehicle routing);
//! 3. local search to a local optimum of the makespan: each sortie by 2-opt and Or-opt, each
//!    drone's sorties cut again optimally (with batteries), and flowers moved from the drone
//!    with the longest time to where another drone takes them cheapest — into one of its
//!    sorties while it stays within the endurance, or as a sortie of its own — while that
//!    shortens the longer of the two.
//!
//! The lower bound is the larger of (a) the time to the farthest flower and its hover (and on
//! to the end point, or with batteries to the nearer of the end and the launch point) — some
//! drone must fly there — and (b) the fleet's least total work shared evenly: the sorties
//! together connect the launch point to every flower (and the end), so their total length is
//! at least the minimum spanning tree of those points, and their total time W is at least
//! tree / speed + hover × flowers; with batteries at least ⌈W / endurance⌉ sorties are flown,
//! of which at most K are first sorties, so at least ⌈W / endurance⌉ − K swaps are made:
//! (W + swap × max(0, ⌈W / endurance⌉ − K)) / K; and (c) with batteries, the drone that flies
//! longest flies at least W / K, so at least ⌈W / (K × endurance)⌉ sorties with a swap
//! between each two: W / K + swap × (⌈W / (K × endurance)⌉ − 1).
//! Compared with OR-Tools and PyVRP by `scripts/fleet_compare.py` (figures in the crate's
//! README).

mod search;
mod split;

use nalgebra::Point3;

use crate::problem::check_point as check;
use crate::{PathProblem, PlanError, PlanSettings};

/// Batteries: the most a sortie may take and the time of a battery swap at the launch point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Batteries {
    /// The longest a sortie may take, flight and hover (s).
    pub endurance: f64,
    /// The time of a battery swap between two sorties (s).
    pub swap: f64,
}

/// The fleet's problem: flowers, a launch point, an optional end point, K drones, the speed,
/// the hover time and optionally the batteries.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetProblem {
    launch: Point3<f64>,
    end: Option<Point3<f64>>,
    flowers: Vec<Point3<f64>>,
    ids: Vec<u32>,
    drones: usize,
    speed: f64,
    hover: f64,
    batteries: Option<Batteries>,
}

/// The fleet's routes: per drone, its sorties (indices into the problem's flowers, in visiting
/// order) and its time.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetPlan {
    /// Per drone, its sorties in the order flown, each its flowers in visiting order (0-based
    /// indices as given; no sortie is empty, a drone that does not fly has none).
    pub sorties: Vec<Vec<Vec<usize>>>,
    /// Per drone, all its flowers in visiting order (its sorties one after another).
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
            batteries: None,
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

    /// The same problem with batteries: no sortie longer than `endurance` (s), and `swap` (s)
    /// at the launch point between two sorties of a drone. Refused when a flower cannot be
    /// served by a sortie of its own (there and back, or there and on to the end point, with
    /// its hover, within the endurance).
    pub fn with_batteries(mut self, endurance: f64, swap: f64) -> Result<Self, PlanError> {
        if !(endurance.is_finite() && endurance > 0.0) {
            return Err(PlanError::Setting {
                setting: "endurance",
                message: format!("must be a positive time in s, got {endurance}"),
            });
        }
        if !(swap.is_finite() && swap >= 0.0) {
            return Err(PlanError::Setting {
                setting: "swap",
                message: format!("must be a time ≥ 0 in s, got {swap}"),
            });
        }
        self.batteries = Some(Batteries { endurance, swap });
        for i in 0..self.flowers.len() {
            let alone = [i];
            let need = self
                .sortie_time(&alone, false)
                .max(self.sortie_time(&alone, true));
            if need > endurance {
                return Err(PlanError::Setting {
                    setting: "endurance",
                    message: format!(
                        "flower {} is {:.1} m from the launch point: a sortie to it alone takes {need:.1} s, more than the endurance of {endurance} s; raise the endurance or leave the flower out",
                        self.ids[i],
                        (self.flowers[i] - self.launch).norm()
                    ),
                });
            }
        }
        Ok(self)
    }

    /// The batteries, if any.
    pub fn batteries(&self) -> Option<Batteries> {
        self.batteries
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

    /// Where a sortie ends: a drone's last at the end point (`None`: at its last flower),
    /// every other back at the launch point.
    fn sortie_end(&self, last: bool) -> Option<Point3<f64>> {
        if last { self.end } else { Some(self.launch) }
    }

    /// The path length of a drone's only or last sortie `route` (flower indices): launch →
    /// flowers → end (if any).
    pub fn route_length(&self, route: &[usize]) -> f64 {
        self.sortie_length(route, true)
    }

    /// The time of a drone flying `route` as its only sortie (s; 0 for no flower).
    pub fn route_time(&self, route: &[usize]) -> f64 {
        self.sortie_time(route, true)
    }

    /// The path length of `sortie` (flower indices): launch → flowers → the end point if
    /// `last` (and there is one), else back to the launch point.
    pub fn sortie_length(&self, sortie: &[usize], last: bool) -> f64 {
        let (Some(&first), Some(&end)) = (sortie.first(), sortie.last()) else {
            return 0.0;
        };
        let mut l = (self.flowers[first] - self.launch).norm();
        for w in sortie.windows(2) {
            l += (self.flowers[w[1]] - self.flowers[w[0]]).norm();
        }
        if let Some(e) = self.sortie_end(last) {
            l += (e - self.flowers[end]).norm();
        }
        l
    }

    /// The time of `sortie` (s; 0 for no flower): its length over the speed and its hovers.
    pub fn sortie_time(&self, sortie: &[usize], last: bool) -> f64 {
        self.sortie_length(sortie, last) / self.speed + self.hover * sortie.len() as f64
    }

    /// The time of a drone flying `sorties` in turn, with a swap between each two (s).
    pub fn drone_time(&self, sorties: &[Vec<usize>]) -> f64 {
        let n = sorties.len();
        let swap = self.batteries.map_or(0.0, |b| b.swap);
        sorties
            .iter()
            .enumerate()
            .map(|(i, s)| self.sortie_time(s, i + 1 == n))
            .sum::<f64>()
            + swap * n.saturating_sub(1) as f64
    }

    /// A lower bound on the least makespan (see the module docs).
    pub fn lower_bound(&self) -> f64 {
        let far = self
            .flowers
            .iter()
            .map(|f| {
                let to_end = self.end.map_or(0.0, |e| (e - f).norm());
                let tail = if self.batteries.is_some() {
                    to_end.min((self.launch - f).norm())
                } else {
                    to_end
                };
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
        let k = self.drones as f64;
        let Some(b) = self.batteries else {
            return far.max(work / k);
        };
        // (A hair below each quotient: rounding in `work` must not add a sortie.)
        let sorties = (work / b.endurance - 1e-9).ceil().max(0.0);
        let shared = (work + b.swap * (sorties - k).max(0.0)) / k;
        let busiest_sorties = (work / (k * b.endurance) - 1e-9).ceil().max(1.0);
        let busiest = work / k + b.swap * (busiest_sorties - 1.0);
        far.max(shared).max(busiest)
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
    let lower_bound = p.lower_bound();
    let mut sorties: Vec<Vec<Vec<usize>>> = vec![Vec::new(); k];
    if !p.is_empty() {
        let order = single_path(p, settings)?;
        sorties = split::split(p, &order, k, lower_bound);
        search::improve(p, &mut sorties)?;
    }
    let times: Vec<f64> = sorties.iter().map(|d| p.drone_time(d)).collect();
    let makespan = times.iter().copied().fold(0.0, f64::max);
    Ok(FleetPlan {
        routes: sorties.iter().map(|d| d.concat()).collect(),
        sorties,
        times,
        makespan,
        lower_bound,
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
        effort: crate::Effort::Quick,
        kicks: Some(KICKS_PER_FLOWER * n),
        time_limit: settings.time_limit,
    })?;
    Ok(planner.solve(&single)?.order)
}

/// The single path's GA generations per flower (the paper's budget, 0.9·N², is for a single
/// drone's best path; here the moves after the cut matter more, and 1 000 flowers must plan in
/// about a second).
const GA_PER_FLOWER: u64 = 20;
/// Its local-search kicks per flower.
const KICKS_PER_FLOWER: u64 = 4;

/// An improvement must beat this (s) to count: no cycling on rounding noise.
const EPS: f64 = 1e-9;

#[cfg(test)]
mod tests;
