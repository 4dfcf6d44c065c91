//! Local search on the makespan (step 3 of the method; see the module docs of [`super`]).

use nalgebra::Point3;

use super::{EPS, FleetProblem};
use crate::local::LocalSearch;
use crate::{PathProblem, PlanError};

/// Improves the drones' sorties to a local optimum of the makespan.
pub(super) fn improve(p: &FleetProblem, drones: &mut [Vec<Vec<usize>>]) -> Result<(), PlanError> {
    for d in drones.iter_mut() {
        polish_drone(p, d)?;
    }
    let mut times: Vec<f64> = drones.iter().map(|d| p.drone_time(d)).collect();
    // Each pass moves one flower off the longest drone; bounded so that it always ends.
    for _ in 0..(4 * p.len() + 16) {
        let Some(long) = (0..drones.len()).max_by(|&a, &b| times[a].total_cmp(&times[b])) else {
            break;
        };
        let Some(m) = best_move(p, drones, &times, long) else {
            break;
        };
        let from = &mut drones[long];
        let flower = from[m.sortie].remove(m.index);
        if from[m.sortie].is_empty() {
            from.remove(m.sortie);
        }
        match m.into {
            Into::Sortie { sortie, position } => drones[m.to][sortie].insert(position, flower),
            Into::NewFirst => drones[m.to].insert(0, vec![flower]),
        }
        // Re-optimise the two drones the move changed, and time them.
        for r in [long, m.to] {
            polish_drone(p, &mut drones[r])?;
            times[r] = p.drone_time(&drones[r]);
        }
    }
    Ok(())
}

/// One flower moved off the longest drone.
struct Move {
    /// Its sortie there.
    sortie: usize,
    /// Its index in that sortie.
    index: usize,
    /// The drone it goes to.
    to: usize,
    /// Where.
    into: Into,
}

/// Where a moved flower goes in its new drone.
enum Into {
    /// Into sortie `sortie`, before its flower at `position` (at the end if `position` is its
    /// length).
    Sortie { sortie: usize, position: usize },
    /// A sortie of its own, flown first (the drone's only one if it had none).
    NewFirst,
}

/// The best move of one flower off drone `long` to another drone at its cheapest place, if one
/// shortens the longer of the two; with batteries no sortie may then exceed the endurance.
/// Removal and insertion are priced by their change of length (O(1) each, but for taking the
/// only flower off a drone's last sortie), so a pass costs O(flowers of `long` × all flowers).
fn best_move(
    p: &FleetProblem,
    drones: &[Vec<Vec<usize>>],
    times: &[f64],
    long: usize,
) -> Option<Move> {
    let d = |a: &Point3<f64>, b: &Point3<f64>| (a - b).norm();
    let endurance = p.batteries.map_or(f64::INFINITY, |b| b.endurance);
    let swap = p.batteries.map_or(0.0, |b| b.swap);
    // The point before position `i` of sortie `r` (the launch point before the first) and
    // the one at it (after the last: where the sortie ends, `end`; `None` for a free end).
    let before = |r: &[usize], i: usize| -> Point3<f64> {
        if i == 0 {
            p.launch
        } else {
            p.flowers[r[i - 1]]
        }
    };
    let at = |r: &[usize], i: usize, end: Option<Point3<f64>>| -> Option<Point3<f64>> {
        if i < r.len() {
            Some(p.flowers[r[i]])
        } else {
            end
        }
    };
    let from = &drones[long];
    let current = times[long];
    let mut best: Option<Move> = None;
    let mut best_max = current - EPS;
    for (s, r) in from.iter().enumerate() {
        let last = s + 1 == from.len();
        let end = p.sortie_end(last);
        for f in 0..r.len() {
            let x = p.flowers[r[f]];
            let t_long = if r.len() > 1 {
                let a = before(r, f);
                let saved = match at(r, f + 1, end) {
                    Some(b) => d(&a, &x) + d(&x, &b) - d(&a, &b),
                    None => d(&a, &x),
                };
                current - saved / p.speed - p.hover
            } else if from.len() == 1 {
                0.0
            } else if !last {
                current - p.sortie_time(r, false) - swap
            } else {
                // The last sortie goes: the one before it becomes the last.
                p.drone_time(&from[..s])
            };
            if t_long >= best_max {
                continue;
            }
            for (to, q) in drones.iter().enumerate() {
                if to == long {
                    continue;
                }
                for (qs, sortie) in q.iter().enumerate() {
                    let q_end = p.sortie_end(qs + 1 == q.len());
                    let q_time = if endurance.is_finite() {
                        p.sortie_time(sortie, qs + 1 == q.len())
                    } else {
                        0.0
                    };
                    for pos in 0..=sortie.len() {
                        let a = before(sortie, pos);
                        let added = match at(sortie, pos, q_end) {
                            Some(b) => d(&a, &x) + d(&x, &b) - d(&a, &b),
                            None => d(&a, &x),
                        };
                        let grow = added / p.speed + p.hover;
                        if q_time + grow > endurance {
                            continue;
                        }
                        let into = Into::Sortie {
                            sortie: qs,
                            position: pos,
                        };
                        let t = t_long.max(times[to] + grow);
                        offer(&mut best, &mut best_max, t, (s, f, to, into));
                    }
                }
                // A sortie of its own: the drone's only one if it flies none (the time of an
                // empty route plus the flower), else flown first, back to the launch point,
                // with a swap (with batteries only: without, every drone flies one sortie).
                let one = &r[f..=f];
                let own = if q.is_empty() {
                    Some((p.sortie_time(one, true), 0.0))
                } else if p.batteries.is_some() {
                    Some((p.sortie_time(one, false), swap))
                } else {
                    None
                };
                if let Some((flight, extra)) = own
                    && flight <= endurance
                {
                    let t = t_long.max(times[to] + flight + extra);
                    offer(&mut best, &mut best_max, t, (s, f, to, Into::NewFirst));
                }
            }
        }
    }
    best
}

