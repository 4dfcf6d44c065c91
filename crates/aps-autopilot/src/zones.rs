//! A fleet's boundary zones ([`Zone`]): stretches of the field's x that two neighbouring
//! drones share, each flown by one of them at a time.
//!
//! A drone starts no hop whose straight path (its x from the vehicle's believed position to the
//! hop's target) enters a zone it does not hold: it asks for the zone and holds where it is (or
//! stays on the ground) until the zone is given to it ([`Autopilot::grant_zone`]). It gives a
//! zone back as soon as it starts a hop whose path lies outside it. Who holds a zone is the
//! fleet's to decide (a token per zone, passed by broadcast); the autopilot only keeps to it.

use super::*;

/// How many zones an autopilot keeps to.
pub const MAX_ZONES: usize = 8;

/// A stretch of the field's x shared with a neighbouring drone (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zone {
    /// Its id (the fleet's: the boundary it lies about).
    pub id: u32,
    /// x from (m).
    pub from: f64,
    /// x to (m).
    pub to: f64,
    /// This drone holds it: its hops may cross it.
    pub held: bool,
    /// This drone waits for it: its next hop crosses it.
    pub wanted: bool,
}

impl Autopilot {
    /// Keeps to a zone `id` over x ∈ (`from`, `to`) (see the module docs); at most
    /// [`MAX_ZONES`], each a finite, non-empty interval with an id of its own.
    pub fn add_zone(&mut self, id: u32, from: f64, to: f64) -> Result<(), AutopilotError> {
        check_interval(from, to)?;
        if self.zones.iter().any(|z| z.id == id) {
            return Err(AutopilotError::Input(format!(
                "zone {id} is kept to already"
            )));
        }
        if self.zones.len() >= MAX_ZONES {
            return Err(AutopilotError::Input(format!(
                "more than {MAX_ZONES} zones to keep to"
            )));
        }
        self.zones.push(Zone {
            id,
            from,
            to,
            held: false,
            wanted: false,
        });
        Ok(())
    }

    /// The zones kept to, with whether each is held and wanted.
    pub fn zones(&self) -> &[Zone] {
        &self.zones
    }

    /// Zone `id` is this drone's now (the fleet's decision): a hop waiting for it flies at the
    /// next tick once every zone it crosses is held. An id it does not keep to is refused.
    pub fn grant_zone(&mut self, id: u32) -> Result<(), AutopilotError> {
        let z = self.zone_mut(id)?;
        z.held = true;
        z.wanted = false;
        Ok(())
    }

    /// Zone `id`, or the error for an id this drone does not keep to.
    fn zone_mut(&mut self, id: u32) -> Result<&mut Zone, AutopilotError> {
        self.zones.iter_mut().find(|z| z.id == id).ok_or_else(|| {
            AutopilotError::Input(format!("zone {id} is not one this drone keeps to"))
        })
    }

    /// Whether a hop from the believed position to `target` may start: every zone its path
    /// crosses is held. Zones it does not cross are given back; those it crosses and does not
    /// hold are asked for.
    pub(super) fn zones_clear(&mut self, target: Point3<f64>) -> bool {
        let p = self.believed_position();
        let (a, b) = (p.x.min(target.x), p.x.max(target.x));
        let mut clear = true;
        for z in &mut self.zones {
            let crosses = a < z.to && b > z.from;
            if !crosses {
                z.held = false;
                z.wanted = false;
            } else if !z.held {
                z.wanted = true;
                clear = false;
            }
        }
        clear
    }

    /// Moves zone `id` to x ∈ (`from`, `to`) (a fleet's boundary that moved), keeping whether
    /// it is held and wanted. An id it does not keep to, or an interval that is not finite and
    /// non-empty, is refused.
    pub fn move_zone(&mut self, id: u32, from: f64, to: f64) -> Result<(), AutopilotError> {
        check_interval(from, to)?;
        let z = self.zone_mut(id)?;
        z.from = from;
        z.to = to;
        Ok(())
    }

    /// The farthest x along the field the vehicle is at or committed to (m): where it believes
    /// it is, and the target of the hop it flies or waits to fly.
    pub fn committed_x(&self) -> f64 {
        let here = self.believed_position().x;
        match self.phase {
            Phase::Hop { target, .. } | Phase::Wait { target, .. } => here.max(target.x),
            _ => here,
        }
    }

