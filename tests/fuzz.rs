//! Fuzzing of every parser a user's file reaches: flower CSV, GeoJSON, URDF, vehicle TOML,
//! mission TOML, world files and orthoimages (TIFF, BigTIFF, PNG). Each target takes arbitrary bytes and structured mutations of a valid document
//! (bit flips, deletions, duplicated slices, inserted format tokens such as quotes, brackets,
//! `nan`, `1e309`, XML comments) and must return `Ok` or a typed error: never panic, never hang
//! (a case slower than 2 s fails; one that hangs for 20 s ends the test process, printing it).
//!
//! `APS_FUZZ_CASES` sets the cases per target (default 10 000, a few seconds in all); the
//! longer runs quoted in the notes used `APS_FUZZ_CASES=1000000 cargo test --release --test
//! tests fuzz -- --nocapture`, which also prints each target's slowest case. With
//! `APS_FUZZ_DUMP=DIR` each input is written to `DIR/<target>` before it runs, so that a hang
//! leaves the input that caused it.

use std::path::Path;
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use aps::config::{EXAMPLE_CONFIG, MissionConfig};
use aps::core::flowers::{FieldBounds, FlowerMap, GeoOrigin};
use aps::core::vehicle::{VehicleToml, load_toml, load_urdf_str};

/// Cases per target.
fn cases() -> u32 {
    std::env::var("APS_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000)
}

/// Tokens that matter to at least one of the formats.
const TOKENS: &[&str] = &[
    "\"",
    "'",
    ",",
    "\n",
    "\r\n",
    "#",
    "=",
    "[",
    "]",
    "{",
    "}",
    "[[",
    "]]",
    ":",
    "<",
    ">",
    "/>",
    "</",
    "<!--",
    "-->",
    "&amp;",
    "&#51;",
    "&bogus;",
    "<![CDATA[",
    "]]>",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e309",
    "-1",
    "0",
    "-0",
    "1e-320",
    "4294967296",
    "18446744073709551616",
    "99999999",
    "0.5",
    "true",
    "null",
    "é",
    "\u{feff}",
    "\0",
    "\\u0000",
    "x",
    "y",
    "z",
    "id",
    "mass",
    "value=\"",
    "xyz=\"",
    "<link name=\"a\">",
    "<joint",
    "coordinates",
    "Feature",
    "[field]",
    "[mission]",
    "flowers = ",
    "urdf = ",
    "base = ",
];

/// One structured mutation of a document.
#[derive(Debug, Clone)]
enum Mutation {
    Flip(usize, u8),
    Delete(usize, usize),
    Insert(usize, usize),
    Duplicate(usize, usize, usize),
    Replace(usize, usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let pos = any::<usize>();
    prop_oneof![
        (pos, 0u8..8).prop_map(|(p, b)| Mutation::Flip(p, b)),
        (pos, 1usize..64).prop_map(|(p, n)| Mutation::Delete(p, n)),
        (pos, 0..TOKENS.len()).prop_map(|(p, t)| Mutation::Insert(p, t)),
        (pos, 1usize..128, any::<usize>()).prop_map(|(p, n, a)| Mutation::Duplicate(p, n, a)),
        (pos, 1usize..16, 0..TOKENS.len()).prop_map(|(p, n, t)| Mutation::Replace(p, n, t)),
    ]
}

fn apply(seed: &[u8], muts: &[Mutation]) -> Vec<u8> {
    let mut d = seed.to_vec();
    for m in muts {
        let len = d.len().max(1);
        match *m {
            Mutation::Flip(p, b) => {
                if !d.is_empty() {
                    let i = p % d.len();
                    d[i] ^= 1 << b;
                }
            }
            Mutation::Delete(p, n) => {
                let i = p % len;
                let j = (i + n).min(d.len());
                if i < j {
                    d.drain(i..j);
                }
            }
            Mutation::Insert(p, t) => {
                let i = p % (d.len() + 1);
                d.splice(i..i, TOKENS[t].bytes());
            }
            Mutation::Duplicate(p, n, at) => {
                if !d.is_empty() && d.len() < 1 << 16 {
                    let i = p % d.len();
                    let j = (i + n).min(d.len());
                    let slice = d[i..j].to_vec();
                    let k = at % (d.len() + 1);
                    d.splice(k..k, slice);
                }
            }
            Mutation::Replace(p, n, t) => {
                let i = p % (d.len() + 1);
                let j = (i + n).min(d.len());
                d.splice(i..j, TOKENS[t].bytes());
            }
        }
    }
    d
}

/// Arbitrary bytes, or a few mutations of one of the seeds.
fn input(seeds: Vec<Vec<u8>>) -> impl Strategy<Value = Vec<u8>> {
    let n = seeds.len();
    prop_oneof![
        1 => proptest::collection::vec(any::<u8>(), 0..512),
        4 => (0..n, proptest::collection::vec(mutation(), 1..8))
            .prop_map(move |(i, muts)| apply(&seeds[i], &muts)),
    ]
}

/// The longest one case may take: 100 × the slowest seen in 10⁶ cases per target (20 ms,
/// GeoJSON, 2026-12-18). A slower case fails the test with its input; one that does not return
/// within [`HANG`] (a hang) ends the test process, printing the input.
const SLOW_CASE: Duration = Duration::from_secs(2);
/// See [`SLOW_CASE`].
const HANG: Duration = Duration::from_secs(20);

/// The case running now (when it started, its input), for the watchdog.
type Running = Option<(Instant, Vec<u8>)>;

/// Runs `target` on `cases()` inputs (it says whether the input was accepted); a panic, or a
/// case slower than [`SLOW_CASE`], fails the test with the (shrunk) input, and a case that
/// hangs ends the process (a watchdog, [`HANG`]). Prints the counts and the slowest case.
fn fuzz(name: &str, seeds: Vec<Vec<u8>>, target: impl Fn(&str) -> bool) {
    fuzz_bytes(name, seeds, |bytes| target(&String::from_utf8_lossy(bytes)))
}

/// [`fuzz`] of a target that takes bytes (a binary format).
fn fuzz_bytes(name: &str, seeds: Vec<Vec<u8>>, target: impl Fn(&[u8]) -> bool) {
    // The case running now, for the watchdog.
    let running: std::sync::Arc<std::sync::Mutex<Running>> = std::sync::Arc::default();
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let watchdog = {
        let (running, done, name) = (running.clone(), done.clone(), name.to_string());
        std::thread::spawn(move || {
            while !done.load(std::sync::atomic::Ordering::SeqCst) {
                if let Some((t0, input)) = &*running.lock().unwrap_or_else(|e| e.into_inner())
                    && t0.elapsed() > HANG
                {
                    eprintln!(
                        "fuzz {name}: a case has run for more than {HANG:?} (a hang); its input: {:?}",
                        String::from_utf8_lossy(input)
                    );
                    std::process::exit(101);
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        })
    };
    let mut runner = TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    });
    let slowest = std::cell::Cell::new(Duration::ZERO);
    let count = std::cell::Cell::new(0u64);
    let accepted = std::cell::Cell::new(0u64);
    let dump = std::env::var_os("APS_FUZZ_DUMP").map(std::path::PathBuf::from);
    let result = runner.run(&input(seeds), |bytes| {
        if let Some(dir) = &dump {
            // The input under test, so that a hang leaves it behind.
            std::fs::write(dir.join(name.replace(' ', "_")), &bytes)
                .expect("APS_FUZZ_DUMP is writable");
        }
        let t = Instant::now();
        *running.lock().unwrap_or_else(|e| e.into_inner()) = Some((t, bytes.clone()));
        if target(&bytes) {
            accepted.set(accepted.get() + 1);
        }
        let took = t.elapsed();
        *running.lock().unwrap_or_else(|e| e.into_inner()) = None;
        slowest.set(slowest.get().max(took));
        count.set(count.get() + 1);
        if took > SLOW_CASE {
            return Err(proptest::test_runner::TestCaseError::fail(format!(
                "a case took {took:?} (> {SLOW_CASE:?})"
            )));
        }
        Ok(())
    });
    done.store(true, std::sync::atomic::Ordering::SeqCst);
    let _ = watchdog.join();
    eprintln!(
        "fuzz {name}: {} executions ({} accepted), slowest {:?}",
        count.get(),
        accepted.get(),
        slowest.get()
    );
    if let Err(e) = result {
        panic!("fuzz {name}: {e}");
    }
}

fn sample_map() -> FlowerMap {
    FlowerMap::uniform(6, FieldBounds::PAPER_ROW, 0.2, 3).unwrap()
}

#[test]
fn fuzz_flower_csv() {
    let seeds = vec![
        sample_map().to_csv_string().into_bytes(),
        b"# a comment\nID,Y,X\n7,1.5,2\n8,3,4\n".to_vec(),
    ];
    fuzz("flower csv", seeds, |text| {
        let Ok(m) = FlowerMap::from_csv_str(text) else {
            return false;
        };
        // What was accepted is a valid map: it writes and reads back.
        let back = FlowerMap::from_csv_str(&m.to_csv_string()).expect("round trip");
        assert_eq!(back.len(), m.len());
        true
    });
}

#[test]
fn fuzz_flower_geojson() {
    let origin = GeoOrigin {
        lat: 51.98,
        lon: 5.66,
    };
    let seeds = vec![sample_map().to_geojson_string(origin).into_bytes()];
    fuzz("flower geojson", seeds, |text| {
        let free = FlowerMap::from_geojson_str(text, None).is_ok();
        FlowerMap::from_geojson_str(text, Some(origin)).is_ok() || free
    });
}

#[test]
fn fuzz_urdf() {
    let seeds = vec![
        include_bytes!("../data/vehicles/crazyflie.urdf").to_vec(),
        include_bytes!("../data/vehicles/paper.urdf").to_vec(),
    ];
    let path = Path::new("fuzz.urdf");
    fuzz("urdf", seeds, |text| {
        let Ok((v, _)) = load_urdf_str(text, path, &VehicleToml::default()) else {
            return false;
        };
        v.validate().expect("a loaded vehicle is valid");
        true
    });
}

#[test]
fn fuzz_vehicle_toml() {
    let seeds = vec![
        include_bytes!("../data/vehicles/crazyflie.toml").to_vec(),
        include_bytes!("../data/vehicles/paper.toml").to_vec(),
        b"base = \"paper\"\nmass = 0.6\ninertia = [0.01, 0.01, 0.02]\nrotors = [{ position = [0.1, 0, 0], spin = 1 }]\n".to_vec(),
    ];
    // Relative `urdf` keys resolve next to this (non-existent) file, into data/vehicles.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/vehicles/fuzz.toml");
    fuzz("vehicle toml", seeds, |text| {
        let Ok(t) = toml::from_str::<VehicleToml>(text) else {
            return false;
        };
        let Ok((v, _)) = load_toml(&t, &path) else {
            return false;
        };
        v.validate().expect("a loaded vehicle is valid");
        true
    });
}

#[test]
fn fuzz_mission_toml() {
    let seeds = vec![
        EXAMPLE_CONFIG.as_bytes().to_vec(),
        b"seed = 3\n[field]\nflowers = 12\nlength = 20.0\n[mission.autopilot.planner]\nmethod = \"exact\"\n".to_vec(),
    ];
    fuzz("mission toml", seeds, |text| {
        let Ok(cfg) = MissionConfig::parse(text, "fuzz") else {
            return false;
        };
        let Ok((map, field)) = cfg.flower_map() else {
            return false;
        };
        let Ok(s) = cfg.settings(field) else {
            return false;
        };
        assert!(field.validate().is_ok());
        assert!(s.validate().is_ok());
        assert!(
            map.flowers()
                .iter()
                .all(|f| field.contains(f.position.x, f.position.y))
        );
        true
    });
}

#[test]
fn fuzz_world_file() {
    let seeds = vec![
        b"0.0025\n0\n0\n-0.0025\n412345.00125\n3278901.24875\n".to_vec(),
        b"  0.004 0.0 0.0 -0.004 1.002 1.998 ".to_vec(),
    ];
    fuzz("world file", seeds, |text| {
        let Ok(t) = aps::vision::ortho_io::parse_world_file(text, std::path::Path::new("fuzz.tfw"))
        else {
            return false;
        };
        // What was accepted is a usable north-up georeference.
        assert!(t.dx > 0.0 && t.dy != 0.0 && t.x0.is_finite() && t.y0.is_finite());
        true
    });
}

#[test]
fn fuzz_orthoimage() {
    use aps::vision::ortho_io::{GeoTransform, OrthoReader, write_geotiff};
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (24usize, 17usize);
    let px: Vec<u8> = (0..w * h * 3).map(|i| (i * 37 % 251) as u8).collect();
    let t = GeoTransform::north_up(10.0, 20.0, 0.0025);
    let mut seeds = Vec::new();
    let p = dir.path().join("seed.tif");
    write_geotiff(&p, w, h, &px, &t, Some(32633)).unwrap();
    seeds.push(std::fs::read(&p).unwrap());
    {
        use tiff::encoder::{TiffEncoder, colortype};
        let mut big = std::io::Cursor::new(Vec::new());
        let mut enc = TiffEncoder::new_big(&mut big).unwrap();
        let mut img = enc.new_image::<colortype::RGBA8>(8, 5).unwrap();
        img.rows_per_strip(2).unwrap();
        img.encoder()
            .write_tag(tiff::tags::Tag::ModelPixelScaleTag, &[0.01, 0.01, 0.0][..])
            .unwrap();
        img.encoder()
            .write_tag(
                tiff::tags::Tag::ModelTiepointTag,
                &[0.0, 0.0, 0.0, 1.0, 2.0, 0.0][..],
            )
            .unwrap();
        img.write_data(&[7u8; 8 * 5 * 4]).unwrap();
        seeds.push(big.into_inner());
    }
    {
        let mut png = std::io::Cursor::new(Vec::new());
        image::RgbImage::from_raw(w as u32, h as u32, px.clone())
            .unwrap()
            .write_to(&mut png, image::ImageFormat::Png)
            .unwrap();
        seeds.push(png.into_inner());
    }
    let file = dir.path().join("case.img");
    let fallback = Some(GeoTransform::north_up(0.0, 0.0, 0.01));
    fuzz_bytes("orthoimage", seeds, |bytes| {
        std::fs::write(&file, bytes).unwrap();
        let Ok(mut r) = OrthoReader::open(&file, fallback) else {
            return false;
        };
        // What opened has a usable georeference, and its pixels read (or fail) band by band;
        // an absurd size claimed by a damaged header is not read (it would only allocate).
        assert!(r.transform.dx > 0.0 && r.transform.x0.is_finite());
        if r.width.saturating_mul(r.height) > 4_000_000 {
            return true;
        }
        let mut band = Vec::new();
        let mut y = 0;
        while y < r.height {
            let rows = 7.min(r.height - y);
            if r.read_rows(y, rows, &mut band).is_err() {
                return false;
            }
            assert_eq!(band.len(), r.width * rows * 3);
            y += rows;
        }
        true
    });
}
