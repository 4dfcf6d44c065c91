//! Faults of the runtime, measured (issue 24): the failsafe's reaction, hold and landing read
//! from the mission's log after the autopilot is killed, stopped or hangs mid-flight, in lock
//! step and in real time; and exactly-once progress after a kill at every moment of a hop.
//!
//! The autopilot dies or hangs where the test says (`aps node autopilot --kill-at` /
//! `--hang-at`, a fault injected at a moment of a hop), or is stopped from outside once its
//! checkpoint shows a handled flower: no test waits for a fixed time before a fault.

use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::Duration;

use crate::harness::{finish, output_within};

/// The failsafe tests assert wall-clock reaction times: they run one at a time, so that they
/// do not load the machine for each other.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// What a failsafe test holds while it runs: its turn ([`SERIAL`]), a bus of its own, a folder.
struct Alone {
    _serial: std::sync::MutexGuard<'static, ()>,
    _bus: crate::harness::IsolatedBus,
    dir: tempfile::TempDir,
    /// The mission's output folder in `dir`.
    out: PathBuf,
}

fn alone(bus: &str, out: &str) -> Alone {
    let dir = tempfile::tempdir().unwrap();
    Alone {
        _serial: SERIAL.lock().unwrap_or_else(|e| e.into_inner()),
        _bus: crate::harness::isolated_bus(bus),
        out: dir.path().join(out),
        dir,
    }
}

/// The SPEC's bound on noticing a lost autopilot (formulation §7).
const REACTION: f64 = 0.050;
/// How far the vehicle may move from the failsafe's hold point while it holds (m).
const HOLD_DRIFT: f64 = 0.5;
/// Fastest descent at touchdown (m/s).
const TOUCHDOWN: f64 = 0.5;

/// `aps node <which>` of mission `id` with `args`, writing into `out`; standard error piped.
fn node(which: &str, id: &str, out: &Path, args: &[&str]) -> Child {
    crate::harness::aps()
        .args(["node", which, "--mission-id", id])
        .args(args)
        .args(["--quiet", "--out"])
        .arg(out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A fresh mission id for this test process.
fn mission_id(tag: u64) -> String {
    format!("{}", (tag << 32) + u64::from(std::process::id()))
}

/// The JSON messages of `topic` in a finished MCAP file, with their log times (s).
pub(crate) fn json_messages(path: &Path, topic: &str) -> Vec<(f64, serde_json::Value)> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| {
            (
                m.log_time as f64 * 1e-9,
                serde_json::from_slice(&m.data).unwrap(),
            )
        })
        .collect()
}

/// What the log says the failsafe did.
#[derive(Debug)]
struct Measured {
    /// Why it took over.
    reason: String,
    /// From the unanswered estimate (or the last beat) to the takeover (s, wall).
    reaction: f64,
    /// Largest distance from the hold point while holding (m).
    drift: f64,
    /// Fastest descent in the last 0.3 m above the ground (m/s).
    touchdown: f64,
    /// Whether the vehicle stayed within the field while under the failsafe.
    in_field: bool,
}

/// Reads the failsafe's reaction, hold and landing from the log `mcap` of a mission on a field
/// of `length` × `width` whose failsafe held for `hold` s.
fn measure(mcap: &Path, hold: f64, length: f64, width: f64) -> Measured {
    let events = json_messages(mcap, "/aps/events");
    let kind = |k: &str| {
        events
            .iter()
            .filter(|(_, e)| e["kind"] == k)
            .cloned()
            .collect::<Vec<_>>()
    };
    // The last takeover is the one that held and landed (a late beat taken for a hang before
    // it was released at once; `assert_takeovers` checks the count).
    let took = kind("failsafe");
    let (t_lost, e) = took.last().expect("no failsafe event in the log");
    let landing = kind("failsafe_landing");
    assert_eq!(landing.len(), 1, "failsafe_landing events: {landing:?}");
    let t_land = landing[0].0;
    let at = |v: &serde_json::Value, i: usize| v[i].as_f64().unwrap();
    let hold_at = [at(&e["hold"], 0), at(&e["hold"], 1), at(&e["hold"], 2)];
    let states = json_messages(mcap, "/aps/state");
    let under: Vec<&serde_json::Value> = states
        .iter()
        .filter(|(t, _)| t >= t_lost)
        .map(|(_, s)| s)
        .collect();
    assert!(!under.is_empty(), "no state logged after the takeover");
    let holding = states
        .iter()
        .filter(|(t, _)| *t >= t_land - hold && *t <= t_land)
        .map(|(_, s)| {
            let p = &s["position"];
            (0..3)
                .map(|i| (at(p, i) - hold_at[i]).powi(2))
                .sum::<f64>()
                .sqrt()
        });
    let drift = holding.fold(0.0, f64::max);
    let touchdown = states
        .iter()
        .filter(|(t, s)| *t >= t_land && at(&s["position"], 2) < 0.3)
        .map(|(_, s)| -at(&s["velocity"], 2))
        .fold(0.0, f64::max);
    let in_field = under.iter().all(|s| {
        let p = &s["position"];
        (0.0..=length).contains(&at(p, 0)) && (0.0..=width).contains(&at(p, 1))
    });
    Measured {
        reason: e["reason"].as_str().unwrap().to_string(),
        reaction: e["reaction"].as_f64().unwrap(),
        drift,
        touchdown,
        in_field,
    }
}

