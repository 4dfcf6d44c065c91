//! The judge of a mission: it watches the autopilot's events and the world's truth, decides
//! each flower's outcome and builds the summary. Nothing it knows flows back to the autopilot.
//!
//! **A flower's outcome.** When the autopilot visits a candidate, the referee traces the visit
//! to what is really there: the true object (flower or clutter) nearest, horizontally, to the
//! point the autopilot aimed at (its hop target less the standoff), within the reach
//! tolerance. (A candidate's estimate moves as detections refine it, so the object that started
//! it need not be the one the vehicle flies to; the visit is judged by where it went.) Clutter,
//! or nothing within the tolerance, is a *false positive visited*; a flower already pollinated
//! is a *duplicate*; otherwise the flower is *pollinated* when the vehicle settled and its true
//! position stayed within the reach tolerance of the true flower's pose (flower + standoff) at
//! every tick of the dwell and at its end, and *missed* when not. A vehicle pushed off the pose
//! during the dwell (a gust, a knock) has not pollinated the flower, even if it is back at the
//! end. Without perception the candidates are the flowers themselves (same ids).
//!
//! A flower counts as *detected* when a candidate's first detection was it, or a visit was
//! traced to it.

use std::collections::BTreeMap;

use nalgebra::{Point3, Vector3};

use aps_autopilot::Event as Onboard;
use aps_autopilot::Perception;
use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_core::model::{POS, State};

use crate::detector::Source;
use crate::event::Event;
use crate::event::Takeover;
use crate::settings::MissionSettings;
use crate::summary::{
    ErrorStats, FlowerOutcome, FlowerRecord, MissionEnd, MissionSummary, TimeStats,
};
use crate::vehicle::Crash;
use crate::world::World;

/// The referee of one mission (see the module docs).
#[derive(Debug)]
pub struct Referee {
    /// The vehicle of the world it judges.
    vehicle: usize,
    map: FlowerMap,
    standoff: f64,
    reach_tolerance: f64,
    perception: Perception,
    /// The field: a vehicle more than 10 m outside it has left it.
    field: FieldBounds,
    /// The survey altitude: a vehicle 20 m above it has left the field.
    ceiling: f64,
    /// Mission time limit (s).
    max_time: f64,
    seed: u64,
    /// Record wall-clock times (else they are recorded as 0, for repeatable outputs).
    record_timings: bool,
    /// Candidates the autopilot confirmed (the whole map's without perception).
    candidates: usize,
    /// Candidate → what its first detection was.
    sources: BTreeMap<u32, Source>,
    /// Candidate → what its visit was traced to (`None`: nothing there); perception only.
    visits: BTreeMap<u32, Option<Source>>,
    /// What the candidates of the vehicle's earlier autopilots were (a fleet's earlier waves).
    detected_before: Vec<Source>,
    /// The target of the latest hop.
    last_target: Option<Point3<f64>>,
    judged: BTreeMap<u32, (FlowerOutcome, f64, f64)>,
    /// The candidate being dwelt at and the largest distance from its true pose so far.
    dwell: Option<(u32, f64)>,
    /// A dwell the world's failsafe cut off: the candidate, the largest distance so far and
    /// the true position when the autopilot was lost. A resumed autopilot that had finished
    /// that dwell reports the flower done again; it is judged on this, the flight the lost
    /// autopilot flew, not on where the failsafe held the vehicle meanwhile.
    cut_dwell: Option<(u32, f64, Point3<f64>)>,
    /// Candidates whose visit was judged: a second report of one is a repeat.
    judged_candidates: std::collections::BTreeSet<u32>,
    /// Candidates whose confirmation was told (perception).
    confirmed: std::collections::BTreeSet<u32>,
    /// Reports repeated by a resumed autopilot (taken once).
    repeats: usize,
    /// The take-off was reported: another report of it is a resumed autopilot's repeat.
    took_off: bool,
    /// Since the failsafe last took over, no hop has started: a report of a candidate already
    /// judged is a resumed autopilot's repeat. After a hop it is a second visit.
    resuming: bool,
    /// Flowers reported done after a settled dwell that the referee never watched.
    unwatched: usize,
    visit_order: Vec<u32>,
    false_pos: usize,
    dups: usize,
    hops: usize,
    recoveries: usize,
    takeovers: usize,
    /// The failsafe's takeover while it has the vehicle.
    failsafe: Option<Takeover>,
    /// Crediting holds ([`Self::credit_holds`]): the dwell time (s) and the flower being dwelt
    /// at (its index in the map) since when (s).
    holds: Option<(f64, Option<(usize, f64)>)>,
    late: u64,
    tracking: Vec<f64>,
    arrivals: Vec<f64>,
    planner_times: Vec<f64>,
    control_times: Vec<f64>,
}

