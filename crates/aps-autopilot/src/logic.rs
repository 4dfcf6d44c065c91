//! The mission logic (see the crate docs): what the planner decides next, the hops and what
//! follows them (settle, dwell, survey, land), the camera's frames into the map, the operator's
//! commands, and the recovery of a failing hop.

use super::*;

/// Detections of a candidate the camera must have predicted over its flower's approach before
/// the candidate, still never seen precisely, is taken for one that is not there (perception;
/// `Autopilot::at_flower`).
pub const NOT_THERE_PREDICTED: f64 = 3.0;

/// How many times a flower's pose is flown to again because its candidate's estimate moved
/// during the approach (perception; `Autopilot::at_flower`).
pub const MAX_RETARGETS: u32 = 2;

/// A flower farther than this (m, horizontally) from a vehicle on the ground is flown to after
/// a vertical lift-off (`Autopilot::lift_off_for`).
pub const LIFT_OFF_REACH: f64 = 1.0;

/// A vehicle less than this (m) above the take-off point is on the ground.
const LIFT_OFF_BELOW: f64 = 0.15;

/// How many places an autopilot keeps out of ([`Autopilot::keep_out`]).
pub const MAX_KEEP_OUT: usize = 16;

impl Autopilot {
    /// Another drone of the fleet pollinated a flower at `at` (its broadcast; perception): a
    /// candidate of this drone's within `revisit_radius` of it, now or later, is that flower and
    /// is marked visited instead of flown to (checked when it is next decided and again at its
    /// pose, where its estimate is precise). At most `max_candidates` points are kept; one more
    /// is refused. A non-finite point is refused.
    pub fn peer_visited(&mut self, at: Point3<f64>) -> Result<(), AutopilotError> {
        if !at.iter().all(|v| v.is_finite()) {
            return Err(AutopilotError::Input(format!(
                "a peer's pollinated point is not finite: {at:?}"
            )));
        }
        if self.peer_visits.len() >= self.peer_visits.capacity() {
            return Err(AutopilotError::Input(format!(
                "more than max_candidates = {} points pollinated by other drones: raise max_candidates",
                self.peer_visits.capacity()
            )));
        }
        self.peer_visits.push(at);
        Ok(())
    }

    /// A place no hop may aim near: a candidate whose estimate lies within `radius` (m,
    /// horizontally) of `at` is left, never flown to (a fleet's lost vehicle, landed there by
    /// the world's failsafe; the others know where from its last broadcast estimate). At most
    /// [`MAX_KEEP_OUT`] places; a non-finite point or a radius that is not a distance ≥ 0 is
    /// refused.
    pub fn keep_out(&mut self, at: Point3<f64>, radius: f64) -> Result<(), AutopilotError> {
        if !(at.iter().all(|v| v.is_finite()) && radius.is_finite() && radius >= 0.0) {
            return Err(AutopilotError::Input(format!(
                "a place to keep out of must be a finite point and a distance ≥ 0 m, got {at:?} and {radius}"
            )));
        }
        if self.keep_out.len() >= MAX_KEEP_OUT {
            return Err(AutopilotError::Input(format!(
                "more than {MAX_KEEP_OUT} places to keep out of"
            )));
        }
        self.keep_out.push((at, radius));
        Ok(())
    }

    /// The places kept out of ([`Self::keep_out`]).
    pub fn kept_out(&self) -> &[(Point3<f64>, f64)] {
        &self.keep_out
    }

    /// Whether candidate `id`'s estimate lies in a place kept out of.
    pub(super) fn is_kept_out(&self, id: u32) -> bool {
        let Some(c) = self.map.get(id) else {
            return false;
        };
        self.keep_out
            .iter()
            .any(|(p, r)| (p.x - c.position.x).hypot(p.y - c.position.y) <= *r)
    }

    /// The points other drones said they pollinated ([`Self::peer_visited`]).
    pub fn peer_visits(&self) -> &[Point3<f64>] {
        &self.peer_visits
    }

    pub(super) fn believed_position(&self) -> Point3<f64> {
        Point3::new(self.seen[0], self.seen[1], self.seen[2])
    }