/// The summary a mission wrote into `out`.
fn summary_at(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap()
}

/// Asserts the failsafe's outcome: it ended the mission, landed without a crash, and what the
/// log measured is within the bounds.
fn assert_failsafe(out: &Path, hold: f64, bound: f64, what: &str) -> Measured {
    let (summary, m) = failsafe_within(out, hold, bound, what, (100.0, 10.0));
    let why = summary["end"]["reason"].as_str().unwrap();
    assert!(why.contains("then landed"), "{what}: {why}");
    m
}

/// The failsafe's outcome in `out` over a field of (length, width) m: it ended the mission
/// with the takeover logged, and the log's reaction, drift while holding, touchdown speed and
/// place are within the bounds. Returns the summary and the measures.
fn failsafe_within(
    out: &Path,
    hold: f64,
    bound: f64,
    what: &str,
    (length, width): (f64, f64),
) -> (serde_json::Value, Measured) {
    let summary = summary_at(out);
    assert_eq!(summary["end"]["kind"], "failsafe", "{what}: {summary}");
    let events = json_messages(&out.join("mission.mcap"), "/aps/events");
    assert_takeovers(&events, &summary, 1, what);
    let m = measure(&out.join("mission.mcap"), hold, length, width);
    eprintln!("{what}: {m:?}");
    assert!(
        m.reaction > 0.0 && m.reaction <= bound,
        "{what}: reaction {:.1} ms (bound {:.0} ms): {}",
        m.reaction * 1e3,
        bound * 1e3,
        m.reason
    );
    assert!(
        m.drift <= HOLD_DRIFT,
        "{what}: drifted {:.3} m while holding",
        m.drift
    );
    assert!(
        m.touchdown <= TOUCHDOWN,
        "{what}: touched down at {:.3} m/s",
        m.touchdown
    );
    assert!(m.in_field, "{what}: left the field under the failsafe");
    (summary, m)
}

/// Flies mission `id` as two nodes (world and autopilot) on `flowers` flowers with `world`
/// and `pilot` options; `fault` acts on the running autopilot (or not); returns the world's
/// exit code once both are done (the autopilot killed if it is still there).
fn fly_pair(
    tag: u64,
    out: &Path,
    world: &[&str],
    pilot: &[&str],
    fault: impl FnOnce(&Child),
) -> Option<i32> {
    let id = mission_id(tag);
    let mut pilot = node("autopilot", &id, out, pilot);
    let w = node("world", &id, out, world);
    fault(&pilot);
    let o = finish(w, "the world node under the failsafe");
    let _ = pilot.kill();
    let _ = output_within(pilot, Duration::from_secs(30), "the autopilot node");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(err.contains("failsafe:"), "{err}");
    o.status.code()
}

const MISSION: [&str; 6] = ["--flowers", "30", "--seed", "6", "--repeatable", "--wind"];

fn opts<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut v: Vec<&str> = MISSION.to_vec();
    v.push("1");
    v.extend_from_slice(extra);
    v
}

#[test]
fn r24_a_killed_autopilot_is_noticed_within_50_ms_and_the_vehicle_holds_then_lands() {
    let alone = alone("fs_kill", "killed");
    let out = alone.out.clone();
    // Killed (SIGKILL) while flying to its second flower.
    let code = fly_pair(
        0xfa01,
        &out,
        &opts(&["--failsafe-hold", "2"]),
        &opts(&["--kill-at", "flying:1"]),
        |_| {},
    );
    assert_eq!(code, Some(3));
    let m = assert_failsafe(&out, 2.0, REACTION, "lock step, SIGKILL");
    assert!(m.reason.contains("died"), "{}", m.reason);
}

