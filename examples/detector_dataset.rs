//! Writes the training scenes of the learned flower detector (`scripts/train_detector.py`):
//! rendered bed scenes whose every setting is drawn at random over a wide range — ground
//! sampling distance 2–5 mm/px, the three mulches, sun to overcast, leaves over the flowers,
//! distractors, sensor noise, blur, vignetting, white balance and JPEG compression — so that
//! the model learns the flower, not one rendering of it.
//!
//! ```text
//! cargo run --release --example detector_dataset -- /tmp/flowers 400
//! ```
//!
//! Arguments: the output folder, the number of scenes (default 400), the first seed (default
//! 1000: the held-out scenes of the tests and the benchmark use seeds below 100) and the share
//! of scenes with every flower hidden — leaves, mulch and distractors only (default 0.15) — and
//! the range of the distractors' density, per m² (default `2..40`; the fine-tuning set of hard
//! negatives uses `20..60`).
//! Each scene `NNNN` is `NNNN.png` (RGB), `NNNN.csv` (one visible flower a row: column, row
//! and diameter in pixels; 0.5 is the middle of the first pixel) and a line of `scenes.jsonl`
//! with its settings.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Write;

use aps::core::flowers::{BedsSpec, FieldBounds, FlowerMap};
use aps::sim::ortho::{Mulch, OrthoSettings, render};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(
        args.next()
            .expect("usage: detector_dataset OUT_DIR [SCENES] [FIRST_SEED] [EMPTY_SHARE] [LO..HI]"),
    );
    let scenes: u64 = args.next().map_or(400, |s| s.parse().expect("scenes"));
    let first: u64 = args.next().map_or(1000, |s| s.parse().expect("first seed"));
    let empty_share: f64 = args
        .next()
        .map_or(0.15, |s| s.parse().expect("empty share"));
    assert!(
        (0.0..=1.0).contains(&empty_share),
        "the share of scenes without a visible flower is 0–1"
    );
    let (lo, hi): (f64, f64) = args.next().map_or((2.0, 40.0), |s| {
        let (lo, hi) = s.split_once("..").expect("distractors as LO..HI");
        (lo.parse().expect("LO"), hi.parse().expect("HI"))
    });
    assert!(
        lo >= 0.0 && hi > lo,
        "the distractors' density range is LO..HI with 0 <= LO < HI"
    );
    std::fs::create_dir_all(&dir).unwrap();
    let mut index = std::fs::File::create(dir.join("scenes.jsonl")).unwrap();
    let mut flowers_total = 0usize;
    let mut pixels_total = 0usize;
    for k in 0..scenes {
        let seed = first + k;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let length = rng.random_range(1.5..3.0);
        let width = rng.random_range(1.0..1.6);
        let bounds = FieldBounds::new(length, width);
        let spec = BedsSpec {
            bounds,
            beds: if width > 1.3 { 2 } else { 1 },
            ..BedsSpec::default()
        };
        let count = rng.random_range(20..90);
        let map = FlowerMap::beds(count, &spec, seed).unwrap();
        let empty = rng.random_bool(empty_share);
        let s = OrthoSettings {
            gsd: rng.random_range(0.002..0.005),
            mulch: [Mulch::Black, Mulch::White, Mulch::Silver][rng.random_range(0..3)],
            sun: rng.random_range(0.0..1.0),
            hidden: if empty {
                1.0
            } else {
                rng.random_range(0.05..0.25)
            },
            partly_covered: rng.random_range(0.05..0.35),
            distractors: rng.random_range(lo..hi),
            noise: rng.random_range(1.0..8.0),
            blur: rng.random_bool(0.3),
            vignetting: rng.random_range(0.0..0.3),
            white_balance: rng.random_range(0.0..0.12),
            jpeg_quality: rng.random_bool(0.5).then(|| rng.random_range(50..=95u8)),
            seed,
            ..OrthoSettings::default()
        };
        let o = render(&map, &bounds, &s).unwrap();
        let name = format!("{k:04}");
        image::save_buffer(
            dir.join(format!("{name}.png")),
            &o.pixels,
            o.width as u32,
            o.height as u32,
            image::ColorType::Rgb8,
        )
        .unwrap();
        let mut csv = String::from("col,row,diameter\n");
        for f in o.truth.iter().filter(|f| f.visible) {
            let col = (f.x - o.x0) / o.gsd;
            let row = (o.y1 - f.y) / o.gsd;
            csv.push_str(&format!("{col:.3},{row:.3},{:.3}\n", f.diameter / o.gsd));
            flowers_total += 1;
        }
        std::fs::write(dir.join(format!("{name}.csv")), csv).unwrap();
        writeln!(
            index,
            "{}",
            serde_json::json!({"scene": name, "width": o.width, "height": o.height, "settings": s})
        )
        .unwrap();
        pixels_total += o.width * o.height;
        if (k + 1) % 50 == 0 || k + 1 == scenes {
            eprintln!("{} of {scenes} scenes", k + 1);
        }
    }
    eprintln!(
        "{scenes} scenes, {flowers_total} visible flowers, {:.1} Mpx in {}",
        pixels_total as f64 / 1e6,
        dir.display()
    );
}
