//! Writes a large GeoTIFF orthoimage — a rendered bed scene repeated to the size asked, strip
//! by strip, never whole in memory — to measure `aps map` on an image larger than the renderer
//! makes (issue 26: "a 100 Mpx orthoimage within 1 GB of memory"):
//!
//! ```text
//! cargo run --release --example large_ortho -- /tmp/big.tif 100
//! /usr/bin/time -v target/release/aps map --ortho /tmp/big.tif --json --quiet
//! ```
//!
//! The second argument is the size in megapixels (default 100). The image is in local metres
//! at 2.5 mm/px, uncompressed BigTIFF, 64 rows a strip; its flowers are the scene's, repeated.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use aps::core::flowers::{BedsSpec, FieldBounds, FlowerMap};
use aps::sim::ortho::{OrthoSettings, render};
use tiff::encoder::{Compression, TiffEncoder, colortype};
use tiff::tags::Tag;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: large_ortho OUT.tif [MEGAPIXELS]");
    let mpx: f64 = args
        .next()
        .map_or(100.0, |s| s.parse().expect("megapixels"));
    // One scene: 4 m × 1.6 m, two beds, 80 flowers (1600 × 640 px).
    let bounds = FieldBounds::new(4.0, 1.6);
    let spec = BedsSpec {
        bounds,
        beds: 2,
        ..BedsSpec::default()
    };
    let map = FlowerMap::beds(80, &spec, 1).unwrap();
    let o = render(&map, &bounds, &OrthoSettings::default()).unwrap();
    // Square-ish: as many scenes across as down (by pixels).
    let side = (mpx * 1e6).sqrt();
    let (across, down) = (
        (side / o.width as f64).ceil() as usize,
        (side / o.height as f64).ceil() as usize,
    );
    let (w, h) = (across * o.width, down * o.height);
    let file = std::fs::File::create(&path).unwrap();
    let mut enc = TiffEncoder::new_big(std::io::BufWriter::new(file))
        .unwrap()
        .with_compression(Compression::Uncompressed);
    let mut img = enc
        .new_image::<colortype::RGB8>(w as u32, h as u32)
        .unwrap();
    const ROWS: usize = 64;
    img.rows_per_strip(ROWS as u32).unwrap();
    let e = img.encoder();
    e.write_tag(Tag::ModelPixelScaleTag, &[o.gsd, o.gsd, 0.0][..])
        .unwrap();
    e.write_tag(
        Tag::ModelTiepointTag,
        &[0.0, 0.0, 0.0, 0.0, h as f64 * o.gsd, 0.0][..],
    )
    .unwrap();
    let mut strip = Vec::with_capacity(w * ROWS * 3);
    let mut y = 0;
    while y < h {
        strip.clear();
        for r in y..(y + ROWS).min(h) {
            let row = &o.pixels[(r % o.height) * o.width * 3..][..o.width * 3];
            for _ in 0..across {
                strip.extend_from_slice(row);
            }
        }
        img.write_strip(&strip).unwrap();
        y += ROWS;
    }
    img.finish().unwrap();
    eprintln!(
        "wrote {path}: {w} × {h} px ({:.1} Mpx), {} scenes of {} flowers",
        (w * h) as f64 / 1e6,
        across * down,
        o.visible().len()
    );
}
