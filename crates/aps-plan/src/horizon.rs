//! Receding-horizon path planning (the paper's "path-planning MPC", formulation §2.4).
//!
//! The planner keeps the known waypoints and which are visited. At each replan it takes the
//! unvisited waypoints no further than the distance horizon ahead of the drone along the row
//! (x ≤ x_drone + horizon; anything left behind stays eligible so that no flower is skipped),
//! plans an open path over them from the drone's position with a free end, and hands out its
//! first waypoint. Replans happen at the start, when a waypoint is reached, when the map changes
//! and at least every time horizon. With nothing in reach it sends the drone along the row
//! towards the next known waypoints, or to the end of the row.
//!
//! Time is passed in by the caller: the mission time as a number, and the wall clock that times
//! the solves (and bounds them, with a time limit) as a [`Clock`]; none is read here.

use nalgebra::Point3;

use aps_core::flowers::Flower;

use crate::problem::{PathProblem, PlanError};
use aps_core::clock::Clock;

use crate::{Effort, Method, PlanSettings, solve_with};

/// Settings of the receding-horizon planner.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HorizonSettings {
    /// How far ahead along the row (+x) waypoints are planned over (m). Default 20.
    pub distance_horizon: f64,
    /// Longest time between replans (s). Default 60.
    pub time_horizon: f64,
    /// The inner solver. Default [`Method::Ga`].
    pub method: Method,
    /// Settings of the inner solver.
    pub plan: PlanSettings,
    /// x at which the row ends: where the drone goes when every known waypoint is visited (m).
    /// Set by the caller from the field (not read from a configuration).
    #[serde(skip)]
    pub row_end: f64,
}

impl Default for HorizonSettings {
    fn default() -> Self {
        Self {
            distance_horizon: 20.0,
            time_horizon: 60.0,
            method: Method::Ga,
            plan: PlanSettings::default(),
            row_end: 100.0,
        }
    }
}

impl HorizonSettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), PlanError> {
        if !(self.distance_horizon.is_finite() || self.distance_horizon == f64::INFINITY)
            || self.distance_horizon <= 0.0
        {
            return Err(PlanError::Setting {
                setting: "distance_horizon",
                message: format!(
                    "must be a positive distance (m) or infinity, got {}",
                    self.distance_horizon
                ),
            });
        }
        if self.time_horizon.is_nan() || self.time_horizon <= 0.0 {
            return Err(PlanError::Setting {
                setting: "time_horizon",
                message: format!(
                    "must be a positive time (s) or infinity, got {}",
                    self.time_horizon
                ),
            });
        }
        if !self.row_end.is_finite() {
            return Err(PlanError::Setting {
                setting: "row_end",
                message: format!("must be finite, got {}", self.row_end),
            });
        }
        Ok(())
    }
}

/// What the drone should do next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Next {
    /// Fly to this waypoint.
    Waypoint {
        /// Its id.
        id: u32,
        /// Its position.
        position: Point3<f64>,
    },
    /// No waypoint within the horizon: fly along the row to this point.
    Transit(Point3<f64>),
    /// Every known waypoint is visited and the drone is at the end of the row.
    Done,
}

#[derive(Debug, Clone, Copy)]
struct Known {
    flower: Flower,
    visited: bool,
}

/// Statistics of the planner's work so far.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HorizonStats {
    /// Replans made.
    pub replans: u64,
    /// Total solver time (s).
    pub solve_seconds: f64,
    /// Largest single solve time (s).
    pub max_solve_seconds: f64,
    /// Largest number of waypoints in one solve.
    pub max_window: usize,
}

/// The receding-horizon planner.
#[derive(Debug, Clone)]
pub struct RecedingHorizon {
    settings: HorizonSettings,
    known: Vec<Known>,
    plan: Vec<u32>,
    last_replan: Option<f64>,
    dirty: bool,
    stats: HorizonStats,
}

impl RecedingHorizon {
    /// A planner over an initial set of known flowers (may be empty when they are discovered in
    /// flight).
    pub fn new(mut settings: HorizonSettings, flowers: &[Flower]) -> Result<Self, PlanError> {
        settings.validate()?;
        settings.plan.effort.get_or_insert(Effort::Quick);
        let mut p = Self {
            settings,
            known: Vec::with_capacity(flowers.len()),
            plan: Vec::new(),
            last_replan: None,
            dirty: true,
            stats: HorizonStats::default(),
        };
        p.add(flowers)?;
        Ok(p)
    }

    /// Reserves room for `additional` more flowers, so that adding them later does not allocate
    /// (onboard: reserve the detection map's capacity once at set-up).
    pub fn reserve(&mut self, additional: usize) {
        self.known.reserve(additional);
        self.plan
            .reserve(self.known.capacity().saturating_sub(self.plan.len()));
    }

    /// Adds flowers (new detections). A known id is updated in place (its position refined).
    pub fn add(&mut self, flowers: &[Flower]) -> Result<(), PlanError> {
        for f in flowers {
            if !f.position.iter().all(|v| v.is_finite()) {
                return Err(PlanError::InvalidPoint {
                    what: format!("flower {}", f.id),
                    x: f.position.x,
                    y: f.position.y,
                    z: f.position.z,
                });
            }
            match self.known.iter_mut().find(|k| k.flower.id == f.id) {
                Some(k) => k.flower.position = f.position,
                None => self.known.push(Known {
                    flower: *f,
                    visited: false,
                }),
            }
            self.dirty = true;
        }
        Ok(())
    }