impl Referee {
    /// The referee of a mission over the true flowers `map` in `field`, with the rules of
    /// `settings`: the autopilot's standoff and reach tolerance, whether it discovers the
    /// flowers (`perception`; without, candidate ids are flower ids), the survey altitude (the
    /// ceiling is 20 m above it), the time limit, the seed and whether wall times are recorded.
    pub fn new(map: &FlowerMap, settings: &MissionSettings, field: FieldBounds) -> Self {
        let a = &settings.autopilot;
        let perception = a.perception;
        let sources = if perception.is_on() {
            BTreeMap::new()
        } else {
            map.flowers()
                .iter()
                .map(|f| (f.id, Source::Flower(f.id)))
                .collect()
        };
        Self {
            vehicle: 0,
            map: map.clone(),
            standoff: a.standoff,
            reach_tolerance: a.reach_tolerance,
            perception,
            field,
            ceiling: a.survey_height(settings.onboard_camera(), &field),
            max_time: settings.max_time,
            seed: settings.seed,
            record_timings: settings.record_timings,
            candidates: if perception.is_on() { 0 } else { map.len() },
            sources,
            visits: BTreeMap::new(),
            detected_before: Vec::new(),
            last_target: None,
            judged: BTreeMap::new(),
            dwell: None,
            cut_dwell: None,
            judged_candidates: std::collections::BTreeSet::new(),
            confirmed: std::collections::BTreeSet::new(),
            repeats: 0,
            took_off: false,
            resuming: false,
            unwatched: 0,
            visit_order: Vec::new(),
            false_pos: 0,
            dups: 0,
            hops: 0,
            recoveries: 0,
            takeovers: 0,
            failsafe: None,
            holds: None,
            late: 0,
            tracking: Vec::new(),
            arrivals: Vec::new(),
            planner_times: Vec::new(),
            control_times: Vec::new(),
        }
    }

    /// The same referee judging vehicle `vehicle` of the world (vehicle 0 unless said; a fleet
    /// has a referee per vehicle).
    pub fn of_vehicle(mut self, vehicle: usize) -> Self {
        self.vehicle = vehicle;
        self
    }

    /// A new autopilot flies the vehicle from the ground (a fleet's next wave): its take-off
    /// report is a take-off, not a repeat. With perception its candidates are new ones,
    /// numbered from 0 again: what the referee knew of the last autopilot's candidates is
    /// kept only as the flowers they were (detected), and its candidates' reports start afresh.
    pub fn relaunched(&mut self) {
        self.took_off = false;
        if self.perception.is_on() {
            let seen = self
                .sources
                .values()
                .chain(self.visits.values().flatten())
                .copied();
            self.detected_before.extend(seen);
            self.sources.clear();
            self.visits.clear();
            self.judged_candidates.clear();
            self.confirmed.clear();
            self.dwell = None;
            self.cut_dwell = None;
        }
    }

    /// The vehicle of the world it judges.
    pub fn vehicle(&self) -> usize {
        self.vehicle
    }

    /// What candidate `candidate`'s visit is judged as.
    fn source_of(&self, candidate: u32) -> Option<Source> {
        if self.perception.is_on() {
            self.visits.get(&candidate).copied().flatten()
        } else {
            self.sources.get(&candidate).copied()
        }
    }

    /// Traces the visit of `candidate` to the true object nearest to the latest hop's aim.
    fn trace(&mut self, candidate: u32, world: &World) {
        if !self.perception.is_on() || self.visits.contains_key(&candidate) {
            return;
        }
        let Some(target) = self.last_target else {
            self.visits.insert(candidate, None);
            return;
        };
        let nearest = world
            .detector()
            .objects()
            .iter()
            .map(|(p, s)| ((p.x - target.x).hypot(p.y - target.y), *s))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let source = nearest
            .filter(|(d, _)| *d <= self.reach_tolerance)
            .map(|(_, s)| s);
        self.visits.insert(candidate, source);
    }

