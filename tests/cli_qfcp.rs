//! `aps qfcp`: the reference hop through the CLI, its JSON, CSV and SVG outputs, and failures.

use crate::harness::{run, run_line, stderr, stdout};

#[test]
fn qfcp_json_reports_the_documented_fields() {
    let o = run(&["qfcp", "--nodes", "40", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["status"], "solved");
    assert_eq!(v["nodes"], 40);
    let j = v["objective"].as_f64().unwrap();
    // J sits just above the closed-form bound m²(g²T + 12‖d‖²/T³) = 61.535 N²·s.
    assert!((61.5..62.5).contains(&j), "{j}");
    assert!(v["seconds"]["total"].as_f64().unwrap() > 0.0);
    // No bound is active on the reference hop: both problems are settled by the direct solve of
    // their equality relaxation (no interior-point iteration).
    for p in ["problem4", "problem6"] {
        assert_eq!(v["seconds"][p]["direct"], true, "{p}");
        assert_eq!(v["seconds"][p]["iterations"], 0, "{p}");
    }
    assert!(v["resim_final_position_error_m"].as_f64().unwrap() < 0.01);
    assert!(v["resim_max_deviation_m"].as_f64().unwrap() < 0.01);
}

#[test]
fn qfcp_writes_csv_read_back_independently_and_an_svg() {
    let dir = tempfile::tempdir().unwrap();
    let csv_path = dir.path().join("hop.csv");
    let svg_path = dir.path().join("hop.svg");
    let o = run_line(
        "qfcp --nodes 20 --csv {} --plot {}",
        &[csv_path.to_str().unwrap(), svg_path.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let mut rdr = csv::Reader::from_path(&csv_path).unwrap();
    assert_eq!(rdr.headers().unwrap().len(), 17);
    let rows: Vec<Vec<f64>> = rdr
        .records()
        .map(|r| r.unwrap().iter().map(|f| f.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 20);
    for (got, want) in rows[0][1..4].iter().zip([0.3, 0.4, 1.5]) {
        assert!(
            (got - want).abs() < 1e-7,
            "starts at the start: {got} vs {want}"
        );
    }
    assert!((rows[19][0] - 2.0).abs() < 1e-12);
    assert!(
        rows[19][1..4].iter().all(|v| v.abs() < 1e-6),
        "ends at the origin"
    );
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("Thrust u1") && svg.contains("polyline"));
    // Existing files are not overwritten without --force.
    let o = run(&["qfcp", "--csv", csv_path.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"));
}

#[test]
fn qfcp_infeasible_hops_exit_nonzero_with_the_reason() {
    let o = run(&["qfcp", "--nodes", "3"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stdout(&o).contains("at least 6 nodes"), "{}", stdout(&o));
    let o = run(&["qfcp", "--to", "100,0,0", "--duration", "0.5", "--json"]);
    assert_eq!(o.status.code(), Some(2));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["status"], "infeasible");
    assert!(v["reason"].as_str().unwrap().contains("Problem 4"));
    let o = run(&["qfcp", "--from", "1,2"]);
    assert!(!o.status.success());
    let o = run(&["qfcp", "--duration", "-2"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("duration"), "{}", stderr(&o));
}
