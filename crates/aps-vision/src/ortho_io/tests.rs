use super::*;
use tiff::encoder::{TiffEncoder, colortype};

fn image() -> (usize, usize, Vec<u8>) {
    let (w, h) = (37, 23);
    let px = (0..w * h * 3).map(|i| (i * 7 % 251) as u8).collect();
    (w, h, px)
}

#[test]
fn a_geotiff_round_trips_with_its_georeference() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("o.tif");
    let (w, h, px) = image();
    let t = GeoTransform::north_up(412_345.5, 3_278_901.25, 0.0025);
    write_geotiff(&p, w, h, &px, &t, Some(32617)).unwrap();
    let o = read_geotiff(&p, None).unwrap();
    assert_eq!((o.width, o.height), (w, h));
    assert_eq!(o.pixels, px);
    assert_eq!(o.transform, t);
    assert_eq!(o.epsg, Some(32617));
    // The local frame: no EPSG code.
    write_geotiff(&p, w, h, &px, &t, None).unwrap();
    assert_eq!(read_geotiff(&p, None).unwrap().epsg, None);
}

#[test]
fn a_bigtiff_with_a_model_transformation_reads_too() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("big.tif");
    let (w, h, px) = image();
    {
        let f = std::fs::File::create(&p).unwrap();
        let mut enc = TiffEncoder::new_big(f).unwrap();
        let mut img = enc
            .new_image::<colortype::RGB8>(w as u32, h as u32)
            .unwrap();
        let m = [
            0.004, 0.0, 0.0, 10.0, 0.0, -0.004, 0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ];
        img.encoder()
            .write_tag(Tag::ModelTransformationTag, &m[..])
            .unwrap();
        img.write_data(&px).unwrap();
    }
    let o = read_geotiff(&p, None).unwrap();
    assert_eq!(o.pixels, px);
    assert_eq!(o.transform, GeoTransform::north_up(10.0, 20.0, 0.004));
}

#[test]
fn a_tiff_without_georeference_needs_a_world_file_or_a_fallback() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("plain.tif");
    let (w, h, px) = image();
    {
        let f = std::fs::File::create(&p).unwrap();
        let mut enc = TiffEncoder::new(f).unwrap();
        enc.write_image::<colortype::RGB8>(w as u32, h as u32, &px)
            .unwrap();
    }
    let e = read_geotiff(&p, None).unwrap_err();
    assert!(matches!(e, OrthoIoError::NoGeoreference { .. }), "{e}");
    assert!(e.to_string().contains("--gsd and --origin"), "{e}");
    let t = GeoTransform::north_up(1.0, 2.0, 0.004);
    assert_eq!(read_geotiff(&p, Some(t)).unwrap().transform, t);
    // A world file beside it: the centre of the top-left pixel.
    std::fs::write(
        p.with_extension("tfw"),
        "0.004\n0\n0\n-0.004\n1.002\n1.998\n",
    )
    .unwrap();
    let o = read_geotiff(&p, None).unwrap();
    assert!((o.transform.x0 - 1.0).abs() < 1e-12 && (o.transform.y0 - 2.0).abs() < 1e-12);
    std::fs::write(p.with_extension("tfw"), "0.004\n0.1\n0\n-0.004\n1\n2\n").unwrap();
    assert!(
        read_geotiff(&p, None)
            .unwrap_err()
            .to_string()
            .contains("rotated")
    );
}

