//! Small Foxglove builders of the log: rounded numbers, timestamps, poses, colours, flowers,
//! line strips.

use foxglove::messages::{
    Color, Duration as FoxDuration, LinePrimitive, Point3 as FoxPoint, Pose, Quaternion,
    SceneEntity, SpherePrimitive, Timestamp, Vector3 as FoxVector,
};
use nalgebra::Point3;

/// Rounds to 1e-6 (µm, µrad, µN): the JSON channels stay readable and half the size; the
/// simulation itself is not affected.
pub(super) fn r6(x: f64) -> f64 {
    if x.is_finite() && x.abs() < 1e9 {
        (x * 1e6).round() / 1e6
    } else {
        x
    }
}

pub(super) fn ns(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

pub(super) fn stamp(t: f64) -> Option<Timestamp> {
    let n = ns(t);
    Some(Timestamp::new(
        (n / 1_000_000_000) as u32,
        (n % 1_000_000_000) as u32,
    ))
}

pub(super) fn fpoint(p: &Point3<f64>) -> FoxPoint {
    FoxPoint {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

pub(super) fn pose_at(p: &Point3<f64>) -> Option<Pose> {
    Some(Pose {
        position: Some(FoxVector {
            x: p.x,
            y: p.y,
            z: p.z,
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    })
}

pub(super) fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

/// Colour of a flower by state: pending yellow, pollinated green, missed red, undetected grey.
pub(super) fn flower_color(state: &str) -> Option<Color> {
    match state {
        "pollinated" => color(0.1, 0.8, 0.2, 1.0),
        "missed" => color(0.9, 0.1, 0.1, 1.0),
        "undetected" => color(0.55, 0.55, 0.55, 1.0),
        _ => color(1.0, 0.85, 0.1, 1.0),
    }
}

pub(super) fn flower_entity(t: f64, id: u32, p: &Point3<f64>, state: &str) -> SceneEntity {
    SceneEntity {
        timestamp: stamp(t),
        frame_id: "world".into(),
        id: format!("flower/{id}"),
        lifetime: Some(FoxDuration::new(0, 0)),
        frame_locked: false,
        spheres: vec![SpherePrimitive {
            pose: pose_at(p),
            size: Some(FoxVector {
                x: 0.15,
                y: 0.15,
                z: 0.15,
            }),
            color: flower_color(state),
        }],
        ..Default::default()
    }
}

/// A world-frame entity `id` at time `t` holding one line strip through `points`, `thickness`
/// m wide (the field's outline, the plan's order).
pub(super) fn line_strip(
    t: f64,
    id: &str,
    points: &[Point3<f64>],
    thickness: f64,
    color: Option<Color>,
) -> SceneEntity {
    SceneEntity {
        timestamp: stamp(t),
        frame_id: "world".into(),
        id: id.into(),
        lifetime: Some(FoxDuration::new(0, 0)),
        lines: vec![LinePrimitive {
            r#type: foxglove::messages::line_primitive::Type::LineStrip as i32,
            pose: pose_at(&Point3::origin()),
            thickness,
            scale_invariant: false,
            points: points.iter().map(fpoint).collect(),
            color,
            ..Default::default()
        }],
        ..Default::default()
    }
}
