//! What a mission's referee reports: each flower's outcome, how the mission ended, and the
//! summary with its figures ([`MissionSummary`]).

use serde::{Deserialize, Serialize};

/// What happened to a true flower.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlowerOutcome {
    /// Reached and pollinated.
    Pollinated,
    /// Visited but not reached within tolerance.
    Missed,
    /// Never detected (perception mode).
    Undetected,
    /// Known but not visited (the mission ended early).
    NotVisited,
}

/// How a mission ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "reason")]
pub enum MissionEnd {
    /// The row is done and the vehicle landed at the end point.
    Completed,
    /// The vehicle crashed (why).
    Crashed(String),
    /// The simulated-time limit was reached.
    TimeLimit,
    /// Stopped on request (Ctrl-C).
    Interrupted,
    /// The autopilot was lost (its process died or stopped answering): the world's own hover
    /// stabiliser held the vehicle, then landed it (what happened).
    Failsafe(String),
}

/// Median, 99th percentile, largest and total of a set of times (s).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TimeStats {
    /// Number of samples.
    pub count: usize,
    /// Median (s).
    pub p50: f64,
    /// 99th percentile (s).
    pub p99: f64,
    /// Largest (s).
    pub max: f64,
    /// Sum (s).
    pub total: f64,
}

impl TimeStats {
    /// The statistics of `samples` (nearest-rank percentiles).
    pub fn of(samples: &[f64]) -> Self {
        if samples.is_empty() {
            return Self::default();
        }
        let mut v = samples.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Self {
            count: v.len(),
            p50: rank(0.5),
            p99: rank(0.99),
            max: v[v.len() - 1],
            total: v.iter().sum(),
        }
    }
}

/// Mean, RMS and largest of a set of distances (m).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Mean (m).
    pub mean: f64,
    /// Root mean square (m).
    pub rms: f64,
    /// 99th percentile (m).
    pub p99: f64,
    /// Largest (m).
    pub max: f64,
}

impl ErrorStats {
    /// The statistics of `samples`.
    pub fn of(samples: &[f64]) -> Self {
        if samples.is_empty() {
            return Self::default();
        }
        let n = samples.len() as f64;
        let t = TimeStats::of(samples);
        Self {
            mean: samples.iter().sum::<f64>() / n,
            rms: (samples.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
            p99: t.p99,
            max: t.max,
        }
    }
}

/// One true flower in the summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlowerRecord {
    /// Its id in the field.
    pub id: u32,
    /// Its true position (m).
    pub position: [f64; 3],
    /// What happened to it.
    pub outcome: FlowerOutcome,
    /// Largest distance of the vehicle from its pose during the dwell and when judged (m).
    pub error: Option<f64>,
    /// Mission time when it was judged (s).
    pub time: Option<f64>,
}

/// The mission's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissionSummary {
    /// How it ended.
    pub end: MissionEnd,
    /// The mission seed.
    pub seed: u64,
    /// How flowers were discovered in flight: `false` (not: the whole map known), `true` (the
    /// statistical camera's detections) or `"images"` (the onboard detector on camera frames).
    pub perception: aps_autopilot::Perception,
    /// Camera frames drawn and handed to the onboard detector (`"images"` only; left out of
    /// the file otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_images: Option<u64>,
    /// True flowers in the field.
    pub flowers_in_field: usize,
    /// Clutter objects in the field.
    pub clutter_in_field: usize,
    /// True flowers with a confirmed candidate.
    pub detected: usize,
    /// Confirmed candidates.
    pub candidates: usize,
    /// Flowers pollinated.
    pub pollinated: usize,
    /// Flowers visited but missed.
    pub missed: usize,
    /// False positives visited (found empty).
    pub false_positives_visited: usize,
    /// Duplicate candidates of a flower already pollinated.
    pub duplicates_visited: usize,
    /// Every true flower.
    pub flowers: Vec<FlowerRecord>,
    /// The order in which candidates were visited (candidate ids).
    pub visit_order: Vec<u32>,
    /// Distance flown (m).
    pub path_length: f64,
    /// Simulated time (s).
    pub mission_time: f64,
    /// ∫ u1² dt of the thrust produced (N²·s), the paper's objective.
    pub energy_thrust_squared: f64,
    /// ∫ ΣFᵢ dt (N·s), proportional to rotor work at constant induced velocity.
    pub energy_thrust_impulse: f64,
    /// Electrical energy the motors drew (Wh; `aps_core::vehicle::power`, momentum theory),
    /// over every battery.
    pub energy_wh: f64,
    /// Batteries swapped in (with a battery capacity set).
    pub battery_swaps: u32,
    /// Deviation of the vehicle from the controller's reference, sampled at the control rate.
    pub tracking_error: ErrorStats,
    /// Distance from the target at each settled arrival.
    pub arrival_error: ErrorStats,
    /// Planner solve times.
    pub planner_seconds: TimeStats,
    /// Flight-control (QFCP) solve times.
    pub control_seconds: TimeStats,
    /// Hops flown.
    pub hops: usize,
    /// Failing hops the autopilot stopped, hovered out and flew again slower (or gave up).
    pub recoveries: usize,
    /// Times the world's failsafe took the vehicle over from a lost autopilot (runtime only;
    /// a mission that completed after one was resumed by a restarted autopilot).
    pub failsafe_takeovers: usize,
    /// Reports a resumed autopilot repeated from its checkpoint and the referee took once
    /// (runtime only; see [`crate::event::Event::Repeated`]).
    #[serde(default)]
    pub repeated_reports: usize,
    /// Flowers reported done after a settled dwell the referee never saw start (no
    /// `Pollinating` report): judged missed. Always 0 with APS's own autopilot.
    #[serde(default)]
    pub unwatched_dwells: usize,
    /// Records of the log that no recorder took (runtime with a recorder node: none alive and
    /// none came back in time, or a failed stream); a mission with a loss exits with status 5.
    #[serde(default)]
    pub log_records_lost: u64,
    /// Motor commands that missed their tick in real time (the previous one was held for it);
    /// always 0 in lock step.
    pub late_commands: u64,
    /// Physics steps taken.
    pub physics_steps: u64,
    /// Wall time of the mission (s), 0 when timings are not recorded.
    pub wall_seconds: f64,
    /// Simulated seconds per wall second (0 when timings are not recorded).
    pub real_time_factor: f64,
}