#[test]
fn grey_sixteen_bit_truncated_and_foreign_files_are_typed_errors() {
    let dir = tempfile::tempdir().unwrap();
    let grey = dir.path().join("grey.tif");
    {
        let f = std::fs::File::create(&grey).unwrap();
        let mut enc = TiffEncoder::new(f).unwrap();
        enc.write_image::<colortype::Gray8>(4, 4, &[0u8; 16])
            .unwrap();
    }
    let e = read_geotiff(&grey, None).unwrap_err();
    assert!(e.to_string().contains("single-band"), "{e}");
    let rgb16 = dir.path().join("rgb16.tif");
    {
        let f = std::fs::File::create(&rgb16).unwrap();
        let mut enc = TiffEncoder::new(f).unwrap();
        enc.write_image::<colortype::RGB16>(4, 4, &[0u16; 48])
            .unwrap();
    }
    let e = read_geotiff(&rgb16, None).unwrap_err();
    assert!(e.to_string().contains("16-bit"), "{e}");
    let (w, h, px) = image();
    let good = dir.path().join("good.tif");
    write_geotiff(
        &good,
        w,
        h,
        &px,
        &GeoTransform::north_up(0.0, 1.0, 0.01),
        None,
    )
    .unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.path().join("cut.tif");
    std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
    let e = read_geotiff(&cut, None).unwrap_err();
    assert!(e.to_string().contains("cut.tif"), "{e}");
    let foreign = dir.path().join("x.tif");
    std::fs::write(&foreign, b"hello, not a tiff").unwrap();
    assert!(matches!(
        read_geotiff(&foreign, None).unwrap_err(),
        OrthoIoError::Tiff { .. }
    ));
    assert!(matches!(
        read_geotiff(&dir.path().join("missing.tif"), None).unwrap_err(),
        OrthoIoError::Io { .. }
    ));
}

/// A tiled, uncompressed, little-endian RGB(A) GeoTIFF written by hand (the `tiff` crate
/// writes strips only): an independent writer for the tiled reading path.
fn write_tiled(
    path: &Path,
    w: usize,
    h: usize,
    px: &[u8],
    tile: (usize, usize),
    channels: usize,
    t: &GeoTransform,
) {
    let (tw, th) = tile;
    let (across, down) = (w.div_ceil(tw), h.div_ceil(th));
    let mut data = Vec::new();
    let mut offsets = Vec::new();
    for ty in 0..down {
        for tx in 0..across {
            offsets.push(data.len());
            for y in 0..th {
                for x in 0..tw {
                    let (gx, gy) = (tx * tw + x, ty * th + y);
                    // Padding beyond the image: a colour the reader must not show.
                    let rgb = if gx < w && gy < h {
                        let i = 3 * (gy * w + gx);
                        [px[i], px[i + 1], px[i + 2]]
                    } else {
                        [255, 0, 255]
                    };
                    data.extend_from_slice(&rgb);
                    if channels == 4 {
                        data.push(200);
                    }
                }
            }
        }
    }
    let tile_bytes = tw * th * channels;
    // Layout: header (8), pixel data, then the IFD and its out-of-line values.
    let mut out = vec![b'I', b'I', 42, 0, 0, 0, 0, 0];
    let base = out.len();
    out.extend_from_slice(&data);
    let mut extra: Vec<u8> = Vec::new();
    let ifd_at = out.len();
    let n_entries = 14usize;
    let extra_at = ifd_at + 2 + 12 * n_entries + 4;
    let mut entries: Vec<(u16, u16, u32, Vec<u8>)> = Vec::new();
    let short = |v: &[u16]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let long = |v: &[u32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let double = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let bits = vec![8u16; channels];
    entries.push((256, 4, 1, long(&[w as u32])));
    entries.push((257, 4, 1, long(&[h as u32])));
    entries.push((258, 3, channels as u32, short(&bits)));
    entries.push((259, 3, 1, short(&[1])));
    entries.push((262, 3, 1, short(&[2])));
    entries.push((277, 3, 1, short(&[channels as u16])));
    entries.push((284, 3, 1, short(&[1])));
    entries.push((322, 4, 1, long(&[tw as u32])));
    entries.push((323, 4, 1, long(&[th as u32])));
    let offs: Vec<u32> = offsets.iter().map(|o| (base + o) as u32).collect();
    entries.push((324, 4, offs.len() as u32, long(&offs)));
    entries.push((
        325,
        4,
        offs.len() as u32,
        long(&vec![tile_bytes as u32; offs.len()]),
    ));
    entries.push((338, 3, 1, short(&[if channels == 4 { 2 } else { 0 }])));
    entries.push((33550, 12, 3, double(&[t.dx, -t.dy, 0.0])));
    entries.push((33922, 12, 6, double(&[0.0, 0.0, 0.0, t.x0, t.y0, 0.0])));
    if channels == 3 {
        // No ExtraSamples for RGB: replace it by a harmless duplicate-free tag (Software).
        entries.retain(|e| e.0 != 338);
        entries.push((305, 2, 4, b"aps\0".to_vec()));
    }
    entries.sort_by_key(|e| e.0);
    assert_eq!(entries.len(), n_entries);
    out.extend_from_slice(&(n_entries as u16).to_le_bytes());
    for (tag, ty, count, bytes) in &entries {
        out.extend_from_slice(&tag.to_le_bytes());
        out.extend_from_slice(&ty.to_le_bytes());
        out.extend_from_slice(&count.to_le_bytes());
        if bytes.len() <= 4 {
            let mut b = bytes.clone();
            b.resize(4, 0);
            out.extend_from_slice(&b);
        } else {
            let at = extra_at + extra.len();
            out.extend_from_slice(&(at as u32).to_le_bytes());
            extra.extend_from_slice(bytes);
            if extra.len() % 2 == 1 {
                extra.push(0);
            }
        }
    }
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&extra);
    out[4..8].copy_from_slice(&(ifd_at as u32).to_le_bytes());
    std::fs::write(path, out).unwrap();
}

