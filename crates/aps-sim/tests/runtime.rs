//! The runtime in lock step (feature `ipc`): the world and the autopilot on two threads, talking
//! only through iceoryx2, give the same mission as the in-process loop. Each test has its own
//! bus configuration (prefix and root directory), so tests run in parallel and leave nothing
//! behind.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use aps_autopilot::Autopilot;
use aps_autopilot::node::{AutopilotNode, NodeEnd};
use aps_core::clock::MonotonicClock;
use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_core::ipc::bus::{Bus, BusConfig};
use aps_core::vehicle::{Vehicle, VehicleParams};
use aps_sim::mission::{MissionSettings, MissionSummary, NoObserver, SimSide, fly_mission};
use aps_sim::runtime::{Failsafe, WorldNode};

fn settings(perception: bool, seed: u64) -> MissionSettings {
    let mut s = MissionSettings {
        seed,
        field: Some(FieldBounds::new(8.0, 4.0)),
        record_timings: false,
        ..MissionSettings::default()
    };
    s.autopilot.perception = perception;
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
    let known = if s.autopilot.perception {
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
    fly_mission(
        &VehicleParams::paper(),
        map,
        s,
        &MonotonicClock::new(),
        None,
        &mut NoObserver,
    )
    .unwrap()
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
