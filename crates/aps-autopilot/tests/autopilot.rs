//! The autopilot driven tick by tick without the simulator: the "world" here is the paper's
//! rigid-body model integrated with RK4 and a scripted camera that sees every flower in its
//! footprint exactly. Recorded ticks are played back into a fresh autopilot, and the operator's
//! commands are checked against what the vehicle does.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

mod common;

use aps_autopilot::{
    Autopilot, AutopilotError, AutopilotSettings, Checkpoint, Command, Event, MissionArea,
};
use aps_core::camera::{CameraFrame, Detection, DetectorSettings};
use aps_core::clock::MonotonicClock;
use aps_core::model::State;
use aps_core::vehicle::VehicleParams;
use common::*;
use nalgebra::{Point3, Vector3, Vector4};

#[test]
fn a_perception_mission_finds_visits_and_lands() {
    let mut rig = Rig::new(true);
    rig.autopilot.command(Command::Start).unwrap();
    rig.fly(200 * 200);
    let ev = rig.events();
    assert_eq!(ev.first(), Some(&Event::TakeOff));
    assert_eq!(ev.last(), Some(&Event::MissionDone));
    assert!(rig.autopilot.is_done());
    // The footprint at the survey altitude is about 5 m long: two survey points cover the row.
    assert_eq!(
        count(&ev, |e| matches!(e, Event::Survey { .. })),
        2,
        "{ev:?}"
    );
    assert!(rig.autopilot.frontier() >= field().x_max);
    // Every flower is detected once, then visited and settled at.
    assert_eq!(count(&ev, |e| matches!(e, Event::Detected { .. })), 3);
    let done: Vec<(u32, bool)> = ev
        .iter()
        .filter_map(|e| match e {
            Event::FlowerDone { candidate, settled } => Some((*candidate, *settled)),
            _ => None,
        })
        .collect();
    let mut ids: Vec<u32> = done.iter().map(|d| d.0).collect();
    ids.sort_unstable();
    assert_eq!(ids, vec![0, 1, 2], "{done:?}");
    assert!(done.iter().all(|d| d.1), "{done:?}");
    // Each candidate was detected before it was visited, and its pose is where the flower is.
    for (id, _) in &done {
        let detected = ev
            .iter()
            .position(|e| matches!(e, Event::Detected { candidate, .. } if candidate == id));
        let visited = ev
            .iter()
            .position(|e| matches!(e, Event::FlowerDone { candidate, .. } if candidate == id));
        assert!(detected < visited);
        let c = rig.autopilot.map().get(*id).unwrap();
        assert!(
            flowers().iter().any(|p| (p - c.position).norm() < 1e-9),
            "candidate {id} at {}",
            c.position
        );
    }
    // A dwell at each flower, and a plan before the first hop to one.
    assert_eq!(count(&ev, |e| matches!(e, Event::Pollinating { .. })), 3);
    assert!(count(&ev, |e| matches!(e, Event::PlanChanged { .. })) >= 1);
    // Landed at the end point (6, 2) on the ground.
    let p = rig.position();
    assert!(
        (p.x - 6.0).abs() < 0.1 && (p.y - 2.0).abs() < 0.1 && p.z < 0.15,
        "{p}"
    );
}

#[test]
fn recorded_estimates_and_frames_replay_to_the_same_commands_and_events() {
    let mut rig = Rig::new(true);
    rig.autopilot.command(Command::Start).unwrap();
    rig.fly(200 * 200);
    // A fresh autopilot fed the recorded inputs alone (no model, no camera).
    let mut replay = new_autopilot(true, &[]);
    let mut out = replay.new_tick();
    replay.command(Command::Start).unwrap();
    for (i, rec) in rig.log.iter().enumerate() {
        let cf = rec
            .frame
            .as_ref()
            .map(|(camera, d)| CameraFrame::of_detections(*camera, d));
        replay
            .tick(
                rec.time,
                &rec.estimate,
                cf.as_ref(),
                &MonotonicClock::new(),
                &mut out,
            )
            .unwrap();
        assert_eq!(out.motors, rec.motors, "tick {i}");
        let events: Vec<Event> = out
            .events()
            .iter()
            .map(|e| match e {
                // Wall times differ between runs.
                Event::PlanChanged { .. } => Event::PlanChanged { seconds: 0.0 },
                e => *e,
            })
            .collect();
        let recorded: Vec<Event> = rec
            .events
            .iter()
            .map(|e| match e {
                Event::PlanChanged { .. } => Event::PlanChanged { seconds: 0.0 },
                e => *e,
            })
            .collect();
        assert_eq!(events, recorded, "tick {i}");
    }
    assert!(replay.is_done());
}

