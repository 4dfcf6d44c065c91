//! The world's failsafe: what flies a vehicle whose autopilot is lost (a flight controller's
//! own failsafe, PX4's "hold, then land" on a lost offboard link).
//!
//! [`FailsafeFlight`] brakes the vehicle to a stop along its path, holds it there for the hold
//! time, then descends it at the descent speed and lands, with the world's own hover stabiliser
//! (the LQR tracker about hover). It is used by the world node of `aps-runtime` when the
//! autopilot process dies or hangs, and by a fleet's mission in process when a drone is lost
//! ([`crate::fleet::FleetSettings::lose`]): written once.

use std::time::Duration;

use nalgebra::{Point3, Vector3, Vector4};

use aps_autopilot::Tick;
use aps_control::tracker::{Tracker, TrackerSettings};
use aps_core::model::{Control, GRAVITY};
use aps_core::vehicle::Vehicle;

use crate::settings::MissionError;
use crate::side::Sensed;
use crate::step::Takeover;

/// What the world does when an autopilot is lost (a flight controller's failsafe).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Failsafe {
    /// How long it holds the vehicle in place before landing. Default 10 s.
    pub hold: Duration,
    /// Descent speed when landing (m/s). Default 0.3.
    pub descent_speed: f64,
    /// Deceleration from the speed it had to a stop (m/s²). Default 1.
    pub brake: f64,
}

impl Default for Failsafe {
    fn default() -> Self {
        Self {
            hold: Duration::from_secs(10),
            descent_speed: 0.3,
            brake: 1.0,
        }
    }
}

impl Failsafe {
    /// Where a failsafe that takes over at `sensed` holds the vehicle (m): the stop at its
    /// braking along the path. A fleet's other drones compute it from the lost drone's last
    /// broadcast estimate: it is where the lost vehicle will be.
    pub fn hold_point(&self, sensed: &Sensed) -> Point3<f64> {
        self.braking(sensed).2
    }

    /// The braking from the speed `sensed` has: that velocity, the time to a stop (at least
    /// 0.5 s) and where it stops.
    fn braking(&self, sensed: &Sensed) -> (Vector3<f64>, f64, Point3<f64>) {
        let v0 = Vector3::new(sensed.estimate[6], sensed.estimate[7], sensed.estimate[8]);
        let brake_time = (v0.norm() / self.brake.max(1e-6)).max(0.5);
        (v0, brake_time, sensed.position() + v0 * (0.5 * brake_time))
    }
}

/// The failsafe's flight of one vehicle from the tick it took over (see the module docs).
#[derive(Debug, Clone)]
pub struct FailsafeFlight {
    settings: Failsafe,
    tracker: Tracker,
    vehicle: Vehicle,
    hover: Control,
    /// What was sensed at the tick the autopilot was lost.
    lost: Sensed,
    v0: Vector3<f64>,
    brake_time: f64,
    /// Where it holds (m).
    p0: Point3<f64>,
    floor: f64,
    /// Lost on the ground (e.g. just after its last answer): motors off.
    grounded: bool,
    told_landing: bool,
}

impl FailsafeFlight {
    /// The failsafe takes `vehicle` over at the tick whose estimate was `sensed`, over a ground
    /// at height `ground` (m); `reason` and `reaction` (how long after the loss it noticed)
    /// are told in the returned [`Takeover`].
    pub fn take_over(
        vehicle: &Vehicle,
        settings: Failsafe,
        sensed: &Sensed,
        ground: f64,
        reason: String,
        reaction: Duration,
    ) -> Result<(Self, Takeover), MissionError> {
        let tracker =
            Tracker::new(vehicle, TrackerSettings::default()).map_err(MissionError::Control)?;
        // Brake along the path at `brake` m/s² to a stop, then hold there: a step from cruise
        // speed to rest would ask the hover tracker for more than it can give.
        let (v0, brake_time, p0) = settings.braking(sensed);
        let floor = ground + 0.06;
        let took = Takeover {
            reason,
            reaction,
            hold: p0,
            hold_time: settings.hold.as_secs_f64(),
        };
        let flight = Self {
            settings,
            tracker,
            vehicle: vehicle.clone(),
            hover: Control::new(vehicle.mass * GRAVITY, 0.0, 0.0, 0.0),
            lost: *sensed,
            v0,
            brake_time,
            p0,
            floor,
            grounded: sensed.estimate[2] <= floor + 0.04 && v0.norm() < 0.2,
            told_landing: false,
        };
        Ok((flight, took))
    }

    /// Where it holds the vehicle (m).
    pub fn hold_point(&self) -> Point3<f64> {
        self.p0
    }

    /// The mission time the autopilot was lost at (s).
    pub fn lost_at(&self) -> f64 {
        self.lost.time
    }

    /// Its answer to the tick of `sensed`, written into `tick` (cleared first: no events, no
    /// plan; `done` once landed, motors off). Returns whether its landing began in this tick.
    pub fn command(&mut self, sensed: &Sensed, tick: &mut Tick) -> Result<bool, MissionError> {
        let fs = self.settings;
        let since = sensed.time - self.lost.time;
        let hold_end = self.brake_time + fs.hold.as_secs_f64();
        let descending = since > hold_end;
        let mut landing = false;
        if descending && !self.told_landing && !self.grounded {
            self.told_landing = true;
            landing = true;
        }
        let (p0, v0, brake_time, floor) = (self.p0, self.v0, self.brake_time, self.floor);
        let mut reference = if since < brake_time {
            let p = self.lost.position() + v0 * (since - since * since / (2.0 * brake_time));
            let v = v0 * (1.0 - since / brake_time);
            let mut r = aps_control::qfcp::rest_state([p.x, p.y, p.z]);
            r[6] = v.x;
            r[7] = v.y;
            r[8] = v.z;
            r
        } else {
            let z = if descending {
                (p0.z - fs.descent_speed * (since - hold_end)).max(floor)
            } else {
                p0.z
            };
            aps_control::qfcp::rest_state([p0.x, p0.y, z])
        };
        if descending && reference[2] > floor {
            reference[8] = -fs.descent_speed;
        }
        let landed = self.grounded || (descending && sensed.estimate[2] <= floor + 0.04);
        let control = self
            .tracker
            .control(&sensed.estimate, &reference, &self.hover)
            .map_err(MissionError::Control)?;
        tick.clear();
        tick.motors = if landed {
            Vector4::zeros()
        } else {
            self.vehicle
                .mixer()
                .forces_from_controls(&control)
                .map(|f| f.clamp(0.0, self.vehicle.f_max))
        };
        tick.control = control;
        tick.reference = reference;
        tick.solve = None;
        tick.done = landed;
        Ok(landing)
    }
}
