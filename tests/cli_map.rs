//! `aps field --ortho` and `aps map`: the paper's pipeline from pixels — a georeferenced
//! orthoimage in, a to-scale flower map out, flown by `aps mission` (issue 26).

use crate::harness::{run, run_line, stderr, stdout};

#[test]
fn r26_an_orthoimage_is_mapped_to_scale_and_the_map_is_flown() {
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f).display().to_string();
    let o = run_line(
        "field --kind beds --count 80 --beds 2 --length 4 --width 1.6 --seed 7 --out {} --ortho {}",
        &[&d("map.csv"), &d("beds.tif")],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::metadata(d("beds.truth.csv")).is_ok());
    let o = run_line(
        "map --ortho {} --out {} --eval {} --json",
        &[&d("beds.tif"), &d("flowers.csv"), &d("beds.truth.csv")],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let f1 = v["eval"]["f1"].as_f64().unwrap();
    let rmse = v["eval"]["rmse"].as_f64().unwrap();
    assert!(f1 >= 0.95, "F1 {f1} at 2.5 mm/px: {v}");
    assert!(rmse <= 0.01, "RMSE {rmse} m: {v}");
    // The map is the mission's: every flower found is flown to and pollinated.
    let o = run_line(
        "mission --map {} --no-perception --repeatable --quiet --json --out {}",
        &[&d("flowers.csv"), &d("run")],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(s["end"]["kind"], "completed", "{s}");
    assert_eq!(s["pollinated"], v["flowers"], "{s}");
}

#[test]
fn r26_a_tiff_without_georeference_is_refused_unless_gsd_and_origin_are_given() {
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f).display().to_string();
    let o = run_line(
        "field --kind beds --count 20 --beds 1 --length 2 --width 1 --seed 3 --out {} --ortho {}",
        &[&d("map.csv"), &d("geo.tif")],
    );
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
    let o = run_line(
        "map --ortho {} --gsd {} --origin {} --eval {} --json",
        &[
            &d("plain.tif"),
            &gsd.to_string(),
            &format!("{x0},{y0}"),
            &d("geo.truth.csv"),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["eval"]["f1"].as_f64().unwrap() >= 0.9, "{v}");
    // Not a TIFF at all: an error naming the file.
    std::fs::write(d("junk.tif"), b"not an image").unwrap();
    let o = run(&["map", "--ortho", &d("junk.tif")]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("junk.tif"), "{}", stderr(&o));
}

/// `aps field --ortho` of a small scene (one bed, 2 m × 1 m, 2.5 mm/px) into `dir`: the
/// image read back.
fn small_scene(dir: &std::path::Path, seed: &str) -> aps::vision::ortho_io::Orthoimage {
    let d = |f: &str| dir.join(f).display().to_string();
    let o = run_line(
        "field --kind beds --count 24 --beds 1 --length 2 --width 1 --seed {} --out {} --ortho {}",
        &[seed, &d("map.csv"), &d("scene.tif")],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    aps::vision::ortho_io::read_geotiff(std::path::Path::new(&d("scene.tif")), None).unwrap()
}

/// The truth CSV's visible flowers, shifted by `offset`.
fn truth(path: &std::path::Path, offset: [f64; 2]) -> Vec<[f64; 2]> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let (x, y, v) = (col("x"), col("y"), col("visible"));
    r.records()
        .map(|r| r.unwrap())
        .filter(|r| &r[v] == "true")
        .map(|r| {
            [
                r[x].parse::<f64>().unwrap() + offset[0],
                r[y].parse::<f64>().unwrap() + offset[1],
            ]
        })
        .collect()
}

#[test]
fn r26_a_utm_orthoimage_gives_a_geojson_and_a_csv_that_agree_and_the_geojson_is_flown() {
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f).display().to_string();
    let img = small_scene(dir.path(), "5");
    // The same pixels placed in UTM zone 33N (EPSG 32633), 120 km east of its meridian.
    let offset = [620_000.0, 5_800_000.0];
    let t = aps::vision::ortho_io::GeoTransform {
        x0: img.transform.x0 + offset[0],
        y0: img.transform.y0 + offset[1],
        ..img.transform
    };
    aps::vision::ortho_io::write_geotiff(
        std::path::Path::new(&d("utm.tif")),
        img.width,
        img.height,
        &img.pixels,
        &t,
        Some(32633),
    )
    .unwrap();
    for out in ["flowers.geojson", "flowers.csv"] {
        let o = run(&["map", "--ortho", &d("utm.tif"), "--out", &d(out), "--quiet"]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(stderr(&o).contains("UTM zone 33N"), "{}", stderr(&o));
    }
    let geo =
        aps::core::flowers::FlowerMap::read(std::path::Path::new(&d("flowers.geojson"))).unwrap();
    let csv = aps::core::flowers::FlowerMap::read(std::path::Path::new(&d("flowers.csv"))).unwrap();
    assert_eq!(geo.len(), csv.len());
    for (g, c) in geo.flowers().iter().zip(csv.flowers()) {
        assert!((g.position - c.position).norm() < 1e-3, "{g:?} vs {c:?}");
    }
    // Each flower's longitude/latitude is a true flower's, placed by the UTM georeference:
    // every flower found lies within 2 cm of one (the detector's error is about 1 mm), and
    // most true flowers are found.
    let text = std::fs::read_to_string(d("flowers.geojson")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let zone = aps::core::flowers::UtmZone::from_epsg(32633).unwrap();
    let found: Vec<(f64, f64)> = v["features"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let c = &f["geometry"]["coordinates"];
            assert!(f["properties"]["score"].as_f64().is_some(), "{f}");
            assert!(f["properties"]["diameter"].as_f64().unwrap() > 0.01, "{f}");
            (c[0].as_f64().unwrap(), c[1].as_f64().unwrap())
        })
        .collect();
    let truth = truth(&dir.path().join("scene.truth.csv"), offset);
    let origin = aps::core::flowers::GeoOrigin {
        lat: found[0].1,
        lon: found[0].0,
    };
    let true_local: Vec<(f64, f64)> = truth
        .iter()
        .map(|p| {
            let (lon, lat) = zone.to_geographic(p[0], p[1]);
            origin.to_local(lon, lat)
        })
        .collect();
    for f in &found {
        let (e, n) = origin.to_local(f.0, f.1);
        let nearest = true_local
            .iter()
            .map(|t| (t.0 - e).hypot(t.1 - n))
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest < 0.02,
            "a flower at {f:?} is {nearest} m from every true one"
        );
    }
    assert!(
        found.len() as f64 >= 0.85 * truth.len() as f64,
        "{} of {} true flowers found",
        found.len(),
        truth.len()
    );
    let o = run_line(
        "mission --map {} --no-perception --repeatable --quiet --json --out {}",
        &[&d("flowers.geojson"), &d("run")],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(s["end"]["kind"], "completed", "{s}");
    assert_eq!(
        s["pollinated"].as_u64().unwrap() as usize,
        found.len(),
        "{s}"
    );
}

#[test]
fn r26_png_and_jpeg_with_world_files_are_mapped_and_a_preview_is_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f).display().to_string();
    let img = small_scene(dir.path(), "9");
    let t = img.transform;
    // World file: pixel sizes, then the centre of the top-left pixel.
    let world = format!(
        "{}\n0\n0\n{}\n{}\n{}\n",
        t.dx,
        t.dy,
        t.x0 + 0.5 * t.dx,
        t.y0 + 0.5 * t.dy
    );
    let buf =
        image::RgbImage::from_raw(img.width as u32, img.height as u32, img.pixels.clone()).unwrap();
    buf.save(d("scene.png")).unwrap();
    std::fs::write(d("scene.pgw"), &world).unwrap();
    {
        let f = std::fs::File::create(d("scene.jpg")).unwrap();
        let mut enc =
            image::codecs::jpeg::JpegEncoder::new_with_quality(std::io::BufWriter::new(f), 92);
        enc.encode_image(&buf).unwrap();
    }
    std::fs::write(d("scene.jgw"), &world).unwrap();
    for (file, least) in [("scene.png", 0.95), ("scene.jpg", 0.9)] {
        let o = run_line(
            "map --ortho {} --eval {} --json --preview {}",
            &[
                &d(file),
                &d("scene.truth.csv"),
                &d(&format!("{file}.preview.png")),
            ],
        );
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        let f1 = v["eval"]["f1"].as_f64().unwrap();
        assert!(f1 >= least, "{file}: F1 {f1}: {v}");
        let p = image::open(d(&format!("{file}.preview.png"))).unwrap();
        assert!(p.width() <= 2000 && p.width() > 100, "{}", p.width());
    }
    // Without the world file: refused, naming the way out.
    std::fs::remove_file(d("scene.pgw")).unwrap();
    let o = run(&["map", "--ortho", &d("scene.png")]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--gsd and --origin"), "{}", stderr(&o));
}

