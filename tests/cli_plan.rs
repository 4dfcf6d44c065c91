//! `aps plan`: text and JSON output, methods, and bad input.

use aps::core::flowers::{FieldBounds, FlowerMap};
use aps::plan::{Method, PathProblem, PlanSettings, solve};

use crate::harness::{run, run_line, stderr, stdout};

fn map_file(dir: &tempfile::TempDir, n: usize, seed: u64) -> std::path::PathBuf {
    let path = dir.path().join(format!("map{n}_{seed}.csv"));
    FlowerMap::uniform(n, FieldBounds::PAPER_ROW, 0.2, seed)
        .unwrap()
        .write(&path, None)
        .unwrap();
    path
}

fn plan_json(args: &[&str]) -> serde_json::Value {
    let o = run(args);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&stdout(&o)).unwrap()
}

#[test]
fn plan_json_has_the_documented_fields_and_a_valid_order() {
    let dir = tempfile::tempdir().unwrap();
    let map = map_file(&dir, 12, 3);
    let v = plan_json(&[
        "plan",
        "--map",
        map.to_str().unwrap(),
        "--method",
        "exact",
        "--json",
    ]);
    assert_eq!(v["method"], "exact");
    assert_eq!(v["status"], "optimal");
    assert!(v["seconds"].as_f64().unwrap() >= 0.0);
    let order: Vec<u64> = v["order"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    // The start defaults to the first flower (id 0), which is not part of the order.
    let mut sorted = order.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (1..12).collect::<Vec<u64>>());
    assert!((v["lower_bound"].as_f64().unwrap() - v["length"].as_f64().unwrap()).abs() < 1e-9);

    // The same optimum through the library.
    let m = FlowerMap::read(&map).unwrap();
    let f = m.flowers();
    let pts: Vec<_> = f[1..].iter().map(|x| x.position).collect();
    let p = PathProblem::from_points(f[0].position, &pts, None).unwrap();
    let r = solve(&p, Method::Exact, &PlanSettings::default()).unwrap();
    assert!((r.length - v["length"].as_f64().unwrap()).abs() < 1e-9);
}

#[test]
fn plan_methods_agree_on_a_small_map_with_start_and_end() {
    let dir = tempfile::tempdir().unwrap();
    let map = map_file(&dir, 8, 5);
    let m = map.to_str().unwrap();
    let exact = plan_json(&[
        "plan", "--map", m, "--start", "0,5", "--end", "100,5", "--method", "exact", "--json",
    ]);
    let len = exact["length"].as_f64().unwrap();
    assert_eq!(
        exact["order"].as_array().unwrap().len(),
        8,
        "with --start every flower is visited"
    );
    for method in ["mtz", "ga", "paper-ga"] {
        let v = plan_json(&[
            "plan", "--map", m, "--start", "0,5", "--end", "100,5", "--method", method, "--json",
        ]);
        let l = v["length"].as_f64().unwrap();
        assert!(
            l >= len - 1e-6,
            "{method} beat the proven optimum: {l} < {len}"
        );
        if method != "paper-ga" {
            assert!((l - len).abs() < 1e-6, "{method}: {l} vs {len}");
        }
    }
}

