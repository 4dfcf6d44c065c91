//! Camera frames drawn from a field's scene (`aps_sim::ortho::camera`, issue 26 item 6): a
//! frame straight above is the orthoimage's window of the same ground, the flowers a detector
//! finds in a frame lie where the flowers are, and bad cameras are refused.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use nalgebra::Point3;

use aps_sim::ortho::{CameraSettings, Frame, FrameRenderer, OrthoSettings, Scene, render};
use aps_vision::eval::evaluate;
use aps_vision::{ClassicalDetector, ClassicalSettings, Detector, RgbView, Tile};

/// Settings without the camera's random and position-dependent effects (noise, vignetting).
fn clean() -> OrthoSettings {
    OrthoSettings {
        noise: 0.0,
        vignetting: 0.0,
        seed: 11,
        ..OrthoSettings::default()
    }
}

fn camera(pixels: usize) -> CameraSettings {
    CameraSettings {
        pixels,
        ..CameraSettings::default()
    }
}

/// The classical detector's flowers in a frame, in world metres.
fn found(frame: &Frame, pixels: &[u8]) -> Vec<[f64; 2]> {
    let mut d = ClassicalDetector::new(ClassicalSettings::default()).unwrap();
    let tile = Tile {
        image: RgbView::new(frame.side, frame.side, pixels).unwrap(),
        gsd: frame.gsd,
    };
    let mut out = Vec::new();
    d.detect(&tile, &mut out).unwrap();
    out.iter()
        .map(|p| {
            let w = frame.world(p.x, p.y);
            [w.x, w.y]
        })
        .collect()
}

#[test]
fn a_frame_straight_above_is_the_orthoimage_window_it_covers() {
    let (map, field) = aps_sim::ortho::reference_field(2).unwrap();
    let s = clean();
    let o = render(&map, &field, &s).unwrap();
    let n = 400;
    let cam = camera(n);
    // The height at which the frame's GSD is the orthoimage's, and a window on its pixel grid:
    // columns 600.., rows 120.. of the orthoimage.
    let h = s.gsd * n as f64 / (2.0 * (0.5 * cam.fov).tan());
    let (c0, r0) = (600usize, 120usize);
    let half = 0.5 * n as f64 * s.gsd;
    let at = Point3::new(
        field.x_min + c0 as f64 * s.gsd + half,
        field.y_max - r0 as f64 * s.gsd - half,
        0.2 + h,
    );
    let mut r = FrameRenderer::new(Scene::new(&map, &field, &s).unwrap(), cam).unwrap();
    let mut px = Vec::new();
    let frame = r.render(&at, 0.2, 5, &mut px).unwrap().expect("a frame");
    assert_eq!(px.len(), 3 * n * n);
    assert!((frame.gsd - s.gsd).abs() < 1e-15, "gsd {}", frame.gsd);
    let (mut same, mut diff) = (0usize, 0u64);
    for row in 0..n {
        for col in 0..n {
            for ch in 0..3 {
                let a = px[3 * (row * n + col) + ch];
                let b = o.pixels[3 * ((r0 + row) * o.width + c0 + col) + ch];
                same += usize::from(a == b);
                diff += u64::from(a.abs_diff(b));
            }
        }
    }
    let total = 3 * n * n;
    let mean = diff as f64 / total as f64;
    println!(
        "frame vs orthoimage window: {:.4}% of the values equal, mean difference {mean:.4} levels",
        100.0 * same as f64 / total as f64
    );
    // Same scene, same grid, same light: only rounding at the edge of a shape may differ.
    assert!(
        same as f64 >= 0.999 * total as f64,
        "{same} of {total} equal"
    );
    assert!(mean < 0.05, "mean difference {mean} levels");
}

