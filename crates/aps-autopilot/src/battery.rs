//! The battery onboard ([`crate::BatterySettings`]): the state of charge the world reports, the
//! return home to swap at the reserve, and the resumption once the new battery is in.

use super::*;

/// Where the battery has the mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Swap {
    /// Flying on this battery.
    Flying,
    /// Flying home to swap it.
    Returning,
    /// On the ground at home, waiting for a full one.
    Waiting,
}

/// The state of charge a swapped battery reports at least (the swap is over).
const FULL: f64 = 0.99;

/// Margin on the energy priced for the way home: manoeuvres, wind, forward flight.
const HOME_MARGIN: f64 = 1.5;

impl Autopilot {
    /// The battery's state of charge now (0–1; the world's battery monitor, given with each
    /// estimate). A value outside [0, 1] or not finite is refused.
    pub fn battery(&mut self, soc: f64) -> Result<(), AutopilotError> {
        if !(soc.is_finite() && (0.0..=1.0).contains(&soc)) {
            return Err(AutopilotError::Input(format!(
                "a state of charge must be in [0, 1], got {soc}"
            )));
        }
        self.soc = Some(soc);
        Ok(())
    }

    /// The battery's last reported state of charge, if any.
    pub fn state_of_charge(&self) -> Option<f64> {
        self.soc
    }

    /// The share of a full battery (0–1) the flight home takes from here: the hover power over
    /// the way there at cruise speed, the climb to and descent from the cruise altitude at
    /// 0.5 m/s and two settle times, with a margin of 1.5.
    pub fn charge_home(&self) -> Option<f64> {
        let cap = self.s.battery.capacity_wh? * 3600.0;
        let p = self.believed_position();
        let home = self.area.start;
        let flat = (p.x - home.x).hypot(p.y - home.y);
        let up = (self.s.cruise_altitude + home.z - p.z).max(0.0) + self.s.cruise_altitude;
        let t = flat / self.s.pilot.cruise_speed + up / 0.5 + 2.0 * self.s.settle_time;
        Some(HOME_MARGIN * self.hover_w * t / cap)
    }

    /// Between hops: the charge is down to the reserve plus the way home. Flies home to swap
    /// ([`Event::BatteryLow`]); returns whether it did.
    pub(super) fn return_to_swap(&mut self) -> Result<bool, AutopilotError> {
        let (Some(soc), Some(home), Swap::Flying) = (self.soc, self.charge_home(), self.swap)
        else {
            return Ok(false);
        };
        if soc > self.s.battery.reserve + home {
            return Ok(false);
        }
        self.events.push(Event::BatteryLow { soc });
        self.swap = Swap::Returning;
        let s = self.area.start;
        let approach = Point3::new(s.x, s.y, s.z + self.s.cruise_altitude);
        let touchdown = Point3::new(s.x, s.y, s.z + 0.06);
        self.travel(approach, Purpose::Approach { touchdown })?;
        Ok(true)
    }

    /// Touched down: home to swap (motors off until a full battery is in), or the mission's end.
    pub(super) fn touched_down(&mut self) {
        self.release_zones();
        if self.swap == Swap::Returning {
            self.swap = Swap::Waiting;
            self.events.push(Event::Swapping);
            self.phase = Phase::Swap;
        } else {
            self.events.push(Event::MissionDone);
            self.phase = Phase::Off;
        }
    }

    /// On the ground for the swap: a full battery in, the mission goes on.
    pub(super) fn swapped(&mut self) -> bool {
        if self.soc.is_some_and(|s| s >= FULL) {
            self.swap = Swap::Flying;
            self.events.push(Event::Resumed);
            self.phase = Phase::Decide;
            true
        } else {
            false
        }
    }
}
