//! The fleet (`data/vehicles/`): real quadrotors from 27 g to 2 kg, thrust-to-weight 1.9 to
//! 8.3, plus and X layouts, motor lags 10 to 40 ms, each flying a 10-flower mission with the
//! default settings — the pilot's node step and re-solve interval derived from the vehicle, the
//! tracker designed for its motor lag — with every flower pollinated and no crash.

use crate::harness::{repo_data, run_line, stderr};

fn flies_every_flower(vehicle: &str) {
    let dir = tempfile::tempdir().unwrap();
    let spec = if vehicle.ends_with(".toml") {
        repo_data(vehicle).display().to_string()
    } else {
        vehicle.to_string()
    };
    let out = dir.path().join("run");
    let o = run_line(
        "mission --vehicle {} --flowers 10 --quiet --json --out {}",
        &[&spec, out.to_str().unwrap()],
    );
    assert!(o.status.success(), "{vehicle}: {}", stderr(&o));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["end"]["kind"], "completed", "{vehicle}: {}", s["end"]);
    assert_eq!(
        s["pollinated"], 10,
        "{vehicle}: {} pollinated",
        s["pollinated"]
    );
}

#[test]
fn r13_the_papers_vehicle_flies_every_flower() {
    flies_every_flower("vehicles/paper.toml");
}

#[test]
fn r13_the_crazyflie_27_g_flies_every_flower() {
    flies_every_flower("vehicles/crazyflie.toml");
}

#[test]
fn r13_a_250_racer_thrust_to_weight_8_flies_every_flower() {
    flies_every_flower("vehicles/racer250.toml");
}

#[test]
fn r13_the_hummingbird_plus_layout_flies_every_flower() {
    flies_every_flower("vehicles/hummingbird.toml");
}

#[test]
fn r13_the_iris_thrust_to_weight_1_9_flies_every_flower() {
    flies_every_flower("vehicles/iris.toml");
}

#[test]
fn r13_a_2_kg_agricultural_frame_with_40_ms_motors_flies_every_flower() {
    flies_every_flower("vehicles/agri2kg.toml");
}

#[test]
fn r13_the_node_step_follows_the_vehicles_attitude_authority() {
    use aps::control::pilot::{MAX_TURN_PER_NODE, PilotSettings};
    use aps::core::vehicle::{Vehicle, VehicleParams};
    let figures = |name: &str| {
        let (p, _) = VehicleParams::load(repo_data(name).to_str().unwrap()).unwrap();
        PilotSettings::default()
            .control_figures(&Vehicle::new(p).unwrap())
            .unwrap()
    };
    // The paper's vehicle keeps the paper's 0.2 s and 2 steps (0.4 s between re-solves).
    let paper = figures("vehicles/paper.toml");
    assert_eq!((paper.dt, paper.steps_per_solve), (0.2, 2));
    assert!(paper.dt_derived && paper.steps_derived);
    // Quicker vehicles get finer steps, each within the turn bound, re-solving about as often.
    let mut last = f64::INFINITY;
    for name in [
        "vehicles/hummingbird.toml",
        "vehicles/racer250.toml",
        "vehicles/crazyflie.toml",
    ] {
        let f = figures(name);
        assert!(f.dt < paper.dt && f.dt < last, "{name}: dt {}", f.dt);
        assert!(f.turn_per_node <= MAX_TURN_PER_NODE + 1e-12, "{name}");
        let interval = f.dt * f.steps_per_solve as f64;
        assert!((0.3..=0.5).contains(&interval), "{name}: {interval} s");
        last = f.dt;
    }
    // An explicit setting wins over the vehicle.
    let (cf, _) = VehicleParams::load("crazyflie").unwrap();
    let set = PilotSettings {
        dt: Some(0.1),
        steps_per_solve: Some(4),
        ..PilotSettings::default()
    }
    .control_figures(&Vehicle::new(cf).unwrap())
    .unwrap();
    assert_eq!((set.dt, set.steps_per_solve), (0.1, 4));
    assert!(!set.dt_derived && !set.steps_derived);
}