#[test]
fn pause_hovers_in_place_and_start_resumes() {
    let mut rig = Rig::new(false);
    rig.autopilot.command(Command::Start).unwrap();
    for _ in 0..300 {
        rig.step().unwrap();
    }
    rig.autopilot.command(Command::Pause).unwrap();
    rig.step().unwrap();
    assert!(rig.events().contains(&Event::Paused));
    // After the stopping hop (and its settling) it holds still.
    for _ in 0..(200 * 5) {
        rig.step().unwrap();
    }
    let held = rig.position();
    for _ in 0..(200 * 3) {
        rig.step().unwrap();
        assert!(
            (rig.position() - held).norm() < 0.02,
            "drifted while paused"
        );
    }
    let done_before = count(&rig.events(), |e| matches!(e, Event::FlowerDone { .. }));
    // Start resumes the mission; it ends with every flower done.
    rig.autopilot.command(Command::Start).unwrap();
    rig.fly(200 * 200);
    let ev = rig.events();
    assert_eq!(count(&ev, |e| matches!(e, Event::FlowerDone { .. })), 3);
    assert!(done_before < 3);
    assert_eq!(ev.last(), Some(&Event::MissionDone));
}

#[test]
fn return_home_lands_at_the_take_off_point_and_land_lands_below() {
    let mut rig = Rig::new(false);
    rig.autopilot.command(Command::Start).unwrap();
    for _ in 0..(200 * 8) {
        rig.step().unwrap();
    }
    assert!(rig.position().x > 0.5, "it has left the start");
    rig.autopilot.command(Command::ReturnHome).unwrap();
    rig.fly(200 * 120);
    let p = rig.position();
    assert!(
        (p.x - 0.0).abs() < 0.1 && (p.y - 2.0).abs() < 0.1 && p.z < 0.15,
        "home is (0, 2): {p}"
    );
    assert!(rig.events().contains(&Event::ReturningHome));

    let mut rig = Rig::new(false);
    rig.autopilot.command(Command::Start).unwrap();
    for _ in 0..(200 * 8) {
        rig.step().unwrap();
    }
    let above = rig.position();
    rig.autopilot.command(Command::Land).unwrap();
    rig.fly(200 * 60);
    let p = rig.position();
    assert!(
        (p.xy() - above.xy()).norm() < 0.3 && p.z < 0.15,
        "landed at {p}, from above {above}"
    );
    // After landing every command is refused.
    for c in [
        Command::Start,
        Command::Pause,
        Command::ReturnHome,
        Command::Land,
    ] {
        assert!(matches!(
            rig.autopilot.command(c),
            Err(AutopilotError::Command { .. })
        ));
    }
}

