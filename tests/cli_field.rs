//! `aps field`: generated maps written to files and read back by independent readers.

use aps::core::flowers::{FieldBounds, FlowerMap};

use crate::harness::{run, run_line, stderr, stdout};

#[test]
fn field_csv_round_trips_through_an_independent_reader() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("row.csv");
    let o = run_line(
        "field --count 50 --seed 9 --out {}",
        &[path.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("wrote 50 flowers"));

    // Read with the csv crate directly, not with APS's reader.
    let mut rdr = csv::Reader::from_path(&path).unwrap();
    assert_eq!(rdr.headers().unwrap(), vec!["id", "x", "y", "z"]);
    let rows: Vec<Vec<f64>> = rdr
        .records()
        .map(|r| {
            r.unwrap()
                .iter()
                .map(|f| f.parse::<f64>().unwrap())
                .collect()
        })
        .collect();
    let expected = FlowerMap::uniform(50, FieldBounds::PAPER_ROW, 0.2, 9).unwrap();
    assert_eq!(rows.len(), 50);
    for (row, f) in rows.iter().zip(expected.flowers()) {
        assert_eq!(row[0], f.id as f64);
        assert_eq!(
            (row[1], row[2], row[3]),
            (f.position.x, f.position.y, f.position.z)
        );
        assert!(FieldBounds::PAPER_ROW.contains(row[1], row[2]));
    }
    // And APS reads its own file back exactly.
    assert_eq!(FlowerMap::read(&path).unwrap(), expected);
}

#[test]
fn field_geojson_is_valid_geojson_about_the_origin() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("beds.geojson");
    let o = run_line(
        "field --kind beds --count 120 --seed 4 --origin 51.98,5.66 --out {}",
        &[path.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(v["type"], "FeatureCollection");
    let feats = v["features"].as_array().unwrap();
    assert_eq!(feats.len(), 120);
    for f in feats {
        assert_eq!(f["geometry"]["type"], "Point");
        let c = f["geometry"]["coordinates"].as_array().unwrap();
        let (lon, lat) = (c[0].as_f64().unwrap(), c[1].as_f64().unwrap());
        // A 100 m × 10 m field spans about 0.0015° of longitude and 0.0001° of latitude here.
        assert!(
            (5.66..5.6616).contains(&lon) && (51.98..51.9801).contains(&lat),
            "{lon} {lat}"
        );
    }
    let back = FlowerMap::read(&path).unwrap();
    assert_eq!(back.len(), 120);
    assert!(
        back.flowers()
            .iter()
            .all(|f| FieldBounds::PAPER_ROW.contains(f.position.x, f.position.y))
    );
}

#[test]
fn field_refuses_to_overwrite_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("keep.csv");
    std::fs::write(&path, "precious").unwrap();
    let o = run(&["field", "--out", path.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "precious");
    let o = run_line(
        "field --count 3 --force --out {}",
        &[path.to_str().unwrap()],
    );
    assert!(o.status.success());
    assert_eq!(FlowerMap::read(&path).unwrap().len(), 3);
}

#[test]
fn field_bad_arguments_fail_with_a_message() {
    let o = run(&["field", "--count", "0"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("count"), "{}", stderr(&o));
    let o = run(&["field", "--out", "x.txt"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains(".csv"), "{}", stderr(&o));
    let o = run(&["field", "--origin", "95,1"]);
    assert!(!o.status.success());
    let o = run(&["field", "--length", "-5"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("positive length"), "{}", stderr(&o));
}

#[test]
fn field_to_stdout_is_csv() {
    let o = run(&["field", "--count", "4", "--seed", "2"]);
    assert!(o.status.success());
    let m = FlowerMap::from_csv_str(&stdout(&o)).unwrap();
    assert_eq!(
        m,
        FlowerMap::uniform(4, FieldBounds::PAPER_ROW, 0.2, 2).unwrap()
    );
}