    fn true_pose(&self, candidate: u32) -> Option<Point3<f64>> {
        match self.source_of(candidate)? {
            Source::Flower(id) => self
                .map
                .get(id)
                .map(|f| f.position + Vector3::new(0.0, 0.0, self.standoff)),
            Source::Clutter(_) => None,
        }
    }

    /// Whether `e` repeats a report already taken: a take-off, a flower done (or a candidate
    /// confirmed) that a resumed autopilot reports again from its checkpoint (see
    /// `aps_autopilot::checkpoint`), before it starts its first hop. A repeat is counted and
    /// otherwise ignored; a flower reported done again after a hop was flown to again, and is
    /// a duplicate visit.
    pub fn is_repeat(&self, e: &Onboard) -> bool {
        match *e {
            Onboard::TakeOff => self.took_off,
            Onboard::FlowerDone { candidate, .. } => {
                self.resuming && self.judged_candidates.contains(&candidate)
            }
            Onboard::Detected { candidate, .. } => {
                self.perception.is_on() && self.confirmed.contains(&candidate)
            }
            _ => false,
        }
    }

    /// Observes one autopilot event at `time` against the world's truth; returns the judged
    /// mission event to publish, if the event calls for one.
    pub fn observe(&mut self, time: f64, e: &Onboard, world: &World) -> Option<Event> {
        if self.is_repeat(e) {
            self.repeats += 1;
            let candidate = match *e {
                Onboard::FlowerDone { candidate, .. } | Onboard::Detected { candidate, .. } => {
                    Some(candidate)
                }
                _ => None,
            };
            return Some(Event::Repeated { candidate });
        }
        let p = world.position(self.vehicle);
        match *e {
            Onboard::TakeOff => {
                self.took_off = true;
                Some(Event::TakeOff)
            }
            Onboard::Survey { x } => Some(Event::Survey { x }),
            Onboard::Detected {
                candidate,
                first_detection,
            } => {
                if let Some(s) = first_detection.and_then(|d| world.source(d)) {
                    self.sources.insert(candidate, s);
                }
                self.confirmed.insert(candidate);
                self.candidates += 1;
                Some(Event::Detected { candidate })
            }
            Onboard::PlanChanged { seconds } => {
                let seconds = self.timed(seconds);
                self.planner_times.push(seconds);
                None
            }
            Onboard::HopStarted { target, .. } => {
                self.resuming = false;
                self.hops += 1;
                self.last_target = Some(target);
                None
            }
            Onboard::Arrived { target, .. } => {
                self.arrivals.push((p - target).norm());
                None
            }
            Onboard::Pollinating { candidate } => {
                self.trace(candidate, world);
                self.dwell = Some((candidate, 0.0));
                self.cut_dwell = None;
                None
            }
            Onboard::FlowerDone { candidate, settled } => {
                self.trace(candidate, world);
                Some(self.judge(time, candidate, settled, p))
            }
            Onboard::Recovery { reason, .. } => {
                self.recoveries += 1;
                Some(Event::Recovery { reason })
            }
            Onboard::BatteryLow { soc } => Some(Event::BatteryLow { soc }),
            Onboard::Waiting { zone } => Some(Event::Waiting { zone }),
            Onboard::Looking { .. }
            | Onboard::NotThere { .. }
            | Onboard::Swapping
            | Onboard::Resumed
            | Onboard::Progress { .. }
            | Onboard::Paused
            | Onboard::ReturningHome
            | Onboard::Landing
            | Onboard::MissionDone => None,
        }
    }

    /// Judges an agent that is not an autopilot and reports no visits (the Gymnasium core,
    /// [`crate::env`]): from now on the referee reports its dwells itself, on the truth
    /// ([`Self::credit_hold`]), with the flowers' ids as candidates. A dwell starts when the
    /// vehicle is slow (under 0.3 m/s) within the reach tolerance of a flower's pose not yet
    /// pollinated, and is judged as an autopilot's visit: pollinated after `dwell` seconds
    /// within the tolerance, missed when it leaves before.
    pub fn credit_holds(&mut self, dwell: f64) {
        self.perception = Perception::Off;
        self.sources = self
            .map
            .flowers()
            .iter()
            .map(|f| (f.id, Source::Flower(f.id)))
            .collect();
        self.candidates = self.map.len();
        self.holds = Some((dwell, None));
    }

