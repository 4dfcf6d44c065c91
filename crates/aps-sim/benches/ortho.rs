//! Orthoimage benchmarks (issue 26): rendering a 4 m × 1.6 m bed scene at 2.5 mm/px (1 Mpx)
//! and the classical detector's throughput over it (Mpx/s, one core).
//! `cargo bench --workspace --bench ortho`.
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
    g.finish();
}

criterion_group!(benches, ortho);
criterion_main!(benches);
