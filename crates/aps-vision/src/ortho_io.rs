//! Orthoimages in and out: GeoTIFF (8-bit RGB or RGBA, striped or tiled, TIFF or BigTIFF,
//! uncompressed, LZW, Deflate or JPEG) with its georeference — ModelPixelScale + ModelTiepoint,
//! or ModelTransformation; the projected CRS's EPSG code from the GeoKeys — and a TIFF with a
//! world file (`.tfw`) beside it. Written: an RGB GeoTIFF (LZW) of a north-up image.
//!
//! [`GeoTransform`] maps image positions to world metres: column c, row r (sub-pixel, (0, 0)
//! the top-left corner of the first pixel) is at (x0 + c·dx, y0 + r·dy); north-up images have
//! dy < 0. Rotated or sheared georeferences are refused.

use std::path::{Path, PathBuf};

use tiff::ColorType;
use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::encoder::{Compression, TiffEncoder, colortype};
use tiff::tags::Tag;

/// Where an image's pixels are on the ground.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GeoTransform {
    /// World x of the image's top-left corner (m).
    pub x0: f64,
    /// World y of the image's top-left corner (m).
    pub y0: f64,
    /// Metres per column (> 0).
    pub dx: f64,
    /// Metres per row (< 0 for a north-up image).
    pub dy: f64,
}

impl GeoTransform {
    /// A north-up transform with square pixels of `gsd` m whose top-left corner is at
    /// (`x0`, `y0`).
    pub fn north_up(x0: f64, y0: f64, gsd: f64) -> Self {
        Self {
            x0,
            y0,
            dx: gsd,
            dy: -gsd,
        }
    }

    /// The world position of image position (column, row).
    pub fn world(&self, col: f64, row: f64) -> [f64; 2] {
        [self.x0 + col * self.dx, self.y0 + row * self.dy]
    }

    /// The ground sampling distance (m per pixel; the mean of the two axes).
    pub fn gsd(&self) -> f64 {
        0.5 * (self.dx.abs() + self.dy.abs())
    }

    fn check(&self, path: &Path) -> Result<(), OrthoIoError> {
        let ok = [self.x0, self.y0, self.dx, self.dy]
            .iter()
            .all(|v| v.is_finite())
            && self.dx > 0.0
            && self.dy != 0.0;
        if ok {
            Ok(())
        } else {
            Err(OrthoIoError::Georeference {
                path: path.to_path_buf(),
                message: format!("its pixel size or origin is not usable: {self:?}"),
            })
        }
    }
}

/// An orthoimage: 8-bit RGB pixels and where they are.
#[derive(Debug, Clone)]
pub struct Orthoimage {
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// RGB, row-major, 3 bytes a pixel.
    pub pixels: Vec<u8>,
    /// The georeference.
    pub transform: GeoTransform,
    /// The projected CRS (EPSG code), if the file names one.
    pub epsg: Option<u16>,
}

/// Errors reading or writing orthoimages: each names the file and what is wrong with it.
#[derive(Debug, thiserror::Error)]
pub enum OrthoIoError {
    /// The file cannot be read or written.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// Read or write.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not a readable TIFF (truncated, corrupt, or a codec that is not built in).
    #[error("{} is not a readable TIFF: {message}", path.display())]
    Tiff {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        message: String,
    },
    /// A TIFF whose pixels are not 8-bit RGB or RGBA.
    #[error(
        "{} holds {what} pixels; APS reads 8-bit RGB or RGBA orthoimages (convert it, e.g. `gdal_translate -ot Byte -b 1 -b 2 -b 3`)",
        path.display()
    )]
    Pixels {
        /// The file.
        path: PathBuf,
        /// What it holds.
        what: String,
    },
    /// No georeference, and none given.
    #[error(
        "{} has no georeference (no ModelPixelScale + ModelTiepoint or ModelTransformation tags, and no world file beside it): give --gsd and --origin, or add a .tfw world file",
        path.display()
    )]
    NoGeoreference {
        /// The file.
        path: PathBuf,
    },
    /// A georeference APS cannot use.
    #[error("the georeference of {} is not usable: {message}", path.display())]
    Georeference {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Too large to decode whole.
    #[error(
        "{} is {width} × {height} px, more than APS decodes at once (400 Mpx); crop it into parts",
        path.display()
    )]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
    },
}

/// The largest image decoded at once (pixels).
pub const MAX_PIXELS: u64 = 400_000_000;

/// GeoKey ids used here.
const GT_MODEL_TYPE: u16 = 1024;
const GT_RASTER_TYPE: u16 = 1025;
const PROJECTED_CS_TYPE: u16 = 3072;
const PROJ_LINEAR_UNITS: u16 = 3076;

