//! A perception fleet's work shared while it flies (see the [module docs](super)): a lost
//! drone's strip flown again by a neighbour once its own work is done, and drones that are
//! done helping the nearest one on their left with the far part of what it has left.

use nalgebra::Point3;

use super::zones::zone;
use super::{Crew, FleetMission, FleetPilot, Order, Task};
use crate::event::MissionObserver;
use crate::settings::MissionError;
use crate::summary::MissionEnd;

/// A relaunch's cost in flowers: landing, take-off and the transit back, some 30 s against
/// about 4 s per flower of a drone's share on the acceptance field.
const RELAUNCH: f64 = 7.0;

impl<P: FleetPilot> FleetMission<P> {
    /// The flowers found per metre surveyed, over the drones flying (1 before any survey).
    fn density(&self) -> f64 {
        let (mut found, mut length) = (0.0, 0.0);
        for d in self.lockstep.drones() {
            if let Some(a) = d.answerer().crew() {
                let f = a.field();
                found += a.found() as f64;
                length += (a.frontier().min(f.x_max) - f.x_min).max(0.0);
            }
        }
        if length > 1.0 && found > 0.0 {
            found / length
        } else {
            1.0
        }
    }

    /// Perception, once the lost drone `j`'s vehicle is down (the failsafe landed it, or it
    /// crashed): its strip [a, b] is flown again, surveyed anew, by both its neighbours, each
    /// as soon as its own work is done: the left one [a, m] and the right one [m, b], keeping to
    /// a zone about m between them (the boundary a's id; [`lost_split`] places m); with one
    /// neighbour only, that one flies all of it. The others then help whoever has the most
    /// left ([`Self::help_neighbours`]). Measured 2026-12-25 on the acceptance field, drone 1
    /// lost at 200 s, seeds 0–2 (makespans): this, 545.7 / 623.3 / 587.2 s; the right neighbour
    /// alone (before), 572.5 / 601.7 / 677.5 s, its left one idle from 403 s on seed 0; cut when
    /// the first neighbour is done, so that both end together by the work each has left,
    /// 607.2 / 607.8 / 620.7 s; growing the left neighbour's strip over it in flight, 642.5 /
    /// 616.3 / 642.5 s and one flower pollinated twice.
    pub(super) fn share_lost_part(&mut self) -> Result<(), MissionError> {
        let Some((j, false)) = self.lost else {
            return Ok(());
        };
        if !self.settings.autopilot.perception.is_on() || !self.lockstep.sim().is_over(j) {
            return Ok(());
        }
        self.lost = Some((j, true));
        let (a, b) = self.shares[j].strip;
        let d = self.fleet.buffer();
        let left = j.checked_sub(1);
        let right = (j + 1 < self.shares.len()).then_some(j + 1);
        let task = |drone: usize, range: (f64, f64), zones: Vec<(u32, f64, f64)>| Task {
            drone,
            range,
            known: Vec::new(),
            zones,
            takeover_of: Some(j),
        };
        match (left, right) {
            (Some(l), Some(r)) => {
                let m = lost_split((a, b), &self.visited, self.density(), d);
                let (from, to) = zone(m, d);
                let between = vec![(l as u32, from, to)];
                self.pending.push(task(l, (a, m), between.clone()));
                self.pending.push(task(r, (m, b), between));
            }
            (Some(n), None) | (None, Some(n)) => self.pending.push(task(n, (a, b), Vec::new())),
            (None, None) => {}
        }
        Ok(())
    }

    /// Perception: a drone whose flight is over (completed, nothing pending) helps the nearest
    /// live drone on its left when that one still has much to do: that one's strip ends
    /// sooner, at m ([`aps_autopilot::Autopilot::set_strip_end`]: the flowers it planned beyond
    /// m leave its plan; the zone between them moves to m), and this one takes off to fly [m,
    /// its old end], surveying it again. m evens out the work ([`help_split`]) and lies 2d +
    /// 0.5 m beyond all the helped drone is at or committed to, so that neither is in the new
    /// zone when it moves. One help begins per step; returns whether one did.
    pub(super) fn help_neighbours(
        &mut self,
        observer: &mut dyn MissionObserver,
    ) -> Result<bool, MissionError> {
        if !self.settings.autopilot.perception.is_on() {
            return Ok(false);
        }
        let d = self.fleet.buffer();
        let sim = self.lockstep.sim();
        for r in 1..self.shares.len() {
            if self.is_lost(r)
                || self.pending.iter().any(|t| t.drone == r)
                || sim.ended(r) != Some(&MissionEnd::Completed)
            {
                continue;
            }
            let Some(j) = (0..r).rev().find(|&i| !self.is_lost(i)) else {
                continue;
            };
            let Some(a) = self.lockstep.drones[j].answerer().crew() else {
                continue;
            };
            if sim.is_over(j) {
                continue;
            }
            let e = a.field().x_max;
            // One that will fly a lost drone's part to its right next (`share_lost_part`) is
            // not helped: its way there would cross the helper's range.
            if self
                .pending
                .iter()
                .any(|t| t.drone == j && t.range.0 >= e - 1e-9)
            {
                continue;
            }
            // (The density only once a drone could help: not at every step.)
            let Some(m) = help_split(a, self.density(), d) else {
                continue;
            };
            let zone_id = j as u32;
            let (from, to) = zone(m, d);
            if let Some(a) = self.lockstep.drones[j].answerer_mut().crew_mut() {
                a.order(Order::SetStripEnd(m))?;
                place_zone(a, zone_id, (from, to))?;
                // Its way home may not cross the helper's range: it lands inside its strip.
                let home = a.landing();
                let x = home.x.min(from - 0.5).max(a.field().x_min);
                a.order(Order::SetLanding(Point3::new(x, home.y, home.z)))?;
            }
            let task = Task {
                drone: r,
                range: (m, e),
                known: Vec::new(),
                zones: vec![(zone_id, from, to)],
                takeover_of: None,
            };
            return self.launch(vec![task], observer);
        }
        Ok(false)
    }

