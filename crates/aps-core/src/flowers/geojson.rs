//! GeoJSON flower maps: a FeatureCollection of Point features in WGS84 longitude/latitude,
//! converted to local east/north metres (x east, y north) about an origin.
//!
//! The conversion is the local tangent-plane approximation with the WGS84 meridian and
//! prime-vertical radii of curvature at the origin's latitude: exact to first order and better
//! than a centimetre over a few hundred metres, which is the size of a field. Each feature's
//! flower height comes from its `z` (or `height`) property, default
//! [`DEFAULT_FLOWER_HEIGHT`]; a third coordinate (ellipsoidal altitude) is ignored. Its id comes
//! from the feature's `id` member or an `id` property, else its position in the collection.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};

use super::{DEFAULT_FLOWER_HEIGHT, Flower, FlowerMap, check_coordinate};
use crate::error::{Location, MapError};

const WGS84_A: f64 = 6_378_137.0;
const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// Name of the foreign member in which APS stores the origin of a file it writes.
pub const ORIGIN_MEMBER: &str = "aps_origin";

/// The geographic point at the local frame's origin (degrees, WGS84).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GeoOrigin {
    /// Latitude, degrees north, within ±89°.
    pub lat: f64,
    /// Longitude, degrees east, within ±180°.
    pub lon: f64,
}

impl GeoOrigin {
    /// Checks the ranges; the tangent plane is undefined at the poles.
    pub fn validate(&self) -> Result<(), MapError> {
        if !(self.lat.is_finite() && self.lat.abs() <= 89.0) {
            return Err(MapError::Generator {
                setting: "origin.lat",
                message: format!("latitude {} must be finite and within ±89°", self.lat),
            });
        }
        if !(self.lon.is_finite() && self.lon.abs() <= 180.0) {
            return Err(MapError::Generator {
                setting: "origin.lon",
                message: format!("longitude {} must be finite and within ±180°", self.lon),
            });
        }
        Ok(())
    }

    /// Metres per radian of latitude (north) and of longitude (east) at the origin.
    fn radii(&self) -> (f64, f64) {
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let phi = self.lat.to_radians();
        let s2 = 1.0 - e2 * phi.sin().powi(2);
        let meridian = WGS84_A * (1.0 - e2) / s2.powf(1.5);
        let prime_vertical = WGS84_A / s2.sqrt();
        (meridian, prime_vertical * phi.cos())
    }

    /// Local (east, north) metres of a longitude/latitude in degrees.
    pub fn to_local(&self, lon: f64, lat: f64) -> (f64, f64) {
        let (m_north, m_east) = self.radii();
        let mut dlon = lon - self.lon;
        // Take the short way round the antimeridian.
        if dlon > 180.0 {
            dlon -= 360.0;
        } else if dlon < -180.0 {
            dlon += 360.0;
        }
        (
            m_east * dlon.to_radians(),
            m_north * (lat - self.lat).to_radians(),
        )
    }

    /// Longitude/latitude in degrees of local (east, north) metres; inverse of [`Self::to_local`].
    pub fn to_geographic(&self, east: f64, north: f64) -> (f64, f64) {
        let (m_north, m_east) = self.radii();
        let mut lon = self.lon + (east / m_east).to_degrees();
        if lon > 180.0 {
            lon -= 360.0;
        } else if lon < -180.0 {
            lon += 360.0;
        }
        (lon, self.lat + (north / m_north).to_degrees())
    }
}

fn syntax(location: String, message: impl Into<String>) -> MapError {
    MapError::Syntax {
        format: "GeoJSON",
        location,
        message: message.into(),
    }
}

fn field_err(at: Location, field: &str, message: impl Into<String>) -> MapError {
    MapError::Field {
        at,
        field: field.to_string(),
        message: message.into(),
    }
}

fn as_number(v: &Value, at: Location, field: &str) -> Result<f64, MapError> {
    v.as_f64()
        .ok_or_else(|| field_err(at, field, format!("`{v}` is not a number")))
}

fn as_id(v: &Value, at: Location) -> Result<u32, MapError> {
    v.as_u64()
        .and_then(|n| u32::try_from(n).ok())
        .ok_or_else(|| {
            field_err(
                at,
                "id",
                format!(
                    "`{v}` is not an id: ids are whole numbers from 0 to {}",
                    u32::MAX
                ),
            )
        })
}

