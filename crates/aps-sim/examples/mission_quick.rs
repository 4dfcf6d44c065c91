//! Flies a mission and prints its summary as JSON: `cargo run --release --example mission_quick
//! -- [flowers] [perception 0|1] [wind m/s] [seed]`. The full command-line tool is `aps mission`.
#![allow(clippy::unwrap_used, missing_docs)]

use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_core::vehicle::VehicleParams;
use aps_sim::mission::{MissionSettings, fly};
use aps_sim::wind::WindSettings;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = a.first().map(|s| s.parse().unwrap()).unwrap_or(100);
    let perception = a.get(1).map(|s| s == "1").unwrap_or(true);
    let wind: f64 = a.get(2).map(|s| s.parse().unwrap()).unwrap_or(1.0);
    let seed: u64 = a.get(3).map(|s| s.parse().unwrap()).unwrap_or(0);
    let length = if n <= 20 {
        10.0 * n as f64 / 10.0
    } else {
        100.0
    };
    let field = FieldBounds::new(length, 10.0);
    let map = FlowerMap::uniform(n, field, 0.2, seed).unwrap();
    let mut s = MissionSettings::for_field(field, seed);
    s.autopilot.perception = perception.into();
    s.sim.wind = WindSettings::across_row(wind);
    let sum = fly(&VehicleParams::paper(), &map, &s).unwrap();
    let mut v = serde_json::to_value(&sum).unwrap();
    v.as_object_mut().unwrap().remove("flowers");
    v.as_object_mut().unwrap().remove("visit_order");
    println!("{}", serde_json::to_string_pretty(&v).unwrap());
}