    /// After a world step, when crediting holds ([`Self::credit_holds`]): the dwell reports of
    /// the vehicle's true state now, judged (at most an end of a dwell and the start of the
    /// next). Nothing otherwise.
    pub fn credit_hold(&mut self, world: &World) -> [Option<Event>; 2] {
        let Some((dwell, mut current)) = self.holds else {
            return [None, None];
        };
        let x = world.truth(self.vehicle);
        let (t, p) = (world.time(), world.position(self.vehicle));
        let lift = Vector3::new(0.0, 0.0, self.standoff);
        let pose = move |f: &aps_core::flowers::Flower| f.position + lift;
        let mut out = [None, None];
        if let Some((i, since)) = current {
            let f = self.map.flowers()[i];
            let far = (p - pose(&f)).norm() > self.reach_tolerance;
            if far || t - since >= dwell {
                let done = Onboard::FlowerDone {
                    candidate: f.id,
                    settled: !far,
                };
                out[0] = self.observe(t, &done, world);
                current = None;
            }
        }
        let slow = Vector3::new(x[6], x[7], x[8]).norm() < 0.3;
        if current.is_none() && slow {
            let open = self
                .map
                .flowers()
                .iter()
                .enumerate()
                .filter(|(_, f)| {
                    !self
                        .judged
                        .get(&f.id)
                        .is_some_and(|j| j.0 == FlowerOutcome::Pollinated)
                })
                .map(|(i, f)| (i, f.id, (p - pose(f)).norm()))
                .filter(|&(_, _, d)| d <= self.reach_tolerance)
                .min_by(|a, b| a.2.total_cmp(&b.2));
            if let Some((i, id, _)) = open {
                out[1] = self.observe(t, &Onboard::Pollinating { candidate: id }, world);
                current = Some((i, t));
            }
        }
        self.holds = Some((dwell, current));
        out
    }

    /// Records a motor command that missed its tick (real time).
    pub fn late_command(&mut self) {
        self.late += 1;
    }

    /// Records that the world's failsafe took the vehicle over: a dwell in progress is cut off
    /// where the vehicle truly is now (`world`).
    /// Until an autopilot takes the vehicle back ([`Self::failsafe_released`]) a landing is
    /// the failsafe's (see [`Self::landing`]).
    pub fn failsafe_took_over(&mut self, world: &World, took: &Takeover) {
        self.takeovers += 1;
        self.resuming = true;
        self.failsafe = Some(took.clone());
        if let Some((candidate, worst)) = self.dwell.take() {
            self.cut_dwell = Some((candidate, worst, world.position(self.vehicle)));
        }
    }

    /// An autopilot took the vehicle back from the failsafe.
    pub fn failsafe_released(&mut self) {
        self.failsafe = None;
    }

    /// The autopilot that took the vehicle back from the failsafe speaks from here on: events
    /// of a lost autopilot's unanswered tick judged just before (their hop start included) do
    /// not end the resumed one's repeats of its checkpointed reports.
    pub fn autopilot_back(&mut self) {
        self.resuming = true;
    }

    /// Watches the true state once per tick: the deviation from the controller's `reference`,
    /// and the distance from the pose of the flower being dwelt at.
    pub fn watch(&mut self, truth: &State, reference: &State) {
        self.tracking
            .push((reference.fixed_rows::<3>(POS) - truth.fixed_rows::<3>(POS)).norm());
        if let Some((candidate, worst)) = self.dwell
            && let Some(pose) = self.true_pose(candidate)
        {
            let d = (Point3::new(truth[0], truth[1], truth[2]) - pose).norm();
            self.dwell = Some((candidate, worst.max(d)));
        }
    }

    /// A wall time as recorded: 0 when timings are off (repeatable outputs).
    pub fn timed(&self, seconds: f64) -> f64 {
        if self.record_timings { seconds } else { 0.0 }
    }

