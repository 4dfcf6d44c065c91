//! The runtime in lock step: the world and the autopilot on two threads, talking
//! only through iceoryx2, give the same mission as the in-process loop. Each test has its own
//! bus configuration (prefix and root directory), so tests run in parallel and leave nothing
//! behind.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use aps_autopilot::Autopilot;
use aps_core::clock::MonotonicClock;
use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_core::vehicle::{Vehicle, VehicleParams};
use aps_runtime::autopilot_node::{AutopilotNode, NodeEnd};
use aps_runtime::bus::{Bus, BusConfig};
use aps_runtime::world_node::{Failsafe, WorldNode};
use aps_sim::mission::{MissionSettings, MissionSummary, NoObserver, SimSide};

fn settings(perception: bool, seed: u64) -> MissionSettings {
    let mut s = MissionSettings {
        seed,
        field: Some(FieldBounds::new(8.0, 4.0)),
        record_timings: false,
        ..MissionSettings::default()
    };
    s.autopilot.perception = perception.into();
    s
}

/// An isolated bus configuration: its own prefix and a fresh root directory, both removed on
/// drop (iceoryx2 keeps a 16-byte management segment per prefix in /dev/shm).
struct Isolated {
    cfg: BusConfig,
    _dir: tempfile::TempDir,
}

impl Drop for Isolated {
    fn drop(&mut self) {
        if let Ok(entries) = std::fs::read_dir("/dev/shm") {
            for e in entries.flatten() {
                if e.file_name()
                    .to_string_lossy()
                    .starts_with(&self.cfg.prefix)
                {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
}

fn isolated(tag: &str) -> Isolated {
    let dir = tempfile::tempdir().unwrap();
    Isolated {
        cfg: BusConfig {
            prefix: format!("apst_{tag}_{}_", std::process::id()),
            root: Some(dir.path().to_path_buf()),
        },
        _dir: dir,
    }
}

/// The mission flown by a world node here and an autopilot node on another thread.
fn over_ipc(map: &FlowerMap, s: &MissionSettings, tag: &str) -> MissionSummary {
    let iso = isolated(tag);
    let cfg = iso.cfg.clone();
    let mission = 0x5eed_0000 + s.seed;
    let vehicle = Vehicle::new(VehicleParams::paper()).unwrap();
    let period = s.autopilot.pilot.tracker.period();
    let (mut sim, area, x0) = SimSide::new(&vehicle, map, s, period).unwrap();
    let known = if s.autopilot.perception.is_on() {
        Vec::new()
    } else {
        map.flowers().to_vec()
    };
    let (acfg, asettings, avehicle, detector) = (
        cfg.clone(),
        s.autopilot.clone(),
        vehicle.clone(),
        s.detector,
    );
    let pilot = std::thread::spawn(move || {
        let bus = Bus::new(mission, "autopilot", &acfg).unwrap();
        let mut node = AutopilotNode::new(&bus).unwrap();
        let mut autopilot =
            Autopilot::new(&avehicle, asettings, &detector, area, &known, &x0).unwrap();
        let stop = AtomicBool::new(false);
        node.run(
            &mut autopilot,
            &MonotonicClock::new(),
            &stop,
            Duration::from_secs(20),
            Duration::from_millis(50),
        )
        .unwrap()
    });
    let bus = Bus::new(mission, "world", &cfg).unwrap();
    let mut world = WorldNode::new(bus, Failsafe::default()).unwrap();
    let stop = AtomicBool::new(false);
    let end = world
        .run(
            &mut sim,
            &stop,
            Duration::from_secs(10),
            Duration::from_secs(20),
            &mut NoObserver,
        )
        .unwrap();
    assert_eq!(pilot.join().unwrap(), NodeEnd::Done);
    drop(world);
    sim.finish(end, 0.0, &mut NoObserver)
}

fn in_process(map: &FlowerMap, s: &MissionSettings) -> MissionSummary {
    aps_sim::mission::fly(&VehicleParams::paper(), map, s).unwrap()
}

#[test]
fn lock_step_over_iceoryx2_equals_the_in_process_mission() {
    for (perception, seed) in [(false, 2), (true, 3)] {
        let s = settings(perception, seed);
        let map = FlowerMap::uniform(6, FieldBounds::new(8.0, 4.0), 0.2, seed).unwrap();
        let reference = in_process(&map, &s);
        let ipc = over_ipc(&map, &s, &format!("eq{seed}"));
        assert_eq!(ipc, reference, "perception {perception}");
        assert!(reference.pollinated >= 5, "{reference:?}");
    }
    let left = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .filter(|e| {
                    let n = e.file_name().to_string_lossy().into_owned();
                    n.starts_with(&format!("apst_eq2_{}_", std::process::id()))
                        || n.starts_with(&format!("apst_eq3_{}_", std::process::id()))
                })
                .count()
        })
        .unwrap_or(0);
    assert_eq!(left, 0, "shared memory left behind");
}

#[test]
fn the_log_stream_reassembles_large_records_and_counts_what_a_slow_recorder_lost() {
    use aps_runtime::msg::{RECORD_BUFFER, RECORD_BYTES};
    use aps_runtime::records::{Record, RecordReceiver, RecordSender};
    use aps_sim::mission::Event;
    let iso = isolated("records");
    let bus = Bus::new(7, "world-records", &iso.cfg).unwrap();
    let mut tx = RecordSender::new(&bus).unwrap();
    let mut rx = RecordReceiver::new(&bus).unwrap();
    assert_eq!(tx.recorders(), 1);
    // A record of several parts (a long plan), NaN and a tagged enum: all survive exactly.
    let order: Vec<nalgebra::Point3<f64>> = (0..400)
        .map(|i| nalgebra::Point3::new(i as f64 * 0.1, 1.0 / 3.0, 0.2))
        .collect();
    let plan = Record::Plan {
        time: 1.5,
        candidates: (0..400).map(|i| (i, order[i as usize])).collect(),
        order: order.clone(),
    };
    let missed = Record::Event {
        time: 2.0,
        event: Event::Missed {
            flower: None,
            candidate: 3,
            error: f64::NAN,
        },
    };
    let mut encoded = Vec::new();
    ciborium::into_writer(&plan, &mut encoded).unwrap();
    assert!(
        encoded.len() > 2 * RECORD_BYTES,
        "the plan record must need several parts"
    );
    tx.send(&plan);
    tx.send(&missed);
    assert_eq!(rx.try_recv().unwrap(), Some(plan.clone()));
    match rx.try_recv().unwrap() {
        Some(Record::Event {
            event: Event::Missed {
                error, candidate, ..
            },
            ..
        }) => assert!(error.is_nan() && candidate == 3),
        other => panic!("{other:?}"),
    }
    assert_eq!(rx.try_recv().unwrap(), None);
    // A recorder that does not read while the buffer overflows loses the oldest parts, says how
    // many, and goes on with the next whole record.
    for k in 0..RECORD_BUFFER + 100 {
        tx.send(&Record::Progress {
            time: k as f64,
            handled: k,
            known: 0,
            frontier: 0.0,
        });
    }
    tx.send(&plan);
    let mut got = Vec::new();
    while let Some(r) = rx.try_recv().unwrap() {
        got.push(r);
    }
    assert!(rx.lost_parts() >= 100, "lost {}", rx.lost_parts());
    assert_eq!(got.last(), Some(&plan));
    assert!(matches!(got[0], Record::Progress { handled, .. } if handled >= 100));
    assert!(tx.error().is_none());
}
