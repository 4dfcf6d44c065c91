//! Setting a mission up: where it takes place and the state at take-off ([`take_off`]), what
//! the autopilot knows before it ([`known_flowers`]), and the two halves built from one
//! configuration — the onboard autopilot ([`autopilot_of`]) and the simulated world
//! ([`world_of`]). The in-process mission, the world node and the autopilot node build theirs
//! with these, so that the two halves agree.

use aps_autopilot::{Autopilot, MissionArea, Perception};
use aps_control::qfcp::rest_state;
use aps_core::flowers::{FieldBounds, Flower, FlowerMap};
use aps_core::model::State;
use aps_core::random::stream_seed;
use aps_core::vehicle::Vehicle;

use crate::settings::{MissionError, MissionSettings};
use crate::world::{World, WorldSettings};

/// Where a mission over `map` takes place and the state at take-off (on the ground at the
/// start): the field (given, or the map's bounding box when the map is known up front), checked
/// to hold every flower. The world side and a separate autopilot process compute it alike.
pub fn take_off(
    map: &FlowerMap,
    settings: &MissionSettings,
) -> Result<(MissionArea, State), MissionError> {
    let field = match settings.field {
        Some(f) => f,
        None if map.is_empty() => {
            return Err(MissionError::Map(
                "the map is empty and no field is given: nothing to fly over".into(),
            ));
        }
        // Only a drone that knows the map up front may take the field from it: with
        // perception on, the flowers are what it is looking for.
        None if settings.autopilot.perception.is_on() => {
            return Err(MissionError::Setting {
                setting: "field",
                message: "a perception mission needs the field it surveys (the true map is not known onboard); give `field`".into(),
            });
        }
        None => map.bounding_box(),
    };
    check_map_in_field(map, &field)?;
    let area = MissionArea::new(field, settings.start, settings.end);
    // The airframe rests on its 5 cm contact ball.
    let s = area.start;
    Ok((area, rest_state([s.x, s.y, s.z.max(0.05)])))
}

/// What the autopilot knows of the flowers before take-off: the whole map without perception,
/// nothing with it (it discovers them).
pub fn known_flowers<'m>(map: &'m FlowerMap, settings: &MissionSettings) -> &'m [Flower] {
    if settings.autopilot.perception.is_on() {
        &[]
    } else {
        map.flowers()
    }
}

/// The autopilot of a mission over `map`, on the ground at the take-off point, as
/// `Mission::new` builds it: for a caller that runs it alone (the autopilot node, Python).
pub fn autopilot_of(
    vehicle: &Vehicle,
    map: &FlowerMap,
    settings: &MissionSettings,
) -> Result<Autopilot, MissionError> {
    let (area, x0) = take_off(map, settings)?;
    Ok(Autopilot::new(
        vehicle,
        settings.autopilot.clone(),
        settings.onboard_camera(),
        area,
        known_flowers(map, settings),
        &x0,
    )?)
}

/// The world of a mission over `map` (its wind, detector and estimate noise drawn from the
/// mission's seed, stepped every `period`), with the mission area and the state at take-off:
/// what [`SimSide`](crate::side::SimSide) flies, for a caller that steps the world itself.
pub fn world_of(
    vehicle: &Vehicle,
    map: &FlowerMap,
    settings: &MissionSettings,
    period: f64,
) -> Result<(World, MissionArea, State), MissionError> {
    let (area, x0) = take_off(map, settings)?;
    let world = world_at(
        vehicle,
        map,
        settings,
        period,
        &area,
        std::slice::from_ref(&x0),
    )?;
    Ok((world, area, x0))
}

/// The world of a fleet's mission over `map`: [`world_of`] with one vehicle at each of the
/// states `starts` (their launch pads, each in the field), returned with the mission area.
pub fn fleet_world_of(
    vehicle: &Vehicle,
    map: &FlowerMap,
    settings: &MissionSettings,
    period: f64,
    starts: &[State],
) -> Result<(World, MissionArea), MissionError> {
    let (area, _) = take_off(map, settings)?;
    if let Some(x) = starts
        .iter()
        .find(|x| !area.field.contains(x[0], x[1]) || x.iter().any(|v| !v.is_finite()))
    {
        return Err(MissionError::Setting {
            setting: "starts",
            message: format!(
                "a vehicle's start ({:.2}, {:.2}) is not a point of the field; give pads inside it",
                x[0], x[1]
            ),
        });
    }
    let world = world_at(vehicle, map, settings, period, &area, starts)?;
    Ok((world, area))
}

fn world_at(
    vehicle: &Vehicle,
    map: &FlowerMap,
    settings: &MissionSettings,
    period: f64,
    area: &MissionArea,
    starts: &[State],
) -> Result<World, MissionError> {
    let mut sim = settings.sim;
    sim.wind.seed = stream_seed(settings.seed, "wind");
    let world_settings = WorldSettings {
        sim,
        detector: settings.detector,
        perception: settings.autopilot.perception.is_on(),
        estimate_noise: settings.estimate_noise,
        hold: settings.hold,
        period,
        detector_seed: stream_seed(settings.seed, "detector"),
        noise_seed: stream_seed(settings.seed, "estimate"),
        battery_wh: settings.autopilot.battery.capacity_wh,
    };
    let mut world = World::with_vehicles(vehicle, map, area.field, &world_settings, starts)?;
    if settings.autopilot.perception == Perception::Images {
        world.take_images(
            map,
            area.field,
            &settings.images_or_default(),
            (settings.detector.fov, settings.detector.min_range),
            stream_seed(settings.seed, "images"),
        )?;
    }
    Ok(world)
}

/// Checks that every flower of `map` lies in `field` (a mission's world must fit its field).
pub fn check_map_in_field(map: &FlowerMap, field: &FieldBounds) -> Result<(), MissionError> {
    match map
        .flowers()
        .iter()
        .find(|f| !field.contains(f.position.x, f.position.y))
    {
        Some(f) => Err(MissionError::Map(format!(
            "flower {} at ({:.2}, {:.2}) is outside the field x ∈ [{}, {}], y ∈ [{}, {}]; fix the map or widen the field",
            f.id, f.position.x, f.position.y, field.x_min, field.x_max, field.y_min, field.y_max
        ))),
        None => Ok(()),
    }
}