#[test]
fn commands_that_make_no_sense_are_refused() {
    let mut a = new_autopilot(true, &[]);
    let mut out = a.new_tick();
    for c in [Command::Pause, Command::ReturnHome, Command::Land] {
        let e = a.command(c).unwrap_err();
        assert!(e.to_string().contains("has not taken off"), "{e}");
    }
    // Before take-off the motors stay off.
    a.tick(0.0, &start_state(), None, &MonotonicClock::new(), &mut out)
        .unwrap();
    assert_eq!(out.motors, Vector4::zeros());
    a.command(Command::Start).unwrap();
    a.tick(0.0, &start_state(), None, &MonotonicClock::new(), &mut out)
        .unwrap();
    let e = a.command(Command::Start).unwrap_err();
    assert!(e.to_string().contains("already flying"), "{e}");
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let mut a = new_autopilot(true, &[]);
    let mut out = a.new_tick();
    a.command(Command::Start).unwrap();
    let clock = MonotonicClock::new();
    let mut x = start_state();
    x[4] = f64::NAN;
    assert!(matches!(
        a.tick(0.0, &x, None, &clock, &mut out),
        Err(AutopilotError::Input(_))
    ));
    assert!(
        a.tick(f64::INFINITY, &start_state(), None, &clock, &mut out)
            .is_err()
    );
    let d = [Detection {
        id: 0,
        offset: Vector3::new(f64::NAN, 0.0, -1.0),
    }];
    let frame = CameraFrame::of_detections(Point3::new(0.0, 2.0, 1.0), &d);
    let e = a
        .tick(0.0, &start_state(), Some(&frame), &clock, &mut out)
        .unwrap_err();
    assert!(e.to_string().contains("detection 0"), "{e}");
    // Bad settings.
    for s in [
        AutopilotSettings {
            standoff: -1.0,
            ..AutopilotSettings::default()
        },
        AutopilotSettings {
            dwell: f64::NAN,
            ..AutopilotSettings::default()
        },
        AutopilotSettings {
            max_candidates: 0,
            ..AutopilotSettings::default()
        },
    ] {
        let r = Autopilot::new(
            &VehicleParams::paper(),
            s,
            &DetectorSettings::default(),
            MissionArea::new(field(), None, None),
            &[],
            &start_state(),
        );
        assert!(matches!(r, Err(AutopilotError::Setting { .. })));
    }
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
        /// Any sequence of estimates and detections, however wild, gives commands or errors:
        /// never a panic, never a non-finite motor command.
        #[test]
        fn arbitrary_inputs_never_panic(
            steps in proptest::collection::vec(
                (proptest::array::uniform12(-50.0f64..50.0), any::<bool>(), -20.0f64..20.0, -20.0f64..20.0),
                1..60,
            )
        ) {
            let mut a = new_autopilot(true, &[]);
            let mut out = a.new_tick();
            a.command(Command::Start).unwrap();
            let clock = MonotonicClock::new();
            for (i, (x, seen, dx, dy)) in steps.iter().enumerate() {
                let x = State::from_column_slice(x);
                let d = [Detection { id: i as u64, offset: Vector3::new(*dx, *dy, -x[2].abs() - 0.3) }];
                let frame = CameraFrame::of_detections(Point3::new(x[0], x[1], x[2]), &d);
                let f = seen.then_some(&frame);
                if a.tick(i as f64 * a.period(), &x, f, &clock, &mut out).is_ok() {
                    prop_assert!(out.motors.iter().all(|m| m.is_finite()));
                }
            }
        }
    }
}

/// Flies `rig` to its first flower done, then restarts its autopilot from the checkpoint of
/// that tick; returns the events before and the reports the checkpoint holds (which the
/// resumed autopilot repeats in its first tick).
fn restart_after_first_flower(rig: &mut Rig, perception: bool) -> (Vec<Event>, Vec<Event>) {
    for _ in 0..200 * 200 {
        rig.step().unwrap();
        if rig
            .tick
            .events()
            .iter()
            .any(|e| matches!(e, Event::FlowerDone { .. }))
        {
            break;
        }
    }
    let before = rig.events();
    assert_eq!(count(&before, |e| matches!(e, Event::FlowerDone { .. })), 1);
    let json = serde_json::to_string(&rig.autopilot.checkpoint()).unwrap();
    let checkpoint: Checkpoint = serde_json::from_str(&json).unwrap();
    assert!(checkpoint.started && !checkpoint.done);
    assert_eq!(checkpoint.visited.len(), 1);
    // Written ahead of the answer, the checkpoint keeps that tick's flower done to repeat it.
    let reports: Vec<Event> = checkpoint.reports.iter().map(|r| r.event()).collect();
    assert!(
        reports
            .iter()
            .any(|e| matches!(e, Event::FlowerDone { .. })),
        "{reports:?}"
    );
    rig.autopilot = resumed(perception, &checkpoint, &rig.x).unwrap();
    rig.log.clear();
    (before, reports)
}

