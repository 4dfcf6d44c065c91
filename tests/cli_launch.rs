//! `aps launch` and `aps node`: the mission as processes (world, autopilot, recorder) over
//! iceoryx2, in lock step; a launched mission writes what `aps mission` writes, MCAP included.

use crate::harness::{run, run_line, stderr};
use crate::late_beats::{assert_same_summary, failsafe_lines, undisturbed};

#[test]
fn r11_launch_in_lock_step_writes_what_the_in_process_mission_writes() {
    let _bus = crate::harness::isolated_bus("launch_eq");
    let dir = tempfile::tempdir().unwrap();
    launch_writes_what_mission_writes(dir.path(), &["--flowers", "5", "--seed", "4"]);
}

/// Flies `opts` (with `--repeatable --quiet`) by `aps launch` into `dir/launch` and by `aps
/// mission` into `dir/mission`, asserts that they wrote the same files, byte for byte, and
/// returns the launched mission's summary.
pub(crate) fn launch_writes_what_mission_writes(
    dir: &std::path::Path,
    opts: &[&str],
) -> serde_json::Value {
    let (a, b) = (dir.join("launch"), dir.join("mission"));
    let fly = |command: &str, out: &std::path::Path| {
        let _ = std::fs::remove_dir_all(out);
        let mut args = vec![
            command,
            "--repeatable",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(opts);
        let o = run(&args);
        assert!(o.status.success(), "aps {command}: {}", stderr(&o));
        stderr(&o)
    };
    let launched = undisturbed("aps launch", || {
        let err = fly("launch", &a);
        (err.clone(), err)
    });
    fly("mission", &b);
    // The failsafe's lines of the launch, if any: the first thing to read when they differ.
    let why = format!(
        "(the launch's failsafe lines: {:?})",
        failsafe_lines(&launched)
    );
    assert_same_summary(&a, &b, &format!("aps launch vs aps mission {why}"));
    for f in ["mission.mcap", "field.svg", "mission.toml"] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs between aps launch and aps mission {why}"
        );
    }
    serde_json::from_slice(&std::fs::read(a.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn launch_carries_camera_images_over_the_bus_and_writes_what_the_in_process_mission_writes() {
    // `perception = "images"` over iceoryx2: the world node draws the frames and publishes
    // them (1000 px: 3 MB each), the autopilot node's onboard detector finds the flowers.
    let _bus = crate::harness::isolated_bus("launch_images");
    let dir = tempfile::tempdir().unwrap();
    let cfg = crate::harness::write_file(
        dir.path().join("images.toml"),
        "seed = 3\n[field]\nflowers = 4\nlength = 6.0\nwidth = 2.0\n[mission.images]\npixels = 1000\n",
    );
    let cfg = cfg.to_str().unwrap();
    let opts = ["--config", cfg, "--perception", "images"];
    let summary = launch_writes_what_mission_writes(dir.path(), &opts);
    eprintln!(
        "launched on images: {} of 4 pollinated, {} frames",
        summary["pollinated"], summary["camera_images"]
    );
    assert_eq!(summary["perception"], "images");
    assert!(summary["camera_images"].as_u64().unwrap() > 10, "{summary}");
    assert!(summary["pollinated"].as_u64().unwrap() >= 1, "{summary}");
    // In real time the frames cannot be drawn in their period here: refused with the reason.
    let real = dir.path().join("real");
    let mut args = vec!["launch", "--quiet", "--out", real.to_str().unwrap()];
    args.extend_from_slice(&opts);
    args.extend_from_slice(&["--clock", "real-time"]);
    let o = run(&args);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("lock step"), "{}", stderr(&o));
}

#[test]
fn r11_a_world_node_without_an_autopilot_says_so_and_fails() {
    let _bus = crate::harness::isolated_bus("no_pilot");
    let dir = tempfile::tempdir().unwrap();
    let o = run_line(
        "node world --mission-id 987654321 --deadline 0.2 --connect 0.6 --flowers 3 --quiet --out {}",
        &[dir.path().join("w").to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("autopilot did not answer"),
        "{}",
        stderr(&o)
    );
}

/// `aps node <which>` of mission `id` over `flowers` generated flowers (seed `seed`), writing
/// into `out`, its standard error captured.
fn node(
    which: &str,
    id: &str,
    flowers: &str,
    seed: &str,
    out: &std::path::Path,
    extra: &[&str],
) -> std::process::Child {
    crate::harness::aps()
        .args([
            "node",
            which,
            "--mission-id",
            id,
            "--flowers",
            flowers,
            "--seed",
            seed,
        ])
        .args(extra)
        .args(["--repeatable", "--quiet", "--out"])
        .arg(out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// `aps mission`'s outputs for `opts` into `out`.
fn mission_into(out: &std::path::Path, opts: &[&str]) {
    let mut args = vec![
        "mission",
        "--repeatable",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(opts);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn r11_two_missions_at_once_never_see_each_other() {
    let _bus = crate::harness::isolated_bus("two");
    let dir = tempfile::tempdir().unwrap();
    // One spins before sleeping (the default), the other only sleeps on events: same outcome.
    let spawn = |name: &str, seed: &str| {
        let spin = if name == "a" { "100" } else { "0" };
        let _ = std::fs::remove_dir_all(dir.path().join(name));
        crate::harness::aps()
            .args([
                "launch",
                "--flowers",
                "4",
                "--seed",
                seed,
                "--repeatable",
                "--quiet",
                "--spin-us",
                spin,
            ])
            .arg("--out")
            .arg(dir.path().join(name))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    // Both at once, again if a late heartbeat (a loaded machine) was taken for a hang.
    let err = undisturbed("two launches at once", || {
        let (a, b) = (spawn("a", "1"), spawn("b", "2"));
        let mut err = String::new();
        for (child, name) in [(a, "a"), (b, "b")] {
            let o = crate::harness::finish(child, &format!("aps launch of mission {name}"));
            assert!(o.status.success(), "{}", stderr(&o));
            err.push_str(&stderr(&o));
        }
        (err.clone(), err)
    });
    for (name, seed) in [("a", "1"), ("b", "2")] {
        let reference = dir.path().join(format!("{name}-ref"));
        mission_into(&reference, &["--flowers", "4", "--seed", seed]);
        assert_same_summary(
            &dir.path().join(name),
            &reference,
            &format!(
                "mission {name} was disturbed by the other (the failsafe's lines: {:?})",
                failsafe_lines(&err)
            ),
        );
    }
}

#[test]
fn r11_a_start_after_a_killed_run_needs_no_clean_up() {
    let bus = crate::harness::isolated_bus("killed_run");
    let dir = tempfile::tempdir().unwrap();
    let id = format!("{}", 0x7e57_0000_u64 + u64::from(std::process::id()));
    let node = |which: &str, out: &str, flowers: &str, extra: &[&str]| {
        node(which, &id, flowers, "5", &dir.path().join(out), extra)
    };
    // A run killed with SIGKILL mid-flight (once its checkpoint has a handled flower) leaves
    // its shared memory and node records behind.
    let checkpoint = dir.path().join("killed.json");
    let cp = checkpoint.to_str().unwrap();
    let (mut w, mut a) = (
        node("world", "killed", "60", &[]),
        node("autopilot", "killed", "60", &["--checkpoint", cp]),
    );
    crate::harness::wait_for_a_visited_flower(&checkpoint);
    w.kill().unwrap();
    a.kill().unwrap();
    let _ = (w.wait(), a.wait());
    assert!(
        !dir.path().join("killed").join("summary.json").exists(),
        "the first run ended before it was killed"
    );
    // The nodes used this test's own bus: their records are in its root directory.
    assert!(
        std::fs::read_dir(bus.root()).unwrap().next().is_some(),
        "the killed nodes left nothing in {}",
        bus.root().display()
    );
    // The same mission id again: it starts and completes as if nothing had happened.
    let mut first = true;
    undisturbed("the run after the killed one", || {
        let _ = std::fs::remove_dir_all(dir.path().join("again"));
        let (w, a) = (
            node("world", "again", "4", &[]),
            node("autopilot", "again", "4", &[]),
        );
        let (wo, ao) = (
            crate::harness::finish(w, "the world node"),
            crate::harness::finish(a, "the autopilot node"),
        );
        assert!(wo.status.success(), "{}", stderr(&wo));
        assert!(ao.status.success(), "{}", stderr(&ao));
        // The clean-up this relies on happened, and was told (not swallowed), by the first
        // run after the killed one.
        let told = format!("{}{}", stderr(&wo), stderr(&ao));
        assert!(
            !std::mem::take(&mut first)
                || (told.contains("removed the records of") && told.contains("dead nodes")),
            "no node said it cleaned up the killed run: {told}"
        );
        ((), told)
    });
    let reference = dir.path().join("ref");
    mission_into(&reference, &["--flowers", "4", "--seed", "5"]);
    assert_same_summary(
        &dir.path().join("again"),
        &reference,
        "the run after the killed one",
    );
}

#[test]
fn r11_a_killed_autopilot_triggers_the_failsafe_which_holds_then_lands() {
    let _bus = crate::harness::isolated_bus("failsafe");
    let dir = tempfile::tempdir().unwrap();
    let id = format!("{}", 0xfa11_0000_u64 + u64::from(std::process::id()));
    let out = dir.path().join("w");
    // Killed (it kills itself with SIGKILL) while flying to its second flower.
    let (mut pilot, world) = (
        node(
            "autopilot",
            &id,
            "40",
            "6",
            &out,
            &["--kill-at", "flying:1"],
        ),
        node("world", &id, "40", "6", &out, &["--failsafe-hold", "2"]),
    );
    let o = crate::harness::finish(world, "the world node under the failsafe");
    let _ = pilot.kill();
    let _ = crate::harness::finish(pilot, "the killed autopilot node");
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let summary = summary_at(&out);
    assert_eq!(summary["end"]["kind"], "failsafe", "{summary}");
    assert_eq!(summary["failsafe_takeovers"], 1, "{summary}");
    let why = summary["end"]["reason"].as_str().unwrap();
    assert!(why.contains("died") && why.contains("landed"), "{why}");
    // The reaction time is reported (measured figures are in the note: no timing assertion in
    // a test that shares the machine with others).
    let ms: f64 = why
        .split_once("ms after the estimate")
        .and_then(|(before, _)| before.rsplit(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no reaction time in {why}"));
    assert!(ms.is_finite() && ms > 0.0, "{why}");
    // It held for the hold time (in real time: an autopilot could have come back) and landed
    // where it was, on the ground, without a crash.
    assert!(why.contains("for 2 s, then landed"), "{why}");
}

/// The pid of the child of `parent` whose command line contains `needle`.
fn child_with(parent: u32, needle: &str) -> Option<i32> {
    let children =
        std::fs::read_to_string(format!("/proc/{parent}/task/{parent}/children")).ok()?;
    children.split_whitespace().find_map(|pid| {
        let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        cmd.contains(needle).then(|| pid.parse().ok()).flatten()
    })
}

/// `aps launch <opts> --repeatable --quiet --out <out>`, its standard error captured.
fn launch_into(opts: &[&str], out: &std::path::Path) -> std::process::Child {
    crate::harness::aps()
        .arg("launch")
        .args(opts)
        .args(["--repeatable", "--quiet", "--out"])
        .arg(out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// The pid of `launch`'s node whose command line contains `needle`, once it exists and
/// `ready()` holds (at most 60 s).
/// The recorder node of `launch` once the log it writes into `out` holds more than `bytes`.
fn recorder_past(
    launch: &std::process::Child,
    out: &std::path::Path,
    bytes: u64,
) -> nix::unistd::Pid {
    let log = out.join("mission.mcap");
    let written = || std::fs::metadata(&log).map(|m| m.len()).unwrap_or(0) > bytes;
    node_of(launch, "node recorder", written)
}

fn node_of(
    launch: &std::process::Child,
    needle: &str,
    ready: impl Fn() -> bool,
) -> nix::unistd::Pid {
    let t0 = std::time::Instant::now();
    loop {
        if let Some(pid) = child_with(launch.id(), needle)
            && ready()
        {
            return nix::unistd::Pid::from_raw(pid);
        }
        assert!(t0.elapsed().as_secs() < 60, "no `{needle}` node appeared");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// A `ready` condition for [`node_of`]: the autopilot of `launch` has checkpointed a handled
/// flower and the mission is not over (mid-flight, whatever the machine's speed: a 12-flower
/// mission in lock step now takes less than the 1.5 s these tests once waited).
fn after_first_flower(launch: &std::process::Child) -> impl Fn() -> bool {
    move || checkpoint_of(launch).is_some_and(|c| c["done"] == false && visited(&c) > 0)
}

/// The checkpoint of `launch`'s autopilot node (the file its `--checkpoint` names), once it can
/// be read.
fn checkpoint_of(launch: &std::process::Child) -> Option<serde_json::Value> {
    let pid = child_with(launch.id(), "node autopilot")?;
    let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
    let args: Vec<String> = cmd
        .split(|&b| b == 0)
        .map(|a| String::from_utf8_lossy(a).into_owned())
        .collect();
    let path = args
        .iter()
        .position(|a| a == "--checkpoint")
        .and_then(|i| args.get(i + 1))?;
    std::fs::read(path)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
}

/// The flowers a checkpoint has visited.
fn visited(checkpoint: &serde_json::Value) -> usize {
    checkpoint["visited"].as_array().map_or(0, Vec::len)
}

/// The summary a mission wrote into `out`.
fn summary_at(out: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap()
}

/// Waits for `launch`: its exit code and its standard error.
fn finished(launch: std::process::Child) -> (Option<i32>, String) {
    let o = crate::harness::finish(launch, "aps launch");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn r11_launch_restarts_a_killed_autopilot_which_resumes_without_revisiting() {
    let _bus = crate::harness::isolated_bus("restart");
    use nix::sys::signal::{Signal, kill};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("resumed");
    let opts = ["--flowers", "12", "--seed", "6"];
    let mut args = opts.to_vec();
    args.extend(["--failsafe-hold", "30"]);
    let launch = launch_into(&args, &out);
    // Mid-flight: after the first flower (the checkpoint has some progress to keep).
    let pilot = node_of(&launch, "node autopilot", after_first_flower(&launch));
    kill(pilot, Signal::SIGKILL).unwrap();
    let (code, err) = finished(launch);
    assert_eq!(code, Some(0), "{err}");
    for said in [
        "failsafe:",
        "restarting it from its checkpoint",
        "resuming from",
    ] {
        assert!(err.contains(said), "no `{said}` in:\n{err}");
    }
    let summary = summary_at(&out);
    assert_eq!(summary["end"]["kind"], "completed", "{summary}");
    let events = crate::faults::json_messages(&out.join("mission.mcap"), "/aps/events");
    crate::faults::assert_takeovers(&events, &summary, 1, "a killed autopilot restarted");
    // No flower visited twice, and as many pollinated as without the fault.
    crate::harness::assert_visited_once(&summary, "launch");
    assert_eq!(summary["duplicates_visited"], 0, "{summary}");
    let reference = dir.path().join("ref");
    mission_into(&reference, &opts);
    let expected = summary_at(&reference);
    assert_eq!(summary["pollinated"], expected["pollinated"], "{summary}");
    assert_ne!(summary, expected, "the fault left no trace");
}

#[test]
fn r11_an_interrupt_or_a_termination_request_to_launch_reaches_both_nodes_which_stop_cleanly() {
    let _bus = crate::harness::isolated_bus("sigint");
    use nix::sys::signal::{Signal, kill};
    let dir = tempfile::tempdir().unwrap();
    // SIGINT (Ctrl-C) or SIGTERM (a service manager's stop) to `aps launch` alone, not to its
    // process group as a terminal would.
    for signal in [Signal::SIGINT, Signal::SIGTERM] {
        let out = dir.path().join(format!("stopped-{signal:?}"));
        let launch = launch_into(&["--flowers", "40", "--seed", "3"], &out);
        // Mid-flight: once a flower is handled.
        let _ = node_of(&launch, "node autopilot", after_first_flower(&launch));
        let pid = nix::unistd::Pid::from_raw(i32::try_from(launch.id()).unwrap());
        kill(pid, signal).unwrap();
        let (code, err) = finished(launch);
        assert_eq!(code, Some(130), "{signal:?}: {err}");
        // The world wrote its outputs, ended as interrupted (not a failsafe, not a restart).
        let summary = summary_at(&out);
        assert_eq!(
            summary["end"]["kind"], "interrupted",
            "{signal:?}: {summary}"
        );
        assert!(!err.contains("restarting"), "{signal:?}: {err}");
    }
}

#[test]
fn r24_a_killed_launcher_takes_its_nodes_with_it_and_the_world_keeps_its_outputs() {
    let _bus = crate::harness::isolated_bus("orphans");
    use nix::sys::signal::{Signal, kill};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("orphaned");
    let launch = launch_into(&["--flowers", "40", "--seed", "3"], &out);
    let pilot = node_of(&launch, "node autopilot", after_first_flower(&launch));
    let nodes: Vec<i32> = ["node world", "node recorder"]
        .iter()
        .filter_map(|n| child_with(launch.id(), n))
        .chain([pilot.as_raw()])
        .collect();
    assert_eq!(nodes.len(), 3, "the three nodes");
    // SIGKILL: `aps launch` forwards nothing. Its nodes see their parent gone and stop as on
    // a termination request (once: the world then finishes its outputs, as interrupted).
    let pid = nix::unistd::Pid::from_raw(i32::try_from(launch.id()).unwrap());
    kill(pid, Signal::SIGKILL).unwrap();
    // `finished` returns once every holder of launch's standard error, the nodes, is gone.
    let (code, err) = finished(launch);
    assert_eq!(code, None, "killed by a signal: {err}");
    let gone = |pid: i32| {
        std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .map(|s| {
                s.rsplit(')')
                    .next()
                    .is_some_and(|r| r.trim_start().starts_with('Z'))
            })
            .unwrap_or(true)
    };
    for n in nodes {
        assert!(gone(n), "node {n} outlived its launcher: {err}");
    }
    let summary = summary_at(&out);
    assert_eq!(summary["end"]["kind"], "interrupted", "{summary}");
}

/// The messages of an MCAP file a stream reader recovers (all of a complete file; those of
/// the complete chunks of a file whose writer was killed), as (channel topic, log time).
fn recovered(path: &std::path::Path) -> Vec<(String, u64)> {
    let bytes = std::fs::read(path).unwrap();
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        match m {
            Ok(m) => out.push((m.channel.topic.clone(), m.log_time)),
            Err(_) => break,
        }
    }
    out
}

#[test]
fn r11_launch_writes_the_log_through_a_recorder_node_which_may_die_and_restart() {
    let _bus = crate::harness::isolated_bus("recorder");
    use nix::sys::signal::{Signal, kill};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("logged");
    let launch = launch_into(&["--flowers", "40", "--seed", "4"], &out);
    // Kill the recorder once its file holds a few complete chunks.
    let first = out.join("mission.mcap");
    let recorder = recorder_past(&launch, &out, 400_000);
    kill(recorder, Signal::SIGKILL).unwrap();
    let (code, err) = finished(launch);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("restarting it into mission.1.mcap"), "{err}");
    let summary = summary_at(&out);
    assert_eq!(summary["end"]["kind"], "completed", "{summary}");
    // The killed recorder's file: its complete chunks are readable, in time order.
    let a = recovered(&first);
    assert!(a.len() > 100, "{} messages recovered", a.len());
    assert!(a.windows(2).all(|w| w[0].1 <= w[1].1));
    // The restarted recorder's file is complete (footer and summary) and goes on from later.
    let second = out.join("mission.1.mcap");
    let bytes = std::fs::read(&second).unwrap();
    assert!(
        bytes.ends_with(b"\x89MCAP0\r\n"),
        "mission.1.mcap is not finished"
    );
    let index = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(
        index
            .metadata_indexes
            .iter()
            .any(|m| m.name == "aps.summary")
    );
    let b = recovered(&second);
    let last_a = a.iter().map(|m| m.1).max().unwrap();
    let first_pose_b = b
        .iter()
        .filter(|m| m.0 == "/drone/pose")
        .map(|m| m.1)
        .min()
        .unwrap();
    assert!(first_pose_b > last_a, "{first_pose_b} ≤ {last_a}");
    // The gap between the two files is at most the killed recorder's unfinished chunk (chunks
    // close every 10 s of mission time): the world paused for the new recorder and sent it
    // its recent records again, so nothing else is missing.
    let gap = (first_pose_b - last_a) as f64 * 1e-9;
    eprintln!("log gap between mission.mcap and mission.1.mcap: {gap:.3} s of mission time");
    assert!(gap <= 10.0 + 0.05, "a gap of {gap:.3} s between the files");
    assert_eq!(summary["log_records_lost"], 0, "{summary}");
    // The mission's end (landing) is in the second file.
    let end = (summary["mission_time"].as_f64().unwrap() * 1e9) as u64;
    assert!(b.iter().any(|m| m.1 + 1_000_000_000 >= end));
}

/// `aps launch` in real time over a small field (2 flowers, 12 m × 4 m) at `speed`; returns the
/// summary and the wall time.
fn real_time(dir: &std::path::Path, name: &str, speed: &str) -> (serde_json::Value, f64) {
    let config = crate::harness::write_file(
        dir.join("small.toml"),
        "[field]\nflowers = 2\nlength = 12.0\nwidth = 4.0\n",
    );
    let out = dir.join(name);
    let t0 = std::time::Instant::now();
    let o = crate::harness::aps()
        .arg("launch")
        .arg("--config")
        .arg(&config)
        .args(["--seed", "1", "--clock", "real-time", "--speed", speed])
        .args(["--repeatable", "--quiet", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let o = crate::harness::finish(o, "aps launch in real time");
    let wall = t0.elapsed().as_secs_f64();
    let summary = std::fs::read(out.join("summary.json"))
        .unwrap_or_else(|_| panic!("no summary: {}", String::from_utf8_lossy(&o.stderr)));
    (serde_json::from_slice(&summary).unwrap(), wall)
}

#[test]
fn r11_real_time_paces_to_the_wall_clock_and_counts_late_commands() {
    let _bus = crate::harness::isolated_bus("real_time");
    let dir = tempfile::tempdir().unwrap();
    // Four times real time: the world never runs ahead of the wall clock.
    let (s, wall) = real_time(dir.path(), "x4", "4");
    let mission = s["mission_time"].as_f64().unwrap();
    assert!(mission > 5.0, "{s}");
    // (The last 0.5 s, motors off on the ground, are simulated at once.)
    assert!(
        wall >= (mission - 0.5) / 4.0,
        "{mission} s of mission in {wall} s of wall time"
    );
    assert!(s["late_commands"].is_u64(), "{s}");
    // Fifty times real time leaves the autopilot 0.1 ms a period: it cannot keep up, and every
    // period it misses is counted, whatever becomes of the flight.
    let (s, _) = real_time(dir.path(), "x50", "50");
    assert!(s["late_commands"].as_u64().unwrap() > 10, "{s}");
}

#[test]
fn r11_a_stopped_autopilot_is_noticed_by_its_heartbeat_and_takes_over_again_when_continued() {
    let _bus = crate::harness::isolated_bus("heartbeat");
    use nix::sys::signal::{Signal, kill};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("stopped");
    let launch = launch_into(&["--flowers", "12", "--seed", "6"], &out);
    let pilot = node_of(&launch, "node autopilot", after_first_flower(&launch));
    // Hung (as far as the world can tell) for half a second: alive, but silent.
    kill(pilot, Signal::SIGSTOP).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(500));
    kill(pilot, Signal::SIGCONT).unwrap();
    let (code, err) = finished(launch);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("stopped beating"), "{err}");
    assert!(err.contains("it has the vehicle again"), "{err}");
    assert!(
        !err.contains("restarting"),
        "the stopped node was not restarted: {err}"
    );
    let summary = summary_at(&out);
    assert_eq!(summary["end"]["kind"], "completed", "{summary}");
    let events = crate::faults::json_messages(&out.join("mission.mcap"), "/aps/events");
    crate::faults::assert_takeovers(&events, &summary, 1, "a stopped autopilot continued");
    assert_eq!(summary["duplicates_visited"], 0, "{summary}");
}

#[test]
fn r24_a_recorder_that_falls_behind_makes_the_mission_exit_5_and_the_summary_count_it() {
    let _bus = crate::harness::isolated_bus("lossy");
    use nix::sys::signal::{Signal, kill};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lossy");
    let launch = launch_into(&["--flowers", "40", "--seed", "4"], &out);
    // Stopped (SIGSTOP) once it has written a little, while the world flies 8 more flowers:
    // alive, so the world goes on, and its buffer of 1024 parts overflows. 8 flowers are about
    // 45 s of mission time (227 s for the 40), over 2 000 samples at 50 Hz, however fast the
    // machine flies them (a fixed 2 s stop overflowed only on a fast, idle machine: a
    // fresh-clone CI sent fewer than 1024 parts in it and lost none).
    let first = out.join("mission.mcap");
    let recorder = recorder_past(&launch, &out, 10_000);
    kill(recorder, Signal::SIGSTOP).unwrap();
    let flown = || checkpoint_of(&launch).map_or(0, |c| visited(&c));
    let (v0, t0) = (flown(), std::time::Instant::now());
    while flown() < v0 + 8 {
        assert!(
            t0.elapsed().as_secs() < 300,
            "the world flew fewer than 8 flowers in 300 s with the recorder stopped"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    kill(recorder, Signal::SIGCONT).unwrap();
    let (code, err) = finished(launch);
    assert_eq!(code, Some(5), "{err}");
    assert!(err.contains("lost"), "{err}");
    let summary = summary_at(&out);
    assert_eq!(summary["end"]["kind"], "completed", "{summary}");
    let lost = summary["log_records_lost"].as_u64().unwrap();
    assert!(lost > 0, "{summary}");
    // The file says so too: its summary and a metadata record of the loss.
    let bytes = std::fs::read(&first).unwrap();
    let index = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(
        index
            .metadata_indexes
            .iter()
            .any(|m| m.name == "aps.log_loss"),
        "no aps.log_loss in the file"
    );
    assert!(!out.join("mission.mcap.loss.json").exists());
}

#[test]
fn r24_in_real_time_records_sent_while_no_recorder_lives_are_counted_lost() {
    let _bus = crate::harness::isolated_bus("rt_lossy");
    use nix::sys::signal::{Signal, kill};
    let dir = tempfile::tempdir().unwrap();
    let config = crate::harness::write_file(
        dir.path().join("small.toml"),
        "[field]\nflowers = 3\nlength = 12.0\nwidth = 4.0\n",
    );
    let out = dir.path().join("rt");
    let cfg = config.to_str().unwrap();
    let launch = launch_into(
        &[
            "--config",
            cfg,
            "--seed",
            "1",
            "--clock",
            "real-time",
            "--speed",
            "2",
        ],
        &out,
    );
    // Mid-flight: once the file holds its first complete chunk (10 s of mission time), so
    // that the world is sending records when the recorder dies (not in the take-off
    // hand-shake, when none are sent).
    let recorder = recorder_past(&launch, &out, 20_000);
    // `aps launch` restarts a dead recorder within tens of milliseconds, which may be before
    // the world sends another record (then nothing is lost, rightly counted 0: a fresh-clone
    // CI run saw it). Held (SIGSTOP) for 300 ms, it cannot: the world flies on meanwhile, and
    // what it sends reaches no recorder.
    let supervisor = nix::unistd::Pid::from_raw(launch.id() as i32);
    kill(supervisor, Signal::SIGSTOP).unwrap();
    kill(recorder, Signal::SIGKILL).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    kill(supervisor, Signal::SIGCONT).unwrap();
    let (code, err) = finished(launch);
    // Real time cannot pause for the restarted recorder: what was sent meanwhile is lost, and
    // counted.
    assert!(err.contains("restarting it into mission.1.mcap"), "{err}");
    let summary = summary_at(&out);
    let lost = summary["log_records_lost"].as_u64().unwrap();
    assert!(lost > 0, "{summary}");
    assert_eq!(code, Some(5), "{err}");
}
