//! `aps field --ortho` and `aps map`: the paper's pipeline from pixels — a georeferenced
//! orthoimage in, a to-scale flower map out, flown by `aps mission` (issue 26).

use crate::harness::{run, stderr, stdout};

#[test]
fn r26_an_orthoimage_is_mapped_to_scale_and_the_map_is_flown() {
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f).display().to_string();
    let o = run(&[
        "field",
        "--kind",
        "beds",
        "--count",
        "80",
        "--beds",
        "2",
        "--length",
        "4",
        "--width",
        "1.6",
        "--seed",
        "7",
        "--out",
        &d("map.csv"),
        "--ortho",
        &d("beds.tif"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::metadata(d("beds.truth.csv")).is_ok());
    let o = run(&[
        "map",
        "--ortho",
        &d("beds.tif"),
        "--out",
        &d("flowers.csv"),
        "--eval",
        &d("beds.truth.csv"),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let f1 = v["eval"]["f1"].as_f64().unwrap();
    let rmse = v["eval"]["rmse"].as_f64().unwrap();
    assert!(f1 >= 0.95, "F1 {f1} at 2.5 mm/px: {v}");
    assert!(rmse <= 0.01, "RMSE {rmse} m: {v}");
    // The map is the mission's: every flower found is flown to and pollinated.
    let o = run(&[
        "mission",
        "--map",
        &d("flowers.csv"),
        "--no-perception",
        "--repeatable",
        "--quiet",
        "--json",
        "--out",
        &d("run"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(s["end"]["kind"], "completed", "{s}");
    assert_eq!(s["pollinated"], v["flowers"], "{s}");
}

#[test]
fn r26_a_tiff_without_georeference_is_refused_unless_gsd_and_origin_are_given() {
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f).display().to_string();
    let o = run(&[
        "field",
        "--kind",
        "beds",
        "--count",
        "20",
        "--beds",
        "1",
        "--length",
        "2",
        "--width",
        "1",
        "--seed",
        "3",
        "--out",
        &d("map.csv"),
        "--ortho",
        &d("geo.tif"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Strip the georeference: the same pixels as a plain TIFF.
    let img =
        aps::vision::ortho_io::read_geotiff(std::path::Path::new(&d("geo.tif")), None).unwrap();
    {
        use tiff::encoder::{TiffEncoder, colortype};
        let f = std::fs::File::create(d("plain.tif")).unwrap();
        TiffEncoder::new(f)
            .unwrap()
            .write_image::<colortype::RGB8>(img.width as u32, img.height as u32, &img.pixels)
            .unwrap();
    }
    let o = run(&["map", "--ortho", &d("plain.tif")]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no georeference"), "{}", stderr(&o));
    let (x0, y0, gsd) = (img.transform.x0, img.transform.y0, img.transform.gsd());
    let o = run(&[
        "map",
        "--ortho",
        &d("plain.tif"),
        "--gsd",
        &gsd.to_string(),
        "--origin",
        &format!("{x0},{y0}"),
        "--eval",
        &d("geo.truth.csv"),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["eval"]["f1"].as_f64().unwrap() >= 0.9, "{v}");
    // Not a TIFF at all: an error naming the file.
    std::fs::write(d("junk.tif"), b"not an image").unwrap();
    let o = run(&["map", "--ortho", &d("junk.tif")]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("junk.tif"), "{}", stderr(&o));
}