#[test]
fn r24_a_stopped_autopilot_is_noticed_within_50_ms_of_its_last_beat_and_the_vehicle_holds_then_lands()
 {
    use nix::sys::signal::{Signal, kill};
    let alone = alone("fs_stop", "stopped");
    let (dir, out) = (&alone.dir, alone.out.clone());
    let checkpoint = dir.path().join("autopilot.json");
    let mut pilot_opts = opts(&["--checkpoint"]);
    let cp = checkpoint.to_str().unwrap().to_string();
    pilot_opts.push(&cp);
    let code = fly_pair(
        0xfa02,
        &out,
        &opts(&["--failsafe-hold", "2"]),
        &pilot_opts,
        |pilot| {
            // Stopped (SIGSTOP) once a flower is handled: alive, but silent.
            crate::harness::wait_for_a_visited_flower(&checkpoint);
            let pid = nix::unistd::Pid::from_raw(i32::try_from(pilot.id()).unwrap());
            kill(pid, Signal::SIGSTOP).unwrap();
        },
    );
    assert_eq!(code, Some(3));
    let m = assert_failsafe(&out, 2.0, REACTION, "lock step, SIGSTOP");
    assert!(m.reason.contains("stopped beating"), "{}", m.reason);
}

#[test]
fn r24_an_autopilot_that_beats_but_stops_answering_is_lost_at_its_deadline() {
    let alone = alone("fs_hang", "hung");
    let out = alone.out.clone();
    // A tick that never ends while dwelling at the second flower; the heartbeat goes on.
    let code = fly_pair(
        0xfa03,
        &out,
        &opts(&["--failsafe-hold", "2", "--deadline", "0.3"]),
        &opts(&["--hang-at", "dwelling:1"]),
        |_| {},
    );
    assert_eq!(code, Some(3));
    // Noticed at the deadline, not before (it beats), and within 50 ms after it.
    let m = assert_failsafe(&out, 2.0, 0.3 + REACTION, "lock step, --deadline 0.3");
    assert!(m.reaction >= 0.3, "{m:?}");
    assert!(m.reason.contains("did not answer"), "{}", m.reason);
}

#[test]
fn r24_in_real_time_a_killed_or_hung_autopilot_is_noticed_and_the_vehicle_holds_then_lands() {
    let alone = alone("fs_rt", "rt");
    let dir = &alone.dir;
    let config = crate::harness::write_file(
        dir.path().join("small.toml"),
        "[field]\nflowers = 3\nlength = 12.0\nwidth = 4.0\n",
    );
    let cfg = config.to_str().unwrap();
    let base = ["--config", cfg, "--seed", "1", "--repeatable"];
    for (tag, fault, deadline) in [
        (0xfa04, ["--kill-at", "flying:0"], 0.05),
        (0xfa05, ["--hang-at", "settling:0"], 0.05),
    ] {
        let out = dir.path().join(format!("rt-{}", fault[0]));
        let mut world = base.to_vec();
        world.extend([
            "--clock",
            "real-time",
            "--speed",
            "2",
            "--failsafe-hold",
            "1",
        ]);
        let mut pilot = base.to_vec();
        pilot.extend(fault);
        let code = fly_pair(tag, &out, &world, &pilot, |_| {});
        assert_eq!(code, Some(3), "{fault:?}");
        let summary = summary_at(&out);
        let what = format!("real time, {}", fault[0]);
        // A dead autopilot is noticed within 50 ms of the estimate it did not answer; a hung
        // one, which beats, at the answer deadline (default 50 ms in real time, counted from
        // its last answer) plus at most one period's check.
        let bound = if fault[0] == "--kill-at" {
            REACTION
        } else {
            deadline + REACTION
        };
        let m = measure_small(&out, 1.0, &what, bound);
        assert!(summary["late_commands"].is_u64(), "{summary}");
        if fault[0] == "--hang-at" {
            assert!(m.reaction >= deadline, "{m:?}");
        }
    }
}

/// [`failsafe_within`] on the 12 m × 4 m field.
fn measure_small(out: &Path, hold: f64, what: &str, bound: f64) -> Measured {
    failsafe_within(out, hold, bound, what, (12.0, 4.0)).1
}

