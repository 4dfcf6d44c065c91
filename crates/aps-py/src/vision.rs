//! Perception from pixels: orthoimages in (`aps.read_ortho`), flowers detected
//! (`aps.detect_flowers`), orthoimages rendered (`aps.render_ortho`) — numpy in and out.

use numpy::ndarray::{Array2, Array3};
use numpy::{
    IntoPyArray, PyArray2, PyArray3, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_vision::VisionError;
use aps_vision::ortho_io::{GeoTransform, OrthoIoError, OrthoReader};
use aps_vision::tiled::{TileSettings, detect_tiled};

use crate::{Failure, Kind, guarded, points_of};

impl From<OrthoIoError> for Failure {
    fn from(e: OrthoIoError) -> Self {
        let kind = match &e {
            OrthoIoError::Io { .. } => Kind::Io,
            _ => Kind::Invalid,
        };
        Self::new(kind, e.to_string())
    }
}

impl From<VisionError> for Failure {
    fn from(e: VisionError) -> Self {
        Self::invalid(e.to_string())
    }
}

impl From<aps_vision::tiled::TiledError<std::convert::Infallible>> for Failure {
    fn from(e: aps_vision::tiled::TiledError<std::convert::Infallible>) -> Self {
        Self::invalid(e.to_string())
    }
}

/// An image `(H, W, 3)` and its transform `(x0, y0, dx, dy, epsg or -1)`.
type ImageAndTransform<'py> = (Bound<'py, PyArray3<u8>>, (f64, f64, f64, f64, i64));

/// Reads an orthoimage (see `aps.read_ortho`).
#[pyfunction]
#[pyo3(signature = (path, gsd, origin))]
pub(crate) fn read_ortho<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    gsd: Option<f64>,
    origin: Option<(f64, f64)>,
) -> PyResult<ImageAndTransform<'py>> {
    let (w, h, pixels, t, epsg) = guarded(py, move || {
        let fallback = match (gsd, origin) {
            (Some(g), Some((x, y))) if g.is_finite() && g > 0.0 => {
                Some(GeoTransform::north_up(x, y, g))
            }
            (None, None) => None,
            _ => {
                return Err(Failure::invalid(format!(
                    "gsd and origin go together, gsd a positive number of metres per pixel; got gsd={gsd:?}, origin={origin:?}"
                )));
            }
        };
        let mut r = OrthoReader::open(&path, fallback)?;
        if (r.width as u64) * (r.height as u64) > aps_vision::ortho_io::MAX_PIXELS {
            return Err(Failure::invalid(format!(
                "{} is {} × {} px, more than is read whole (400 Mpx): map it with `aps map`, which reads it band by band",
                path.display(),
                r.width,
                r.height
            )));
        }
        let mut pixels = Vec::new();
        r.read_rows(0, r.height, &mut pixels)?;
        Ok((r.width, r.height, pixels, r.transform, r.epsg))
    })?;
    let a = Array3::from_shape_vec((h, w, 3), pixels)
        .map_err(|e| Failure::new(Kind::Internal, e.to_string()).into_py(py))?;
    Ok((
        a.into_pyarray(py),
        (t.x0, t.y0, t.dx, t.dy, epsg.map_or(-1, i64::from)),
    ))
}

/// Detects flowers in an `(H, W, 3)` uint8 image (see `aps.detect_flowers`): `(N, 4)` of
/// column, row, diameter (px) and score.
#[pyfunction]
#[pyo3(signature = (image, gsd, detector, tile))]
pub(crate) fn detect_flowers<'py>(
    py: Python<'py>,
    image: PyReadonlyArray3<'py, u8>,
    gsd: f64,
    detector: &str,
    tile: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let shape = image.shape().to_vec();
    if shape.len() != 3 || shape[2] != 3 {
        return Err(Failure::invalid(format!(
            "image must be an (H, W, 3) uint8 array, got shape {shape:?}"
        ))
        .into_py(py));
    }
    let (h, w) = (shape[0], shape[1]);
    // A C-contiguous copy only if the array is not one already.
    let pixels: Vec<u8> = match image.as_slice() {
        Ok(s) => s.to_vec(),
        Err(_) => image.as_array().iter().copied().collect(),
    };
    let detector = detector.to_string();
    let found = guarded(py, move || {
        let mut d = aps_vision::detector_by_name(&detector)?;
        Ok(detect_tiled(
            w,
            h,
            gsd,
            d.as_mut(),
            &TileSettings {
                size: tile,
                overlap: None,
            },
            |y0, rows, out| {
                out.clear();
                out.extend_from_slice(&pixels[y0 * w * 3..(y0 + rows) * w * 3]);
                Ok::<(), std::convert::Infallible>(())
            },
            |_| {},
        )?)
    })?;
    let flat: Vec<f64> = found
        .iter()
        .flat_map(|d| [d.x, d.y, d.diameter, d.score])
        .collect();
    let a = Array2::from_shape_vec((found.len(), 4), flat)
        .map_err(|e| Failure::new(Kind::Internal, e.to_string()).into_py(py))?;
    Ok(a.into_pyarray(py))
}

/// A rendered image `(H, W, 3)`, its transform `(x0, y0, dx, dy)` and its truth `(N, 4)` of
/// id, x, y, visible.
type Rendered<'py> = (
    Bound<'py, PyArray3<u8>>,
    (f64, f64, f64, f64),
    Bound<'py, PyArray2<f64>>,
);

/// Renders an orthoimage of flowers `points` over a field (see `aps.render_ortho`).
#[pyfunction]
#[pyo3(signature = (points, length, width, gsd, seed, mulch, sun, blur))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn render_ortho<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    length: f64,
    width: f64,
    gsd: f64,
    seed: u64,
    mulch: &str,
    sun: f64,
    blur: bool,
) -> PyResult<Rendered<'py>> {
    let pts = points_of(&points, "points").map_err(|e| e.into_py(py))?;
    let mulch = mulch.to_string();
    let o = guarded(py, move || {
        let mulch = match mulch.as_str() {
            "black" => aps_sim::ortho::Mulch::Black,
            "white" => aps_sim::ortho::Mulch::White,
            "silver" => aps_sim::ortho::Mulch::Silver,
            other => {
                return Err(Failure::invalid(format!(
                    "unknown mulch `{other}`: expected \"black\", \"white\" or \"silver\""
                )));
            }
        };
        let bounds = FieldBounds::new(length, width);
        bounds.validate()?;
        let map = FlowerMap::from_positions(&pts)?;
        let s = aps_sim::ortho::OrthoSettings {
            gsd,
            mulch,
            sun,
            blur,
            seed,
            ..Default::default()
        };
        aps_sim::ortho::render(&map, &bounds, &s).map_err(|e| Failure::invalid(e.to_string()))
    })?;
    let truth: Vec<f64> = o
        .truth
        .iter()
        .flat_map(|f| [f64::from(f.id), f.x, f.y, f64::from(u8::from(f.visible))])
        .collect();
    let n = o.truth.len();
    let img = Array3::from_shape_vec((o.height, o.width, 3), o.pixels)
        .map_err(|e| Failure::new(Kind::Internal, e.to_string()).into_py(py))?;
    let truth = Array2::from_shape_vec((n, 4), truth)
        .map_err(|e| Failure::new(Kind::Internal, e.to_string()).into_py(py))?;
    Ok((
        img.into_pyarray(py),
        (o.x0, o.y1, o.gsd, -o.gsd),
        truth.into_pyarray(py),
    ))
}