/// Keeps the move of flower `index` of sortie `sortie` to drone `to` at `into` as the best if
/// `t`, the longer time of the two drones after it, beats `best_max`.
fn offer(
    best: &mut Option<Move>,
    best_max: &mut f64,
    t: f64,
    (sortie, index, to, into): (usize, usize, usize, Into),
) {
    if t < *best_max {
        *best_max = t;
        *best = Some(Move {
            sortie,
            index,
            to,
            into,
        });
    }
}

/// A drone's sorties each by 2-opt and Or-opt to a local optimum of its length, and with
/// batteries its flowers (its sorties one after another) cut into sorties again, optimally for
/// that order, when that is shorter.
fn polish_drone(p: &FleetProblem, sorties: &mut Vec<Vec<usize>>) -> Result<(), PlanError> {
    let n = sorties.len();
    for (i, s) in sorties.iter_mut().enumerate() {
        polish(p, s, i + 1 == n)?;
    }
    if let Some(b) = p.batteries
        && n > 0
    {
        let now = p.drone_time(sorties);
        let (t, cut) = super::split::best_sorties(p, b, &sorties.concat());
        if t < now - EPS {
            *sorties = cut;
            let n = sorties.len();
            for (i, s) in sorties.iter_mut().enumerate() {
                polish(p, s, i + 1 == n)?;
            }
        }
    }
    Ok(())
}

/// `sortie` by 2-opt and Or-opt to a local optimum of its length (the single-drone local
/// search), from the launch point to where it ends.
fn polish(p: &FleetProblem, sortie: &mut Vec<usize>, last: bool) -> Result<(), PlanError> {
    if sortie.len() < 3 {
        return Ok(());
    }
    let pts: Vec<Point3<f64>> = sortie.iter().map(|&i| p.flowers[i]).collect();
    let sub = PathProblem::from_points(p.launch, &pts, p.sortie_end(last))?;
    let mut ls = LocalSearch::new(&sub);
    let identity: Vec<usize> = (0..sortie.len()).collect();
    ls.load(&identity);
    ls.polish();
    let mut order = Vec::with_capacity(sortie.len());
    ls.order_into(&mut order);
    let mapped: Vec<usize> = order.iter().map(|&i| sortie[i]).collect();
    *sortie = mapped;
    Ok(())
}
