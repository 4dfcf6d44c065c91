//! Flower maps: the waypoints a mission visits.
//!
//! A [`FlowerMap`] is a list of [`Flower`]s, each with a unique id and a 3-D position in the
//! local field frame (metres; x along the row, y across it, z the flower's height above ground).
//! Maps come from files ([`FlowerMap::read`], CSV or GeoJSON) or from seeded generators
//! ([`FlowerMap::uniform`], [`FlowerMap::beds`]). Every constructor validates: finite coordinates
//! within [`MAX_COORDINATE`], unique ids, at least one flower.

mod csv_io;
mod generate;
mod geojson;
pub mod utm;

use std::collections::HashMap;
use std::path::Path;

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::error::{Location, MapError};

pub use generate::BedsSpec;
pub use geojson::GeoOrigin;
pub use utm::UtmZone;

/// Default flower height above ground (m) when a file gives none (formulation §1.1).
pub const DEFAULT_FLOWER_HEIGHT: f64 = 0.2;

/// The flowers' mean height (m): the plane a downward camera sees them in;
/// [`DEFAULT_FLOWER_HEIGHT`] for none.
pub fn mean_height(flowers: &[Flower]) -> f64 {
    if flowers.is_empty() {
        DEFAULT_FLOWER_HEIGHT
    } else {
        flowers.iter().map(|f| f.position.z).sum::<f64>() / flowers.len() as f64
    }
}

/// Largest accepted |coordinate| in metres. A field is at most a few kilometres across; a larger
/// value is almost always a unit mistake (degrees or millimetres where metres were meant).
pub const MAX_COORDINATE: f64 = 1.0e6;

/// One flower: a unique id and its position in the field frame (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Flower {
    /// Unique id within its map.
    pub id: u32,
    /// Position (x along the row, y across it, z height above ground), metres.
    pub position: Point3<f64>,
}

/// A validated set of flowers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlowerMap {
    flowers: Vec<Flower>,
}

/// The file formats a flower map can be read from and written to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapFormat {
    /// Comma-separated values with a header naming `x`, `y` and optionally `z`, `id`.
    Csv,
    /// A GeoJSON FeatureCollection of Point features in longitude/latitude.
    GeoJson,
}

impl MapFormat {
    /// The format a path's extension names (`.csv`; `.geojson` or `.json`).
    pub fn from_path(path: &Path) -> Result<Self, MapError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("csv") => Ok(Self::Csv),
            Some("geojson") | Some("json") => Ok(Self::GeoJson),
            _ => Err(MapError::UnknownFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// An axis-aligned field rectangle in the local frame (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldBounds {
    /// Lower x (along the row).
    pub x_min: f64,
    /// Upper x.
    pub x_max: f64,
    /// Lower y (across the row).
    pub y_min: f64,
    /// Upper y.
    pub y_max: f64,
}

impl FieldBounds {
    /// The paper's reference row: x ∈ [0, 100], y ∈ [0, 10].
    pub const PAPER_ROW: FieldBounds = FieldBounds {
        x_min: 0.0,
        x_max: 100.0,
        y_min: 0.0,
        y_max: 10.0,
    };

    /// A rectangle from the origin to (`length`, `width`).
    pub fn new(length: f64, width: f64) -> Self {
        Self {
            x_min: 0.0,
            x_max: length,
            y_min: 0.0,
            y_max: width,
        }
    }

    /// Length along x.
    pub fn length(&self) -> f64 {
        self.x_max - self.x_min
    }

    /// Width along y.
    pub fn width(&self) -> f64 {
        self.y_max - self.y_min
    }

    /// Whether (x, y) lies inside (edges included).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x_min && x <= self.x_max && y >= self.y_min && y <= self.y_max
    }

    /// Checks that the rectangle is finite and non-degenerate.
    pub fn validate(&self) -> Result<(), MapError> {
        let vals = [self.x_min, self.x_max, self.y_min, self.y_max];
        if vals
            .iter()
            .any(|v| !v.is_finite() || v.abs() > MAX_COORDINATE)
        {
            return Err(MapError::Generator {
                setting: "bounds",
                message: format!(
                    "field bounds must be finite and within ±{MAX_COORDINATE} m, got {self:?}"
                ),
            });
        }
        if self.x_max <= self.x_min || self.y_max <= self.y_min {
            return Err(MapError::Generator {
                setting: "bounds",
                message: format!(
                    "field must have positive length and width, got x ∈ [{}, {}], y ∈ [{}, {}]",
                    self.x_min, self.x_max, self.y_min, self.y_max
                ),
            });
        }
        Ok(())
    }
}

impl Default for FieldBounds {
    fn default() -> Self {
        Self::PAPER_ROW
    }
}

