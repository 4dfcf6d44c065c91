//! The battery: drained by the motors' power, swapped at home, the mission going on.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::settings;

use aps_core::clock::MonotonicClock;
use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_core::vehicle::VehicleParams;
use aps_sim::mission::{MissionEnd, NoObserver, fly_mission};

/// What a battery mission's observer keeps: each sample's time, state of charge and height,
/// and the judged events.
#[derive(Default)]
struct Battery {
    samples: Vec<(f64, Option<f64>, f64)>,
    events: Vec<(f64, aps_sim::mission::Event)>,
}

impl aps_sim::mission::MissionObserver for Battery {
    fn sample(&mut self, s: &aps_sim::mission::Sample) {
        self.samples.push((s.time, s.soc, s.state[2]));
    }
    fn event(&mut self, t: f64, e: &aps_sim::mission::Event) {
        self.events.push((t, e.clone()));
    }
}

/// A battery too small for the mission: the autopilot flies home when the charge is down to
/// the reserve plus the way home, lands there with at least the reserve, waits the swap and
/// finishes the row; every flower pollinated once. The charge is in every sample; the energy
/// drawn is the momentum-theory power's integral, the same with or without the battery model.
#[test]
fn a_small_battery_is_swapped_at_home_and_the_mission_goes_on() {
    use aps_sim::mission::Event;
    let field = FieldBounds::new(20.0, 6.0);
    let map = FlowerMap::uniform(20, field, 0.2, 2).unwrap();
    let endless = settings(field, false, 0.0, 2);
    let mut s = endless.clone();
    s.autopilot.battery.capacity_wh = Some(0.8);
    let mut obs = Battery::default();
    let v = VehicleParams::paper();
    let sum = fly_mission(&v, &map, &s, &MonotonicClock::new(), None, &mut obs).unwrap();
    assert_eq!(sum.end, MissionEnd::Completed, "{:?}", sum.end);
    assert_eq!(sum.pollinated, 20);
    assert_eq!(sum.duplicates_visited, 0);
    assert!(sum.battery_swaps >= 1, "{} swaps", sum.battery_swaps);
    let lows: Vec<f64> = obs
        .events
        .iter()
        .filter_map(|(_, e)| match e {
            Event::BatteryLow { soc } => Some(*soc),
            _ => None,
        })
        .collect();
    let swaps: Vec<f64> = obs
        .events
        .iter()
        .filter_map(|(t, e)| matches!(e, Event::BatterySwapped { .. }).then_some(*t))
        .collect();
    assert_eq!(lows.len(), swaps.len(), "{lows:?} {swaps:?}");
    assert_eq!(swaps.len() as u32, sum.battery_swaps);
    // Never below the reserve in flight; on the ground for the swap time before each swap.
    let reserve = s.autopilot.battery.reserve;
    for &(t, soc, _) in &obs.samples {
        let soc = soc.expect("every sample has the charge");
        assert!(
            soc >= reserve - 1e-9,
            "t = {t:.1} s: charge {soc:.3} under the reserve"
        );
    }
    for &t in &swaps {
        let grounded = obs
            .samples
            .iter()
            .filter(|(ts, _, _)| *ts > t - s.autopilot.battery.swap_time + 0.5 && *ts < t - 0.5)
            .all(|(_, _, z)| *z < 0.2);
        assert!(grounded, "not on the ground before the swap at {t:.1} s");
    }
    // The same energy model without a battery: the mission as before, energy drawn reported.
    let plain = fly_mission(
        &v,
        &map,
        &endless,
        &MonotonicClock::new(),
        None,
        &mut NoObserver,
    )
    .unwrap();
    assert_eq!(plain.battery_swaps, 0);
    assert!(plain.energy_wh > 0.0 && sum.energy_wh > plain.energy_wh);
    assert!(sum.mission_time > plain.mission_time + s.autopilot.battery.swap_time);
}