    /// Records the wall time of a control step that re-solved the MPC (s; as [`Self::timed`]).
    pub fn control_solve(&mut self, seconds: f64) {
        let seconds = self.timed(seconds);
        self.control_times.push(seconds);
    }

    /// The survey altitude (m): a vehicle 20 m above it has left the field.
    pub fn ceiling(&self) -> f64 {
        self.ceiling
    }

    /// The field judged in.
    pub fn field(&self) -> &FieldBounds {
        &self.field
    }

    /// The true flowers.
    pub fn flowers(&self) -> &FlowerMap {
        &self.map
    }

    fn judge(&mut self, time: f64, candidate: u32, settled: bool, p: Point3<f64>) -> Event {
        // The largest distance from the pose during the dwell, if it was this candidate's; a
        // dwell the failsafe cut off is judged where it was cut off.
        let (dwell, p) = match (self.dwell.take(), self.cut_dwell) {
            (Some((c, worst)), _) if c == candidate => (Some(worst), p),
            (None, Some((c, worst, at))) if c == candidate => {
                self.cut_dwell = None;
                (Some(worst), at)
            }
            _ => (None, p),
        };
        let again = !self.judged_candidates.insert(candidate);
        self.visit_order.push(candidate);
        if again {
            // The same candidate flown to a second time (not a repeated report).
            self.dups += 1;
            let flower = match self.source_of(candidate) {
                Some(Source::Flower(fid)) => Some(fid),
                _ => None,
            };
            return Event::Duplicate { flower, candidate };
        }
        match self.source_of(candidate) {
            Some(Source::Clutter(_)) => {
                self.false_pos += 1;
                Event::FalsePositive { candidate }
            }
            Some(Source::Flower(fid)) => {
                // (A flower source comes from the map, so it has a pose; should it not, the
                // visit cannot be judged and is missed, never pollinated.)
                let Some(true_pose) = self.true_pose(candidate) else {
                    return Event::Missed {
                        flower: Some(fid),
                        candidate,
                        error: f64::NAN,
                    };
                };
                let error = (p - true_pose).norm();
                let already = self
                    .judged
                    .get(&fid)
                    .is_some_and(|j| j.0 == FlowerOutcome::Pollinated);
                // A settled visit whose dwell was never watched (no `Pollinating` before it)
                // cannot be judged pollinated: it is missed and counted.
                let watched = dwell.is_some() || !settled;
                if settled && !watched {
                    self.unwatched += 1;
                }
                let error = error.max(dwell.unwrap_or(0.0));
                if already {
                    self.dups += 1;
                    Event::Duplicate {
                        flower: Some(fid),
                        candidate,
                    }
                } else if settled && watched && error <= self.reach_tolerance {
                    self.judged
                        .insert(fid, (FlowerOutcome::Pollinated, error, time));
                    Event::Pollinated {
                        flower: fid,
                        candidate,
                        error,
                    }
                } else {
                    self.judged
                        .insert(fid, (FlowerOutcome::Missed, error, time));
                    Event::Missed {
                        flower: Some(fid),
                        candidate,
                        error,
                    }
                }
            }
            // Nothing there (perception: a phantom of noise), or a candidate the referee was
            // never told of (whole map: cannot happen).
            None if self.perception.is_on() => {
                self.false_pos += 1;
                Event::FalsePositive { candidate }
            }
            None => Event::Missed {
                flower: None,
                candidate,
                error: f64::NAN,
            },
        }
    }

    /// Whether the flight must end now: a crash, leaving the field (by more than 10 m, or 20 m
    /// above the survey altitude), a stop request, the time limit.
    pub fn check(&self, world: &World, stop: bool) -> Option<MissionEnd> {
        let (field, ceiling, max_time) = (&self.field, self.ceiling, self.max_time);
        if let Some(c) = world.crash(self.vehicle) {
            let why = match c {
                Crash::GroundImpact(v) => format!("hit the ground at {v:.2} m/s"),
                Crash::Tilt(a) => format!("tilted {:.0}° (beyond the limit)", a.to_degrees()),
                Crash::NonFinite => "the simulated state became non-finite".into(),
            };
            return Some(MissionEnd::Crashed(why));
        }
        let p = world.position(self.vehicle);
        let margin = 10.0;
        if p.x < field.x_min - margin
            || p.x > field.x_max + margin
            || p.y < field.y_min - margin
            || p.y > field.y_max + margin
            || p.z > ceiling + 20.0
        {
            return Some(MissionEnd::Crashed(format!(
                "left the field (at {:.1}, {:.1}, {:.1})",
                p.x, p.y, p.z
            )));
        }
        if stop {
            return Some(MissionEnd::Interrupted);
        }
        if world.time() > max_time {
            return Some(MissionEnd::TimeLimit);
        }
        None
    }