/// What the fleet's referee measured of the shared airspace ([`FleetSummary::of`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FleetFigures {
    /// Meetings of two airframes' hulls.
    pub collisions: u64,
    /// The separation rule: the least distance between two vehicles' centres (m).
    pub separation: f64,
    /// Approaches closer than the rule.
    pub separation_violations: u64,
    /// The closest two vehicles came (m; infinite for one vehicle).
    pub closest: f64,
}

/// A fleet mission's figures: each vehicle's part and the fleet's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetSummary {
    /// How it ended: completed when every vehicle's part did, else the first vehicle's end
    /// that did not complete.
    pub end: MissionEnd,
    /// Each vehicle's part, as its referee judged it (its own flowers, hops, energy, times;
    /// a flower another vehicle did is "not visited" in it).
    pub drones: Vec<MissionSummary>,
    /// When each vehicle's part was over (s): its landing judged, or the mission's end.
    pub drone_times: Vec<f64>,
    /// The longest of them (s).
    pub makespan: f64,
    /// True flowers in the field.
    pub flowers_in_field: usize,
    /// Distinct flowers pollinated, by any vehicle.
    pub pollinated: usize,
    /// Visits of a flower already pollinated: each vehicle's own duplicates, plus a flower
    /// pollinated by more than one vehicle once for every vehicle after the first.
    pub duplicates: usize,
    /// Meetings of two airframes.
    pub collisions: u64,
    /// The separation rule (m).
    pub separation: f64,
    /// Approaches closer than the separation rule.
    pub separation_violations: u64,
    /// The closest two vehicles came (m; absent for one vehicle).
    pub closest_approach: Option<f64>,
}

impl FleetSummary {
    /// The fleet's summary from each vehicle's (`drones`), when each was over (`finished`,
    /// s) and the airspace's figures.
    pub fn of(
        end: MissionEnd,
        drones: Vec<MissionSummary>,
        finished: &[f64],
        figures: FleetFigures,
    ) -> Self {
        let mut by: std::collections::BTreeMap<u32, usize> = std::collections::BTreeMap::new();
        for d in &drones {
            for f in &d.flowers {
                if f.outcome == FlowerOutcome::Pollinated {
                    *by.entry(f.id).or_default() += 1;
                }
            }
        }
        let across: usize = by.values().map(|k| k - 1).sum();
        Self {
            end,
            flowers_in_field: drones.first().map_or(0, |d| d.flowers_in_field),
            pollinated: by.len(),
            duplicates: across + drones.iter().map(|d| d.duplicates_visited).sum::<usize>(),
            makespan: finished.iter().copied().fold(0.0, f64::max),
            drone_times: finished.to_vec(),
            drones,
            collisions: figures.collisions,
            separation: figures.separation,
            separation_violations: figures.separation_violations,
            closest_approach: figures.closest.is_finite().then_some(figures.closest),
        }
    }
}
