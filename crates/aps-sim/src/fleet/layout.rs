//! How a fleet shares its field before take-off (see the [module docs](super)): the strips,
//! the boundaries between them, and each drone's autopilot for its first flight.

use aps_autopilot::Autopilot;
use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_core::vehicle::{Vehicle, VehicleSpec};

use super::{FleetSettings, Share, Sortie, equal_strips, sortie_autopilot, strips, zones};
use crate::SimError;
use crate::settings::{MissionError, MissionSettings};
use crate::setup::take_off;

/// How a fleet shares its field before take-off: the field, its shares and the boundaries
/// between them (checked against the fleet's rule).
pub(super) struct Layout {
    pub(super) field: FieldBounds,
    pub(super) shares: Vec<Share>,
    bounds: Vec<f64>,
    pub(super) perception: bool,
}

impl Layout {
    pub(super) fn new(
        map: &FlowerMap,
        settings: &MissionSettings,
        fleet: &FleetSettings,
    ) -> Result<Self, MissionError> {
        settings.validate()?;
        fleet.validate()?;
        let (area, _) = take_off(map, settings)?;
        let perception = settings.autopilot.perception.is_on();
        let shares = if perception {
            // The flowers are not known onboard: strips of equal width.
            equal_strips(&area.field, area.start, fleet.drones, fleet.pad_spacing)?
        } else {
            strips(map, &area.field, area.start, fleet)?
        };
        // The boundaries between strips, and (perception) the zones about them.
        let bounds: Vec<f64> = shares.iter().skip(1).map(|s| s.strip.0).collect();
        if perception {
            check_zones(&shares, fleet)?;
        }
        Ok(Self {
            field: area.field,
            shares,
            bounds,
            perception,
        })
    }

    /// Drone `i`'s autopilot for its first flight: its share's interior, from its pad and back,
    /// keeping (perception) to the zones at its strip's sides.
    pub(super) fn first_autopilot(
        &self,
        vehicle: &Vehicle,
        settings: &MissionSettings,
        fleet: &FleetSettings,
        i: usize,
    ) -> Result<Autopilot, MissionError> {
        let share = self.shares.get(i).ok_or_else(|| MissionError::Setting {
            setting: "drones",
            message: format!(
                "there is no drone {i} in a fleet of {} (drones are 0 to {})",
                self.shares.len(),
                self.shares.len().saturating_sub(1)
            ),
        })?;
        let sortie = Sortie {
            range: share.interior,
            from: share.pad,
            home: share.pad,
            known: share.flowers.clone(),
        };
        let mut a = sortie_autopilot(vehicle, settings, &self.field, &sortie)?;
        if self.perception {
            zones::keep_to(&mut a, i, &self.bounds, fleet.buffer())?;
        }
        Ok(a)
    }
}

/// Drone `drone`'s autopilot for its first flight in the fleet `fleet` over `map` (see the
/// module docs): what [`super::FleetMission::new`] flies it with, for an autopilot in a process of its
/// own (`aps node autopilot --drones K --drone I`) to fly the same.
pub fn first_autopilot(
    vehicle: &impl VehicleSpec,
    map: &FlowerMap,
    settings: &MissionSettings,
    fleet: &FleetSettings,
    drone: usize,
) -> Result<Autopilot, MissionError> {
    let vehicle = vehicle.checked().map_err(SimError::from)?.into_owned();
    Layout::new(map, settings, fleet)?.first_autopilot(&vehicle, settings, fleet, drone)
}

/// A perception fleet's zones fit its strips: each strip at least 4d wide (d = separation/2 +
/// margin), so that its pad lies outside the zones at its sides and they do not overlap.
fn check_zones(shares: &[Share], fleet: &FleetSettings) -> Result<(), MissionError> {
    let need = 4.0 * fleet.buffer();
    match shares.iter().find(|s| s.strip.1 - s.strip.0 < need) {
        Some(s) if shares.len() > 1 => Err(MissionError::Setting {
            setting: "drones",
            message: format!(
                "the strip x ∈ [{:.2}, {:.2}] m is narrower than the {need:.2} m its boundary zones need (4 × (separation/2 + margin), separation {} m, margin {} m); use fewer drones",
                s.strip.0, s.strip.1, fleet.separation, fleet.margin
            ),
        }),
        _ => Ok(()),
    }
}