    /// Launches each pending task whose drone's flight is over (it landed, completed); returns
    /// whether any took off.
    pub(super) fn launch_pending(
        &mut self,
        observer: &mut dyn MissionObserver,
    ) -> Result<bool, MissionError> {
        let sim = self.lockstep.sim();
        let Some(at) = self
            .pending
            .iter()
            .position(|t| sim.ended(t.drone) == Some(&MissionEnd::Completed))
        else {
            return Ok(false);
        };
        let task = self.pending.swap_remove(at);
        let launched = self.launch(vec![task], observer)?;
        // Any other due task is launched at the next step.
        Ok(launched)
    }
}

/// Where a drone's strip would end if a drone beside it took over its far part (see
/// [`FleetMission::help_neighbours`]), if that is worth it: the work on either side, in flowers,
/// is its planned flowers and its unsurveyed length at `rho` (flowers per m), plus a relaunch
/// for the helper; m is searched in steps of 0.1 m between 2d + 0.5 m beyond all it is at or
/// committed to and 4d before its end.
fn help_split(a: &dyn Crew, rho: f64, d: f64) -> Option<f64> {
    let (f, e) = (a.frontier(), a.field().x_max);
    let lo = a.committed_x() + 2.0 * d + 0.5;
    let hi = e - 4.0 * d;
    let plan = a.plan();
    let work = |m: f64| {
        let near = plan.iter().filter(|p| p.x < m).count() as f64;
        let far = plan.len() as f64 - near;
        let unsurveyed_near = (m.min(e) - f).max(0.0);
        let unsurveyed_far = (e - m.max(f)).max(0.0);
        (
            near + rho * unsurveyed_near,
            far + rho * unsurveyed_far + RELAUNCH,
        )
    };
    // The split nearest to even (the helper's share falls as m grows).
    let (m, (_, helper)) = even_split(lo, hi, work)?;
    (helper - RELAUNCH >= 2.0 * RELAUNCH).then_some(m)
}

/// The x in [`lo`, `hi`], in steps of 0.1 m from `lo`, where the work `work(x)` gives on
/// either side of it is nearest to even (the first such x), with that work; `None` when the
/// interval is empty.
fn even_split(lo: f64, hi: f64, work: impl Fn(f64) -> (f64, f64)) -> Option<(f64, (f64, f64))> {
    let steps = ((hi - lo) / 0.1).floor();
    if steps.is_nan() || steps < 0.0 {
        return None;
    }
    (0..=steps as u32)
        .map(|k| lo + 0.1 * f64::from(k))
        .map(|m| (m, work(m)))
        .min_by(|x, y| (x.1.0 - x.1.1).abs().total_cmp(&(y.1.0 - y.1.1).abs()))
}

/// Where a lost drone's strip `(a, b)` is cut between its two neighbours (see
/// [`FleetMission::share_lost_part`]): the work left on either side even, in flowers (the
/// part's length at the fleet's density `rho`, less the flowers already pollinated there,
/// `visited`), searched in steps of 0.1 m at least 2d + 0.5 m from either end (each part keeps
/// room outside the zone about m); the middle when the strip is too narrow for that.
fn lost_split((a, b): (f64, f64), visited: &[nalgebra::Point3<f64>], rho: f64, d: f64) -> f64 {
    let work = |from: f64, to: f64| {
        let done = visited.iter().filter(|p| p.x >= from && p.x < to).count();
        rho * (to - from) - done as f64
    };
    let (lo, hi) = (a + 2.0 * d + 0.5, b - 2.0 * d - 0.5);
    even_split(lo, hi, |m| (work(a, m), work(m, b))).map_or(0.5 * (a + b), |(m, _)| m)
}

/// Moves zone `id` of `a` to `(from, to)`, or adds it if `a` does not keep to it yet.
fn place_zone(a: &mut dyn Crew, id: u32, (from, to): (f64, f64)) -> Result<(), MissionError> {
    if a.zones().iter().any(|z| z.id == id) {
        a.order(Order::MoveZone { id, from, to })
    } else {
        a.order(Order::AddZone { id, from, to })
    }
}
