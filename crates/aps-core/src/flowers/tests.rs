#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nalgebra::Point3;
use proptest::prelude::*;

use super::*;
use crate::error::Location;

fn field_err(text: &str) -> (Location, String, String) {
    match FlowerMap::from_csv_str(text) {
        Err(MapError::Field { at, field, message }) => (at, field, message),
        other => panic!("expected a field error, got {other:?}"),
    }
}

#[test]
fn csv_minimal_header_defaults_height_and_ids() {
    let m = FlowerMap::from_csv_str("x,y\n1,2\n3.5,-4\n").unwrap();
    assert_eq!(m.len(), 2);
    assert_eq!(m.flowers()[0].id, 0);
    assert_eq!(m.flowers()[1].id, 1);
    assert_eq!(
        m.flowers()[1].position,
        Point3::new(3.5, -4.0, DEFAULT_FLOWER_HEIGHT)
    );
}

#[test]
fn csv_any_column_order_case_comments_blank_lines_and_extra_columns() {
    let text =
        "# exported by the orthoimage pipeline\nID, Z ,label,Y,X\n7,0.3,a,2,1\n\n9,0.25,b,4,3\n";
    let m = FlowerMap::from_csv_str(text).unwrap();
    assert_eq!(m.len(), 2);
    assert_eq!(m.get(7).unwrap().position, Point3::new(1.0, 2.0, 0.3));
    assert_eq!(m.get(9).unwrap().position, Point3::new(3.0, 4.0, 0.25));
}

#[test]
fn csv_missing_column_is_a_header_error() {
    match FlowerMap::from_csv_str("x,z\n1,2\n") {
        Err(MapError::Header { message }) => assert!(message.contains("y"), "{message}"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        FlowerMap::from_csv_str("x,y,x\n1,2,3\n"),
        Err(MapError::Header { .. })
    ));
}

#[test]
fn csv_bad_values_name_line_and_field() {
    let (at, field, msg) = field_err("x,y,z\n1,2,0.2\n1,abc,0.2\n");
    assert_eq!((at, field.as_str()), (Location::Line(3), "y"));
    assert!(msg.contains("abc"));

    let (at, field, _) = field_err("x,y\n1,2\nNaN,2\n");
    assert_eq!((at, field.as_str()), (Location::Line(3), "x"));

    let (at, field, _) = field_err("x,y\ninf,2\n");
    assert_eq!((at, field.as_str()), (Location::Line(2), "x"));

    let (at, field, msg) = field_err("x,y\n1,1e300\n");
    assert_eq!((at, field.as_str()), (Location::Line(2), "y"));
    assert!(msg.contains("units"), "{msg}");

    let (at, field, _) = field_err("x,y\n1,1e400\n"); // overflows to inf when parsed
    assert_eq!((at, field.as_str()), (Location::Line(2), "y"));

    let (at, field, _) = field_err("x,y,z\n1,2,\n");
    assert_eq!((at, field.as_str()), (Location::Line(2), "z"));

    let (at, field, _) = field_err("x,y,id\n1,2,-3\n");
    assert_eq!((at, field.as_str()), (Location::Line(2), "id"));

    let (at, field, _) = field_err("x,y,id\n1,2,1.5\n");
    assert_eq!((at, field.as_str()), (Location::Line(2), "id"));

    let (at, field, msg) = field_err("x,y,z\n1,2\n");
    assert_eq!((at, field.as_str()), (Location::Line(2), "(row)"));
    assert!(msg.contains("2 fields"), "{msg}");
}