#[test]
fn flowers_found_in_a_camera_frame_lie_where_the_flowers_are() {
    // The reference field (4 m × 1.6 m) whole in one frame from 2.1 m, at 2.47 mm/px, and the
    // same from a camera 0.1 m east and 0.25 m south: the frames' geometry puts what the
    // detector finds on the true flowers (issue 26's 2.5 mm/px targets: F1 ≥ 0.95, RMSE ≤ 1 cm).
    let (map, field) = aps_sim::ortho::reference_field(1).unwrap();
    let s = OrthoSettings {
        seed: 1,
        ..OrthoSettings::default()
    };
    let scene = Scene::new(&map, &field, &s).unwrap();
    let truth: Vec<[f64; 2]> = scene
        .truth()
        .iter()
        .filter(|f| f.visible)
        .map(|f| [f.x, f.y])
        .collect();
    let mut r = FrameRenderer::new(scene, camera(1700)).unwrap();
    let mut px = Vec::new();
    for (k, (dx, dy)) in [(0.0, 0.0), (0.1, -0.25)].into_iter().enumerate() {
        let at = Point3::new(2.0 + dx, 0.8 + dy, 0.2 + 2.1);
        let frame = r.render(&at, 0.2, k as u64, &mut px).unwrap().unwrap();
        let scores = evaluate(&truth, &found(&frame, &px), 0.02);
        println!(
            "camera at {:?}: {:.2} mm/px, F1 {:.3}, precision {:.3}, recall {:.3}, RMSE {:.2} mm",
            at,
            1e3 * frame.gsd,
            scores.f1,
            scores.precision,
            scores.recall,
            1e3 * scores.rmse
        );
        assert!(scores.f1 >= 0.95, "F1 {}", scores.f1);
        assert!(scores.rmse <= 0.01, "RMSE {}", scores.rmse);
    }
}

#[test]
fn frames_are_drawn_only_above_the_lowest_height_and_bad_cameras_are_refused() {
    let (map, field) = aps_sim::ortho::reference_field(3).unwrap();
    let scene = Scene::new(&map, &field, &clean()).unwrap();
    let mut r = FrameRenderer::new(scene.clone(), camera(64)).unwrap();
    let mut px = vec![1u8; 7];
    assert_eq!(
        r.render(&Point3::new(1.0, 1.0, 0.25), 0.2, 0, &mut px)
            .unwrap(),
        None
    );
    assert!(px.is_empty(), "a frame not drawn leaves nothing behind");
    let e = r
        .render(&Point3::new(f64::NAN, 1.0, 2.0), 0.2, 0, &mut px)
        .unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
    // Far outside the field the camera sees soil, not an error.
    let frame = r
        .render(&Point3::new(50.0, 50.0, 2.0), 0.2, 0, &mut px)
        .unwrap();
    assert!(frame.is_some() && px.len() == 3 * 64 * 64);
    for (bad, what) in [
        (
            CameraSettings {
                pixels: 8,
                ..camera(64)
            },
            "camera.pixels",
        ),
        (
            CameraSettings {
                fov: 0.0,
                ..camera(64)
            },
            "camera.fov",
        ),
        (
            CameraSettings {
                fov: f64::NAN,
                ..camera(64)
            },
            "camera.fov",
        ),
        (
            CameraSettings {
                min_height: -1.0,
                ..camera(64)
            },
            "camera.min_height",
        ),
    ] {
        let e = FrameRenderer::new(scene.clone(), bad).unwrap_err();
        assert!(e.to_string().contains(what), "{e}");
    }
    // Two frames from one seed are the same; another seed gives other sensor noise.
    let noisy = Scene::new(&map, &field, &OrthoSettings::default()).unwrap();
    let mut r = FrameRenderer::new(noisy, camera(64)).unwrap();
    let at = Point3::new(1.0, 0.8, 1.0);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    r.render(&at, 0.2, 9, &mut a).unwrap();
    r.render(&at, 0.2, 9, &mut b).unwrap();
    assert!(a == b, "one seed, two frames");
    r.render(&at, 0.2, 10, &mut b).unwrap();
    assert!(a != b, "another seed, the same frame");
}