    /// A camera frame: merge, hand the confirmed candidates to the planner, move the frontier.
    pub(super) fn camera_frame(&mut self, frame: &CameraFrame<'_>) -> Result<(), AutopilotError> {
        self.confirmed.clear();
        match (&frame.image, &mut self.vision) {
            (None, _) => self.map.merge(frame, &mut self.confirmed),
            (Some(image), Some(v)) => {
                // The onboard detector finds the flowers; the map merges them as detections.
                let height = frame.camera.z - DEFAULT_FLOWER_HEIGHT;
                v.found.clear();
                v.detections.clear();
                if height > self.camera.min_range {
                    let bad = |e| AutopilotError::Input(format!("camera image: {e}"));
                    let view = aps_vision::RgbView::new(image.side, image.side, image.pixels)
                        .map_err(bad)?;
                    v.detector
                        .detect(&view, height, self.camera.fov, &mut v.found)
                        .map_err(bad)?;
                }
                for f in &v.found {
                    v.detections.push(aps_core::camera::Detection {
                        id: v.next_id,
                        offset: Vector3::new(f.east, f.north, -height),
                    });
                    v.next_id += 1;
                }
                let found = CameraFrame::of_detections(frame.camera, &v.detections);
                self.map.merge(&found, &mut self.confirmed);
            }
            (Some(_), None) => {
                return Err(AutopilotError::Input(format!(
                    "a camera image reached an autopilot with perception = \"{}\": set perception = \"images\" to detect flowers in images",
                    self.s.perception.name()
                )));
            }
        }
        if let Some(claim) = &self.area.claim {
            // A fleet's drone plans the flowers of its own part of the field only.
            self.confirmed
                .retain(|f| claim.contains(f.position.x, f.position.y));
        }
        if !self.confirmed.is_empty() {
            // The planner takes them at its next decision.
            self.planner.add(&self.confirmed)?;
            for f in &self.confirmed {
                let first_detection = self.map.get(f.id).and_then(|c| c.first_detection);
                self.events.push(Event::Detected {
                    candidate: f.id,
                    first_detection,
                });
            }
        }
        self.retracted.clear();
        self.map.take_retracted(&mut self.retracted);
        if !self.retracted.is_empty() {
            self.revision += 1;
            // Seen no more where it should be, or one flower with a better candidate: off the
            // plan. A visited one stays visited and makes the candidate it was absorbed into
            // visited too (the same flower).
            let visited: Vec<u32> = self.planner.visited().collect();
            let mut remove = Vec::new();
            for &(id, into) in &self.retracted {
                if visited.contains(&id) {
                    if let Some(into) = into {
                        self.planner.mark_visited(into);
                    }
                } else {
                    remove.push(id);
                }
            }
            self.planner.remove(&remove);
        }
        // The frontier moves when the footprint spans the field's width without a gap behind.
        let cam = frame.camera;
        let half = self.camera.half_footprint(cam.z - DEFAULT_FLOWER_HEIGHT);
        let f = &self.area.field;
        if half >= (cam.y - f.y_min).max(f.y_max - cam.y) && cam.x - half <= self.frontier + 1e-9 {
            self.frontier = self.frontier.max(cam.x + half);
        }
        Ok(())
    }

    pub(super) fn obey(&mut self, c: Command) -> Result<(), AutopilotError> {
        match c {
            Command::Start => {
                if self.phase == Phase::Idle {
                    self.events.push(Event::TakeOff);
                }
                self.phase = Phase::Decide;
            }
            Command::Pause => {
                self.events.push(Event::Paused);
                self.start_hop(self.believed_position(), Then::Hover)?;
            }
            Command::ReturnHome => {
                self.events.push(Event::ReturningHome);
                let s = self.area.start;
                let approach = Point3::new(s.x, s.y, s.z + self.s.cruise_altitude);
                let touchdown = Point3::new(s.x, s.y, s.z + 0.06);
                self.travel(approach, Purpose::Approach { touchdown })?;
            }
            Command::Land => {
                self.events.push(Event::Landing);
                let p = self.believed_position();
                let z = self.area.start.z.min(self.area.end.z);
                self.start_hop(Point3::new(p.x, p.y, z + 0.06), Then::Touchdown)?;
            }
        }
        Ok(())
    }