#[test]
fn csv_duplicate_ids_and_empty_files() {
    match FlowerMap::from_csv_str("x,y,id\n1,2,5\n3,4,6\n5,6,5\n") {
        Err(MapError::DuplicateId { id, at, first }) => {
            assert_eq!((id, at, first), (5, Location::Line(4), Location::Line(2)));
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(FlowerMap::from_csv_str(""), Err(MapError::Empty)));
    assert!(matches!(
        FlowerMap::from_csv_str("x,y\n"),
        Err(MapError::Empty)
    ));
    assert!(matches!(
        FlowerMap::from_csv_str("x,y\n\n\n"),
        Err(MapError::Empty)
    ));
}

#[test]
fn duplicate_points_with_distinct_ids_are_fine() {
    let m = FlowerMap::from_csv_str("x,y\n1,1\n1,1\n").unwrap();
    assert_eq!(m.len(), 2);
}

#[test]
fn error_messages_read_well() {
    let e = FlowerMap::from_csv_str("x,y\n1,oops\n").unwrap_err();
    assert_eq!(e.to_string(), "line 2, field `y`: `oops` is not a number");
}

#[test]
fn geojson_reads_points_about_first_point() {
    // Two points 0.001° apart in latitude at 52° N: ≈ 111.26 m north.
    let text = r#"{"type":"FeatureCollection","features":[
        {"type":"Feature","geometry":{"type":"Point","coordinates":[5.0,52.0]},"properties":{}},
        {"type":"Feature","id":4,"geometry":{"type":"Point","coordinates":[5.0,52.001,12.0]},"properties":{"z":0.3}}]}"#;
    let (m, origin) = FlowerMap::from_geojson_str(text, None).unwrap();
    assert_eq!(
        origin,
        GeoOrigin {
            lat: 52.0,
            lon: 5.0
        }
    );
    assert_eq!(
        m.flowers()[0].position,
        Point3::new(0.0, 0.0, DEFAULT_FLOWER_HEIGHT)
    );
    let p = m.get(4).unwrap().position;
    assert!(p.x.abs() < 1e-9);
    assert!((p.y - 111.26).abs() < 0.05, "{}", p.y);
    assert_eq!(p.z, 0.3);
    // 0.001° of longitude at 52° N is about 68.6 m east.
    let (e, n) = origin.to_local(5.001, 52.0);
    assert!((e - 68.69).abs() < 0.1 && n.abs() < 1e-9, "{e} {n}");
}

#[test]
fn geojson_round_trip_with_origin() {
    let m = FlowerMap::beds(200, &BedsSpec::default(), 3).unwrap();
    let origin = GeoOrigin {
        lat: -33.9,
        lon: 151.2,
    };
    let text = m.to_geojson_string(origin);
    let (back, used) = FlowerMap::from_geojson_str(&text, None).unwrap();
    assert_eq!(used, origin, "the written origin member is honoured");
    assert_eq!(back.len(), m.len());
    for (a, b) in m.flowers().iter().zip(back.flowers()) {
        assert_eq!(a.id, b.id);
        assert!((a.position - b.position).norm() < 1e-6, "{a:?} vs {b:?}");
    }
}

#[test]
fn geojson_bad_files() {
    let bad = |t: &str| FlowerMap::from_geojson_str(t, None).unwrap_err();
    assert!(matches!(bad("{not json"), MapError::Syntax { .. }));
    assert!(matches!(
        bad(r#"{"type":"Feature"}"#),
        MapError::Syntax { .. }
    ));
    assert!(matches!(
        bad(r#"{"type":"FeatureCollection","features":[]}"#),
        MapError::Empty
    ));
    let poly = r#"{"type":"FeatureCollection","features":[{"type":"Feature","geometry":{"type":"Polygon","coordinates":[]}}]}"#;
    assert!(bad(poly).to_string().contains("Polygon"));
    let lat = r#"{"type":"FeatureCollection","features":[{"type":"Feature","geometry":{"type":"Point","coordinates":[1, 95]}}]}"#;
    match bad(lat) {
        MapError::Field { at, field, .. } => {
            assert_eq!((at, field.as_str()), (Location::Feature(0), "latitude"))
        }
        e => panic!("{e:?}"),
    }
    let nonnum = r#"{"type":"FeatureCollection","features":[
        {"type":"Feature","geometry":{"type":"Point","coordinates":[1, 2]}},
        {"type":"Feature","geometry":{"type":"Point","coordinates":["a", 2]}}]}"#;
    match bad(nonnum) {
        MapError::Field { at, field, .. } => {
            assert_eq!((at, field.as_str()), (Location::Feature(1), "longitude"))
        }
        e => panic!("{e:?}"),
    }
    let dup = r#"{"type":"FeatureCollection","features":[
        {"type":"Feature","id":1,"geometry":{"type":"Point","coordinates":[1, 2]}},
        {"type":"Feature","properties":{"id":1},"geometry":{"type":"Point","coordinates":[1, 2.001]}}]}"#;
    assert!(matches!(bad(dup), MapError::DuplicateId { id: 1, .. }));
    let huge_z = r#"{"type":"FeatureCollection","features":[{"type":"Feature","properties":{"z":1e9},"geometry":{"type":"Point","coordinates":[1, 2]}}]}"#;
    assert!(matches!(bad(huge_z), MapError::Field { .. }));
    let polar = r#"{"type":"FeatureCollection","features":[{"type":"Feature","geometry":{"type":"Point","coordinates":[1, 89.9]}}]}"#;
    assert!(matches!(bad(polar), MapError::Generator { .. }));
}

