//! `aps launch` and `aps node`: the mission as two processes over iceoryx2, in lock step.

use crate::harness::{run, stderr};

#[test]
fn r11_launch_in_lock_step_writes_what_the_in_process_mission_writes() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("launch"), dir.path().join("mission"));
    let opts = |out: &std::path::Path| {
        vec![
            "--flowers".to_string(),
            "5".into(),
            "--seed".into(),
            "4".into(),
            "--repeatable".into(),
            "--quiet".into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let mut launch = vec!["launch".to_string()];
    launch.extend(opts(&a));
    let o = run(&launch.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    let mut mission = vec!["mission".to_string()];
    mission.extend(opts(&b));
    let o = run(&mission.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["summary.json", "mission.mcap", "field.svg", "mission.toml"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs between aps launch and aps mission"
        );
    }
}

#[test]
fn r11_a_world_node_without_an_autopilot_says_so_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&[
        "node",
        "world",
        "--mission-id",
        "987654321",
        "--deadline",
        "0.2",
        "--flowers",
        "3",
        "--quiet",
        "--out",
        dir.path().join("w").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("autopilot did not answer"),
        "{}",
        stderr(&o)
    );
}
