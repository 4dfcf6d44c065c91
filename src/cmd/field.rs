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
    /// Also render the field as a georeferenced orthoimage (GeoTIFF, in the field's local
    /// metres), with its truth beside it (`<name>.truth.csv`: id, x, y, visible).
    #[arg(long, value_name = "FILE.tif")]
    pub ortho: Option<PathBuf>,
    /// Orthoimage: ground sampling distance (m per pixel; 0.0025 ≈ 2 m height, 0.004 ≈ 3 m).
    #[arg(long, default_value_t = 0.0025)]
    pub gsd: f64,
    /// Orthoimage: the mulch over the beds.
    #[arg(long, value_enum, default_value_t = MulchArg::Black)]
    pub mulch: MulchArg,
    /// Orthoimage: sunlight, 0 (overcast) to 1 (full sun).
    #[arg(long, default_value_t = 0.8)]
    pub sun: f64,
    /// Orthoimage: blur the image (a 3 × 3 binomial kernel).
    #[arg(long)]
    pub blur: bool,
    /// Orthoimage: JPEG compression artefacts at this quality (1–100), as a camera or an
    /// orthomosaic export leaves them (the GeoTIFF itself stays lossless).
    #[arg(long, value_name = "QUALITY", value_parser = clap::value_parser!(u8).range(1..=100))]
    pub jpeg_quality: Option<u8>,
}

/// The mulch of a rendered orthoimage.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum MulchArg {
    /// Black plastic.
    Black,
    /// White plastic.
    White,
    /// Silver plastic.
    Silver,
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
    if let Some(path) = &a.ortho {
        ortho(&a, &map, &bounds, path)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Renders `map` over `bounds` into the GeoTIFF `path` and its truth CSV.
fn ortho(
    a: &FieldArgs,
    map: &aps::core::flowers::FlowerMap,
    bounds: &FieldBounds,
    path: &Path,
) -> Result<()> {
    use aps::sim::ortho::{Mulch, OrthoSettings, render};
    use aps::vision::ortho_io::{GeoTransform, write_geotiff};
    if path.exists() && !a.force {
        anyhow::bail!(
            "{} already exists; pass --force to overwrite it",
            path.display()
        );
    }
    let s = OrthoSettings {
        gsd: a.gsd,
        mulch: match a.mulch {
            MulchArg::Black => Mulch::Black,
            MulchArg::White => Mulch::White,
            MulchArg::Silver => Mulch::Silver,
        },
        sun: a.sun,
        blur: a.blur,
        jpeg_quality: a.jpeg_quality,
        seed: a.seed,
        ..OrthoSettings::default()
    };
    let o = render(map, bounds, &s)?;
    let tmp = path.with_extension("tif.tmp");
    write_geotiff(
        &tmp,
        o.width,
        o.height,
        &o.pixels,
        &GeoTransform::north_up(o.x0, o.y1, o.gsd),
        None,
    )?;
    std::fs::rename(&tmp, path)?;
    let mut truth = String::from("id,x,y,visible\n");
    for f in &o.truth {
        truth.push_str(&format!("{},{:.6},{:.6},{}\n", f.id, f.x, f.y, f.visible));
    }
    let truth_path = truth_path(path);
    write_atomically(&truth_path, &truth, true)?;
    eprintln!(
        "wrote {} ({} × {} px at {} m/px, {} flowers, {} visible) and its truth {}",
        path.display(),
        o.width,
        o.height,
        o.gsd,
        o.truth.len(),
        o.truth.iter().filter(|f| f.visible).count(),
        truth_path.display()
    );
    Ok(())
}

/// `field.tif` → `field.truth.csv`.
pub fn truth_path(ortho: &Path) -> PathBuf {
    ortho.with_extension("truth.csv")
}