/// Checks one coordinate value; `line` and `field` only label the error.
pub(crate) fn check_coordinate(value: f64, at: Location, field: &str) -> Result<f64, MapError> {
    if !value.is_finite() {
        return Err(MapError::Field {
            at,
            field: field.to_string(),
            message: format!("value {value} is not a finite number"),
        });
    }
    if value.abs() > MAX_COORDINATE {
        return Err(MapError::Field {
            at,
            field: field.to_string(),
            message: format!(
                "value {value} m is beyond ±{MAX_COORDINATE} m; coordinates are local metres (check the units)"
            ),
        });
    }
    Ok(value)
}

impl FlowerMap {
    /// Builds a map from flowers, checking coordinates and id uniqueness.
    ///
    /// Errors name the flower by its 0-based index ([`Location::Index`]).
    pub fn new(flowers: Vec<Flower>) -> Result<Self, MapError> {
        let at: Vec<Location> = (0..flowers.len()).map(Location::Index).collect();
        Self::from_parts(flowers, &at)
    }

    /// Builds a map, labelling errors with the given source location of each flower.
    pub(crate) fn from_parts(
        flowers: Vec<Flower>,
        locations: &[Location],
    ) -> Result<Self, MapError> {
        if flowers.is_empty() {
            return Err(MapError::Empty);
        }
        let mut seen: HashMap<u32, Location> = HashMap::with_capacity(flowers.len());
        for (k, f) in flowers.iter().enumerate() {
            let at = locations.get(k).copied().unwrap_or(Location::Index(k));
            for (name, v) in [
                ("x", f.position.x),
                ("y", f.position.y),
                ("z", f.position.z),
            ] {
                check_coordinate(v, at, name)?;
            }
            if let Some(&first) = seen.get(&f.id) {
                return Err(MapError::DuplicateId {
                    id: f.id,
                    at,
                    first,
                });
            }
            seen.insert(f.id, at);
        }
        Ok(Self { flowers })
    }

    /// Builds a map from positions, numbering the flowers 0, 1, 2, …
    pub fn from_positions(positions: &[Point3<f64>]) -> Result<Self, MapError> {
        let flowers = positions
            .iter()
            .enumerate()
            .map(|(i, p)| Flower {
                id: i as u32,
                position: *p,
            })
            .collect();
        Self::new(flowers)
    }

    /// The flowers, in file order.
    pub fn flowers(&self) -> &[Flower] {
        &self.flowers
    }

    /// Number of flowers (never zero).
    pub fn len(&self) -> usize {
        self.flowers.len()
    }

    /// Always false: a map holds at least one flower.
    pub fn is_empty(&self) -> bool {
        self.flowers.is_empty()
    }

    /// The flower with this id, if any.
    pub fn get(&self, id: u32) -> Option<&Flower> {
        self.flowers.iter().find(|f| f.id == id)
    }

    /// The positions, in file order.
    pub fn positions(&self) -> Vec<Point3<f64>> {
        self.flowers.iter().map(|f| f.position).collect()
    }

    /// The smallest rectangle holding every flower.
    pub fn bounding_box(&self) -> FieldBounds {
        let mut b = FieldBounds {
            x_min: f64::INFINITY,
            x_max: f64::NEG_INFINITY,
            y_min: f64::INFINITY,
            y_max: f64::NEG_INFINITY,
        };
        for f in &self.flowers {
            b.x_min = b.x_min.min(f.position.x);
            b.x_max = b.x_max.max(f.position.x);
            b.y_min = b.y_min.min(f.position.y);
            b.y_max = b.y_max.max(f.position.y);
        }
        b
    }

    /// Reads a map file, choosing the format from its extension (GeoJSON about its first point).
    pub fn read(path: &Path) -> Result<Self, MapError> {
        let text = std::fs::read_to_string(path).map_err(|source| MapError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        match MapFormat::from_path(path)? {
            MapFormat::Csv => Self::from_csv_str(&text),
            MapFormat::GeoJson => Self::from_geojson_str(&text, None).map(|(m, _)| m),
        }
    }

    /// Writes a map file in the format its extension names. GeoJSON needs an `origin`; without
    /// one the local frame is placed at latitude 0, longitude 0.
    pub fn write(&self, path: &Path, origin: Option<GeoOrigin>) -> Result<(), MapError> {
        let text = match MapFormat::from_path(path)? {
            MapFormat::Csv => self.to_csv_string(),
            MapFormat::GeoJson => self.to_geojson_string(origin.unwrap_or_default()),
        };
        std::fs::write(path, text).map_err(|source| MapError::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}

#[cfg(test)]
mod tests;