    /// Moves the end of this drone's part of the field to `x_max` (m; a fleet's re-balancing,
    /// perception): its field's and its claim's x_max, and the planner's end of the row. Grown,
    /// the candidates it had found beyond its old end and now owns go to the planner (the
    /// survey goes on up to the new end); shrunk, the candidates beyond the new end leave the
    /// plan (another drone flies them) and so does what it has surveyed beyond. It may not
    /// shrink to before where the vehicle is or is flying to ([`Self::committed_x`]), nor to before
    /// its field's start; a non-finite x is refused.
    pub fn set_strip_end(&mut self, x_max: f64) -> Result<(), AutopilotError> {
        let field = self.area.field;
        if !(x_max.is_finite() && x_max > field.x_min) {
            return Err(AutopilotError::Input(format!(
                "a strip's new end must be a finite x beyond its start {}, got {x_max}",
                field.x_min
            )));
        }
        let reach = self.committed_x();
        if x_max < field.x_max && x_max < reach {
            return Err(AutopilotError::Input(format!(
                "a strip may not end at x = {x_max} before where its drone is or is flying to (x = {reach})"
            )));
        }
        let old = self.area.claim.unwrap_or(field);
        self.area.field.x_max = x_max;
        self.frontier = self.frontier.min(x_max);
        let claim = self.area.claim.as_mut().map(|c| {
            c.x_max = x_max;
            *c
        });
        self.planner.set_row_end(x_max)?;
        let Some(claim) = claim else {
            return Ok(());
        };
        self.confirmed.clear();
        self.confirmed.extend(
            self.map
                .confirmed()
                .filter(|(_, p)| claim.contains(p.x, p.y) && !old.contains(p.x, p.y))
                .map(|(id, position)| Flower { id, position }),
        );
        if !self.confirmed.is_empty() {
            self.planner.add(&self.confirmed)?;
        }
        // (Every candidate outside, also one planned inside the old claim whose estimate has
        // since moved out of it.)
        let beyond: Vec<u32> = self
            .map
            .confirmed()
            .filter(|(_, p)| !claim.contains(p.x, p.y))
            .map(|(id, _)| id)
            .collect();
        self.planner.remove(&beyond);
        Ok(())
    }

    /// Lands at `end` instead (m; a fleet's drone whose strip shrank lands inside it, so that
    /// its way home crosses no other drone's range). A non-finite point is refused.
    pub fn set_landing(&mut self, end: Point3<f64>) -> Result<(), AutopilotError> {
        if !end.iter().all(|v| v.is_finite()) {
            return Err(AutopilotError::Input(format!(
                "a landing point must be finite, got {end:?}"
            )));
        }
        self.area.end = end;
        Ok(())
    }

    /// Every zone given back (the vehicle has landed).
    pub(super) fn release_zones(&mut self) {
        for z in &mut self.zones {
            z.held = false;
            z.wanted = false;
        }
    }

    /// Holds (or stays on the ground) until the zones a hop to `target` crosses are held,
    /// then flies it (see [`Phase::Wait`]).
    pub(super) fn wait_for_zones(&mut self, target: Point3<f64>, then: Then, recoveries: u32) {
        if !matches!(self.phase, Phase::Wait { .. })
            && let Some(z) = self.zones.iter().find(|z| z.wanted)
        {
            self.events.push(Event::Waiting { zone: z.id });
        }
        let last = self.pilot.hop_duration();
        self.phase = Phase::Wait {
            target,
            then,
            recoveries,
            k: 0,
            t0: last.unwrap_or(0.0) + self.s.settle_time,
            grounded: last.is_none(),
        };
    }
}

/// A zone's interval: finite and non-empty, or the error that says so.
fn check_interval(from: f64, to: f64) -> Result<(), AutopilotError> {
    if from.is_finite() && to.is_finite() && from < to {
        Ok(())
    } else {
        Err(AutopilotError::Input(format!(
            "a zone must be a finite interval of x with from < to, got ({from}, {to})"
        )))
    }
}