/// Reads an orthoimage: a GeoTIFF, or a TIFF with a world file (`.tfw`) beside it; `fallback`
/// is the georeference to use when the file has none (e.g. from `--gsd` and `--origin`).
pub fn read_geotiff(
    path: &Path,
    fallback: Option<GeoTransform>,
) -> Result<Orthoimage, OrthoIoError> {
    let tiff_err = |e: tiff::TiffError| OrthoIoError::Tiff {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let file = std::fs::File::open(path).map_err(|source| OrthoIoError::Io {
        action: "read",
        path: path.to_path_buf(),
        source,
    })?;
    let mut limits = Limits::default();
    limits.decoding_buffer_size = (MAX_PIXELS * 4) as usize;
    let mut d = Decoder::new(std::io::BufReader::new(file))
        .map_err(tiff_err)?
        .with_limits(limits);
    let (width, height) = d.dimensions().map_err(tiff_err)?;
    if u64::from(width) * u64::from(height) > MAX_PIXELS {
        return Err(OrthoIoError::TooLarge {
            path: path.to_path_buf(),
            width,
            height,
        });
    }
    let channels = match d.colortype().map_err(tiff_err)? {
        ColorType::RGB(8) => 3,
        ColorType::RGBA(8) => 4,
        ColorType::RGB(b) | ColorType::RGBA(b) => {
            return Err(OrthoIoError::Pixels {
                path: path.to_path_buf(),
                what: format!("{b}-bit RGB"),
            });
        }
        ColorType::Gray(b) | ColorType::GrayA(b) => {
            return Err(OrthoIoError::Pixels {
                path: path.to_path_buf(),
                what: format!("single-band (grey, {b}-bit)"),
            });
        }
        ColorType::Palette(_) => {
            return Err(OrthoIoError::Pixels {
                path: path.to_path_buf(),
                what: "palette (indexed colour)".into(),
            });
        }
        other => {
            return Err(OrthoIoError::Pixels {
                path: path.to_path_buf(),
                what: format!("{other:?}"),
            });
        }
    };
    let transform = match georeference(&mut d, path)? {
        Some(t) => t,
        None => match world_file_of(path)? {
            Some(t) => t,
            None => fallback.ok_or_else(|| OrthoIoError::NoGeoreference {
                path: path.to_path_buf(),
            })?,
        },
    };
    transform.check(path)?;
    let epsg = d
        .find_tag_unsigned_vec::<u16>(Tag::GeoKeyDirectoryTag)
        .ok()
        .flatten()
        .and_then(|keys| {
            keys.get(4..)?
                .chunks_exact(4)
                .find(|k| k[0] == PROJECTED_CS_TYPE && k[1] == 0 && k[3] != 32767)
                .map(|k| k[3])
        });
    let data = match d.read_image().map_err(tiff_err)? {
        DecodingResult::U8(v) => v,
        _ => {
            return Err(OrthoIoError::Pixels {
                path: path.to_path_buf(),
                what: "non-8-bit".into(),
            });
        }
    };
    let n = width as usize * height as usize;
    if data.len() != n * channels {
        return Err(OrthoIoError::Tiff {
            path: path.to_path_buf(),
            message: format!(
                "{} bytes of pixels for {width} × {height} × {channels}",
                data.len()
            ),
        });
    }
    let pixels = if channels == 3 {
        data
    } else {
        data.chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect()
    };
    Ok(Orthoimage {
        width: width as usize,
        height: height as usize,
        pixels,
        transform,
        epsg,
    })
}

/// The GeoTIFF tags' georeference, if any.
fn georeference<R: std::io::Read + std::io::Seek>(
    d: &mut Decoder<R>,
    path: &Path,
) -> Result<Option<GeoTransform>, OrthoIoError> {
    let vec = |d: &mut Decoder<R>, tag| -> Option<Vec<f64>> {
        d.find_tag(tag).ok().flatten()?.into_f64_vec().ok()
    };
    let bad = |message: String| OrthoIoError::Georeference {
        path: path.to_path_buf(),
        message,
    };
    if let Some(m) = vec(d, Tag::ModelTransformationTag) {
        if m.len() != 16 {
            return Err(bad(format!(
                "ModelTransformation has {} values, not 16",
                m.len()
            )));
        }
        if m[1] != 0.0 || m[4] != 0.0 {
            return Err(bad(
                "it is rotated or sheared (APS reads north-up images)".into()
            ));
        }
        return Ok(Some(GeoTransform {
            x0: m[3],
            y0: m[7],
            dx: m[0],
            dy: m[5],
        }));
    }
    let (Some(scale), Some(tie)) = (
        vec(d, Tag::ModelPixelScaleTag),
        vec(d, Tag::ModelTiepointTag),
    ) else {
        return Ok(None);
    };
    if scale.len() < 2 || tie.len() < 6 {
        return Err(bad(format!(
            "ModelPixelScale has {} values and ModelTiepoint {} (need 3 and 6)",
            scale.len(),
            tie.len()
        )));
    }
    let (sx, sy) = (scale[0], scale[1]);
    Ok(Some(GeoTransform {
        x0: tie[3] - tie[0] * sx,
        y0: tie[4] + tie[1] * sy,
        dx: sx,
        dy: -sy,
    }))
}

/// The world file beside `image` (`.tfw`, `.tifw` or `.wld`), if one exists.
fn world_file_of(image: &Path) -> Result<Option<GeoTransform>, OrthoIoError> {
    for ext in ["tfw", "tifw", "wld", "TFW"] {
        let p = image.with_extension(ext);
        if p.exists() {
            return read_world_file(&p).map(Some);
        }
    }
    Ok(None)
}

/// Reads a world file: six numbers, one a line — A (x size), D, B (rotation terms, which must be
/// 0), E (y size, negative), C, F (the centre of the top-left pixel).
pub fn read_world_file(path: &Path) -> Result<GeoTransform, OrthoIoError> {
    let text = std::fs::read_to_string(path).map_err(|source| OrthoIoError::Io {
        action: "read",
        path: path.to_path_buf(),
        source,
    })?;
    parse_world_file(&text, path)
}

/// Parses the text of a world file (see [`read_world_file`]); `path` names it in errors.
pub fn parse_world_file(text: &str, path: &Path) -> Result<GeoTransform, OrthoIoError> {
    let bad = |message: String| OrthoIoError::Georeference {
        path: path.to_path_buf(),
        message,
    };
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| bad(format!("`{t}` is not a number")))
        })
        .collect::<Result<_, _>>()?;
    if v.len() != 6 {
        return Err(bad(format!(
            "a world file has 6 numbers, this one {}",
            v.len()
        )));
    }
    if v[1] != 0.0 || v[2] != 0.0 {
        return Err(bad("it is rotated (APS reads north-up images)".into()));
    }
    let t = GeoTransform {
        x0: v[4] - 0.5 * v[0],
        y0: v[5] - 0.5 * v[3],
        dx: v[0],
        dy: v[3],
    };
    t.check(path)?;
    Ok(t)
}

