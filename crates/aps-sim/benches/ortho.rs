//! Orthoimage benchmarks (issue 26): rendering a 4 m × 1.6 m bed scene at 2.5 mm/px (1 Mpx),
//! the classical detector's throughput over it (Mpx/s, one core) whole and in 256 px tiles,
//! the learned detector's (flowernet through tract, one core) at 2.5 and 4 mm/px, and reading
//! it back from an LZW GeoTIFF band by band; and a camera frame in flight (issue 26 item 6):
//! the default camera's 3000 px frame over the default mission's field (100 flowers over
//! 100 m × 10 m) from the survey height, 5.7 m (3.8 mm/px), and from 1.3 m (a closer look).
//! `cargo bench --workspace --bench ortho` (`-- camera` for the frames alone).
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};

use aps_core::flowers::{BedsSpec, FieldBounds, FlowerMap};
use aps_sim::ortho::{OrthoSettings, render};
use aps_vision::{ClassicalDetector, ClassicalSettings, Detector, RgbView, Tile};

fn ortho(c: &mut Criterion) {
    let bounds = FieldBounds::new(4.0, 1.6);
    let spec = BedsSpec {
        bounds,
        beds: 2,
        ..BedsSpec::default()
    };
    let map = FlowerMap::beds(80, &spec, 1).unwrap();
    let s = OrthoSettings {
        seed: 1,
        ..OrthoSettings::default()
    };
    let o = render(&map, &bounds, &s).unwrap();
    let mut g = c.benchmark_group("ortho");
    g.sample_size(10);
    g.throughput(Throughput::Elements((o.width * o.height) as u64));
    g.bench_function("render 4 m x 1.6 m at 2.5 mm/px", |b| {
        b.iter(|| render(black_box(&map), &bounds, &s).unwrap())
    });
    let mut d = ClassicalDetector::new(ClassicalSettings::default()).unwrap();
    let mut out = Vec::new();
    g.bench_function("classical detector, 1 Mpx", |b| {
        b.iter(|| {
            out.clear();
            let tile = Tile {
                image: RgbView::new(o.width, o.height, &o.pixels).unwrap(),
                gsd: o.gsd,
            };
            d.detect(black_box(&tile), &mut out).unwrap();
            out.len()
        })
    });
    g.bench_function("classical detector, 1 Mpx in 256 px tiles", |b| {
        b.iter(|| {
            aps_vision::tiled::detect_tiled(
                o.width,
                o.height,
                o.gsd,
                &mut d,
                &aps_vision::tiled::TileSettings {
                    size: 256,
                    overlap: None,
                },
                |y0, rows, buf: &mut Vec<u8>| {
                    buf.clear();
                    buf.extend_from_slice(&o.pixels[y0 * o.width * 3..(y0 + rows) * o.width * 3]);
                    Ok::<(), std::io::Error>(())
                },
                |_| {},
            )
            .unwrap()
            .len()
        })
    });
    // The learned detector (flowernet through tract), one core: at 2.5 mm/px (this 1 Mpx
    // scene) and at 4 mm/px (the paper's 3 m height; 0.4 Mpx).
    let mut m = aps_vision::ModelDetector::flowernet().unwrap();
    g.bench_function("learned detector, 1 Mpx", |b| {
        b.iter(|| {
            out.clear();
            let tile = Tile {
                image: RgbView::new(o.width, o.height, &o.pixels).unwrap(),
                gsd: o.gsd,
            };
            m.detect(black_box(&tile), &mut out).unwrap();
            out.len()
        })
    });
    let coarse = render(
        &map,
        &bounds,
        &OrthoSettings {
            gsd: 0.004,
            ..s.clone()
        },
    )
    .unwrap();
    g.throughput(Throughput::Elements((coarse.width * coarse.height) as u64));
    g.bench_function("learned detector, 4 mm/px scene", |b| {
        b.iter(|| {
            out.clear();
            let tile = Tile {
                image: RgbView::new(coarse.width, coarse.height, &coarse.pixels).unwrap(),
                gsd: coarse.gsd,
            };
            m.detect(black_box(&tile), &mut out).unwrap();
            out.len()
        })
    });
    g.throughput(Throughput::Elements((o.width * o.height) as u64));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.tif");
    aps_vision::ortho_io::write_geotiff(
        &path,
        o.width,
        o.height,
        &o.pixels,
        &aps_vision::ortho_io::GeoTransform::north_up(0.0, 1.6, o.gsd),
        None,
    )
    .unwrap();
    g.bench_function("read an LZW GeoTIFF, 1 Mpx, in bands of 256 rows", |b| {
        b.iter(|| {
            let mut r = aps_vision::ortho_io::OrthoReader::open(&path, None).unwrap();
            let mut band = Vec::new();
            let mut y = 0;
            while y < r.height {
                let rows = 256.min(r.height - y);
                r.read_rows(y, rows, &mut band).unwrap();
                y += rows;
            }
            band.len()
        })
    });
    g.finish();
}

fn camera(c: &mut Criterion) {
    use aps_sim::ortho::{CameraSettings, FrameRenderer, Scene};
    let field = FieldBounds::new(100.0, 10.0);
    let map = FlowerMap::uniform(100, field, 0.2, 0).unwrap();
    let scene = Scene::new(&map, &field, &OrthoSettings::default()).unwrap();
    let ops = scene.len();
    let cam = CameraSettings::default();
    let mut r = FrameRenderer::new(scene, cam).unwrap();
    let mut g = c.benchmark_group("camera");
    g.sample_size(10);
    g.throughput(Throughput::Elements((cam.pixels * cam.pixels) as u64));
    let mut px = Vec::new();
    for (what, z) in [("survey, 5.7 m", 5.9), ("closer look, 1.3 m", 1.5)] {
        let name = format!("3000 px frame, {what}, scene of {ops} shapes");
        let mut seed = 0;
        g.bench_function(&name, |b| {
            b.iter(|| {
                seed += 1;
                let at = nalgebra::Point3::new(40.0, 5.0, z);
                r.render(black_box(&at), 0.2, seed, &mut px).unwrap()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, ortho, camera);
criterion_main!(benches);
