//! The GeoTIFF writer (north-up RGB, LZW, with its GeoKeys).

use std::path::Path;

use tiff::encoder::{Compression, TiffEncoder, colortype};
use tiff::tags::Tag;

use super::*;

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
