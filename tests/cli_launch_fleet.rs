//! `aps launch --drones K`: a fleet as processes — one world node and K autopilot nodes over
//! iceoryx2, one mission id. Flown in lock step it writes what `aps mission --drones K` writes,
//! byte for byte (the fleet's orders reach each autopilot at the tick they would in process);
//! a drone whose node dies is landed by the world's failsafe and its part taken over.

use crate::cli_launch::launch_writes_what_mission_writes;
use crate::harness::{run, stderr, stdout};

/// Perception, three drones, the middle one lost at 30 s: boundary zones passed as tokens,
/// pollinated flowers broadcast, the lost drone's strip flown again by a neighbour (a new
/// sortie ordered over the bus) and the drones that are done helping the others.
#[test]
fn r27_launch_flies_a_perception_fleet_as_processes_as_the_in_process_fleet_flies() {
    let _bus = crate::harness::isolated_bus("fleet_perception");
    let dir = tempfile::tempdir().unwrap();
    let v = launch_writes_what_mission_writes(
        dir.path(),
        &["--drones", "3", "--lose", "1@30", "--seed", "3"],
    );
    assert_eq!(v["end"]["kind"], "completed", "{v}");
    assert_eq!(v["drones"][1]["end"]["kind"], "failsafe", "{v}");
    // Its strip was flown again by the others (a sortie ordered over the bus): nearly every
    // flower is pollinated, none twice.
    let (done, all) = (
        v["pollinated"].as_u64().unwrap(),
        v["flowers_in_field"].as_u64().unwrap(),
    );
    assert!(done as f64 >= 0.95 * all as f64, "{done} of {all}: {v}");
    assert_eq!(v["duplicates"], 0, "{v}");
}

/// A known map, three drones, one lost at 30 s: the bands between the strips as a second
/// wave, and the lost drone's remaining flowers sent to its neighbours as sorties of known
/// flowers.
#[test]
fn r27_launch_flies_a_known_map_fleet_as_processes_as_the_in_process_fleet_flies() {
    let _bus = crate::harness::isolated_bus("fleet_known");
    let dir = tempfile::tempdir().unwrap();
    let v = launch_writes_what_mission_writes(
        dir.path(),
        &[
            "--drones",
            "3",
            "--no-perception",
            "--lose",
            "1@30",
            "--seed",
            "5",
        ],
    );
    assert_eq!(v["end"]["kind"], "completed", "{v}");
    assert_eq!(v["duplicates"], 0, "{v}");
}

/// Drone 1's node kills itself (SIGKILL) on its way to its fourth flower: the world notices
/// it dead, its failsafe lands the vehicle, the others keep out of it and fly its part.
#[test]
fn r27_a_fleet_drone_whose_node_dies_is_landed_and_its_part_taken_over() {
    let _bus = crate::harness::isolated_bus("fleet_kill");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("killed");
    let args = [
        "launch",
        "--drones",
        "3",
        "--kill-at",
        "flying:3",
        "--fault-drone",
        "1",
        "--repeatable",
        "--quiet",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = run(&args);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("drone 1's autopilot node failed") && err.contains("drone 1: failsafe: "),
        "{err}"
    );
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["end"]["kind"], "completed", "{v}");
    let lost = &v["drones"][1];
    assert_eq!(lost["end"]["kind"], "failsafe", "{v}");
    assert!(
        lost["end"]["reason"].as_str().unwrap().contains("died"),
        "{v}"
    );
    assert_eq!(lost["pollinated"], 3, "{v}");
    // Its part was flown by the others: the fleet pollinates (nearly) every flower, once.
    let (done, all) = (
        v["pollinated"].as_u64().unwrap(),
        v["flowers_in_field"].as_u64().unwrap(),
    );
    assert!(done as f64 >= 0.95 * all as f64, "{done} of {all}: {v}");
    assert_eq!(v["duplicates"], 0, "{v}");
    assert_eq!(v["separation_violations"], 0, "{v}");
    assert_eq!(v["collisions"], 0, "{v}");
}