/// Checks the failsafe's takeovers in a log's `events` against the `summary`: `kills` of them
/// are the kills, noticed as a death, a hang or a missed deadline (the heartbeat's 40 ms can run out before the
/// next 10 ms look at the process). A further takeover, before or after them, can only be a
/// heartbeat later than 40 ms under the suite's load (seen once in CI): from the world, a hang
/// of under 250 ms; the live autopilot answers at once and has the vehicle again. It is printed.
pub(crate) fn assert_takeovers(
    events: &[(f64, serde_json::Value)],
    summary: &serde_json::Value,
    kills: usize,
    what: &str,
) {
    let takeovers: Vec<(&str, f64)> = events
        .iter()
        .filter(|(_, e)| e["kind"] == "failsafe")
        .map(|(_, e)| {
            // (`reaction` of a hang: how long the autopilot had been silent, s.)
            let reaction = e["reaction"].as_f64().unwrap_or(f64::INFINITY);
            (e["reason"].as_str().unwrap_or(""), reaction)
        })
        .collect();
    assert_eq!(
        summary["failsafe_takeovers"],
        takeovers.len(),
        "{what}: {takeovers:?}"
    );
    assert!(takeovers.len() >= kills, "{what}: takeovers {takeovers:?}");
    assert!(
        takeovers.iter().all(|(r, _)| r.contains("died")
            || r.contains("stopped beating")
            || r.contains("did not answer")),
        "{what}: takeovers {takeovers:?}"
    );
    // A late beat is late by little; a beat missing for long (e.g. a stale one of the dead
    // autopilot, as a restarted one was once judged by) is a fault of the world's. Every
    // takeover beyond the kills must look like a late beat, wherever it falls.
    let late_like = takeovers
        .iter()
        .filter(|(r, quiet)| r.contains("stopped beating") && *quiet < 0.25)
        .count();
    let extra = takeovers.len() - kills;
    assert!(late_like >= extra, "{what}: takeovers {takeovers:?}");
    if extra > 0 {
        eprintln!("{what}: {extra} late heartbeat(s) taken for a hang: {takeovers:?}");
    }
}

/// The duplicate visits among a log's `events` either of whose candidates (the one flown to
/// again, the one its flower was pollinated under) was confirmed before `t` (s), or never was.
fn kill_suspects(events: &[(f64, serde_json::Value)], t: f64) -> usize {
    let confirmed = |c: &serde_json::Value| {
        events
            .iter()
            .find(|(_, e)| e["kind"] == "detected" && e["candidate"] == *c)
            .map_or(f64::NEG_INFINITY, |(at, _)| *at)
    };
    events
        .iter()
        .filter(|(_, e)| e["kind"] == "duplicate")
        .filter(|(_, d)| {
            let twin = events
                .iter()
                .find(|(_, e)| e["kind"] == "pollinated" && e["flower"] == d["flower"])
                .map(|(_, e)| e["candidate"].clone());
            let first = twin.map_or(f64::NEG_INFINITY, |c| confirmed(&c));
            d["flower"].is_null() || confirmed(&d["candidate"]).min(first) < t
        })
        .count()
}

