//! What several test files of the crate share.

use aps_core::flowers::FieldBounds;
use aps_sim::mission::MissionSettings;
use aps_sim::wind::WindSettings;

/// A mission over `field` with the seed, perception on or off and a wind of `wind` m/s across
/// the row (gusts as `aps mission --wind` sets them).
pub fn settings(field: FieldBounds, perception: bool, wind: f64, seed: u64) -> MissionSettings {
    let mut s = MissionSettings::for_field(field, seed);
    s.autopilot.perception = perception.into();
    s.sim.wind = WindSettings::across_row(wind);
    s
}