    /// Asks the planner what is next and starts it.
    pub(super) fn decide(&mut self, clock: &dyn Clock) -> Result<(), AutopilotError> {
        if self.return_to_swap()? {
            return Ok(());
        }
        let c0 = clock.now();
        let (next, replanned) = self
            .planner
            .decide(self.believed_position(), self.time, clock)?;
        if replanned {
            let seconds = (clock.now() - c0).as_secs_f64();
            self.plan_positions.clear();
            for id in self.planner.plan() {
                if let Some(c) = self.map.get(*id) {
                    self.plan_positions.push(c.position);
                }
            }
            self.events.push(Event::PlanChanged { seconds });
        }
        let (known, handled) = self.planner.counts();
        self.events.push(Event::Progress {
            handled,
            known,
            frontier: self.frontier,
        });
        let field = self.area.field;
        let survey_due = self.s.perception.is_on() && self.frontier < field.x_max - 1e-6;
        match next {
            Next::Waypoint { id, .. } => {
                if self.map.get(id).is_none()
                    || self.already_visited_there(id)
                    || self.is_kept_out(id)
                {
                    self.planner.mark_visited(id);
                    return Ok(());
                }
                if let Some(up) = self.lift_off_for(id) {
                    return self.start_hop(up, Then::Lift { candidate: id });
                }
                self.fly_to_flower(id, 0)?;
            }
            Next::Transit(_) | Next::Done if survey_due => {
                let half = self
                    .camera
                    .half_footprint(self.survey_height - DEFAULT_FLOWER_HEIGHT);
                let x = (self.frontier + half - 1.0)
                    .min(field.x_max - 0.5 * half)
                    .max(field.x_min);
                let x = x.max(self.frontier - half + 0.5);
                self.events.push(Event::Survey { x });
                let y_mid = 0.5 * (field.y_min + field.y_max);
                let purpose = Purpose::Survey {
                    x,
                    half,
                    before: self.frontier,
                };
                self.travel(Point3::new(x, y_mid, self.survey_height), purpose)?;
            }
            Next::Transit(p) => {
                let target = Point3::new(p.x, p.y, self.s.cruise_altitude.max(p.z));
                self.travel(target, Purpose::Transit)?;
            }
            Next::Done => {
                let e = self.area.end;
                let approach = Point3::new(e.x, e.y, e.z + self.s.cruise_altitude);
                let touchdown = Point3::new(e.x, e.y, e.z + 0.06);
                self.travel(approach, Purpose::Approach { touchdown })?;
            }
        }
        Ok(())
    }

    /// On the ground with candidate `id` farther than [`LIFT_OFF_REACH`] away: the point straight
    /// above to lift off to first (the pose's height, at least 0.5 m above the take-off point).
    /// A hop that set off sideways from the ground would tilt the airframe about its contact
    /// with the ground, and can tip it over (a fleet's drone taking off from its pad for a
    /// far part of the field did).
    fn lift_off_for(&self, id: u32) -> Option<Point3<f64>> {
        let c = self.map.get(id)?.position;
        self.lift_off_to(c, |ground| (c.z + self.s.standoff).max(ground + 0.5))
    }

    /// On the ground with `to` farther than [`LIFT_OFF_REACH`] away horizontally: the point
    /// straight above at the height `z` gives for the ground's height (see
    /// [`Self::lift_off_for`]).
    fn lift_off_to(&self, to: Point3<f64>, z: impl FnOnce(f64) -> f64) -> Option<Point3<f64>> {
        let p = self.believed_position();
        let ground = self.area.start.z.min(self.area.end.z);
        let far = (to.x - p.x).hypot(to.y - p.y) > LIFT_OFF_REACH;
        (p.z < ground + LIFT_OFF_BELOW && far).then(|| Point3::new(p.x, p.y, z(ground)))
    }

    /// Whether candidate `id` lies within `revisit_radius` of a candidate already visited
    /// (both at their latest estimates) or of a point another drone pollinated
    /// ([`Autopilot::peer_visited`]): then it is most likely the flower pollinated there, seen
    /// again, and is not flown to. Perception only.
    pub(super) fn already_visited_there(&self, id: u32) -> bool {
        let r = self.s.revisit_radius;
        if !self.s.perception.is_on() || r <= 0.0 {
            return false;
        }
        let Some(c) = self.map.get(id) else {
            return false;
        };
        let near = |p: &Point3<f64>| (p.x - c.position.x).hypot(p.y - c.position.y) <= r;
        self.peer_visits.iter().any(near)
            || self
                .planner
                .visited()
                .any(|v| v != id && self.map.get(v).is_some_and(|o| near(&o.position)))
    }

