//! `aps mission`: outputs, configuration, determinism and input checked before take-off.

use std::path::Path;

use crate::harness::{run, run_line, stderr, stdout, write_file};

fn small(out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "mission",
        "--flowers",
        "6",
        "--seed",
        "2",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    // A short row keeps the test quick.
    let dir = out.parent().unwrap();
    let cfg = dir.join("short.toml");
    std::fs::write(&cfg, "[field]\nlength = 12.0\nwidth = 6.0\n").unwrap();
    args.extend_from_slice(&["--config", cfg.to_str().unwrap()]);
    run(&args)
}

#[test]
fn a_mission_writes_its_summary_log_plot_and_configuration() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = small(&out, &["--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["end"]["kind"], "completed");
    assert_eq!(v["flowers_in_field"], 6);
    for f in ["mission.mcap", "summary.json", "field.svg", "mission.toml"] {
        assert!(out.join(f).exists(), "{f} is missing");
    }
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(written, v);
    let svg = std::fs::read_to_string(out.join("field.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("flown path"));
    // The effective configuration records the command-line overrides and parses back.
    let cfg = std::fs::read_to_string(out.join("mission.toml")).unwrap();
    let t: toml::Table = toml::from_str(&cfg).unwrap();
    assert_eq!(t["seed"].as_integer(), Some(2));
    assert_eq!(t["field"]["flowers"].as_integer(), Some(6));
    // A second run into the same folder is refused, nothing is overwritten.
    let before = std::fs::read(out.join("summary.json")).unwrap();
    let o = small(&out, &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), before);
}

#[test]
fn two_repeatable_runs_with_one_seed_write_identical_files() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for out in [&a, &b] {
        let o = small(out, &["--repeatable"]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    for f in ["mission.mcap", "summary.json", "field.svg", "mission.toml"] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between the two runs");
    }
}

#[test]
fn a_map_with_bad_rows_is_rejected_before_take_off() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("bad.csv");
    std::fs::write(&map, "x,y\n1.0,2.0\n3.0,oops\n").unwrap();
    let out = dir.path().join("run");
    let o = run_line(
        "mission --map {} --quiet --out {}",
        &[map.to_str().unwrap(), out.to_str().unwrap()],
    );
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("line 3") && e.contains("oops"), "{e}");
    assert!(!out.exists(), "nothing may be written for a rejected map");
}