fn known_flowers(perception: bool) -> Vec<aps_core::flowers::Flower> {
    if perception {
        return Vec::new();
    }
    flowers()
        .iter()
        .enumerate()
        .map(|(i, p)| aps_core::flowers::Flower {
            id: i as u32,
            position: *p,
        })
        .collect()
}

/// The paper's vehicle's autopilot over [`field`] resumed from `checkpoint` at `x`.
fn resumed(
    perception: bool,
    checkpoint: &Checkpoint,
    x: &State,
) -> Result<Autopilot, AutopilotError> {
    Autopilot::resume(
        &VehicleParams::paper(),
        AutopilotSettings {
            perception: perception.into(),
            ..AutopilotSettings::default()
        },
        &DetectorSettings::default(),
        MissionArea::new(field(), None, None),
        &known_flowers(perception),
        checkpoint,
        x,
    )
}

fn done_ids(ev: &[Event]) -> Vec<u32> {
    ev.iter()
        .filter_map(|e| match e {
            Event::FlowerDone { candidate, .. } => Some(*candidate),
            _ => None,
        })
        .collect()
}

#[test]
fn a_resumed_autopilot_finishes_without_revisiting_a_flower() {
    for perception in [true, false] {
        let mut rig = Rig::new(perception);
        rig.autopilot.command(Command::Start).unwrap();
        let (before, reports) = restart_after_first_flower(&mut rig, perception);
        // No Start command: a checkpoint of a flying mission resumes flying.
        rig.fly(200 * 200);
        let all = rig.events();
        // It first repeats the checkpoint's reports (the answer carrying them may not have
        // left), then goes on with what is new.
        assert_eq!(&all[..reports.len()], reports.as_slice(), "{all:?}");
        let after = all[reports.len()..].to_vec();
        assert!(!after.contains(&Event::TakeOff), "{after:?}");
        assert_eq!(after.last(), Some(&Event::MissionDone));
        let mut ids = done_ids(&before);
        ids.extend(done_ids(&after));
        let mut sorted = ids.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, vec![0, 1, 2], "perception {perception}: {ids:?}");
        // With perception, the candidates found before the restart are not detected again.
        if perception {
            let again: Vec<u32> = after
                .iter()
                .filter_map(|e| match e {
                    Event::Detected { candidate, .. } => Some(*candidate),
                    _ => None,
                })
                .collect();
            let first: Vec<u32> = before
                .iter()
                .filter_map(|e| match e {
                    Event::Detected { candidate, .. } => Some(*candidate),
                    _ => None,
                })
                .collect();
            assert!(
                again.iter().all(|c| !first.contains(c)),
                "{first:?} {again:?}"
            );
        }
    }
}

#[test]
fn checkpoints_that_do_not_fit_the_mission_are_refused() {
    let mut rig = Rig::new(true);
    rig.autopilot.command(Command::Start).unwrap();
    let _ = restart_after_first_flower(&mut rig, true).0;
    let good = rig.autopilot.checkpoint();
    let resume = |c: &Checkpoint, perception: bool| resumed(perception, c, &start_state());
    assert!(resume(&good, true).is_ok());
    let mut cases: Vec<(Checkpoint, bool, &str)> = Vec::new();
    let mut c = good.clone();
    c.version = 99;
    cases.push((c, true, "version 99"));
    cases.push((good.clone(), false, "with perception"));
    let mut c = good.clone();
    c.visited.push(77);
    cases.push((c, true, "candidate 77"));
    let mut c = good.clone();
    c.candidates[0].position[0] = f64::NAN;
    cases.push((c, true, "non-finite"));
    let mut c = good.clone();
    c.candidates.swap(0, 1);
    cases.push((c, true, "numbered"));
    let mut c = good.clone();
    c.time = f64::INFINITY;
    cases.push((c, true, "mission time"));
    let mut c = good.clone();
    c.reports.push(aps_autopilot::Report::FlowerDone {
        candidate: 88,
        settled: true,
    });
    cases.push((c, true, "reports candidate 88"));
    let mut c = good.clone();
    c.started = false;
    c.reports.push(aps_autopilot::Report::TakeOff);
    cases.push((c, true, "reports a take-off"));
    for (c, perception, needle) in cases {
        match resume(&c, perception) {
            Err(e @ AutopilotError::Checkpoint(_)) => {
                assert!(e.to_string().contains(needle), "{e} (expected {needle})")
            }
            other => panic!("expected a checkpoint error with {needle}, got {other:?}"),
        }
    }
    // A whole-map checkpoint of another field.
    let mut rig = Rig::new(false);
    rig.autopilot.command(Command::Start).unwrap();
    let _ = restart_after_first_flower(&mut rig, false).0;
    let mut c = rig.autopilot.checkpoint();
    c.candidates[1].position[1] += 1.0;
    let e = resume(&c, false).unwrap_err();
    assert!(e.to_string().contains("not this mission's"), "{e}");
}

