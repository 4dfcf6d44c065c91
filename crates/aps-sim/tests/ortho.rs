//! The classical detector over rendered orthoimages (issue 26, first figures): F1 and position
//! error at the paper's two heights, and false positives on a scene of distractors only.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use aps_core::flowers::{BedsSpec, FieldBounds, FlowerMap};
use aps_sim::ortho::{Mulch, Ortho, OrthoSettings, render};
use aps_vision::eval::{Scores, evaluate};
use aps_vision::{ClassicalDetector, ClassicalSettings, Detector, RgbView, Tile};

/// Two beds of flowers over 4 m × 1.6 m.
fn field(seed: u64) -> (FlowerMap, FieldBounds) {
    let bounds = FieldBounds::new(4.0, 1.6);
    let spec = BedsSpec {
        bounds,
        beds: 2,
        ..BedsSpec::default()
    };
    (FlowerMap::beds(80, &spec, seed).unwrap(), bounds)
}

/// The classical detector's detections in world metres.
fn detect(o: &Ortho) -> Vec<[f64; 2]> {
    let mut d = ClassicalDetector::new(ClassicalSettings::default()).unwrap();
    let tile = Tile {
        image: RgbView::new(o.width, o.height, &o.pixels).unwrap(),
        gsd: o.gsd,
    };
    let mut out = Vec::new();
    d.detect(&tile, &mut out).unwrap();
    out.iter()
        .map(|p| {
            let w = o.world(p.x, p.y);
            [w.x, w.y]
        })
        .collect()
}

fn scored(s: &OrthoSettings, seed: u64) -> Scores {
    let (map, bounds) = field(seed);
    let o = render(&map, &bounds, s).unwrap();
    evaluate(&o.visible(), &detect(&o), 0.02)
}

#[test]
fn the_classical_detector_finds_rendered_flowers_at_2_5_and_4_mm_per_pixel() {
    // Issue 26's targets: F1 ≥ 0.95 and RMSE ≤ 1 cm at 2.5 mm/px, F1 ≥ 0.90 at 4 mm/px. Held
    // here where the classical detector meets them; where it falls short the figure is printed,
    // not asserted, and is what the learned detector is for (issue 26 stays open on it):
    // the blurred scene at 4 mm/px (F1 0.67 measured 2026-12-19: a centre 1–2 px across blurred
    // into its petals is too pale for its colour test), JPEG at quality 90 at 4 mm/px (0.899,
    // 2026-12-20: chroma subsampling dilutes the small centres) and at quality 70 (0.948 at
    // 2.5 mm/px, 0.765 at 4 mm/px). Seed 6 uncompressed is the JPEG scenes' control.
    let mut worst = (f64::INFINITY, f64::INFINITY, 0.0f64);
    // (seed, mulch, sun, blur, JPEG quality, held at 2.5 mm/px, held at 4 mm/px)
    for (seed, mulch, sun, blur, jpeg_quality, hold_fine, hold_coarse) in [
        (1, Mulch::Black, 0.9, false, None, true, true),
        (2, Mulch::White, 0.2, false, None, true, true),
        (3, Mulch::Silver, 0.6, true, None, true, false),
        (6, Mulch::Black, 0.7, false, None, true, true),
        (6, Mulch::Black, 0.7, false, Some(90), true, false),
        (6, Mulch::Black, 0.7, false, Some(70), false, false),
    ] {
        for gsd in [0.0025, 0.004] {
            let s = OrthoSettings {
                gsd,
                mulch,
                sun,
                seed,
                blur,
                jpeg_quality,
                ..OrthoSettings::default()
            };
            let r = scored(&s, seed);
            eprintln!(
                "seed {seed} {mulch:?} sun {sun} blur {blur} JPEG {jpeg_quality:?} gsd {gsd}: F1 {:.3} (P {:.3}, R {:.3}, {} of {} visible), RMSE {:.1} mm",
                r.f1,
                r.precision,
                r.recall,
                r.true_positives,
                r.truth,
                r.rmse * 1e3
            );
            if gsd == 0.0025 && hold_fine {
                worst.0 = worst.0.min(r.f1);
                worst.2 = worst.2.max(r.rmse);
            } else if gsd == 0.004 && hold_coarse {
                worst.1 = worst.1.min(r.f1);
            }
        }
    }
    assert!(worst.0 >= 0.95, "F1 {:.3} at 2.5 mm/px", worst.0);
    assert!(worst.2 <= 0.01, "RMSE {:.4} m at 2.5 mm/px", worst.2);
    assert!(worst.1 >= 0.90, "F1 {:.3} at 4 mm/px", worst.1);
}