    /// How a flight whose motors went off ends, once the vehicle came to rest: completed,
    /// landed by the failsafe (when it had the vehicle), or crashed on landing.
    pub fn landing(&self, world: &World) -> MissionEnd {
        match (world.crash(self.vehicle), &self.failsafe) {
            (Some(c), _) => MissionEnd::Crashed(format!("on landing: {c:?}")),
            (None, Some(f)) => MissionEnd::Failsafe(format!(
                "{}; held ({:.1}, {:.1}, {:.1}) for {:.0} s, then landed at t = {:.1} s",
                f.reason,
                f.hold.x,
                f.hold.y,
                f.hold.z,
                f.hold_time,
                world.time()
            )),
            (None, None) => MissionEnd::Completed,
        }
    }

    /// The summary of the mission that ended with `end`; `wall` is its wall time (s).
    pub fn summary(&self, end: MissionEnd, world: &World, wall: f64) -> MissionSummary {
        let (seed, candidates) = (self.seed, self.candidates);
        let detected: std::collections::BTreeSet<u32> = self
            .sources
            .values()
            .chain(self.visits.values().flatten())
            .chain(&self.detected_before)
            .filter_map(|s| match s {
                Source::Flower(id) => Some(*id),
                Source::Clutter(_) => None,
            })
            .collect();
        let flowers: Vec<FlowerRecord> = self
            .map
            .flowers()
            .iter()
            .map(|fl| {
                let (outcome, error, time) = match self.judged.get(&fl.id) {
                    Some(&(o, e, t)) => (o, Some(e), Some(t)),
                    None if detected.contains(&fl.id) => (FlowerOutcome::NotVisited, None, None),
                    None => (FlowerOutcome::Undetected, None, None),
                };
                FlowerRecord {
                    id: fl.id,
                    position: [fl.position.x, fl.position.y, fl.position.z],
                    outcome,
                    error,
                    time,
                }
            })
            .collect();
        let count = |o: FlowerOutcome| flowers.iter().filter(|r| r.outcome == o).count();
        let mission_time = world.time();
        let (e_sq, e_imp) = world.energy(self.vehicle);
        MissionSummary {
            end,
            seed,
            perception: self.perception,
            camera_images: world
                .takes_images()
                .then(|| world.images_taken(self.vehicle)),
            flowers_in_field: self.map.len(),
            clutter_in_field: world.detector().clutter(),
            detected: detected.len(),
            candidates,
            pollinated: count(FlowerOutcome::Pollinated),
            missed: count(FlowerOutcome::Missed),
            false_positives_visited: self.false_pos,
            duplicates_visited: self.dups,
            flowers,
            visit_order: self.visit_order.clone(),
            path_length: world.path_length(self.vehicle),
            mission_time,
            energy_thrust_squared: e_sq,
            energy_thrust_impulse: e_imp,
            energy_wh: world.electric_energy(self.vehicle).0 / 3600.0,
            battery_swaps: world.electric_energy(self.vehicle).1,
            tracking_error: ErrorStats::of(&self.tracking),
            arrival_error: ErrorStats::of(&self.arrivals),
            planner_seconds: TimeStats::of(&self.planner_times),
            control_seconds: TimeStats::of(&self.control_times),
            hops: self.hops,
            recoveries: self.recoveries,
            failsafe_takeovers: self.takeovers,
            repeated_reports: self.repeats,
            unwatched_dwells: self.unwatched,
            log_records_lost: 0,
            late_commands: self.late,
            physics_steps: world.physics_steps(),
            wall_seconds: wall,
            real_time_factor: if wall > 0.0 { mission_time / wall } else { 0.0 },
        }
    }
}