#[test]
fn generators_are_seeded_and_inside_the_field() {
    let a = FlowerMap::uniform(100, FieldBounds::PAPER_ROW, 0.2, 42).unwrap();
    let b = FlowerMap::uniform(100, FieldBounds::PAPER_ROW, 0.2, 42).unwrap();
    let c = FlowerMap::uniform(100, FieldBounds::PAPER_ROW, 0.2, 43).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert!(
        a.flowers()
            .iter()
            .all(|f| FieldBounds::PAPER_ROW.contains(f.position.x, f.position.y))
    );
    // Uniform really spreads along the row: every 10 m slice holds some flowers.
    for s in 0..10 {
        let lo = s as f64 * 10.0;
        assert!(
            a.flowers()
                .iter()
                .any(|f| f.position.x >= lo && f.position.x < lo + 10.0)
        );
    }

    let spec = BedsSpec::default();
    let beds = FlowerMap::beds(300, &spec, 7).unwrap();
    assert_eq!(beds, FlowerMap::beds(300, &spec, 7).unwrap());
    let pitch = spec.bounds.width() / spec.beds as f64;
    for f in beds.flowers() {
        assert!(spec.bounds.contains(f.position.x, f.position.y));
        // Every flower lies within its bed's width.
        let bed = ((f.position.y - spec.bounds.y_min) / pitch).floor();
        let yc = spec.bounds.y_min + (bed + 0.5) * pitch;
        assert!((f.position.y - yc).abs() <= 0.5 * spec.bed_width + 1e-12);
        assert!((f.position.z - spec.height).abs() <= spec.height_jitter + 1e-12);
    }
}

#[test]
fn generator_settings_are_validated() {
    assert!(FlowerMap::uniform(0, FieldBounds::PAPER_ROW, 0.2, 1).is_err());
    assert!(FlowerMap::uniform(5, FieldBounds::new(-1.0, 10.0), 0.2, 1).is_err());
    assert!(FlowerMap::uniform(5, FieldBounds::PAPER_ROW, f64::NAN, 1).is_err());
    let spec = BedsSpec {
        bed_width: 5.0,
        ..BedsSpec::default()
    };
    assert!(matches!(
        FlowerMap::beds(5, &spec, 1),
        Err(MapError::Generator {
            setting: "bed_width",
            ..
        })
    ));
    let spec = BedsSpec {
        beds: 0,
        ..BedsSpec::default()
    };
    assert!(FlowerMap::beds(5, &spec, 1).is_err());
}

#[test]
fn format_from_extension() {
    use std::path::Path;
    assert_eq!(
        MapFormat::from_path(Path::new("a.CSV")).unwrap(),
        MapFormat::Csv
    );
    assert_eq!(
        MapFormat::from_path(Path::new("a.geojson")).unwrap(),
        MapFormat::GeoJson
    );
    assert!(matches!(
        MapFormat::from_path(Path::new("a.txt")),
        Err(MapError::UnknownFormat { .. })
    ));
}

proptest! {
    /// Any valid map survives CSV writing and reading exactly (shortest round-trip floats).
    #[test]
    fn csv_round_trip_is_exact(points in prop::collection::vec(
        (-1.0e5f64..1.0e5, -1.0e5f64..1.0e5, 0.0f64..10.0, any::<u32>()), 1..40)) {
        let mut seen = std::collections::HashSet::new();
        let flowers: Vec<Flower> = points.into_iter()
            .filter(|p| seen.insert(p.3))
            .map(|(x, y, z, id)| Flower { id, position: Point3::new(x, y, z) })
            .collect();
        let m = FlowerMap::new(flowers).unwrap();
        let back = FlowerMap::from_csv_str(&m.to_csv_string()).unwrap();
        prop_assert_eq!(m, back);
    }

    /// The local tangent-plane conversion inverts exactly (to rounding) within a field.
    #[test]
    fn geo_conversion_inverts(lat in -80.0f64..80.0, lon in -180.0f64..180.0,
                              e in -2000.0f64..2000.0, n in -2000.0f64..2000.0) {
        let o = GeoOrigin { lat, lon };
        let (glon, glat) = o.to_geographic(e, n);
        let (e2, n2) = o.to_local(glon, glat);
        prop_assert!((e - e2).abs() < 1e-6 && (n - n2).abs() < 1e-6);
    }
}