    /// A hop to the pose of candidate `id` at its latest estimate.
    pub(super) fn fly_to_flower(
        &mut self,
        candidate: u32,
        attempt: u32,
    ) -> Result<(), AutopilotError> {
        let Some(c) = self.map.get(candidate) else {
            self.flower_done(candidate, false);
            return Ok(());
        };
        let look = &self.s.closer_look;
        let slot = candidate as usize;
        if self.s.perception.is_on()
            && look.enabled
            && c.sigma > look.max_sigma
            && self.looked.get(slot) == Some(&false)
            && (look.crowd_radius <= 0.0 || self.crowded(c, look.crowd_radius))
        {
            self.looked[slot] = true;
            let above = c.position + Vector3::new(0.0, 0.0, look.height.max(self.s.standoff));
            return self.start_hop(above, Then::Look { candidate });
        }
        let pose = c.position + Vector3::new(0.0, 0.0, self.s.standoff);
        let then = Then::Flower {
            candidate,
            attempt,
            retargets: 0,
            predicted: c.expected,
        };
        self.start_hop(pose, then)
    }

    /// Settled at the pose of `candidate` (the hop's `target`), what the close-by frames of
    /// the approach say, before the dwell (perception only; see the crate docs):
    /// - *Not there*: predicted at least [`NOT_THERE_PREDICTED`] times since the hop started,
    ///   yet its most precise detection is still coarser than one from twice the standoff: no
    ///   close-by frame saw it (a candidate of distant, biased detections; the flower's close
    ///   detections, if any, made a precise candidate of their own): dropped
    ///   ([`Event::NotThere`]), not flown to again.
    /// - *Seen again*: its newer estimate within `revisit_radius` of a visited candidate: the
    ///   flower pollinated there, marked visited without a visit.
    /// - *Moved*: its newer estimate more than half `reach_tolerance` from the aim, or more
    ///   than half `revisit_radius` with another candidate within `reach_tolerance` of it (a
    ///   crowd, where the point pollinated decides which flower it was): flown to again (at
    ///   most [`MAX_RETARGETS`] times).
    ///
    /// Otherwise the candidate is pinned ([`DetectionMap::pin`]) where it is pollinated: at
    /// the aim in a crowd, else at its newer estimate. A pinned candidate stays there whatever
    /// close-by detections of its neighbours pull it towards later, so that a later candidate
    /// of the same flower is known for it (`already_visited_there`) and a neighbour's is not.
    /// Returns whether to dwell.
    fn at_flower(&mut self, target: Point3<f64>, then: Then) -> Result<bool, AutopilotError> {
        let Then::Flower {
            candidate,
            attempt,
            retargets,
            predicted,
        } = then
        else {
            return Ok(true);
        };
        let Some(c) = self.map.get(candidate).copied() else {
            return Ok(true);
        };
        if !self.s.perception.is_on() || c.first_detection.is_none() {
            return Ok(true);
        }
        let close = self.camera.noise_at(2.0 * self.s.standoff);
        if c.expected - predicted >= NOT_THERE_PREDICTED && c.best > close {
            self.map.reject(candidate);
            self.planner.remove(&[candidate]);
            self.revision += 1;
            self.events.push(Event::NotThere { candidate });
            self.phase = Phase::Decide;
            return Ok(false);
        }
        if self.already_visited_there(candidate) {
            self.planner.mark_visited(candidate);
            self.phase = Phase::Decide;
            return Ok(false);
        }
        let moved = (c.position.x - target.x).hypot(c.position.y - target.y);
        let reach = self.s.reach_tolerance;
        let crowded = self.crowded(&c, reach);
        let off = moved > 0.5 * reach || (crowded && moved > 0.5 * self.s.revisit_radius);
        if off && retargets < MAX_RETARGETS {
            let pose = c.position + Vector3::new(0.0, 0.0, self.s.standoff);
            let then = Then::Flower {
                candidate,
                attempt,
                retargets: retargets + 1,
                predicted: c.expected,
            };
            self.start_hop(pose, then)?;
            return Ok(false);
        }
        let at = if crowded { target } else { c.position };
        self.map.pin(candidate, at);
        Ok(true)
    }

    /// Whether another candidate, not retracted, lies within `radius` of `c` (horizontally).
    fn crowded(&self, c: &Candidate, radius: f64) -> bool {
        self.map.candidates().iter().any(|o| {
            o.id != c.id
                && !o.retracted
                && (o.position.x - c.position.x).hypot(o.position.y - c.position.y) <= radius
        })
    }

    /// Hovers at candidate `candidate`'s pose for the dwell time (reported done at once
    /// without one).
    fn start_dwell(&mut self, candidate: u32) {
        if self.s.dwell > 0.0 {
            let n = (self.s.dwell / self.period).round() as u64;
            self.events.push(Event::Pollinating { candidate });
            let t0 = self.pilot.hop_duration().unwrap_or(0.0) + self.s.settle_time;
            self.phase = Phase::Dwell {
                candidate,
                k: 0,
                n,
                t0,
            };
        } else {
            self.flower_done(candidate, true);
        }
    }

