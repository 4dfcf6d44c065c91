//! A fleet's mission in process ([`FleetMission`]): K autopilots, one per vehicle, in one
//! world (one physics scene: [`crate::airspace`]), each judged by a referee of its own, stepped
//! together by the one mission step ([`crate::step::step`]).
//!
//! **Sharing the field (a known map).** The field is cut across its length into K strips
//! ([`strips`]), each holding as near an equal number of flowers as can be (the flowers sorted
//! along the row, cut into K runs; a boundary halfway between two runs). Each drone knows only
//! the flowers of its strip and plans their order itself, as a single drone does (its strip is
//! its field: when its flowers are done it flies on to the strip's end, as a single drone does
//! to the row's, then home); it takes off
//! from its own pad on the launch point's side of the field (at the launch point's y, its
//! strip's middle x) and lands back on it.
//!
//! **The airspace.** Every point a drone flies to lies in its own strip and a strip is convex,
//! so a drone leaves its strip only by a tracking error (and the take-off drift): two drones can
//! come close only near a shared boundary. No rule keeps them apart there yet (the fleet issue's
//! deconfliction, item 2); the referee counts approaches closer than `separation` and
//! collisions (the physics makes airframes that meet collide), measured on the truth.
//!
//! **Finding the flowers in flight (perception).** The strips are then of equal width (the
//! flowers are not known onboard); each drone surveys its own strip and plans only what it
//! finds inside it ([`aps_autopilot::MissionArea::claim`]). The drones share no map yet: a
//! flower whose estimates fall on both sides of a boundary may be flown to twice, or by neither
//! (the referee counts both).

use nalgebra::Point3;

use aps_autopilot::{Autopilot, MissionArea};
use aps_control::qfcp::rest_state;
use aps_core::clock::Clock;
use aps_core::flowers::{Flower, FlowerMap};
use aps_core::model::State;
use aps_core::vehicle::{Vehicle, VehicleSpec};

use crate::SimError;
use crate::event::MissionObserver;
use crate::settings::{MissionError, MissionSettings};
use crate::setup::take_off;
use crate::side::SimSide;
use crate::step::{Drone, Lockstep};
use crate::summary::{FleetSummary, MissionEnd};

/// Settings of a fleet (with the [`MissionSettings`] every drone shares).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FleetSettings {
    /// Vehicles (1–64). Default 2.
    pub drones: usize,
    /// The least distance between neighbouring launch pads (m). Default 2.
    pub pad_spacing: f64,
    /// The separation rule: two vehicles' centres closer than this (m) are a violation the
    /// referee counts. Default 1 (the paper's vehicle's hulls touch at 0.6 m).
    pub separation: f64,
}

impl Default for FleetSettings {
    fn default() -> Self {
        Self {
            drones: 2,
            pad_spacing: 2.0,
            separation: 1.0,
        }
    }
}

impl FleetSettings {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), MissionError> {
        let bad = |setting, message: String| Err(MissionError::Setting { setting, message });
        if !(1..=64).contains(&self.drones) {
            return bad("drones", format!("must be 1 to 64, got {}", self.drones));
        }
        if !(self.pad_spacing.is_finite() && self.pad_spacing > 0.0) {
            return bad(
                "pad_spacing",
                format!("must be a positive distance in m, got {}", self.pad_spacing),
            );
        }
        if !(self.separation.is_finite() && self.separation >= 0.0) {
            return bad(
                "separation",
                format!("must be a distance ≥ 0 m, got {}", self.separation),
            );
        }
        Ok(())
    }
}

/// A fleet's mission in progress (see the module docs).
pub type FleetMission = Lockstep<Autopilot>;

/// One drone's share of the field ([`strips`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Share {
    /// Its strip: x from, x to (m).
    pub strip: (f64, f64),
    /// Its flowers (ids as in the map).
    pub flowers: Vec<Flower>,
    /// Its launch pad (m).
    pub pad: Point3<f64>,
}

