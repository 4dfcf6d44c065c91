//! `aps map`: an orthoimage (GeoTIFF, or a TIFF with a world file) in, a flower map out — the
//! paper's first module: the detector's pixel positions become flower waypoints, to scale.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};

use aps::vision::eval::evaluate;
use aps::vision::ortho_io::{GeoTransform, read_geotiff};
use aps::vision::{ClassicalDetector, ClassicalSettings, Detector, RgbView, Tile};

use super::write_atomically;

/// Which detector.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum DetectorArg {
    /// Colour and shape (no model file).
    Classical,
}

#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct MapArgs {
    /// The orthoimage: a GeoTIFF (8-bit RGB/RGBA), or a TIFF with a .tfw world file beside it.
    #[arg(long, value_name = "FILE.tif")]
    pub ortho: PathBuf,
    /// Where the flower map goes (.csv, in the image's metres: `aps mission --map` reads it).
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// The detector.
    #[arg(long, value_enum, default_value_t = DetectorArg::Classical)]
    pub detector: DetectorArg,
    /// For an image without georeference: metres per pixel (with --origin).
    #[arg(long, requires = "origin")]
    pub gsd: Option<f64>,
    /// For an image without georeference: X,Y (m) of its top-left corner (with --gsd).
    #[arg(long, value_parser = parse_xy, requires = "gsd")]
    pub origin: Option<[f64; 2]>,
    /// Height given to every flower of the map (m).
    #[arg(long, default_value_t = 0.2)]
    pub height: f64,
    /// Compare with a truth CSV (x, y and optionally `visible`, as `aps field --ortho` writes
    /// it): precision, recall, F1 and position error, matching one to one within --radius.
    #[arg(long, value_name = "TRUTH.csv")]
    pub eval: Option<PathBuf>,
    /// Matching radius of --eval (m).
    #[arg(long, default_value_t = 0.02)]
    pub radius: f64,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

fn parse_xy(s: &str) -> Result<[f64; 2], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("expected X,Y in metres, got `{s}`"))?;
    match v.as_slice() {
        [x, y] if x.is_finite() && y.is_finite() => Ok([*x, *y]),
        _ => Err(format!("expected X,Y in metres, got `{s}`")),
    }
}

/// A truth CSV: (x, y) of the visible flowers.
fn read_truth(path: &std::path::Path) -> Result<Vec<[f64; 2]>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let header: Vec<String> = lines
        .next()
        .with_context(|| format!("{} is empty", path.display()))?
        .split(',')
        .map(|h| h.trim().to_ascii_lowercase())
        .collect();
    let col = |name: &str| header.iter().position(|h| h == name);
    let (Some(xi), Some(yi)) = (col("x"), col("y")) else {
        bail!("{}: the header must name x and y columns", path.display());
    };
    let vi = col("visible");
    let mut out = Vec::new();
    for (k, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |i: usize| -> Result<f64> {
            f.get(i)
                .and_then(|v| v.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .with_context(|| format!("{} line {}: a bad number", path.display(), k + 2))
        };
        if vi.is_some_and(|i| f.get(i) == Some(&"false")) {
            continue;
        }
        out.push([num(xi)?, num(yi)?]);
    }
    Ok(out)
}

pub fn run(a: MapArgs) -> Result<ExitCode> {
    if !(a.height.is_finite() && a.height >= 0.0) {
        bail!("--height must be a height in metres, got {}", a.height);
    }
    let fallback = match (a.gsd, a.origin) {
        (Some(g), Some([x, y])) if g.is_finite() && g > 0.0 => {
            Some(GeoTransform::north_up(x, y, g))
        }
        (Some(g), _) => bail!("--gsd must be a positive number of metres per pixel, got {g}"),
        _ => None,
    };
    let t0 = std::time::Instant::now();
    let o = read_geotiff(&a.ortho, fallback)?;
    let read = t0.elapsed().as_secs_f64();
    let mut detector = match a.detector {
        DetectorArg::Classical => ClassicalDetector::new(ClassicalSettings::default())?,
    };
    let tile = Tile {
        image: RgbView::new(o.width, o.height, &o.pixels)?,
        gsd: o.transform.gsd(),
    };
    let mut found = Vec::new();
    let t1 = std::time::Instant::now();
    detector.detect(&tile, &mut found)?;
    let detect = t1.elapsed().as_secs_f64();
    let positions: Vec<[f64; 2]> = found.iter().map(|d| o.transform.world(d.x, d.y)).collect();
    let mpx = (o.width * o.height) as f64 / 1e6;
    if let Some(out) = &a.out {
        let mut csv = String::from("id,x,y,z,score,diameter\n");
        for (k, (d, p)) in found.iter().zip(&positions).enumerate() {
            csv.push_str(&format!(
                "{k},{:.4},{:.4},{:.3},{:.3},{:.4}\n",
                p[0],
                p[1],
                a.height,
                d.score,
                d.diameter * o.transform.gsd()
            ));
        }
        if found.is_empty() {
            bail!(
                "no flower found in {}: nothing to write to {}",
                a.ortho.display(),
                out.display()
            );
        }
        write_atomically(out, &csv, a.force)?;
    }
    let scores = match &a.eval {
        Some(p) => Some(evaluate(&read_truth(p)?, &positions, a.radius)),
        None => None,
    };
    if a.json {
        let v = serde_json::json!({
            "image": {"width": o.width, "height": o.height, "gsd": o.transform.gsd(), "epsg": o.epsg},
            "flowers": found.len(),
            "read_seconds": read,
            "detect_seconds": detect,
            "megapixels_per_second": mpx / detect.max(1e-9),
            "eval": scores,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{}: {} × {} px at {:.4} m/px: {} flowers ({:.2} s to read, {:.2} s to detect, {:.1} Mpx/s)",
            a.ortho.display(),
            o.width,
            o.height,
            o.transform.gsd(),
            found.len(),
            read,
            detect,
            mpx / detect.max(1e-9)
        );
        if let Some(s) = scores {
            println!(
                "against {}: precision {:.3}, recall {:.3}, F1 {:.3} ({} of {} matched within {} m), position RMSE {:.1} mm, max {:.1} mm",
                a.eval
                    .as_ref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_default(),
                s.precision,
                s.recall,
                s.f1,
                s.true_positives,
                s.truth,
                a.radius,
                s.rmse * 1e3,
                s.max_error * 1e3
            );
        }
    }
    if let Some(out) = &a.out {
        eprintln!("wrote {} flowers to {}", found.len(), out.display());
    }
    Ok(ExitCode::SUCCESS)
}