    pub(super) fn flower_done(&mut self, candidate: u32, settled: bool) {
        self.planner.mark_visited(candidate);
        // Absorbed while flown to: the candidate it became is the same flower.
        if let Some(into) = self.map.get(candidate).and_then(|c| c.absorbed_into) {
            self.planner.mark_visited(into);
        }
        self.events.push(Event::FlowerDone { candidate, settled });
        self.phase = Phase::Decide;
    }

    /// Flies towards `goal` in legs no longer than the pilot's longest hop allows.
    pub(super) fn travel(
        &mut self,
        goal: Point3<f64>,
        purpose: Purpose,
    ) -> Result<(), AutopilotError> {
        let reach = self.s.pilot.cruise_speed * self.s.pilot.max_hop_time;
        let p = self.believed_position();
        let field = self.area.field;
        // Straight up first (see `lift_off_for`) when taking off from beside the field: a
        // relaunched fleet drone's pad can lie a strip away from its first survey point.
        let beside = !(field.x_min - 1e-6..=field.x_max + 1e-6).contains(&p.x);
        if beside
            && goal.z > p.z
            && let Some(up) = self.lift_off_to(goal, |ground| {
                goal.z.min(ground + self.s.cruise_altitude.max(0.5))
            })
        {
            return self.start_hop(
                up,
                Then::Leg {
                    goal,
                    last: false,
                    purpose,
                },
            );
        }
        let d = goal - p;
        if d.norm() <= reach {
            return self.start_hop(
                goal,
                Then::Leg {
                    goal,
                    last: true,
                    purpose,
                },
            );
        }
        let leg = p + d * (reach / d.norm());
        self.start_hop(
            leg,
            Then::Leg {
                goal,
                last: false,
                purpose,
            },
        )
    }

    pub(super) fn start_hop(
        &mut self,
        target: Point3<f64>,
        then: Then,
    ) -> Result<(), AutopilotError> {
        self.start_hop_recovered(target, then, 0)
    }

    /// A hop after `recoveries` recoveries of it: slowed `slow_down^recoveries` times.
    pub(super) fn start_hop_recovered(
        &mut self,
        target: Point3<f64>,
        then: Then,
        recoveries: u32,
    ) -> Result<(), AutopilotError> {
        if !self.zones.is_empty() && !self.zones_clear(target) {
            // Its path crosses a zone another drone may be in.
            self.wait_for_zones(target, then, recoveries);
            return Ok(());
        }
        if let Some(over) = self.detour(target) {
            // Its path passes low by a place kept out of: up, across above it, then decide
            // again from above the target (the way down is clear: a target is never kept out).
            let p = self.believed_position();
            let then = Then::Leg {
                goal: over,
                last: false,
                purpose: Purpose::Transit,
            };
            return self.start_hop_recovered(Point3::new(p.x, p.y, over.z), then, 0);
        }
        let goal = rest_state([target.x, target.y, target.z]);
        let slower = self.s.recovery.slow_down.powi(recoveries as i32);
        let duration = self.pilot.start_hop_slower(&self.seen, &goal, slower)?;
        let h = self.period;
        self.events.push(Event::HopStarted { target, duration });
        self.phase = Phase::Hop {
            target,
            k: 0,
            hop_ticks: (duration / h).round() as u64,
            settle_ticks: ((duration + self.s.settle_time) / h).round() as u64,
            then,
            recoveries,
        };
        self.last_reference = None;
        self.saturated_ticks = 0;
        Ok(())
    }

    /// Where to fly over instead, if the straight path from the believed position to `target`
    /// passes within the radius of a place kept out of ([`Autopilot::keep_out`], a lost
    /// drone's vehicle) below its height plus that radius: above `target` at that height.
    fn detour(&self, target: Point3<f64>) -> Option<Point3<f64>> {
        let p = self.believed_position();
        let mut safe = f64::NEG_INFINITY;
        for (at, r) in &self.keep_out {
            let z = at.z + r;
            if p.z.min(target.z) >= z - 1e-9 {
                continue;
            }
            let (dx, dy) = (target.x - p.x, target.y - p.y);
            let len2 = dx * dx + dy * dy;
            if len2 < 1e-6 {
                continue; // straight up or down: the way it came, or its target's
            }
            let s = (((at.x - p.x) * dx + (at.y - p.y) * dy) / len2).clamp(0.0, 1.0);
            let (cx, cy) = (p.x + s * dx - at.x, p.y + s * dy - at.y);
            if cx.hypot(cy) < *r {
                safe = safe.max(z);
            }
        }
        safe.is_finite()
            .then(|| Point3::new(target.x, target.y, safe.max(target.z)))
    }

