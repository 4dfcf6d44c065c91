//! `aps vehicle`: presets, URDF and TOML files.

use crate::harness::{repo_data, run, stderr, stdout};

fn json(args: &[&str]) -> serde_json::Value {
    let o = run(args);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&stdout(&o)).unwrap()
}

#[test]
fn paper_vehicle_by_default() {
    let o = run(&["vehicle"]);
    assert!(o.status.success());
    let text = stdout(&o);
    assert!(text.contains("0.560000 kg"), "{text}");
    assert!(text.contains("hover thrust/motor 1.3734"), "{text}");
    let v = json(&["vehicle", "--json"]);
    assert_eq!(v["mass_kg"], 0.56);
    let hover = v["hover_thrust_per_motor_n"].as_array().unwrap();
    for h in hover {
        assert!((h.as_f64().unwrap() - 0.56 * 9.81 / 4.0).abs() < 1e-12);
    }
}

#[test]
fn the_gust_drift_is_printed_in_millimetres_as_the_json_gives_it() {
    // It used to print "0.000 m" for the paper's vehicle, whose drift is a fraction of a mm.
    let text = stdout(&run(&["vehicle"]));
    let v = json(&["vehicle", "--json"]);
    let metres = v["envelope"]["default_wind"]["gust_drift"]
        .as_f64()
        .unwrap();
    assert!(metres > 0.0, "{v}");
    let printed: f64 = text
        .split("gust drift ")
        .nth(1)
        .and_then(|rest| rest.split(" mm").next())
        .and_then(|x| x.trim().parse().ok())
        .unwrap_or_else(|| panic!("no gust drift in mm in:\n{text}"));
    assert!(printed > 0.0, "{text}");
    assert!(
        (printed - 1000.0 * metres).abs() <= 0.005 + 1e-12,
        "{printed} mm vs {metres} m"
    );
}

#[test]
fn shipped_crazyflie_urdf_loads_with_its_mass_and_inertia() {
    let path = repo_data("vehicles/crazyflie.urdf");
    let v = json(&["vehicle", path.to_str().unwrap(), "--json"]);
    assert_eq!(v["mass_kg"], 0.027);
    let i = &v["inertia_kg_m2"];
    assert!((i[0][0].as_f64().unwrap() - 1.4e-5).abs() < 1e-15);
    assert!((i[1][1].as_f64().unwrap() - 1.4e-5).abs() < 1e-15);
    assert!((i[2][2].as_f64().unwrap() - 2.17e-5).abs() < 1e-15);
    assert!(
        (v["thrust_to_weight"].as_f64().unwrap() - 2.25).abs() < 1e-12,
        "from <properties thrust2weight>"
    );
    assert!(!v["assumptions"].as_array().unwrap().is_empty());
}

#[test]
fn toml_sidecar_next_to_the_urdf() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        repo_data("vehicles/crazyflie.urdf"),
        dir.path().join("cf2x.urdf"),
    )
    .unwrap();
    let toml = crate::harness::write_file(
        dir.path().join("cf.toml"),
        "name = \"my-cf\"\nurdf = \"cf2x.urdf\"\nf_max = 0.16\nkappa = 0.005\nmotor_time_constant = 0.03\nspins = [-1, 1, -1, 1]\n",
    );
    let v = json(&["vehicle", toml.to_str().unwrap(), "--json"]);
    assert_eq!(v["name"], "my-cf");
    assert_eq!(v["f_max_n"], 0.16);
    assert_eq!(v["kappa_m"], 0.005);
    assert_eq!(v["rotors"][0]["spin"], -1.0);
    assert_eq!(v["assumptions"].as_array().unwrap().len(), 0, "{v}");
}

#[test]
fn unknown_vehicle_and_bad_files_fail_clearly() {
    let o = run(&["vehicle", "blimp"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("known presets: paper, crazyflie"),
        "{}",
        stderr(&o)
    );
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "base = \"paper\"\nmass = -1\n").unwrap();
    let o = run(&["vehicle", bad.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("mass"), "{}", stderr(&o));
    let missing = dir.path().join("nope.urdf");
    let o = run(&["vehicle", missing.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("cannot read vehicle file"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn control_figures_are_derived_from_the_vehicle() {
    // The paper's vehicle keeps the paper's δU = 1 N; a 27 g Crazyflie gets the same
    // acceleration (0.048 N), and its plan bounds, reference reach and tracker gains are its own.
    let paper = json(&["vehicle", "paper", "--json"]);
    let cf = json(&["vehicle", "data/vehicles/crazyflie.toml", "--json"]);
    assert_eq!(paper["control"]["trust_thrust_n"], 1.0);
    assert_eq!(paper["control"]["trust_thrust_derived"], true);
    let du = cf["control"]["trust_thrust_n"].as_f64().unwrap();
    assert!((du - 0.027 / 0.56).abs() < 1e-9, "{du}");
    assert_eq!(cf["control"]["trust_angle_rad"], 0.1);
    let bounds = |v: &serde_json::Value| v["control"]["motor_bounds_n"].clone();
    assert_eq!(bounds(&cf)[1], cf["f_max_n"]);
    assert!(bounds(&cf)[0].as_f64().unwrap() < bounds(&paper)[0].as_f64().unwrap());
    let reach = |v: &serde_json::Value| v["control"]["reference_authority_rad_s2"][0].as_f64();
    assert!(reach(&cf).unwrap() > 5.0 * reach(&paper).unwrap());
    let z = |v: &serde_json::Value| v["tracker"]["z_gain_n_per_m"].as_f64().unwrap();
    assert!(z(&paper) > 10.0 * z(&cf), "{} vs {}", z(&paper), z(&cf));
}