/// The field of `map` cut across its length into `drones` strips of as near equal flower counts
/// as can be, with a pad each at `launch`'s y and height, in the middle of its strip (see the
/// module docs). Refused: more drones than flowers, and pads closer than `pad_spacing`.
pub fn strips(
    map: &FlowerMap,
    field: &aps_core::flowers::FieldBounds,
    launch: Point3<f64>,
    drones: usize,
    pad_spacing: f64,
) -> Result<Vec<Share>, MissionError> {
    let n = map.len();
    if drones > n {
        return Err(MissionError::Setting {
            setting: "drones",
            message: format!(
                "{drones} drones for {n} flowers: give each drone one flower at least (fewer drones)"
            ),
        });
    }
    let mut order: Vec<&Flower> = map.flowers().iter().collect();
    order.sort_by(|a, b| {
        a.position
            .x
            .total_cmp(&b.position.x)
            .then(a.position.y.total_cmp(&b.position.y))
            .then(a.id.cmp(&b.id))
    });
    let (base, extra) = (n / drones, n % drones);
    let mut runs = Vec::with_capacity(drones);
    let mut from = 0;
    for k in 0..drones {
        let len = base + usize::from(k < extra);
        runs.push(&order[from..from + len]);
        from += len;
    }
    let mut shares = Vec::with_capacity(drones);
    let mut left = field.x_min;
    for (k, run) in runs.iter().enumerate() {
        let right = match runs.get(k + 1) {
            Some(next) => 0.5 * (run[run.len() - 1].position.x + next[0].position.x),
            None => field.x_max,
        };
        let pad = Point3::new(0.5 * (left + right), launch.y, launch.z);
        shares.push(Share {
            strip: (left, right),
            flowers: run.iter().map(|f| **f).collect(),
            pad,
        });
        left = right;
    }
    check_pads(&shares, pad_spacing)?;
    Ok(shares)
}

/// The field cut across its length into `drones` strips of equal width, with a pad each at
/// `launch`'s y and height, in the middle of its strip, and no flower known: a perception
/// fleet's shares (each drone finds the flowers of its strip). Refused: pads closer than
/// `pad_spacing`.
pub fn equal_strips(
    field: &aps_core::flowers::FieldBounds,
    launch: Point3<f64>,
    drones: usize,
    pad_spacing: f64,
) -> Result<Vec<Share>, MissionError> {
    let width = field.length() / drones as f64;
    let shares: Vec<Share> = (0..drones)
        .map(|k| {
            let left = field.x_min + width * k as f64;
            let right = if k + 1 == drones {
                field.x_max
            } else {
                left + width
            };
            Share {
                strip: (left, right),
                flowers: Vec::new(),
                pad: Point3::new(0.5 * (left + right), launch.y, launch.z),
            }
        })
        .collect();
    check_pads(&shares, pad_spacing)?;
    Ok(shares)
}

fn check_pads(shares: &[Share], pad_spacing: f64) -> Result<(), MissionError> {
    match shares
        .windows(2)
        .find(|w| w[1].pad.x - w[0].pad.x < pad_spacing)
    {
        Some(w) => Err(MissionError::Setting {
            setting: "pad_spacing",
            message: format!(
                "the pads of two neighbouring strips, at x = {:.2} and {:.2} m, are closer than pad_spacing = {pad_spacing} m; use fewer drones or a smaller pad_spacing",
                w[0].pad.x, w[1].pad.x
            ),
        }),
        None => Ok(()),
    }
}