    /// Removes flowers by id (e.g. detections found to be false positives). Unknown ids are ignored.
    pub fn remove(&mut self, ids: &[u32]) {
        let before = self.known.len();
        self.known.retain(|k| !ids.contains(&k.flower.id));
        if self.known.len() != before {
            self.plan.retain(|id| !ids.contains(id));
            self.dirty = true;
        }
    }

    /// Marks a waypoint visited (reached and pollinated, or found empty). Returns false for an
    /// unknown id.
    pub fn mark_visited(&mut self, id: u32) -> bool {
        match self.known.iter_mut().find(|k| k.flower.id == id) {
            Some(k) => {
                k.visited = true;
                self.plan.retain(|&p| p != id);
                self.dirty = true;
                true
            }
            None => false,
        }
    }

    /// The ids of the visited waypoints, in the order they are known.
    pub fn visited(&self) -> impl Iterator<Item = u32> + '_ {
        self.known.iter().filter(|k| k.visited).map(|k| k.flower.id)
    }

    /// Whether a replan is due at time `now` (s).
    pub fn replan_due(&self, now: f64) -> bool {
        self.dirty
            || self
                .last_replan
                .is_none_or(|t| now - t >= self.settings.time_horizon)
    }

    /// Replans from `position` at time `now` over the waypoints in the horizon; `clock` times
    /// the solve.
    pub fn replan(
        &mut self,
        position: Point3<f64>,
        now: f64,
        clock: &dyn Clock,
    ) -> Result<(), PlanError> {
        let reach = position.x + self.settings.distance_horizon;
        let window: Vec<&Known> = self
            .known
            .iter()
            .filter(|k| !k.visited && k.flower.position.x <= reach)
            .collect();
        self.plan.clear();
        if !window.is_empty() {
            let pts: Vec<Point3<f64>> = window.iter().map(|k| k.flower.position).collect();
            let ids: Vec<u32> = window.iter().map(|k| k.flower.id).collect();
            let problem = PathProblem::from_points(position, &pts, None)?.with_ids(ids)?;
            let r = solve_with(&problem, self.settings.method, &self.settings.plan, clock)?;
            self.stats.solve_seconds += r.stats.seconds;
            self.stats.max_solve_seconds = self.stats.max_solve_seconds.max(r.stats.seconds);
            self.stats.max_window = self.stats.max_window.max(window.len());
            self.plan = r.ids;
        }
        self.stats.replans += 1;
        self.last_replan = Some(now);
        self.dirty = false;
        Ok(())
    }

    /// Replans if due, then returns what to do next from `position` at time `now`.
    pub fn next(
        &mut self,
        position: Point3<f64>,
        now: f64,
        clock: &dyn Clock,
    ) -> Result<Next, PlanError> {
        self.decide(position, now, clock).map(|(next, _)| next)
    }

    /// [`Self::next`], also saying whether this call replanned (so that a caller can time the
    /// solve and publish the new plan).
    pub fn decide(
        &mut self,
        position: Point3<f64>,
        now: f64,
        clock: &dyn Clock,
    ) -> Result<(Next, bool), PlanError> {
        let replanned = self.replan_due(now);
        if replanned {
            self.replan(position, now, clock)?;
        }
        Ok((self.next_after_plan(position), replanned))
    }

    fn next_after_plan(&self, position: Point3<f64>) -> Next {
        if let Some(&id) = self.plan.first()
            && let Some(k) = self.known.iter().find(|k| k.flower.id == id)
        {
            return Next::Waypoint {
                id,
                position: k.flower.position,
            };
        }
        // Nothing in reach: head for the next unvisited waypoint's horizon, or the row's end.
        let ahead = self
            .known
            .iter()
            .filter(|k| !k.visited)
            .map(|k| k.flower.position.x)
            .fold(f64::INFINITY, f64::min);
        if ahead.is_finite() {
            let x = (ahead - 0.5 * self.settings.distance_horizon).max(position.x + 1e-3);
            return Next::Transit(Point3::new(x, position.y, position.z));
        }
        if position.x < self.settings.row_end - 1e-6 {
            return Next::Transit(Point3::new(self.settings.row_end, position.y, position.z));
        }
        Next::Done
    }

    /// Moves the row's end (a fleet's drone whose part of the field grew or shrank): where the
    /// drone goes once every known waypoint is visited. A non-finite x is refused.
    pub fn set_row_end(&mut self, x: f64) -> Result<(), PlanError> {
        if !x.is_finite() {
            return Err(PlanError::Setting {
                setting: "row_end",
                message: format!("must be finite, got {x}"),
            });
        }
        self.settings.row_end = x;
        Ok(())
    }

    /// The current plan: ids in visiting order.
    pub fn plan(&self) -> &[u32] {
        &self.plan
    }

    /// Number of known flowers and how many are visited.
    pub fn counts(&self) -> (usize, usize) {
        (
            self.known.len(),
            self.known.iter().filter(|k| k.visited).count(),
        )
    }

    /// Work done so far.
    pub fn stats(&self) -> HorizonStats {
        self.stats
    }
}