impl FlowerMap {
    /// Parses a GeoJSON FeatureCollection of Point features.
    ///
    /// The origin is, in order of preference: `origin`, the file's own `aps_origin` member
    /// (written by [`FlowerMap::to_geojson_string`]), or the first feature's position. Returns the
    /// map and the origin used.
    pub fn from_geojson_str(
        text: &str,
        origin: Option<GeoOrigin>,
    ) -> Result<(Self, GeoOrigin), MapError> {
        let root: Value = serde_json::from_str(text).map_err(|e| {
            syntax(
                format!("line {}, column {}", e.line(), e.column()),
                e.to_string(),
            )
        })?;
        let obj = root
            .as_object()
            .ok_or_else(|| syntax("top level".into(), "expected a JSON object"))?;
        match obj.get("type").and_then(Value::as_str) {
            Some("FeatureCollection") => {}
            Some(other) => {
                return Err(syntax(
                    "$.type".into(),
                    format!("expected a FeatureCollection, found `{other}`"),
                ));
            }
            None => {
                return Err(syntax(
                    "$.type".into(),
                    "missing `type`: expected \"FeatureCollection\"",
                ));
            }
        }
        let features = obj
            .get("features")
            .and_then(Value::as_array)
            .ok_or_else(|| syntax("$.features".into(), "missing or not an array"))?;
        if features.is_empty() {
            return Err(MapError::Empty);
        }

        // First pass: lon/lat/z/id of each feature.
        let mut raw = Vec::with_capacity(features.len());
        for (i, feat) in features.iter().enumerate() {
            let at = Location::Feature(i);
            let loc = format!("$.features[{i}]");
            let f = feat
                .as_object()
                .ok_or_else(|| syntax(loc.clone(), "a feature must be an object"))?;
            if f.get("type").and_then(Value::as_str) != Some("Feature") {
                return Err(syntax(loc, "expected `\"type\": \"Feature\"`"));
            }
            let geom = f
                .get("geometry")
                .and_then(Value::as_object)
                .ok_or_else(|| syntax(format!("{loc}.geometry"), "missing or null geometry"))?;
            match geom.get("type").and_then(Value::as_str) {
                Some("Point") => {}
                other => {
                    return Err(syntax(
                        format!("{loc}.geometry.type"),
                        format!(
                            "geometry type {} is not supported; flower maps need Point features",
                            other
                                .map(|s| format!("`{s}`"))
                                .unwrap_or_else(|| "(missing)".into())
                        ),
                    ));
                }
            }
            let coords = geom
                .get("coordinates")
                .and_then(Value::as_array)
                .ok_or_else(|| field_err(at, "coordinates", "missing or not an array"))?;
            if coords.len() < 2 || coords.len() > 3 {
                return Err(field_err(
                    at,
                    "coordinates",
                    format!(
                        "expected [longitude, latitude] or [lon, lat, alt], got {} values",
                        coords.len()
                    ),
                ));
            }
            let lon = as_number(&coords[0], at, "longitude")?;
            let lat = as_number(&coords[1], at, "latitude")?;
            if !(lon.is_finite() && (-180.0..=180.0).contains(&lon)) {
                return Err(field_err(
                    at,
                    "longitude",
                    format!("{lon} is outside [-180, 180] degrees"),
                ));
            }
            if !(lat.is_finite() && (-90.0..=90.0).contains(&lat)) {
                return Err(field_err(
                    at,
                    "latitude",
                    format!("{lat} is outside [-90, 90] degrees"),
                ));
            }
            let props = f.get("properties").and_then(Value::as_object);
            let z = match props.and_then(|p| p.get("z").or_else(|| p.get("height"))) {
                Some(v) => check_coordinate(as_number(v, at, "z")?, at, "z")?,
                None => DEFAULT_FLOWER_HEIGHT,
            };
            let id = match f.get("id").or_else(|| props.and_then(|p| p.get("id"))) {
                Some(v) => as_id(v, at)?,
                None => i as u32,
            };
            raw.push((lon, lat, z, id));
        }

        let origin = match origin {
            Some(o) => o,
            None => match obj.get(ORIGIN_MEMBER) {
                Some(v) => serde_json::from_value::<GeoOrigin>(v.clone()).map_err(|e| {
                    syntax(
                        format!("$.{ORIGIN_MEMBER}"),
                        format!("expected {{\"lat\": .., \"lon\": ..}}: {e}"),
                    )
                })?,
                None => GeoOrigin {
                    lat: raw[0].1,
                    lon: raw[0].0,
                },
            },
        };
        origin.validate()?;

        let mut flowers = Vec::with_capacity(raw.len());
        let mut locations = Vec::with_capacity(raw.len());
        for (i, (lon, lat, z, id)) in raw.into_iter().enumerate() {
            let (x, y) = origin.to_local(lon, lat);
            flowers.push(Flower {
                id,
                position: Point3::new(x, y, z),
            });
            locations.push(Location::Feature(i));
        }
        Ok((Self::from_parts(flowers, &locations)?, origin))
    }

    /// Writes the map as a GeoJSON FeatureCollection about `origin`, recording the origin in an
    /// `aps_origin` member so that reading the file back restores the same local frame.
    pub fn to_geojson_string(&self, origin: GeoOrigin) -> String {
        let features: Vec<Value> = self
            .flowers()
            .iter()
            .map(|f| {
                let (lon, lat) = origin.to_geographic(f.position.x, f.position.y);
                json!({
                    "type": "Feature",
                    "id": f.id,
                    "geometry": { "type": "Point", "coordinates": [lon, lat] },
                    "properties": { "id": f.id, "z": f.position.z },
                })
            })
            .collect();
        let mut root = Map::new();
        root.insert("type".into(), json!("FeatureCollection"));
        root.insert(
            ORIGIN_MEMBER.into(),
            json!({ "lat": origin.lat, "lon": origin.lon }),
        );
        root.insert("features".into(), Value::Array(features));
        // Serialising a Value cannot fail.
        serde_json::to_string_pretty(&Value::Object(root)).unwrap_or_default()
    }
}
