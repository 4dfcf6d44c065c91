//! Scores the flower detectors on held-out rendered scenes, scene by scene — the figures of
//! issue 26 — and, for a learned model, over a range of score thresholds (to choose one for a
//! model of your own):
//!
//! ```text
//! cargo run --release --example detector_scores
//! cargo run --release --example detector_scores -- --model my.onnx --thresholds 0.2,0.3,0.4 --nms 0.4
//! ```
//!
//! The scenes are those of `crates/aps-sim/tests/ortho.rs` (4 m × 1.6 m, two beds, 80
//! flowers; seeds below 100, never used in training) at 2.5 and 4 mm/px, and three scenes of
//! distractors with every flower hidden (false positives per 10 m²). Matching radius 2 cm.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use aps::sim::ortho::{HELD_OUT_SCENES, Mulch, reference_field, render};
use aps::vision::eval::evaluate;
use aps::vision::{ClassicalDetector, ClassicalSettings, ModelDetector, ModelSettings};

fn main() {
    let mut model_path: Option<String> = None;
    let mut thresholds: Vec<f64> = Vec::new();
    let mut nms: Option<f64> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--model" => model_path = args.next(),
            "--nms" => nms = Some(args.next().expect("--nms D").parse().expect("a distance")),
            "--thresholds" => {
                thresholds = args
                    .next()
                    .expect("--thresholds T1,T2,…")
                    .split(',')
                    .map(|t| t.parse().expect("a threshold"))
                    .collect()
            }
            other => {
                eprintln!(
                    "unknown argument {other}: expected --model FILE.onnx, --thresholds T1,T2, --nms D"
                );
                std::process::exit(2);
            }
        }
    }
    let load = |t: Option<f64>| -> ModelDetector {
        match &model_path {
            Some(p) => {
                let mut d = ModelDetector::from_path(std::path::Path::new(p)).unwrap();
                if let Some(t) = t {
                    let s = ModelSettings {
                        score_threshold: t,
                        nms_distance: nms.unwrap_or(d.settings().nms_distance),
                        ..d.settings().clone()
                    };
                    d = ModelDetector::from_bytes(&std::fs::read(p).unwrap(), s, p).unwrap();
                }
                d
            }
            None => {
                let s = ModelSettings {
                    score_threshold: t.unwrap_or(ModelSettings::default().score_threshold),
                    nms_distance: nms.unwrap_or(ModelSettings::default().nms_distance),
                    ..ModelSettings::default()
                };
                ModelDetector::from_bytes(aps::vision::model::FLOWERNET, s, "flowernet").unwrap()
            }
        }
    };
    let mut models: Vec<(String, ModelDetector)> = if thresholds.is_empty() {
        vec![("learned".to_string(), load(None))]
    } else {
        thresholds
            .iter()
            .map(|&t| (format!("learned@{t}"), load(Some(t))))
            .collect()
    };
    let mut classical = ClassicalDetector::new(ClassicalSettings::default()).unwrap();
    let mut header = String::from("| scene | mm/px | classical F1 (RMSE mm) |");
    for (name, _) in &models {
        header.push_str(&format!(" {name} F1 (RMSE mm) |"));
    }
    println!("{header}");
    let mut sums = vec![0.0; models.len() + 1];
    for (seed, mulch, sun, blur, jpeg_quality) in HELD_OUT_SCENES {
        for gsd in [0.0025, 0.004] {
            let s = aps::sim::ortho::scene_settings((seed, mulch, sun, blur, jpeg_quality), gsd);
            let (map, bounds) = reference_field(seed).unwrap();
            let o = render(&map, &bounds, &s).unwrap();
            let c = evaluate(&o.visible(), &o.detect(&mut classical).unwrap(), 0.02);
            sums[0] += c.f1;
            let mut row = format!(
                "| seed {seed}, {mulch:?}, sun {sun}{}{} | {} | {:.3} ({:.1}) |",
                if blur { ", blurred" } else { "" },
                jpeg_quality.map_or(String::new(), |q| format!(", JPEG {q}")),
                gsd * 1e3,
                c.f1,
                c.rmse * 1e3
            );
            for (k, (_, m)) in models.iter_mut().enumerate() {
                let r = evaluate(&o.visible(), &o.detect(m).unwrap(), 0.02);
                sums[k + 1] += r.f1;
                row.push_str(&format!(" {:.3} ({:.1}) |", r.f1, r.rmse * 1e3));
            }
            println!("{row}");
        }
    }
    let mut row = String::from("| F1 summed | | ");
    for s in &sums {
        row.push_str(&format!("{s:.3} | "));
    }
    println!("{}", row.trim_end());
    for (seed, mulch) in [(4, Mulch::White), (5, Mulch::Black), (8, Mulch::Silver)] {
        let (o, area) = aps::sim::ortho::distractors_only(seed, mulch).unwrap();
        let mut row = format!(
            "| distractors only, seed {seed}, {mulch:?} ({area} m²): false positives | | {} |",
            o.detect(&mut classical).unwrap().len()
        );
        for (_, m) in models.iter_mut() {
            row.push_str(&format!(" {} |", o.detect(m).unwrap().len()));
        }
        println!("{row}");
    }
}