    /// Why the hop being flown is failing, if it is (see [`RecoverySettings`]).
    pub(super) fn failing(&self) -> Option<RecoveryReason> {
        let r = &self.s.recovery;
        let Phase::Hop { then, .. } = self.phase else {
            return None;
        };
        if !r.enabled || matches!(then, Then::Touchdown | Then::Recover) {
            return None;
        }
        let x = &self.seen;
        if r.max_tilt.is_some_and(|max| aps_core::model::tilt(x) > max) {
            return Some(RecoveryReason::Tilted);
        }
        if let Some(reference) = &self.last_reference {
            let error = (x.fixed_rows::<3>(0) - reference.fixed_rows::<3>(0)).norm();
            if error > r.max_error {
                return Some(RecoveryReason::Diverged);
            }
        }
        if self.saturated_ticks as f64 * self.period >= r.max_saturation {
            return Some(RecoveryReason::Saturated);
        }
        None
    }

    /// Stops the failing hop and hovers where the vehicle is; the hop is flown again slower
    /// once settled, or given up after too many recoveries.
    pub(super) fn recover(&mut self, reason: RecoveryReason) -> Result<(), AutopilotError> {
        let Phase::Hop {
            target,
            then,
            recoveries,
            ..
        } = self.phase
        else {
            return Ok(());
        };
        self.events.push(Event::Recovery { target, reason });
        if recoveries >= self.s.recovery.max_per_hop {
            // Give the hop up: a flower is missed, any other hop counts as ended.
            self.resume_hop = None;
            self.events.push(Event::Arrived {
                target,
                settled: false,
            });
            return match then {
                Then::Flower { candidate, .. } => {
                    self.flower_done(candidate, false);
                    Ok(())
                }
                other => self.after_hop(other, false, target),
            };
        }
        self.resume_hop = Some((target, then, recoveries + 1));
        self.start_hop(self.believed_position(), Then::Recover)
    }

    pub(super) fn after_hop(
        &mut self,
        then: Then,
        settled: bool,
        target: Point3<f64>,
    ) -> Result<(), AutopilotError> {
        match then {
            Then::Flower {
                candidate, attempt, ..
            } => {
                if settled {
                    // Unless it was dropped, seen again or is flown to again.
                    if self.at_flower(target, then)? {
                        self.start_dwell(candidate);
                    }
                } else if attempt < self.s.retries {
                    self.fly_to_flower(candidate, attempt + 1)?;
                } else {
                    self.flower_done(candidate, false);
                }
            }
            Then::Leg {
                goal,
                last: false,
                purpose,
            } => self.travel(goal, purpose)?,
            Then::Leg { purpose, .. } => match purpose {
                Purpose::Survey { x, half, before } => {
                    if self.frontier <= before + 1e-9 {
                        // The survey point could not see further (e.g. a footprint too small):
                        // take its footprint as seen to avoid looping.
                        self.frontier = (x + half).max(before + half);
                    }
                    self.phase = Phase::Decide;
                }
                Purpose::Transit => self.phase = Phase::Decide,
                Purpose::Approach { touchdown } => self.start_hop(touchdown, Then::Touchdown)?,
            },
            Then::Touchdown => self.touched_down(),
            Then::Hover => {
                let t0 = self.pilot.hop_duration().unwrap_or(0.0) + self.s.settle_time;
                self.phase = Phase::Hover { k: 0, t0 };
            }
            Then::Look { candidate } => {
                self.events.push(Event::Looking { candidate });
                let n = (self.s.closer_look.time / self.period).round() as u64;
                let t0 = self.pilot.hop_duration().unwrap_or(0.0) + self.s.settle_time;
                self.phase = Phase::Look { k: 0, n, t0 };
            }
            Then::Lift { candidate } => self.fly_to_flower(candidate, 0)?,
            Then::Recover => match self.resume_hop.take() {
                Some((target, then, recoveries)) => {
                    self.start_hop_recovered(target, then, recoveries)?;
                }
                None => self.phase = Phase::Decide,
            },
        }
        Ok(())
    }
}