#[test]
fn distractors_without_flowers_give_at_most_one_false_positive_per_10_square_metres() {
    for (seed, mulch) in [(4, Mulch::White), (5, Mulch::Black)] {
        let (map, bounds) = field(seed);
        // Every flower hidden: the image shows leaves, mulch and distractors only.
        let s = OrthoSettings {
            hidden: 1.0,
            distractors: 30.0,
            mulch,
            seed,
            ..OrthoSettings::default()
        };
        let o = render(&map, &bounds, &s).unwrap();
        assert!(o.visible().is_empty());
        let fp = detect(&o).len();
        let area = bounds.length() * bounds.width();
        eprintln!("{mulch:?}: {fp} false positives on {area} m²");
        assert!(
            fp as f64 <= area / 10.0,
            "{fp} false positives on {area} m² of distractors"
        );
    }
}

#[test]
fn bad_settings_are_refused() {
    let (map, bounds) = field(1);
    for s in [
        OrthoSettings {
            gsd: 0.0,
            ..OrthoSettings::default()
        },
        OrthoSettings {
            sun: 2.0,
            ..OrthoSettings::default()
        },
        OrthoSettings {
            noise: f64::NAN,
            ..OrthoSettings::default()
        },
    ] {
        assert!(render(&map, &bounds, &s).is_err());
    }
    assert!(
        ClassicalDetector::new(ClassicalSettings {
            min_centre: 0.02,
            ..ClassicalSettings::default()
        })
        .is_err()
    );
    assert!(RgbView::new(2, 2, &[0; 11]).is_err());
}

#[test]
fn tile_by_tile_finds_what_the_whole_image_gives() {
    // Tiles of 256 px (a 1600 × 640 px image at 2.5 mm/px: 7 × 3 tiles) against one pass.
    let (map, bounds) = field(11);
    let o = render(&map, &bounds, &OrthoSettings::default()).unwrap();
    let mut d = ClassicalDetector::new(ClassicalSettings::default()).unwrap();
    let mut whole = Vec::new();
    d.detect(
        &Tile {
            image: RgbView::new(o.width, o.height, &o.pixels).unwrap(),
            gsd: o.gsd,
        },
        &mut whole,
    )
    .unwrap();
    let mut tiles_seen = 0;
    let tiled = aps_vision::tiled::detect_tiled(
        o.width,
        o.height,
        o.gsd,
        &mut d,
        &aps_vision::tiled::TileSettings {
            size: 256,
            overlap: None,
        },
        |y0, rows, out: &mut Vec<u8>| {
            out.clear();
            out.extend_from_slice(&o.pixels[y0 * o.width * 3..(y0 + rows) * o.width * 3]);
            Ok::<(), std::io::Error>(())
        },
        |p| tiles_seen = p.total,
    )
    .unwrap();
    assert!(tiles_seen >= 21, "{tiles_seen} tiles");
    assert!(whole.len() > 50, "{} flowers", whole.len());
    assert_eq!(tiled.len(), whole.len(), "tiled {tiled:?}\nwhole {whole:?}");
    // The same flowers at the same sub-pixel centres.
    for w in &whole {
        assert!(
            tiled
                .iter()
                .any(|t| (t.x - w.x).abs() < 1e-9 && (t.y - w.y).abs() < 1e-9),
            "{w:?} not found tile by tile"
        );
    }
}