/// What a fleet over the bus does not fly yet is refused before take-off, saying what to do.
#[test]
fn r27_a_fleet_over_the_bus_refuses_what_it_cannot_fly() {
    let _bus = crate::harness::isolated_bus("fleet_refusals");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rt");
    let o = run(&[
        "launch",
        "--drones",
        "2",
        "--clock",
        "real-time",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("lock step only"), "{}", stderr(&o));
    let o = run(&[
        "node",
        "autopilot",
        "--mission-id",
        "7",
        "--drones",
        "2",
        "--quiet",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("needs --drone I"), "{}", stderr(&o));
    let o = run(&["launch", "--drones", "0"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("from 1 to 64"), "{}", stderr(&o));
}

/// A battery over the bus: the state of charge travels in the estimate message, and a launched
/// mission on a battery too small for it (swapped at home, then on) writes what `aps mission`
/// writes, for one drone and for a fleet of two.
#[test]
fn r27_a_battery_flies_over_the_bus_as_in_process() {
    let _bus = crate::harness::isolated_bus("battery_bus");
    let dir = tempfile::tempdir().unwrap();
    let cfg = crate::harness::write_file(
        dir.path().join("battery.toml"),
        "[field]\nflowers = 20\nlength = 20.0\nwidth = 6.0\n\n\
         [mission.autopilot.battery]\ncapacity_wh = 0.8\n",
    );
    let cfg = cfg.to_str().unwrap();
    let one = launch_writes_what_mission_writes(
        &dir.path().join("one"),
        &["--config", cfg, "--no-perception", "--seed", "2"],
    );
    assert_eq!(one["pollinated"], 20, "{one}");
    assert!(one["battery_swaps"].as_u64().unwrap() >= 1, "{one}");
    let two = launch_writes_what_mission_writes(
        &dir.path().join("two"),
        &["--config", cfg, "--drones", "2", "--seed", "2"],
    );
    assert_eq!(two["end"]["kind"], "completed", "{two}");
}

/// Ctrl-C to `aps launch --drones 3` mid-flight: forwarded once to every node (they are in a
/// process group of their own, so a terminal's Ctrl-C reaches the launcher alone); the world
/// ends the fleet's mission and writes its outputs, and the autopilots answer on until it tells
/// them to leave, so that none is taken for lost.
#[test]
fn r27_an_interrupt_to_a_fleet_launch_stops_every_node_cleanly() {
    let _bus = crate::harness::isolated_bus("fleet_interrupt");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("int");
    let launch = crate::harness::aps()
        .args([
            "launch",
            "--drones",
            "3",
            "--repeatable",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Mid-flight: the world's log (a temporary file until the end) has grown.
    let t0 = std::time::Instant::now();
    let flying = || {
        std::fs::read_dir(&out).ok().is_some_and(|d| {
            d.flatten().any(|e| {
                e.file_name().to_string_lossy().contains("mission.mcap.tmp")
                    && e.metadata().is_ok_and(|m| m.len() > 200_000)
            })
        })
    };
    while !flying() {
        assert!(t0.elapsed().as_secs() < 60, "the fleet never flew");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let pid = nix::unistd::Pid::from_raw(i32::try_from(launch.id()).unwrap());
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).unwrap();
    let o = crate::harness::finish(launch, "the interrupted fleet launch");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(!err.contains("failsafe: "), "{err}");
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(v["end"]["kind"], "interrupted", "{v}");
    assert!(out.join("mission.mcap").exists());
}

/// `perception = "images"` over the bus for a fleet: each world node draws its drone's frames
/// and publishes them on the drone's images topic; each autopilot node's onboard detector finds
/// the flowers; the outputs are the in-process fleet's, byte for byte.
#[test]
fn r27_launch_carries_each_drones_camera_images_as_the_in_process_fleet_flies() {
    let _bus = crate::harness::isolated_bus("fleet_images");
    let dir = tempfile::tempdir().unwrap();
    let cfg = crate::harness::write_file(
        dir.path().join("images.toml"),
        "seed = 3\n[field]\nflowers = 6\nlength = 10.0\nwidth = 2.0\n[mission.images]\npixels = 1000\n",
    );
    let v = launch_writes_what_mission_writes(
        dir.path(),
        &[
            "--config",
            cfg.to_str().unwrap(),
            "--perception",
            "images",
            "--drones",
            "2",
        ],
    );
    for d in v["drones"].as_array().unwrap() {
        assert_eq!(d["perception"], "images", "{v}");
        assert!(d["camera_images"].as_u64().unwrap() > 10, "{v}");
    }
    assert!(v["pollinated"].as_u64().unwrap() >= 3, "{v}");
}