#[test]
fn a_checkpoint_of_the_take_off_tick_makes_the_resumed_autopilot_repeat_the_take_off() {
    // With the whole map, the take-off tick also starts the first hop (a checkpoint is
    // written); a kill before its answer leaves a world that never heard of the take-off.
    let mut rig = Rig::new(false);
    rig.autopilot.command(Command::Start).unwrap();
    rig.step().unwrap();
    assert!(rig.tick.events().contains(&Event::TakeOff));
    let json = serde_json::to_string(&rig.autopilot.checkpoint()).unwrap();
    let checkpoint: Checkpoint = serde_json::from_str(&json).unwrap();
    assert!(checkpoint.started);
    assert!(
        checkpoint.reports.contains(&aps_autopilot::Report::TakeOff),
        "{:?}",
        checkpoint.reports
    );
    rig.autopilot = resumed(false, &checkpoint, &rig.x).unwrap();
    // A second start is refused (it is flying), and the first tick repeats the take-off.
    assert!(rig.autopilot.command(Command::Start).is_err());
    rig.step().unwrap();
    assert!(
        rig.tick.events().contains(&Event::TakeOff),
        "{:?}",
        rig.tick.events()
    );
    rig.step().unwrap();
    assert!(!rig.tick.events().contains(&Event::TakeOff));
}

#[test]
fn a_retraction_no_event_reports_moves_the_revision_a_checkpoint_writer_watches() {
    // A flower seen and confirmed, then gone (a ghost: the camera keeps predicting it and no
    // longer sees it): the map retracts its candidate without an event of progress. The
    // revision must move in that very tick, so that the node writes a checkpoint (a resumed
    // autopilot that missed a retraction or an absorption would fly there again).
    let mut rig = Rig::new(true);
    rig.autopilot.command(Command::Start).unwrap();
    let mut ghost = None;
    let mut retractions = 0;
    for _ in 0..200 * 120 {
        let (before, retracted_before) = (
            rig.autopilot.revision(),
            rig.autopilot
                .map()
                .candidates()
                .iter()
                .filter(|c| c.retracted)
                .count(),
        );
        let out = rig.step().unwrap();
        let retracted = rig
            .autopilot
            .map()
            .candidates()
            .iter()
            .filter(|c| c.retracted)
            .count();
        if retracted > retracted_before {
            retractions += 1;
            assert!(
                rig.autopilot.revision() > before,
                "a candidate was retracted and the revision stayed at {before}"
            );
        } else {
            assert_eq!(rig.autopilot.revision(), before, "moved with no retraction");
        }
        if ghost.is_none()
            && let Some(Event::Detected { candidate, .. }) = rig
                .tick
                .events()
                .iter()
                .find(|e| matches!(e, Event::Detected { .. }))
        {
            // The first flower confirmed vanishes from the world.
            let c = *candidate;
            let p = rig.autopilot.map().get(c).unwrap().position;
            rig.flowers.retain(|f| (f.x - p.x).hypot(f.y - p.y) > 0.05);
            ghost = Some(c);
        }
        if out.done {
            break;
        }
    }
    assert!(ghost.is_some(), "no flower was confirmed");
    assert!(retractions >= 1, "the ghost {ghost:?} was never retracted");
}