#[test]
fn plan_text_output_for_people() {
    let dir = tempfile::tempdir().unwrap();
    let map = map_file(&dir, 20, 1);
    let o = run(&["plan", "--map", map.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for key in ["method     ga", "status     feasible", "length", "order"] {
        assert!(text.contains(key), "missing `{key}` in\n{text}");
    }
}

#[test]
fn plan_bad_input_is_rejected_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "x,y\n1,2\n3,nope\n").unwrap();
    let o = run(&["plan", "--map", bad.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("line 3, field `y`"), "{}", stderr(&o));
    let map = map_file(&dir, 5, 1);
    let o = run(&["plan", "--map", map.to_str().unwrap(), "--start", "1,2,3,4"]);
    assert!(!o.status.success());
    let o = run(&["plan", "--map", map.to_str().unwrap(), "--time-limit", "-1"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("positive"), "{}", stderr(&o));
    let o = run(&["plan", "--map", "/nonexistent/map.csv"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cannot"), "{}", stderr(&o));
}

#[cfg(not(feature = "highs"))]
#[test]
fn dfj_without_the_highs_feature_says_how_to_get_it() {
    let dir = tempfile::tempdir().unwrap();
    let map = map_file(&dir, 8, 1);
    let o = run(&["plan", "--map", map.to_str().unwrap(), "--method", "dfj"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("--features highs") && e.contains("exact"), "{e}");
}

#[test]
fn r9_fixed_end_exact_is_optimal_against_brute_force() {
    // The reported case in small: the paper's row from (0, 5) to (100, 5). Every `optimal`
    // printed must be the brute-force optimum, with a bound that is not above it.
    let dir = tempfile::tempdir().unwrap();
    for seed in 0..4 {
        let map = map_file(&dir, 9, 40 + seed);
        let v = plan_json(&[
            "plan",
            "--map",
            map.to_str().unwrap(),
            "--start",
            "0,5",
            "--end",
            "100,5",
            "--method",
            "exact",
            "--json",
        ]);
        let m = FlowerMap::read(&map).unwrap();
        let pts: Vec<_> = m.positions();
        let p = PathProblem::from_points(
            nalgebra::Point3::new(0.0, 5.0, 0.2),
            &pts,
            Some(nalgebra::Point3::new(100.0, 5.0, 0.2)),
        )
        .unwrap();
        let best = aps::plan::exact::brute_force(&p).unwrap();
        assert_eq!(v["status"], "optimal");
        let length = v["length"].as_f64().unwrap();
        assert!((length - best.length).abs() < 1e-9, "seed {seed}");
        assert!(v["lower_bound"].as_f64().unwrap() <= best.length + 1e-9);
    }
}

#[test]
fn r9_duration_options_reject_out_of_range_values() {
    let dir = tempfile::tempdir().unwrap();
    let map = map_file(&dir, 5, 1);
    let map = map.to_str().unwrap();
    for bad in ["1e20", "-1", "0", "nan", "inf", "soon"] {
        let o = run(&["plan", "--map", map, "--time-limit", bad]);
        assert_eq!(
            o.status.code(),
            Some(2),
            "--time-limit {bad}: {}",
            stderr(&o)
        );
        assert!(
            stderr(&o).contains("positive number of seconds")
                || stderr(&o).contains("not a number"),
            "{}",
            stderr(&o)
        );
        let o = run(&["qfcp", "--duration", bad]);
        assert_eq!(o.status.code(), Some(2), "--duration {bad}: {}", stderr(&o));
    }
    // The largest accepted value works.
    let o = run_line("plan --map {} --time-limit 1e6 --method exact", &[map]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn plan_drones_shares_the_flowers_and_reports_the_makespan_with_its_bound() {
    let dir = tempfile::tempdir().unwrap();
    let map = map_file(&dir, 40, 5);
    let m = map.to_str().unwrap();
    let v = plan_json(&[
        "plan", "--map", m, "--start", "0,5", "--drones", "3", "--speed", "2", "--hover", "3",
        "--json",
    ]);
    let drones = v["drones"].as_array().unwrap();
    assert_eq!(drones.len(), 3);
    let mut ids: Vec<u64> = drones
        .iter()
        .flat_map(|d| {
            d["sorties"][0]
                .as_array()
                .unwrap()
                .iter()
                .map(|i| i.as_u64().unwrap())
        })
        .collect();
    ids.sort_unstable();
    let truth: Vec<u64> = FlowerMap::read(&map)
        .unwrap()
        .flowers()
        .iter()
        .map(|f| u64::from(f.id))
        .collect();
    assert_eq!(ids, truth, "each flower once");
    let makespan = v["makespan"].as_f64().unwrap();
    let longest = drones
        .iter()
        .map(|d| d["time"].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert!((makespan - longest).abs() < 1e-9);
    assert!(makespan >= v["lower_bound"].as_f64().unwrap());
    // The time model: length / speed + hover × flowers.
    for d in drones {
        let (l, n, t) = (
            d["length"].as_f64().unwrap(),
            d["flowers"].as_f64().unwrap(),
            d["time"].as_f64().unwrap(),
        );
        assert!((l / 2.0 + 3.0 * n - t).abs() < 1e-9, "{d}");
    }
    // Without the time model, or with another method: refused with the reason.
    let o = run(&["plan", "--map", m, "--drones", "2"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--speed"), "{}", stderr(&o));
    let o = run(&[
        "plan", "--map", m, "--drones", "2", "--speed", "2", "--hover", "3", "--method", "exact",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("ga"), "{}", stderr(&o));
    let o = run(&[
        "plan", "--map", m, "--drones", "2", "--speed", "0", "--hover", "3",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("speed"), "{}", stderr(&o));
}

#[test]
fn plan_drones_with_batteries_flies_sorties_within_the_endurance_with_swaps_between() {
    let dir = tempfile::tempdir().unwrap();
    let map = map_file(&dir, 40, 5);
    let m = map.to_str().unwrap();
    let (endurance, swap) = (60.0, 20.0);
    let args = [
        "plan",
        "--map",
        m,
        "--start",
        "50,5",
        "--drones",
        "2",
        "--speed",
        "2",
        "--hover",
        "3",
        "--endurance",
        "60",
        "--swap",
        "20",
    ];
    let v = plan_json(&[&args[..], &["--json"]].concat());
    assert_eq!(v["batteries"]["endurance"], endurance);
    assert_eq!(v["batteries"]["swap"], swap);
    let drones = v["drones"].as_array().unwrap();
    let mut ids: Vec<u64> = Vec::new();
    let mut flown = 0;
    for d in drones {
        let sorties = d["sorties"].as_array().unwrap();
        let times: Vec<f64> = d["sortie_times"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_f64().unwrap())
            .collect();
        assert_eq!(sorties.len(), times.len(), "{d}");
        flown += sorties.len();
        for (s, t) in sorties.iter().zip(&times) {
            assert!(!s.as_array().unwrap().is_empty(), "{d}");
            assert!(*t <= endurance + 1e-9, "{d}");
            ids.extend(s.as_array().unwrap().iter().map(|i| i.as_u64().unwrap()));
        }
        // A drone's time: its sorties and a swap between each two.
        let swaps = swap * sorties.len().saturating_sub(1) as f64;
        let t = d["time"].as_f64().unwrap();
        assert!((times.iter().sum::<f64>() + swaps - t).abs() < 1e-9, "{d}");
    }
    // 120 s of hovering (and the flights) in sorties of at most 60 s: at least 3 sorties.
    assert!(flown >= 3, "{v}");
    ids.sort_unstable();
    assert_eq!(ids.len(), 40, "each flower once");
    ids.dedup();
    assert_eq!(ids.len(), 40, "each flower once");
    assert!(v["makespan"].as_f64().unwrap() >= v["lower_bound"].as_f64().unwrap());
    // The text output shows the sorties.
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("batteries  60 s a sortie, 20 s a swap"),
        "{}",
        stdout(&o)
    );
    assert!(stdout(&o).contains(" | "), "{}", stdout(&o));
    // Bad batteries are refused with the reason: a swap without an endurance, an endurance
    // without drones, one too short for a flower alone (named).
    let o = run(&[
        "plan", "--map", m, "--drones", "2", "--speed", "2", "--hover", "3", "--swap", "5",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--endurance"), "{}", stderr(&o));
    let o = run(&["plan", "--map", m, "--endurance", "60"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--drones"), "{}", stderr(&o));
    let o = run_line(
        "plan --map {} --start 50,5 --drones 2 --speed 2 --hover 3 --endurance 3.5",
        &[m],
    );
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("endurance") && stderr(&o).contains("flower"),
        "{}",
        stderr(&o)
    );
}