impl Lockstep<Autopilot> {
    /// Builds and checks a fleet's mission over the true flowers of `map` (known up front),
    /// `fleet.drones` vehicles of `vehicle` (see the module docs).
    pub fn fleet(
        vehicle: &impl VehicleSpec,
        map: &FlowerMap,
        settings: &MissionSettings,
        fleet: &FleetSettings,
    ) -> Result<Self, MissionError> {
        settings.validate()?;
        fleet.validate()?;
        let vehicle = vehicle.checked().map_err(SimError::from)?;
        let vehicle: &Vehicle = &vehicle;
        let period = settings.autopilot.pilot.tracker.period();
        let (area, _) = take_off(map, settings)?;
        let shares = if settings.autopilot.perception.is_on() {
            // The flowers are not known onboard: strips of equal width.
            equal_strips(&area.field, area.start, fleet.drones, fleet.pad_spacing)?
        } else {
            strips(
                map,
                &area.field,
                area.start,
                fleet.drones,
                fleet.pad_spacing,
            )?
        };
        let starts: Vec<State> = shares
            .iter()
            .map(|s| rest_state([s.pad.x, s.pad.y, s.pad.z.max(0.05)]))
            .collect();
        let (sim, _) = SimSide::fleet(vehicle, map, settings, period, &starts, fleet.separation)?;
        let mut drones = Vec::with_capacity(fleet.drones);
        for (share, x0) in shares.iter().zip(&starts) {
            // Its own strip is its field (the planner's end of the row is the strip's end, the
            // survey covers the strip) and its claim (what it finds beyond is not its own).
            let strip = aps_core::flowers::FieldBounds {
                x_min: share.strip.0,
                x_max: share.strip.1,
                ..area.field
            };
            let own = MissionArea {
                field: strip,
                start: share.pad,
                end: share.pad,
                claim: Some(strip),
            };
            let autopilot = Autopilot::new(
                vehicle,
                settings.autopilot.clone(),
                settings.onboard_camera(),
                own,
                &share.flowers,
                x0,
            )?;
            let tick = autopilot.new_tick();
            drones.push(Drone::new(autopilot, tick));
        }
        Lockstep::from_parts(sim, drones)
    }
}

/// Flies a fleet's mission over the true flowers of `map` to its end (see the module docs):
/// `clock` measures wall time only; `stop` ends it at the next control step.
pub fn fly_fleet(
    vehicle: &impl VehicleSpec,
    map: &FlowerMap,
    settings: &MissionSettings,
    fleet: &FleetSettings,
    clock: &dyn Clock,
    stop: Option<&std::sync::atomic::AtomicBool>,
    observer: &mut dyn MissionObserver,
) -> Result<FleetSummary, MissionError> {
    let t_wall = clock.now();
    let mut mission = FleetMission::fleet(vehicle, map, settings, fleet)?;
    mission.start(observer)?;
    let end: MissionEnd = loop {
        let stop = stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed));
        if let Some(end) = mission.step(clock, stop, observer)? {
            break end;
        }
    };
    let wall = mission.timed((clock.now() - t_wall).as_secs_f64());
    Ok(mission.finish_fleet(end, wall, observer))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use aps_core::flowers::FieldBounds;
    use proptest::prelude::*;

    proptest! {
        /// The strips share out every flower once, in order along the row, as evenly as
        /// counts allow; they tile the field, each holds its flowers and its pad.
        #[test]
        fn strips_share_every_flower_once_and_tile_the_field(
            n in 1usize..60,
            drones in 1usize..9,
            seed in 0u64..1000,
        ) {
            prop_assume!(drones <= n);
            let field = FieldBounds::new(40.0, 20.0);
            let map = FlowerMap::uniform(n, field, 0.2, seed).unwrap();
            let launch = Point3::new(0.0, 10.0, 0.0);
            let shares = strips(&map, &field, launch, drones, 0.0).unwrap();
            prop_assert_eq!(shares.len(), drones);
            let mut ids: Vec<u32> = shares.iter().flat_map(|s| s.flowers.iter().map(|f| f.id)).collect();
            ids.sort_unstable();
            prop_assert_eq!(ids, (0..n as u32).collect::<Vec<_>>());
            let counts: Vec<usize> = shares.iter().map(|s| s.flowers.len()).collect();
            prop_assert!(counts.iter().max().unwrap() - counts.iter().min().unwrap() <= 1);
            prop_assert_eq!(shares[0].strip.0, field.x_min);
            prop_assert_eq!(shares[drones - 1].strip.1, field.x_max);
            for w in shares.windows(2) {
                prop_assert_eq!(w[0].strip.1, w[1].strip.0);
            }
            for s in &shares {
                prop_assert!(s.strip.0 <= s.pad.x && s.pad.x <= s.strip.1);
                prop_assert_eq!(s.pad.y, launch.y);
                for f in &s.flowers {
                    prop_assert!(s.strip.0 <= f.position.x && f.position.x <= s.strip.1);
                }
            }
        }
    }
}
