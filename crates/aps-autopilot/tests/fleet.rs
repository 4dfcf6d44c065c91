//! A fleet drone's autopilot, tick by tick against the rig (see `autopilot.rs`): its strip
//! grown and shrunk in flight, its zones moved, its landing moved, and the way over a place
//! kept out of.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;

use aps_autopilot::{Autopilot, AutopilotSettings, Command, Event, MissionArea};
use aps_core::camera::DetectorSettings;
use aps_core::flowers::FieldBounds;
use common::*;
use nalgebra::Point3;

/// A fleet drone's autopilot: perception, its claim the field's x ∈ [0, `x_max`].
fn fleet_rig(x_max: f64) -> Rig {
    let mut rig = Rig::new(true);
    let strip = FieldBounds { x_max, ..field() };
    let area = MissionArea {
        field: strip,
        claim: Some(strip),
        ..MissionArea::new(field(), None, None)
    };
    rig.autopilot = Autopilot::new(
        &rig.vehicle,
        AutopilotSettings {
            perception: true.into(),
            ..AutopilotSettings::default()
        },
        &DetectorSettings::default(),
        area,
        &[],
        &start_state(),
    )
    .unwrap();
    rig.tick = rig.autopilot.new_tick();
    rig
}

/// Flies until the first flower is done; returns whether it was.
fn fly_to_first_flower(rig: &mut Rig) -> bool {
    for _ in 0..200 * 300 {
        let out = rig.step().unwrap();
        if out
            .events()
            .iter()
            .any(|e| matches!(e, Event::FlowerDone { .. }))
        {
            return true;
        }
    }
    false
}

#[test]
fn a_strip_that_shrinks_leaves_its_far_flowers_and_lands_where_told() {
    let mut rig = fleet_rig(field().x_max);
    let f = flowers();
    rig.autopilot.command(Command::Start).unwrap();
    assert!(fly_to_first_flower(&mut rig));
    // Not before where it is or flies to, nor to nowhere.
    let here = rig.autopilot.committed_x();
    assert!(here >= f[0].x - 0.2, "{here}");
    for bad in [here - 0.5, f64::NAN, -1.0] {
        let e = rig.autopilot.set_strip_end(bad).unwrap_err();
        assert!(
            e.to_string().contains("before where") || e.to_string().contains("finite x"),
            "{bad}: {e}"
        );
    }
    // A helper takes x > 3.8 (flower 2, at 4.5): it leaves the plan, and the drone lands at
    // (2, 2) inside its strip.
    rig.autopilot.set_strip_end(3.8).unwrap();
    assert_eq!(rig.autopilot.area().field.x_max, 3.8);
    assert!(rig.autopilot.frontier() <= 3.8);
    let home = Point3::new(2.0, 2.0, 0.0);
    rig.autopilot.set_landing(home).unwrap();
    assert!(
        rig.autopilot
            .set_landing(Point3::new(f64::INFINITY, 0.0, 0.0))
            .is_err()
    );
    let mut farthest = f64::NEG_INFINITY;
    for _ in 0..200 * 300 {
        let out = rig.step().unwrap();
        farthest = farthest.max(rig.position().x);
        if out.done {
            break;
        }
    }
    assert!(rig.autopilot.is_done());
    let done = done_at(&rig);
    assert_eq!(done.len(), 2, "{done:?}");
    assert!(done.iter().all(|p| (p - f[2]).norm() > 0.5), "{done:?}");
    // (The camera's footprint had reached past 3.8 before the shrink; the vehicle never did.)
    assert!(farthest < 3.8 + 0.2, "{farthest}");
    assert!(
        (rig.position().xy() - home.xy()).norm() < 0.2,
        "{}",
        rig.position()
    );
}

#[test]
fn a_strip_that_grows_flies_the_flowers_it_now_owns() {
    // Claim x ≤ 3.8: flower 2 (x = 4.5) is another drone's, until the strip grows.
    let mut rig = fleet_rig(3.8);
    rig.autopilot.command(Command::Start).unwrap();
    assert!(fly_to_first_flower(&mut rig));
    rig.autopilot.set_strip_end(field().x_max).unwrap();
    rig.fly(200 * 300);
    assert!(rig.autopilot.is_done());
    let done = done_at(&rig);
    assert_eq!(done.len(), 3, "{done:?}");
    // Without the growth it leaves flower 2.
    let mut rig = fleet_rig(3.8);
    rig.autopilot.command(Command::Start).unwrap();
    rig.fly(200 * 300);
    assert_eq!(done_at(&rig).len(), 2);
}

#[test]
fn a_zone_moves_and_bad_moves_are_refused() {
    let mut rig = Rig::new(false);
    rig.autopilot.add_zone(3, 2.5, 3.5).unwrap();
    rig.autopilot.move_zone(3, 4.0, 5.0).unwrap();
    let z = rig.autopilot.zones()[0];
    assert_eq!((z.id, z.from, z.to), (3, 4.0, 5.0));
    assert!(rig.autopilot.move_zone(4, 1.0, 2.0).is_err());
    assert!(rig.autopilot.move_zone(3, 2.0, 1.0).is_err());
    assert!(rig.autopilot.move_zone(3, f64::NAN, 1.0).is_err());
}

#[test]
fn a_hop_past_a_place_kept_out_of_goes_over_it() {
    // A lost vehicle on the ground halfway between flowers 0 and 1, kept 0.6 m clear of: the
    // flowers themselves lie 1.25 m from it.
    let at = Point3::new(2.25, 2.0, 0.05);
    let r = 0.6;
    let mut rig = Rig::new(false);
    rig.autopilot.keep_out(at, r).unwrap();
    rig.autopilot.command(Command::Start).unwrap();
    let mut closest = f64::INFINITY;
    let mut over = false;
    for _ in 0..200 * 300 {
        let out = rig.step().unwrap();
        let p = rig.position();
        let d = (p - at).norm();
        closest = closest.min(d);
        if (p.xy() - at.xy()).norm() < r {
            over = true;
        }
        if out.done {
            break;
        }
    }
    assert!(rig.autopilot.is_done());
    assert_eq!(done_at(&rig).len(), 3);
    // It passed over it (the straight path crosses it), never nearer than the radius (the
    // rig's model tracks within a few cm).
    assert!(over, "it never passed over the place");
    assert!(closest > r - 0.05, "{closest}");
}