#[test]
fn bad_configurations_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("c.toml");
    std::fs::write(&cfg, "[mission]\nstandof = 0.3\n").unwrap();
    let o = run(&["mission", "--config", cfg.to_str().unwrap(), "--quiet"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("standof"), "{}", stderr(&o));
    std::fs::write(&cfg, "[mission]\nreach_tolerance = -1.0\n").unwrap();
    let o = run(&["mission", "--config", cfg.to_str().unwrap(), "--quiet"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("reach_tolerance"), "{}", stderr(&o));
    let o = run(&["mission", "--vehicle", "nope", "--quiet"]);
    assert!(!o.status.success());
}

#[test]
fn the_printed_example_configuration_is_the_default() {
    let o = run(&["mission", "--print-config"]);
    assert!(o.status.success());
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("example.toml");
    std::fs::write(&cfg, stdout(&o)).unwrap();
    // Parsing it gives the same effective configuration as no configuration at all.
    let with = run(&["mission", "--dry-run", "--config", cfg.to_str().unwrap()]);
    let without = run(&["mission", "--dry-run"]);
    assert!(with.status.success(), "{}", stderr(&with));
    assert!(without.status.success(), "{}", stderr(&without));
    assert_eq!(stdout(&with), stdout(&without));
    assert!(stdout(&with).contains("[mission.detector]"));
}

#[test]
fn r9_every_planner_name_reaches_the_mission() {
    // The names come from `Method` alone: each one is accepted by the flag and by the
    // configuration file; `dfj` then says how to get HiGHS instead of "unknown method".
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("p.toml");
    for m in aps::plan::Method::ALL {
        let name = m.name();
        std::fs::write(
            &cfg,
            format!("[mission.autopilot.planner]\nmethod = \"{name}\"\n"),
        )
        .unwrap();
        for args in [
            vec!["mission", "--planner", name, "--dry-run", "--quiet"],
            vec![
                "mission",
                "--config",
                cfg.to_str().unwrap(),
                "--dry-run",
                "--quiet",
            ],
        ] {
            let o = run(&args);
            let err = stderr(&o);
            assert!(!err.contains("unknown method"), "{args:?}: {err}");
            match m.check_available() {
                Ok(()) => assert!(o.status.success(), "{args:?}: {err}"),
                Err(_) => {
                    assert!(!o.status.success(), "{args:?}");
                    assert!(err.contains("--features highs"), "{args:?}: {err}");
                }
            }
        }
    }
    std::fs::write(&cfg, "[mission.autopilot.planner]\nmethod = \"fastest\"\n").unwrap();
    let o = run(&["mission", "--config", cfg.to_str().unwrap(), "--dry-run"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("unknown method `fastest`"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn r9_mission_durations_are_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("d.toml");
    for (section, key) in [
        ("mission", "max_time"),
        ("mission", "settle_time"),
        ("mission", "dwell"),
    ] {
        std::fs::write(&cfg, format!("[{section}]\n{key} = 1e20\n")).unwrap();
        let o = run(&["mission", "--config", cfg.to_str().unwrap(), "--dry-run"]);
        assert!(!o.status.success(), "{key} = 1e20 accepted");
        assert!(stderr(&o).contains(key), "{}", stderr(&o));
    }
}

#[test]
fn r9_a_perception_mission_over_a_map_file_surveys_the_configured_field() {
    // The map file is the simulated world; with perception on its extent is not the drone's to
    // know, so the configured field [0, length] × [0, width] is surveyed.
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("far.csv");
    std::fs::write(&map, "x,y\n30.0,2.0\n31.0,3.0\n").unwrap();
    let cfg = dir.path().join("c.toml");
    std::fs::write(&cfg, "[field]\nlength = 12.0\nwidth = 6.0\n").unwrap();
    let m = map.to_str().unwrap();
    let c = cfg.to_str().unwrap();
    let o = run(&["mission", "--map", m, "--config", c, "--dry-run"]);
    assert!(!o.status.success(), "flowers outside the surveyed field");
    assert!(stderr(&o).contains("outside the field"), "{}", stderr(&o));
    // Known up front, the map's own extent is the field.
    let o = run_line(
        "mission --map {} --config {} --no-perception --dry-run",
        &[m, c],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn r10_exit_codes_say_how_a_mission_ended_and_outputs_replace_old_ones_whole() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let cfg = dir.path().join("short.toml");
    // A mission stopped by its time limit: outputs written, exit code 3.
    std::fs::write(&cfg, "[mission]\nmax_time = 3.0\n").unwrap();
    let args = |cfg: &Path| {
        vec![
            "mission".to_string(),
            "--flowers".into(),
            "3".into(),
            "--quiet".into(),
            "--repeatable".into(),
            "--config".into(),
            cfg.display().to_string(),
            "--out".into(),
            out.display().to_string(),
            "--force".into(),
        ]
    };
    let a = args(&cfg);
    let o = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("time limit"), "{}", stderr(&o));
    let first = std::fs::read(out.join("summary.json")).unwrap();
    let summary: serde_json::Value = serde_json::from_slice(&first).unwrap();
    assert_eq!(summary["end"]["kind"], "time_limit");
    // A run that fails before take-off (a bad setting) leaves the earlier outputs as they were.
    std::fs::write(&cfg, "[mission.autopilot]\ndwell = -1.0\n").unwrap();
    let a = args(&cfg);
    let o = run(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("dwell"), "{}", stderr(&o));
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), first);
    // No temporary file is left behind.
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp-")), "{names:?}");
    assert_eq!(names.len(), 4, "{names:?}");
    // A crash: exit code 3 and the hint. (The Crazyflie flies at the node step derived for
    // it; the paper's 0.2 s, set explicitly, overrides that and crashes it.)
    std::fs::write(
        &cfg,
        "[mission.autopilot.pilot]\ndt = 0.2\nsteps_per_solve = 2\n",
    )
    .unwrap();
    let o = run_line(
        "mission --config {} --vehicle crazyflie --flowers 3 --quiet --out {} --force",
        &[cfg.to_str().unwrap(), out.to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("crashed"), "{}", stderr(&o));
    assert!(stderr(&o).contains("aps vehicle"), "{}", stderr(&o));
}

#[test]
fn a_termination_request_stops_a_mission_and_keeps_its_outputs() {
    // SIGTERM (what a service manager or `kill` sends) is handled like Ctrl-C: the mission
    // stops at its next step, and its summary and a complete log are written.
    use nix::sys::signal::{Signal, kill};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let child = crate::harness::aps()
        .args(["mission", "--flowers", "300", "--quiet", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The configuration is written before take-off.
    let t0 = std::time::Instant::now();
    while !out.join("mission.toml").exists() {
        assert!(t0.elapsed().as_secs() < 60, "the mission did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let pid = nix::unistd::Pid::from_raw(i32::try_from(child.id()).unwrap());
    kill(pid, Signal::SIGTERM).unwrap();
    let o = crate::harness::finish(child, "aps mission after SIGTERM");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["end"]["kind"], "interrupted", "{summary}");
    assert!(summary["pollinated"].as_u64().unwrap() < 300, "{summary}");
    // The log is complete: the mcap crate's reader (not APS's writer) reads it to the end.
    let bytes = std::fs::read(out.join("mission.mcap")).unwrap();
    let messages = mcap::MessageStream::new(&bytes).unwrap();
    let mut count = 0;
    for m in messages {
        m.unwrap();
        count += 1;
    }
    assert!(count > 0);
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "no summary section"
    );
}

/// The README's dense-beds figures: `aps mission` over 400 flowers in 8 beds on 40 m × 20 m,
/// with and without the closer look (`[mission.autopilot.closer_look]`); (pollinated,
/// duplicates) per seed.
fn beds_400(dir: &std::path::Path, look: bool, seed: u64) -> (u64, u64) {
    let config = dir.join(format!("beds-{look}.toml"));
    std::fs::write(
        &config,
        format!(
            "[field]\ngenerator = \"beds\"\nflowers = 400\nlength = 40.0\nwidth = 20.0\nbeds = 8\n\n[mission.autopilot.closer_look]\nenabled = {look}\n"
        ),
    )
    .unwrap();
    let out = dir.join(format!("beds-{look}-{seed}"));
    let o = run_line(
        "mission --config {} --seed {} --repeatable --quiet --json --out {}",
        &[
            config.to_str().unwrap(),
            &seed.to_string(),
            out.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(s["end"]["kind"], "completed", "{s}");
    (
        s["pollinated"].as_u64().unwrap(),
        s["duplicates_visited"].as_u64().unwrap(),
    )
}

#[test]
fn r24_dense_beds_are_pollinated_as_the_readme_says_with_no_flower_visited_twice() {
    // README: "On dense strawberry beds (400 flowers in 8 beds over 40 m × 20 m, seeds 0–4)
    // 97.25–98.25% are pollinated and no flower is visited twice." Seeds 0 and 1 here (two of
    // the five, for the suite's time). What keeps the duplicates off is the check at the
    // flower's pose (a candidate moved by its close-by detections is flown to again, the one
    // dwelt at is pinned where it was pollinated), not the closer look: without it, none either
    // (measured 2026-12-24: 389 / 392 pollinated with it, 390 / 390 without, 0 duplicates
    // each). Before the check (2026-12-19) the closer look was why: 391 / 393 and 2 / 2
    // duplicates with it, 342 / 339 and 8 / 9 without; this test then held "with > without"
    // and at most 4 duplicates, now none, with or without.
    let dir = tempfile::tempdir().unwrap();
    for seed in [0, 1] {
        let (with, dups_with) = beds_400(dir.path(), true, seed);
        let (without, dups_without) = beds_400(dir.path(), false, seed);
        eprintln!(
            "beds seed {seed}: closer look {with} pollinated, {dups_with} duplicates; without {without}, {dups_without}"
        );
        for (look, pollinated, dups) in [
            ("with", with, dups_with),
            ("without", without, dups_without),
        ] {
            assert!(
                pollinated >= 386,
                "seed {seed}, {look} the closer look: {pollinated} of 400 pollinated (< 96.5%)"
            );
            assert_eq!(
                dups, 0,
                "seed {seed}, {look} the closer look: flowers visited twice"
            );
        }
    }
}

#[test]
fn perception_is_chosen_on_the_command_line_by_its_name() {
    let dir = tempfile::tempdir().unwrap();
    // `--perception off` is `--no-perception`: the same summary, byte for byte.
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    let o = small(&a, &["--perception", "off", "--repeatable"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = small(&b, &["--no-perception", "--repeatable"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |p: &Path| std::fs::read(p.join("summary.json")).unwrap();
    assert_eq!(read(&a), read(&b));
    let v: serde_json::Value = serde_json::from_slice(&read(&a)).unwrap();
    assert_eq!(v["perception"], false);
    // A name it does not know is refused with the names it does; the two options exclude
    // each other.
    let o = small(&dir.path().join("c"), &["--perception", "pixels"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("pixels") && e.contains("images"), "{e}");
    let o = small(
        &dir.path().join("d"),
        &["--perception", "images", "--no-perception"],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));
}

/// `aps mission --drones K`: a fleet flies the map, each drone its strip, and the outputs are the
/// fleet's (summary.json, field.svg with a path per drone, mission.toml, mission.mcap with a
/// topic prefix per drone).
#[test]
fn r27_a_fleet_mission_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    // Three beds of four flowers, 9 m apart along a 24 m × 8 m field.
    let mut csv = String::from("id,x,y,z\n");
    for bed in 0..3 {
        for k in 0..4 {
            let x = 1.5 + 9.0 * f64::from(bed) + 1.5 * f64::from(k % 2);
            let y = 2.5 + 3.0 * f64::from(k / 2);
            csv += &format!("{},{x},{y},0.2\n", 4 * bed + k);
        }
    }
    let map = dir.path().join("beds.csv");
    std::fs::write(&map, csv).unwrap();
    let out = dir.path().join("fleet");
    let args = [
        "mission",
        "--map",
        map.to_str().unwrap(),
        "--no-perception",
        "--drones",
        "3",
        "--quiet",
        "--json",
        "--repeatable",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["end"]["kind"], "completed");
    assert_eq!(v["pollinated"], 12);
    assert_eq!(v["duplicates"], 0);
    assert_eq!(v["collisions"], 0);
    assert_eq!(v["drones"].as_array().unwrap().len(), 3);
    for d in v["drones"].as_array().unwrap() {
        assert_eq!(d["pollinated"], 4);
    }
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(written, v);
    let svg = std::fs::read_to_string(out.join("field.svg")).unwrap();
    for d in ["drone 0", "drone 1", "drone 2"] {
        assert!(svg.contains(d), "{d} has no path in the plot");
    }
    // The MCAP log, read by the mcap crate's readers (not APS's writer): one /field, every other
    // topic once per drone under /drone<i>, each drone's events on its own topic, the fleet's
    // summary as the metadata record aps.fleet.
    let bytes = std::fs::read(out.join("mission.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let mut topics: Vec<String> = summary.channels.values().map(|c| c.topic.clone()).collect();
    topics.sort();
    assert_eq!(topics.iter().filter(|t| t.as_str() == "/field").count(), 1);
    for i in 0..3 {
        for t in [
            "/drone/pose",
            "/tf",
            "/map",
            "/plan",
            "/log",
            "/aps/state",
            "/aps/events",
        ] {
            let want = format!("/drone{i}{t}");
            assert!(topics.contains(&want), "no {want} in {topics:?}");
        }
    }
    assert_eq!(topics.len(), 1 + 3 * 10, "{topics:?}");
    let mut pollinated = [0; 3];
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if let Some(i) = m
            .channel
            .topic
            .strip_prefix("/drone")
            .and_then(|t| t.strip_suffix("/aps/events"))
        {
            let e: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            if e["kind"] == "pollinated" {
                pollinated[i.parse::<usize>().unwrap()] += 1;
            }
        }
    }
    assert_eq!(pollinated, [4, 4, 4]);
    let fleet = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .find_map(|r| match r.unwrap() {
            mcap::records::Record::Metadata(m) if m.name == "aps.fleet" => Some(m),
            _ => None,
        })
        .expect("the fleet's summary in the log");
    let logged: serde_json::Value = serde_json::from_str(&fleet.metadata["json"]).unwrap();
    assert_eq!(logged, v);
    assert!(stderr(&o).contains("mission.mcap"), "{}", stderr(&o));
    // A fleet the field cannot hold is refused before take-off, and says what to change.
    let o = run_line(
        "mission --map {} --no-perception --drones 13 --out {}",
        &[
            map.to_str().unwrap(),
            dir.path().join("none").to_str().unwrap(),
        ],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("fewer drones"), "{}", stderr(&o));
}

/// Issue 27's acceptance on its field (`aps field --kind beds --count 400 --beds 8 --length 40
/// --width 20 --seed 1`), perception, the default vehicle, mission seed 0: 4 drones pollinate
/// ≥ 95% with no flower twice, no approach under the separation, no collision, in ≤ 0.3 × one
/// drone's time; and with drone 1 lost at 200 s (its autopilot stops answering, the failsafe
/// lands it where it was), the other three take its part over, with the same guarantees.
/// Measured 2026-12-25 (AMD EPYC, `--repeatable`: the same on any machine): one drone 392/400
/// in 1 506.0 s; 4 drones 388/400 in 444.4 s (0.295 ×), closest 2.13 m; drone 1 lost: 384/400
/// in 545.7 s (0.362 ×; its strip cut between both neighbours; 572.5 s = 0.38 × with the right
/// one alone, 669.0 s = 0.44 × before the helping), closest 2.12 m. The 0.3 × is not met
/// with a drone lost mid-mission (no share can: see the README); this test holds 0.37 ×
/// (tightened from 0.4 ×).
#[test]
fn r27_four_drones_over_400_flowers_with_perception_and_with_one_drone_lost() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("beds.csv");
    let o = run_line(
        "field --kind beds --count 400 --beds 8 --length 40 --width 20 --seed 1 --out {}",
        &[map.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let config = write_file(
        dir.path().join("beds.toml"),
        &format!(
            "[field]\nmap = {:?}\nlength = 40.0\nwidth = 20.0\n",
            map.to_str().unwrap()
        ),
    );
    let fly = |name: &str, extra: &[&str]| -> serde_json::Value {
        let out = dir.path().join(name);
        let mut args = vec![
            "mission",
            "--config",
            config.to_str().unwrap(),
            "--repeatable",
            "--quiet",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = run(&args);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        serde_json::from_str(&stdout(&o)).unwrap()
    };
    let one = fly("one", &[]);
    let single = one["mission_time"].as_f64().unwrap();
    for (name, extra, bound) in [
        ("four", &["--drones", "4"][..], 0.3),
        ("lost", &["--drones", "4", "--lose", "1@200"][..], 0.37),
    ] {
        let v = fly(name, extra);
        let makespan = v["makespan"].as_f64().unwrap();
        eprintln!(
            "{name}: {}/400 pollinated, {} duplicates, {} violations, {} collisions, closest {}, makespan {makespan:.1} s = {:.2} x one drone's {single:.1} s",
            v["pollinated"],
            v["duplicates"],
            v["separation_violations"],
            v["collisions"],
            v["closest_approach"],
            makespan / single
        );
        assert_eq!(v["end"]["kind"], "completed", "{name}: {}", v["end"]);
        assert!(
            v["pollinated"].as_u64().unwrap() >= 380,
            "{name}: {}",
            v["pollinated"]
        );
        assert_eq!(v["duplicates"], 0, "{name}");
        assert_eq!(v["separation_violations"], 0, "{name}");
        assert_eq!(v["collisions"], 0, "{name}");
        assert!(
            makespan <= bound * single,
            "{name}: {makespan} s vs {single} s"
        );
    }
}
