//! `perception = "images"` (issue 26 item 6): the world draws the downward camera's images of
//! the field's scene and the autopilot's onboard detector finds the flowers in them.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use aps_autopilot::Perception;
use aps_core::clock::MonotonicClock;
use aps_core::vehicle::VehicleParams;
use aps_sim::config::MissionConfig;
use aps_sim::mission::{Mission, MissionEnd, MissionSummary, NoObserver};

/// A 12 m × 2 m row of 10 flowers surveyed from 1.5 m with 1000 px frames (3 mm/px).
const SMALL: &str = r#"
seed = 3
[field]
flowers = 10
length = 12.0
width = 2.0
[mission.autopilot]
perception = "images"
[mission.images]
pixels = 1000
"#;

/// Flies `text`'s mission in process; returns its summary and the camera images taken.
fn fly(text: &str) -> (MissionSummary, u64) {
    let config = MissionConfig::parse(text, "test").unwrap();
    let (map, field) = config.flower_map().unwrap();
    let s = config.settings(field).unwrap();
    let clock = MonotonicClock::new();
    let mut m = Mission::new(&VehicleParams::paper(), &map, &s).unwrap();
    let mut obs = NoObserver;
    m.start(&mut obs).unwrap();
    let end = loop {
        if let Some(end) = m.step(&clock, false, &mut obs).unwrap() {
            break end;
        }
    };
    let images = m.world().images_taken(0);
    (m.finish(end, 0.0, &mut obs), images)
}

/// What [`SMALL`]'s row flown on images is held to, with either detector: completed, at
/// least 8 of the 10 pollinated, at most 1 false positive visited.
fn assert_the_row_is_flown(s: &MissionSummary) {
    assert_eq!(s.end, MissionEnd::Completed);
    assert!(s.pollinated >= 8, "{} pollinated", s.pollinated);
    assert!(
        s.false_positives_visited <= 1,
        "{} false positives",
        s.false_positives_visited
    );
}

#[test]
fn a_mission_flown_on_camera_images_finds_and_pollinates_the_flowers() {
    let (s, images) = fly(SMALL);
    println!(
        "images: {:?}, {} of {} pollinated, {} detected, {} false positives, {} duplicates, {images} images, {:.1} s",
        s.end,
        s.pollinated,
        s.flowers_in_field,
        s.detected,
        s.false_positives_visited,
        s.duplicates_visited,
        s.mission_time
    );
    // Measured 2026-12-24: 9 of 10 (the tenth is under a leaf in the scene: 12% are), none
    // false, no duplicate.
    assert_the_row_is_flown(&s);
    // The summary says how the flowers were found and counts the frames.
    assert_eq!(s.perception, Perception::Images);
    assert_eq!(s.camera_images, Some(images));
    let json = serde_json::to_value(&s).unwrap();
    assert_eq!(json["perception"], "images");
    assert_eq!(json["camera_images"], images);
    // Two a second over the mission, from the take-off on.
    assert!(
        images as f64 >= 1.5 * s.mission_time,
        "{images} images in {} s",
        s.mission_time
    );
}

#[test]
fn the_learned_detector_flies_on_camera_images_too() {
    // flowernet onboard: the frames binned into its training range (1.8–5.5 mm/px). Measured
    // 2026-12-24: 9 of 10 (as the classical detector), none false, 86 frames.
    let text = format!("{SMALL}[mission.autopilot.vision]\ndetector = \"model\"\n");
    let (s, images) = fly(&text);
    println!(
        "images, learned: {:?}, {} of {} pollinated, {} false positives, {images} images, {:.1} s",
        s.end, s.pollinated, s.flowers_in_field, s.false_positives_visited, s.mission_time
    );
    assert_the_row_is_flown(&s);
}

#[test]
fn perception_is_spelled_true_false_detections_or_images_and_nothing_else() {
    for (text, want) in [
        ("true", Perception::Detections),
        ("false", Perception::Off),
        ("\"detections\"", Perception::Detections),
        ("\"images\"", Perception::Images),
        ("\"off\"", Perception::Off),
    ] {
        let c = MissionConfig::parse(&format!("[mission.autopilot]\nperception = {text}\n"), "t")
            .unwrap();
        assert_eq!(c.mission.autopilot.perception, want, "{text}");
    }
    let e = MissionConfig::parse("[mission.autopilot]\nperception = \"pixels\"\n", "t")
        .unwrap_err()
        .to_string();
    assert!(e.contains("images") && e.contains("pixels"), "{e}");
    // A bad image setting is refused with its name.
    let c = MissionConfig::parse(&format!("{SMALL}rate_hz = 0.0\n"), "t").unwrap();
    let (_, field) = c.flower_map().unwrap();
    let e = c.settings(field).unwrap_err().to_string();
    assert!(e.contains("images.rate_hz"), "{e}");
}

#[test]
fn a_detections_summary_reads_and_writes_as_before_images() {
    // `perception` stays a boolean and there is no frame count: summaries of the earlier modes
    // are unchanged, and they read back.
    let (s, _) = fly(&SMALL
        .replace("\"images\"", "true")
        .replace("flowers = 10", "flowers = 3"));
    assert_eq!(s.camera_images, None);
    let json = serde_json::to_value(&s).unwrap();
    assert_eq!(json["perception"], true);
    assert!(json.get("camera_images").is_none());
    let back: MissionSummary = serde_json::from_value(json).unwrap();
    assert_eq!(back.perception, Perception::Detections);
}