#[test]
fn a_candidate_not_seen_from_close_by_is_dropped_at_its_pose_not_visited() {
    // Seen from the survey altitude only: at its pose the camera sees nothing there.
    let mut rig = Rig::new(true);
    let ghost = Point3::new(3.0, 1.0, 0.2);
    rig.ghosts.push(ghost);
    rig.autopilot.command(Command::Start).unwrap();
    rig.fly(200 * 300);
    let ev = rig.events();
    let dropped: Vec<u32> = ev
        .iter()
        .filter_map(|e| match e {
            Event::NotThere { candidate } => Some(*candidate),
            _ => None,
        })
        .collect();
    // (Seen again from the next survey point, it makes a candidate again, dropped again.)
    assert!((1..=2).contains(&dropped.len()), "{ev:?}");
    for id in &dropped {
        let c = rig.autopilot.map().get(*id).unwrap();
        assert!((c.position - ghost).norm() < 0.05, "{c:?}");
        assert!(c.retracted && !c.confirmed, "{c:?}");
        assert!(!rig.autopilot.planner().plan().contains(id));
    }
    // Every flower visited once, the ghost never.
    let done = done_at(&rig);
    assert_eq!(done.len(), 3, "{done:?}");
    for f in flowers() {
        assert_eq!(done.iter().filter(|p| (*p - f).norm() < 0.01).count(), 1);
    }
    assert!(rig.autopilot.is_done());
}

#[test]
fn a_flower_another_drone_pollinated_is_not_flown_to() {
    let mut rig = Rig::new(true);
    let f = flowers();
    // Another drone's broadcast, a centimetre from the flower (within revisit_radius).
    rig.autopilot
        .peer_visited(f[1] + Vector3::new(0.01, 0.0, 0.0))
        .unwrap();
    assert_eq!(rig.autopilot.peer_visits().len(), 1);
    rig.autopilot.command(Command::Start).unwrap();
    rig.fly(200 * 300);
    let done = done_at(&rig);
    assert_eq!(done.len(), 2, "{done:?}");
    assert!(done.iter().all(|p| (p - f[1]).norm() > 0.5), "{done:?}");
    assert!(rig.autopilot.is_done());
    // Bad broadcasts are refused with a reason.
    let e = rig
        .autopilot
        .peer_visited(Point3::new(f64::NAN, 0.0, 0.0))
        .unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
}

#[test]
fn a_flower_in_a_place_kept_out_of_is_never_flown_to() {
    for perception in [false, true] {
        let mut rig = Rig::new(perception);
        let f = flowers();
        // A lost vehicle 0.3 m from flower 2, kept 0.5 m clear of.
        rig.autopilot
            .keep_out(f[2] + Vector3::new(0.3, 0.0, -0.2), 0.5)
            .unwrap();
        assert_eq!(rig.autopilot.kept_out().len(), 1);
        rig.autopilot.command(Command::Start).unwrap();
        rig.fly(200 * 300);
        let done = done_at(&rig);
        assert_eq!(done.len(), 2, "perception {perception}: {done:?}");
        assert!(done.iter().all(|p| (p - f[2]).norm() > 0.5), "{done:?}");
        // No hop aimed within the place either.
        for e in rig.events() {
            if let Event::HopStarted { target, .. } = e {
                let d = (target.xy() - (f[2] + Vector3::new(0.3, 0.0, 0.0)).xy()).norm();
                assert!(d > 0.5, "perception {perception}: a hop to {target}");
            }
        }
        assert!(rig.autopilot.is_done());
    }
    let mut rig = Rig::new(false);
    for bad in [
        (Point3::new(f64::NAN, 0.0, 0.0), 1.0),
        (Point3::origin(), -1.0),
    ] {
        let e = rig.autopilot.keep_out(bad.0, bad.1).unwrap_err();
        assert!(e.to_string().contains("finite point and a distance"), "{e}");
    }
    for _ in 0..aps_autopilot::MAX_KEEP_OUT {
        rig.autopilot.keep_out(Point3::origin(), 0.1).unwrap();
    }
    let e = rig.autopilot.keep_out(Point3::origin(), 0.1).unwrap_err();
    assert!(e.to_string().contains("more than"), "{e}");
}