#[test]
fn r26_a_geojson_of_an_image_in_local_metres_needs_its_geographic_origin() {
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f).display().to_string();
    small_scene(dir.path(), "4");
    let o = run(&["map", "--ortho", &d("scene.tif"), "--out", &d("f.geojson")]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--geo-origin"), "{}", stderr(&o));
    assert!(!dir.path().join("f.geojson").exists());
    let o = run_line(
        "map --ortho {} --out {} --geo-origin 52.1,5.2 --quiet",
        &[&d("scene.tif"), &d("f.geojson")],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // Read back about its recorded origin: the local metres of the CSV route.
    let o2 = run_line(
        "map --ortho {} --out {} --quiet",
        &[&d("scene.tif"), &d("f.csv")],
    );
    assert!(o2.status.success(), "{}", stderr(&o2));
    let g = aps::core::flowers::FlowerMap::read(std::path::Path::new(&d("f.geojson"))).unwrap();
    let c = aps::core::flowers::FlowerMap::read(std::path::Path::new(&d("f.csv"))).unwrap();
    assert_eq!(g.len(), c.len());
    for (a, b) in g.flowers().iter().zip(c.flowers()) {
        assert!((a.position - b.position).norm() < 1e-3, "{a:?} vs {b:?}");
    }
    // An existing output is kept without --force; a bad extension is refused before work.
    let o = run(&["map", "--ortho", &d("scene.tif"), "--out", &d("f.csv")]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    let o = run(&["map", "--ortho", &d("scene.tif"), "--out", &d("f.txt")]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains(".geojson"), "{}", stderr(&o));
}

#[test]
fn r26_aps_field_leaves_jpeg_artefacts_when_asked_and_refuses_a_bad_quality() {
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f).display().to_string();
    let render = |name: &str, extra: &[&str]| {
        let mut args = vec![
            "field", "--kind", "beds", "--count", "24", "--beds", "1", "--length", "2", "--width",
            "1", "--seed", "8", "--force", "--out",
        ];
        let map = d(&format!("{name}.csv"));
        let tif = d(&format!("{name}.tif"));
        args.extend([map.as_str(), "--ortho", tif.as_str()]);
        args.extend(extra);
        run(&args)
    };
    let o = render("plain", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = render("jpeg", &["--jpeg-quality", "85"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |f: &str| {
        aps::vision::ortho_io::read_geotiff(std::path::Path::new(&d(f)), None)
            .unwrap()
            .pixels
    };
    let (a, b) = (read("plain.tif"), read("jpeg.tif"));
    assert_eq!(a.len(), b.len());
    let changed = a.iter().zip(&b).filter(|(x, y)| x != y).count();
    assert!(
        changed > a.len() / 10,
        "{changed} of {} bytes changed",
        a.len()
    );
    // The same scene, compressed: its flowers are still found.
    let o = run_line(
        "map --ortho {} --eval {} --json",
        &[&d("jpeg.tif"), &d("jpeg.truth.csv")],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["eval"]["f1"].as_f64().unwrap() >= 0.85, "{v}");
    for bad in ["0", "101", "x"] {
        let o = render("bad", &["--jpeg-quality", bad]);
        assert_eq!(o.status.code(), Some(2), "quality {bad}: {}", stderr(&o));
    }
}

#[test]
fn r26_aps_map_with_the_learned_detector_or_a_model_file_maps_a_blurred_compressed_image() {
    // At the paper's 3 m height (4 mm/px), blurred and JPEG-compressed: where the classical
    // detector's colour test fails (F1 0.20 on such a scene, crates/aps-sim/tests/ortho.rs),
    // the learned one holds issue 26's target.
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f).display().to_string();
    let o = run_line(
        "field --kind beds --count 80 --beds 2 --length 4 --width 1.6 --seed 9 --gsd 0.004 --blur --jpeg-quality 80 --out {} --ortho {}",
        &[&d("map.csv"), &d("beds.tif")],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let f1 = |detector: &str| {
        let o = run_line(
            "map --ortho {} --detector {} --out {} --geo-origin 51.98,5.66 --eval {} --json --quiet --force",
            &[
                &d("beds.tif"),
                detector,
                &d("flowers.geojson"),
                &d("beds.truth.csv"),
            ],
        );
        assert!(o.status.success(), "{detector}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        eprintln!("{detector}: {}", v["eval"]);
        v["eval"]["f1"].as_f64().unwrap()
    };
    let learned = f1("model");
    assert!(learned >= 0.90, "learned F1 {learned} at 4 mm/px");
    // A model file with its settings beside it (a YOLOv8 layout, fixed input).
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/models/flowernet-yolov8.onnx"
    );
    let from_file = f1(file);
    assert!(
        (from_file - learned).abs() <= 0.02,
        "{from_file} vs {learned}"
    );
    // Bad names and files are refused with what to give.
    let o = run(&["map", "--ortho", &d("beds.tif"), "--detector", "magic"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("expected `classical`, `model`"),
        "{}",
        stderr(&o)
    );
    let o = run(&[
        "map",
        "--ortho",
        &d("beds.tif"),
        "--detector",
        &d("none.onnx"),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("none.onnx"), "{}", stderr(&o));
}