/// Writes an RGB GeoTIFF (LZW) of `width × height` pixels with `transform` (north-up) and, if
/// given, its projected CRS's EPSG code (otherwise a user-defined CRS in metres: the mission's
/// local east/north frame).
pub fn write_geotiff(
    path: &Path,
    width: usize,
    height: usize,
    rgb: &[u8],
    transform: &GeoTransform,
    epsg: Option<u16>,
) -> Result<(), OrthoIoError> {
    transform.check(path)?;
    let tiff_err = |e: tiff::TiffError| OrthoIoError::Tiff {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    if rgb.len() != width * height * 3 || transform.dy >= 0.0 {
        return Err(OrthoIoError::Georeference {
            path: path.to_path_buf(),
            message: format!(
                "{} bytes for {width} × {height} RGB, dy = {} (a north-up image needs dy < 0)",
                rgb.len(),
                transform.dy
            ),
        });
    }
    let (w, h) = (
        u32::try_from(width).map_err(|_| OrthoIoError::TooLarge {
            path: path.to_path_buf(),
            width: u32::MAX,
            height: 0,
        })?,
        u32::try_from(height).map_err(|_| OrthoIoError::TooLarge {
            path: path.to_path_buf(),
            width: 0,
            height: u32::MAX,
        })?,
    );
    let io = |source| OrthoIoError::Io {
        action: "write",
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut enc = TiffEncoder::new(std::io::BufWriter::new(file))
        .map_err(tiff_err)?
        .with_compression(Compression::Lzw);
    let mut img = enc.new_image::<colortype::RGB8>(w, h).map_err(tiff_err)?;
    let scale = [transform.dx, -transform.dy, 0.0];
    let tie = [0.0, 0.0, 0.0, transform.x0, transform.y0, 0.0];
    let crs = epsg.unwrap_or(32767);
    // Header (version 1.1.0, 4 keys), then the keys: projected, pixel is area, the CRS, metres.
    let keys: [u16; 20] = [
        1,
        1,
        0,
        4,
        GT_MODEL_TYPE,
        0,
        1,
        1,
        GT_RASTER_TYPE,
        0,
        1,
        1,
        PROJECTED_CS_TYPE,
        0,
        1,
        crs,
        PROJ_LINEAR_UNITS,
        0,
        1,
        9001,
    ];
    let e = img.encoder();
    e.write_tag(Tag::ModelPixelScaleTag, &scale[..])
        .map_err(tiff_err)?;
    e.write_tag(Tag::ModelTiepointTag, &tie[..])
        .map_err(tiff_err)?;
    e.write_tag(Tag::GeoKeyDirectoryTag, &keys[..])
        .map_err(tiff_err)?;
    img.write_data(rgb).map_err(tiff_err)?;
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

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
                0.004, 0.0, 0.0, 10.0, 0.0, -0.004, 0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                1.0,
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
}