#[test]
fn a_far_first_flower_is_flown_to_after_a_vertical_lift_off() {
    // With the whole map known, the first hop from the ground goes to flower 0, 1.8 m away:
    // straight up first (a sideways hop off the ground tilts the airframe about its contact).
    let mut rig = Rig::new(false);
    rig.autopilot.command(Command::Start).unwrap();
    rig.fly(200 * 300);
    let hops: Vec<Point3<f64>> = rig
        .events()
        .iter()
        .filter_map(|e| match e {
            Event::HopStarted { target, .. } => Some(*target),
            _ => None,
        })
        .collect();
    let start = start_state();
    let up = hops[0];
    assert!(
        (up.x - start[0]).abs() < 0.05 && (up.y - start[1]).abs() < 0.05,
        "{up}"
    );
    assert!(up.z >= 0.5 - 1e-9, "{up}");
    assert!(
        (hops[1].xy() - flowers()[0].xy()).norm() < 0.01,
        "{:?}",
        &hops[..2]
    );
    assert!(aps_autopilot::LIFT_OFF_REACH < (flowers()[0].xy() - up.xy()).norm());
    assert_eq!(done_at(&rig).len(), 3);
}

#[test]
fn a_hop_into_a_zone_not_held_waits_for_it_and_the_zone_is_given_back_after() {
    let mut rig = Rig::new(false);
    let f = flowers();
    // A neighbour's zone about x = 3 (flower 1 lies in it).
    rig.autopilot.add_zone(7, 2.5, 3.5).unwrap();
    rig.autopilot.command(Command::Start).unwrap();
    let mut waited = 0;
    let mut granted_at = None;
    for k in 0..200 * 300 {
        let out = rig.step().unwrap();
        let z = rig.autopilot.zones()[0];
        if z.wanted {
            waited += 1;
            if waited == 400 {
                // 2 s of waiting: the neighbour gives the zone up.
                rig.autopilot.grant_zone(7).unwrap();
                granted_at = Some(k);
            }
        }
        // Never inside the zone without holding it (the rig's model tracks closely).
        let x = rig.position().x;
        if !z.held {
            assert!(
                !(2.6..=3.4).contains(&x),
                "at x = {x} without the zone (tick {k})"
            );
        }
        if out.done {
            break;
        }
    }
    let granted_at = granted_at.expect("it waited for the zone");
    assert!(rig.autopilot.is_done());
    let ev = rig.events();
    assert_eq!(
        count(&ev, |e| matches!(e, Event::Waiting { zone: 7 })),
        1,
        "{ev:?}"
    );
    // No hop towards flower 1 started before the grant; all three were pollinated once.
    let first_to_1 = rig
        .log
        .iter()
        .position(|t| {
            t.events.iter().any(|e| {
                matches!(e, Event::HopStarted { target, .. } if (target.xy() - f[1].xy()).norm() < 0.01)
            })
        })
        .unwrap();
    assert!(
        first_to_1 as u64 > granted_at,
        "{first_to_1} vs {granted_at}"
    );
    assert_eq!(done_at(&rig).len(), 3);
    // Landed away from it: given back.
    assert!(!rig.autopilot.zones()[0].held);
    // Bad zones are refused.
    for (id, a, b) in [(1, 3.0, 2.0), (1, f64::NAN, 1.0), (7, 0.0, 1.0)] {
        assert!(
            rig.autopilot.add_zone(id, a, b).is_err(),
            "({id}, {a}, {b})"
        );
    }
    assert!(rig.autopilot.grant_zone(99).is_err());
}
