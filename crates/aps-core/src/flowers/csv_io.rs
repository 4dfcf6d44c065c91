//! CSV flower maps: a header naming `x`, `y` and optionally `z` and `id` (any order, any case;
//! other columns are ignored), one flower per row, `#` comment lines allowed.

use std::fmt::Write as _;

use nalgebra::Point3;

use super::{DEFAULT_FLOWER_HEIGHT, Flower, FlowerMap, check_coordinate};
use crate::error::{Location, MapError};

struct Columns {
    x: usize,
    y: usize,
    z: Option<usize>,
    id: Option<usize>,
    count: usize,
}

fn find_columns(header: &csv::StringRecord) -> Result<Columns, MapError> {
    let mut found: [Option<usize>; 4] = [None; 4];
    for (i, name) in header.iter().enumerate() {
        let name = name
            .trim()
            .trim_start_matches('\u{feff}')
            .to_ascii_lowercase();
        let slot = match name.as_str() {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            "id" => 3,
            _ => continue,
        };
        if found[slot].is_some() {
            return Err(MapError::Header {
                message: format!("column `{name}` appears twice"),
            });
        }
        found[slot] = Some(i);
    }
    let missing: Vec<&str> = [("x", found[0]), ("y", found[1])]
        .iter()
        .filter(|(_, c)| c.is_none())
        .map(|(n, _)| *n)
        .collect();
    match (found[0], found[1]) {
        (Some(x), Some(y)) => Ok(Columns {
            x,
            y,
            z: found[2],
            id: found[3],
            count: header.len(),
        }),
        _ => Err(MapError::Header {
            message: format!(
                "missing required column(s) {} (found: {})",
                missing.join(", "),
                header.iter().collect::<Vec<_>>().join(",")
            ),
        }),
    }
}

fn number(
    record: &csv::StringRecord,
    col: usize,
    at: Location,
    field: &str,
) -> Result<f64, MapError> {
    let raw = record.get(col).unwrap_or("").trim();
    if raw.is_empty() {
        return Err(MapError::Field {
            at,
            field: field.to_string(),
            message: "empty value; every row needs a number here".to_string(),
        });
    }
    let v: f64 = raw.parse().map_err(|_| MapError::Field {
        at,
        field: field.to_string(),
        message: format!("`{raw}` is not a number"),
    })?;
    check_coordinate(v, at, field)
}

fn id_value(record: &csv::StringRecord, col: usize, at: Location) -> Result<u32, MapError> {
    let raw = record.get(col).unwrap_or("").trim();
    raw.parse::<u32>().map_err(|_| MapError::Field {
        at,
        field: "id".to_string(),
        message: format!(
            "`{raw}` is not an id: ids are whole numbers from 0 to {}",
            u32::MAX
        ),
    })
}

impl FlowerMap {
    /// Parses a CSV flower map (see the module docs of [`crate::flowers`] for the layout).
    ///
    /// Without an `id` column flowers are numbered 0, 1, 2, … in row order; without a `z` column
    /// every flower gets [`DEFAULT_FLOWER_HEIGHT`].
    pub fn from_csv_str(text: &str) -> Result<Self, MapError> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .comment(Some(b'#'))
            .flexible(true)
            .from_reader(text.as_bytes());
        let header = reader.headers().map_err(syntax)?.clone();
        if header.is_empty() || header.iter().all(|h| h.trim().is_empty()) {
            return Err(if text.trim().is_empty() {
                MapError::Empty
            } else {
                MapError::Header {
                    message: "the header line is empty".to_string(),
                }
            });
        }
        let cols = find_columns(&header)?;
        let mut flowers = Vec::new();
        let mut lines = Vec::new();
        let mut record = csv::StringRecord::new();
        loop {
            match reader.read_record(&mut record) {
                Ok(false) => break,
                Ok(true) => {}
                Err(e) => return Err(syntax(e)),
            }
            let at = Location::Line(record.position().map(|p| p.line() as usize).unwrap_or(0));
            if record.iter().all(|f| f.trim().is_empty()) {
                continue; // a blank line
            }
            if record.len() != cols.count {
                return Err(MapError::Field {
                    at,
                    field: "(row)".to_string(),
                    message: format!(
                        "row has {} fields but the header has {}",
                        record.len(),
                        cols.count
                    ),
                });
            }
            let x = number(&record, cols.x, at, "x")?;
            let y = number(&record, cols.y, at, "y")?;
            let z = match cols.z {
                Some(c) => number(&record, c, at, "z")?,
                None => DEFAULT_FLOWER_HEIGHT,
            };
            let id = match cols.id {
                Some(c) => id_value(&record, c, at)?,
                None => u32::try_from(flowers.len()).map_err(|_| MapError::Field {
                    at,
                    field: "id".to_string(),
                    message: "too many rows to number".to_string(),
                })?,
            };
            flowers.push(Flower {
                id,
                position: Point3::new(x, y, z),
            });
            lines.push(at);
        }
        Self::from_parts(flowers, &lines)
    }

    /// Writes the map as CSV with header `id,x,y,z`. Numbers are written in Rust's shortest
    /// round-trip form, so reading the text back gives exactly the same map.
    pub fn to_csv_string(&self) -> String {
        let mut s = String::with_capacity(32 * self.len() + 16);
        s.push_str("id,x,y,z\n");
        for f in self.flowers() {
            // Writing to a String cannot fail.
            let _ = writeln!(
                s,
                "{},{},{},{}",
                f.id, f.position.x, f.position.y, f.position.z
            );
        }
        s
    }
}

fn syntax(e: csv::Error) -> MapError {
    let location = e
        .position()
        .map(|p| format!("line {}", p.line()))
        .unwrap_or_else(|| "unknown position".to_string());
    MapError::Syntax {
        format: "CSV",
        location,
        message: e.to_string(),
    }
}