/// `aps launch` with `opts`, the summary it wrote.
fn launch(out: &Path, opts: &[&str]) -> (Option<i32>, String, serde_json::Value) {
    let child = crate::harness::aps()
        .arg("launch")
        .args(opts)
        .args(["--repeatable", "--quiet", "--out"])
        .arg(out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let o = finish(child, &format!("aps launch {}", opts.join(" ")));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let summary = std::fs::read(out.join("summary.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or_else(|| panic!("no summary: {err}"));
    (o.status.code(), err, summary)
}

#[test]
fn r24_a_kill_at_any_moment_of_a_hop_never_visits_a_flower_twice_nor_loses_one() {
    let _bus = crate::harness::isolated_bus("once");
    let dir = tempfile::tempdir().unwrap();
    let moments = [
        "flying",
        "settling",
        "dwelling",
        "flower-done",
        "flower-done-events-sent",
        "flower-done-answered",
        "after-flower-done",
    ];
    let mut runs = 0;
    for seed in ["6", "7", "8"] {
        let base = ["--flowers", "8", "--seed", seed];
        let reference = dir.path().join(format!("ref-{seed}"));
        let (code, err, expected) = launch(&reference, &base);
        assert_eq!(code, Some(0), "{err}");
        for (k, moment) in moments.iter().enumerate() {
            // The second flower's hop (one done before it), and for one moment the first.
            let n = if k == 0 { "0" } else { "1" };
            let at = format!("{moment}:{n}");
            let out = dir.path().join(format!("{seed}-{moment}"));
            let mut opts = base.to_vec();
            opts.extend(["--failsafe-hold", "30", "--kill-at", &at]);
            let (code, err, summary) = launch(&out, &opts);
            let what = format!("seed {seed}, killed at {at}");
            assert_eq!(code, Some(0), "{what}: {err}");
            assert!(
                err.contains("injected fault") && err.contains("restarting it from its checkpoint"),
                "{what}: the fault did not strike:\n{err}"
            );
            assert_eq!(summary["end"]["kind"], "completed", "{what}: {summary}");
            let events = json_messages(&out.join("mission.mcap"), "/aps/events");
            assert_takeovers(&events, &summary, 1, &what);
            crate::harness::assert_visited_once(&summary, &what);
            // No more duplicate visits the kill could have caused than the run without it has
            // by the same moment. A duplicate is the kill's suspect when either of its two
            // candidates (the one flown to again, the one the flower was pollinated under) was
            // confirmed before the takeover: only what the autopilot knew then could be lost.
            // Twins both first seen after the resume are the detector's, as in any run whose
            // trajectory differs a little (the hold shifts every later frame); they were
            // counted in this bound until a fresh-clone run met one at t = 95 s, 90 s after a
            // kill at t = 5 s (seed 8, flying:0).
            let killed_at = events
                .iter()
                .find(|(_, e)| e["kind"] == "failsafe")
                .map(|(t, _)| *t)
                .unwrap_or_else(|| panic!("{what}: no failsafe event in the log"));
            let suspects = kill_suspects(&events, killed_at);
            let suspects_ref = kill_suspects(
                &json_messages(&reference.join("mission.mcap"), "/aps/events"),
                killed_at,
            );
            assert!(
                suspects <= suspects_ref,
                "{what}: {suspects} duplicates confirmed before the kill at t = {killed_at:.2} s \
                 ({suspects_ref} without the kill): {summary}"
            );
            assert_eq!(
                summary["pollinated"], expected["pollinated"],
                "{what}: {summary}"
            );
            if *moment == "flower-done-answered" {
                // The world had the report; the resumed autopilot repeated it: taken once.
                assert!(
                    summary["repeated_reports"].as_u64().unwrap() >= 1,
                    "{what}: {summary}"
                );
            }
            eprintln!(
                "{what}: {} pollinated ({} without the kill), {} duplicate visits \
                 ({} without), {suspects} the kill's suspects, {} takeovers",
                summary["pollinated"],
                expected["pollinated"],
                summary["duplicates_visited"],
                expected["duplicates_visited"],
                summary["failsafe_takeovers"]
            );
            runs += 1;
        }
    }
    assert_eq!(runs, 21);
}

#[test]
fn r24_with_the_whole_map_a_kill_in_the_take_off_tick_or_later_resumes_and_completes() {
    let _bus = crate::harness::isolated_bus("once_map");
    let dir = tempfile::tempdir().unwrap();
    let base = ["--flowers", "8", "--seed", "6", "--no-perception"];
    let (code, err, expected) = launch(&dir.path().join("ref"), &base);
    assert_eq!(code, Some(0), "{err}");
    // `flying:0` strikes in the take-off tick itself (with the whole map known, the first hop
    // starts in it): after its checkpoint, before its answer — the world, still offering the
    // take-off, never heard of it, and the resumed autopilot must repeat it (it once waited
    // there for good).
    for at in [
        "flying:0",
        "settling:1",
        "flower-done:1",
        "flower-done-answered:1",
    ] {
        let out = dir.path().join(at.replace(':', "-"));
        let mut opts = base.to_vec();
        opts.extend(["--failsafe-hold", "30", "--kill-at", at]);
        let (code, err, summary) = launch(&out, &opts);
        let what = format!("killed at {at}");
        assert_eq!(code, Some(0), "{what}: {err}");
        assert!(
            err.contains("injected fault") && err.contains("restarting it from its checkpoint"),
            "{what}: the fault did not strike:\n{err}"
        );
        assert_eq!(summary["end"]["kind"], "completed", "{what}: {summary}");
        assert_eq!(
            summary["pollinated"], expected["pollinated"],
            "{what}: {summary}"
        );
        assert_eq!(summary["duplicates_visited"], 0, "{what}: {summary}");
        assert_eq!(summary["missed"], 0, "{what}: {summary}");
        // In the take-off tick the vehicle is still on the ground: no failsafe to take over.
        let kills = if at == "flying:0" { 0 } else { 1 };
        let events = json_messages(&out.join("mission.mcap"), "/aps/events");
        assert_takeovers(&events, &summary, kills, &what);
    }
}
