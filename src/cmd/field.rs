//! `aps field`: generate a flower map (CSV or GeoJSON) with a seeded generator.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use clap::ValueEnum;

use aps::core::flowers::{FieldBounds, GeoOrigin, MapFormat};

use super::{parse_origin, write_atomically};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum FieldKind {
    /// Uniform in the rectangle (the paper's test instances).
    Uniform,
    /// Strawberry-like parallel beds with clustered flowers.
    Beds,
}

#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct FieldArgs {
    /// Generator.
    #[arg(long, value_enum, default_value_t = FieldKind::Uniform)]
    pub kind: FieldKind,
    /// Number of flowers.
    #[arg(long, default_value_t = 100)]
    pub count: usize,
    /// Random seed (same seed, same map).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Field length along the row, x (m).
    #[arg(long, default_value_t = 100.0)]
    pub length: f64,
    /// Field width across the row, y (m).
    #[arg(long, default_value_t = 10.0)]
    pub width: f64,
    /// Flower height above ground (m) for the uniform generator; mean height for beds.
    #[arg(long, default_value_t = 0.2)]
    pub height: f64,
    /// Number of beds (beds generator).
    #[arg(long, default_value_t = 5)]
    pub beds: usize,
    /// Output file: .csv, .geojson or .json; `-` or omitted prints CSV to standard output.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Geographic origin LAT,LON of the local frame for GeoJSON output (degrees).
    #[arg(long, value_parser = parse_origin)]
    pub origin: Option<GeoOrigin>,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

pub fn run(a: FieldArgs) -> Result<ExitCode> {
    let bounds = FieldBounds::new(a.length, a.width);
    let beds = match a.kind {
        FieldKind::Uniform => None,
        FieldKind::Beds => Some(a.beds),
    };
    let map = aps::config::generate_map(a.count, bounds, a.height, beds, a.seed)?;
    match a.out.as_deref() {
        None => print!("{}", map.to_csv_string()),
        Some(p) if p == Path::new("-") => print!("{}", map.to_csv_string()),
        Some(path) => {
            let text = match MapFormat::from_path(path)? {
                MapFormat::Csv => map.to_csv_string(),
                MapFormat::GeoJson => map.to_geojson_string(a.origin.unwrap_or_default()),
            };
            write_atomically(path, &text, a.force)?;
            eprintln!(
                "wrote {} flowers ({:?}, seed {}, {} m × {} m) to {}",
                map.len(),
                a.kind,
                a.seed,
                a.length,
                a.width,
                path.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