#[test]
fn a_tiled_geotiff_reads_band_by_band_as_a_whole_image() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (101, 67);
    let px: Vec<u8> = (0..w * h * 3).map(|i| (i * 13 % 253) as u8).collect();
    let t = GeoTransform::north_up(5.0, 7.0, 0.003);
    for (channels, tile) in [(3, (16, 16)), (4, (32, 16)), (3, (128, 128))] {
        let p = dir.path().join(format!("tiled-{channels}-{}.tif", tile.0));
        write_tiled(&p, w, h, &px, tile, channels, &t);
        let o = read_geotiff(&p, None).unwrap();
        assert_eq!((o.width, o.height), (w, h));
        assert!(o.pixels == px, "{channels} channels, tiles {tile:?}");
        assert_eq!(o.transform, t);
        // Bands of odd heights, crossing tile rows anywhere.
        let mut r = OrthoReader::open(&p, None).unwrap();
        let mut band = Vec::new();
        for (y0, rows) in [(0, 1), (5, 13), (15, 2), (31, 36), (66, 1), (10, 0)] {
            r.read_rows(y0, rows, &mut band).unwrap();
            assert!(
                band[..] == px[y0 * w * 3..(y0 + rows) * w * 3],
                "rows {y0}+{rows}"
            );
        }
        let e = r.read_rows(60, 10, &mut band).unwrap_err();
        assert!(e.to_string().contains("60..70"), "{e}");
    }
}

#[test]
fn a_striped_tiff_reads_band_by_band_decoding_only_its_strips() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("strips.tif");
    let (w, h, px) = image();
    {
        let f = std::fs::File::create(&p).unwrap();
        let mut enc = TiffEncoder::new(f).unwrap();
        let mut img = enc
            .new_image::<colortype::RGB8>(w as u32, h as u32)
            .unwrap();
        img.rows_per_strip(4).unwrap();
        img.encoder()
            .write_tag(Tag::ModelPixelScaleTag, &[0.01, 0.01, 0.0][..])
            .unwrap();
        img.encoder()
            .write_tag(Tag::ModelTiepointTag, &[0.0, 0.0, 0.0, 1.0, 2.0, 0.0][..])
            .unwrap();
        img.write_data(&px).unwrap();
    }
    let mut r = OrthoReader::open(&p, None).unwrap();
    assert!(
        matches!(
            r.source,
            Source::Tiff {
                chunks: Chunks::Strips { rows: 4 },
                ..
            }
        ),
        "{r:?}"
    );
    let mut band = Vec::new();
    for (y0, rows) in [(0, 23), (3, 2), (4, 4), (22, 1), (7, 9)] {
        r.read_rows(y0, rows, &mut band).unwrap();
        assert!(
            band[..] == px[y0 * w * 3..(y0 + rows) * w * 3],
            "rows {y0}+{rows}"
        );
    }
}
