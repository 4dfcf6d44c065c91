//! `aps map`: an orthoimage (GeoTIFF, or a TIFF, PNG or JPEG with a world file) in, a flower
//! map out — the paper's first module: the detector's pixel positions become flower waypoints,
//! to scale. The image is read band by band and detected tile by tile (bounded memory: a
//! tiled GeoTIFF is never decoded whole).
//!
//! The map's frame: an image in a UTM zone (EPSG 326xx/327xx) gives local east/north metres
//! about its south-west corner, whose longitude/latitude the GeoJSON records (`aps_origin`), so
//! that the CSV and the GeoJSON agree; an image in local metres (no EPSG code, as `aps field
//! --ortho` writes) keeps them, and a GeoJSON of it needs `--geo-origin`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};

use aps::core::flowers::{Flower, FlowerMap, GeoOrigin, UtmZone};
use aps::vision::Detection;
use aps::vision::eval::evaluate;
use aps::vision::ortho_io::{GeoTransform, OrthoReader};
use aps::vision::preview::Preview;
use aps::vision::tiled::{TileSettings, detect_tiled};

use super::write_atomically;

#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct MapArgs {
    /// The orthoimage: a GeoTIFF (8-bit RGB/RGBA, striped or tiled, BigTIFF), or a TIFF, PNG or
    /// JPEG with a world file beside it (.tfw, .pgw, .jgw, .wld).
    #[arg(long, value_name = "FILE.tif")]
    pub ortho: PathBuf,
    /// Where the flower map goes: .csv (local east/north metres, with score and diameter) or
    /// .geojson (WGS84); `aps mission --map` reads either.
    #[arg(long, value_name = "FILE.csv|FILE.geojson")]
    pub out: Option<PathBuf>,
    /// A PNG of the image (at most 2000 px a side) with the detections drawn.
    #[arg(long, value_name = "FILE.png")]
    pub preview: Option<PathBuf>,
    /// For an image in local metres: the latitude,longitude (degrees) of its (0, 0), for a
    /// GeoJSON map.
    #[arg(long, value_parser = parse_lat_lon, value_name = "LAT,LON")]
    pub geo_origin: Option<GeoOrigin>,
    /// Side of the tiles the image is detected in (px).
    #[arg(long, default_value_t = 2048)]
    pub tile: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// The detector: `classical` (colour and shape, no model file), `model` (the shipped
    /// learned detector, flowernet) or an ONNX model file (its settings — input size,
    /// normalisation, output decoding — from the .toml beside it; see aps_vision::model).
    #[arg(
        long,
        value_name = "classical|model|FILE.onnx",
        default_value = "classical"
    )]
    pub detector: String,
    /// For an image without georeference: metres per pixel (with --origin).
    #[arg(long, requires = "origin")]
    pub gsd: Option<f64>,
    /// For an image without georeference: X,Y (m) of its top-left corner (with --gsd).
    #[arg(long, value_parser = parse_xy, requires = "gsd")]
    pub origin: Option<[f64; 2]>,
    /// Height given to every flower of the map (m).
    #[arg(long, default_value_t = 0.2)]
    pub height: f64,
    /// Compare with a truth CSV (x, y in the image's coordinates and optionally `visible`, as
    /// `aps field --ortho` writes it): precision, recall, F1 and position error, matching one
    /// to one within --radius.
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

fn parse_lat_lon(s: &str) -> Result<GeoOrigin, String> {
    let [lat, lon] = parse_xy(s).map_err(|_| format!("expected LAT,LON in degrees, got `{s}`"))?;
    let o = GeoOrigin { lat, lon };
    o.validate().map_err(|e| e.to_string())?;
    Ok(o)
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

/// How the image's coordinates become the map's.
enum Frame {
    /// UTM: local metres about the geographic origin (the image's south-west corner).
    Utm { zone: UtmZone, origin: GeoOrigin },
    /// Local metres already (no CRS), or a projected CRS less its south-west corner; the
    /// geographic origin, if given, for a GeoJSON.
    Local {
        offset: [f64; 2],
        origin: Option<GeoOrigin>,
    },
}

impl Frame {
    fn local(&self, p: [f64; 2]) -> [f64; 2] {
        match self {
            Frame::Utm { zone, origin } => {
                let (lon, lat) = zone.to_geographic(p[0], p[1]);
                let (e, n) = origin.to_local(lon, lat);
                [e, n]
            }
            Frame::Local { offset, .. } => [p[0] - offset[0], p[1] - offset[1]],
        }
    }

    fn origin(&self) -> Option<GeoOrigin> {
        match self {
            Frame::Utm { origin, .. } => Some(*origin),
            Frame::Local { origin, .. } => *origin,
        }
    }

    fn describe(&self) -> String {
        match self {
            Frame::Utm { zone, origin } => format!(
                "local east/north metres about the image's south-west corner (UTM zone {}{}), latitude {:.8}, longitude {:.8}",
                zone.zone,
                if zone.north { "N" } else { "S" },
                origin.lat,
                origin.lon
            ),
            Frame::Local {
                offset: [0.0, 0.0], ..
            } => "the image's own metres (local east/north)".into(),
            Frame::Local { offset, .. } => format!(
                "the image's projected metres less its south-west corner ({:.3}, {:.3})",
                offset[0], offset[1]
            ),
        }
    }
}

/// Peak resident memory of this process (MB), where the system says (Linux).
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

pub fn run(a: MapArgs) -> Result<ExitCode> {
    if !(a.height.is_finite() && a.height >= 0.0) {
        bail!("--height must be a height in metres, got {}", a.height);
    }
    if !(a.radius.is_finite() && a.radius > 0.0) {
        bail!(
            "--radius must be a positive distance in metres, got {}",
            a.radius
        );
    }
    let fallback = match (a.gsd, a.origin) {
        (Some(g), Some([x, y])) if g.is_finite() && g > 0.0 => {
            Some(GeoTransform::north_up(x, y, g))
        }
        (Some(g), _) => bail!("--gsd must be a positive number of metres per pixel, got {g}"),
        _ => None,
    };
    let geojson = a.out.as_ref().is_some_and(|p| {
        p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "geojson" | "json"))
    });
    if let Some(out) = &a.out {
        let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("");
        if !geojson && !ext.eq_ignore_ascii_case("csv") {
            bail!(
                "--out {}: the map is written as .csv or .geojson; name the file so",
                out.display()
            );
        }
        if out.exists() && !a.force {
            bail!("{} exists; give --force to replace it", out.display());
        }
    }
    if let Some(p) = &a.preview {
        if !p
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("png"))
        {
            bail!(
                "--preview {}: the preview is a PNG; name it .png",
                p.display()
            );
        }
        if p.exists() && !a.force {
            bail!("{} exists; give --force to replace it", p.display());
        }
    }
    let t0 = std::time::Instant::now();
    let mut reader = OrthoReader::open(&a.ortho, fallback)?;
    let (width, height, transform) = (reader.width, reader.height, reader.transform);
    let south_west = transform.world(0.0, height as f64);
    let south_west = [
        south_west[0].min(transform.x0),
        south_west[1].min(transform.y0),
    ];
    let frame = match reader.epsg.and_then(UtmZone::from_epsg) {
        Some(zone) => {
            let (lon, lat) = zone.to_geographic(south_west[0], south_west[1]);
            let origin = GeoOrigin { lat, lon };
            origin.validate().with_context(|| {
                format!("the image's corner is not a usable geographic origin: {lat}, {lon}")
            })?;
            Frame::Utm { zone, origin }
        }
        None => Frame::Local {
            offset: if reader.epsg.is_some() {
                south_west
            } else {
                [0.0, 0.0]
            },
            origin: a.geo_origin,
        },
    };
    if geojson && frame.origin().is_none() {
        bail!(
            "{} is in {} with no geographic position: a GeoJSON map needs --geo-origin LAT,LON (where its (0, 0) is), or write a .csv",
            a.ortho.display(),
            frame.describe()
        );
    }
    let mut detector = aps::vision::detector_by_name(&a.detector)?;
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} mapping [{bar:30}] {pos}/{len} tiles, {msg} ({elapsed}, about {eta} left)",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let mut preview = a
        .preview
        .as_ref()
        .map(|_| Preview::new(width, height, 2000));
    let mut next_row = 0;
    let mut read_seconds = 0.0;
    let t1 = std::time::Instant::now();
    let found = detect_tiled(
        width,
        height,
        transform.gsd(),
        detector.as_mut(),
        &TileSettings {
            size: a.tile,
            overlap: None,
        },
        |y0, rows, out| {
            let t = std::time::Instant::now();
            reader.read_rows(y0, rows, out)?;
            read_seconds += t.elapsed().as_secs_f64();
            if let Some(p) = &mut preview
                && y0 + rows > next_row
            {
                let skip = next_row.saturating_sub(y0);
                p.add_rows(y0 + skip, width, &out[skip * width * 3..]);
                next_row = y0 + rows;
            }
            Ok::<(), aps::vision::ortho_io::OrthoIoError>(())
        },
        |p| {
            bar.set_length(p.total as u64);
            bar.set_position(p.tiles as u64);
            bar.set_message(format!("{} flowers", p.found));
        },
    )?;
    bar.finish_and_clear();
    let detect = t1.elapsed().as_secs_f64() - read_seconds;
    let positions: Vec<[f64; 2]> = found.iter().map(|d| transform.world(d.x, d.y)).collect();
    let mpx = (width * height) as f64 / 1e6;
    if let Some(out) = &a.out {
        if found.is_empty() {
            bail!(
                "no flower found in {}: nothing to write to {}",
                a.ortho.display(),
                out.display()
            );
        }
        let text = map_text(&found, &positions, &frame, &a, geojson, transform.gsd())?;
        write_atomically(out, &text, a.force)?;
    }
    if let (Some(path), Some(p)) = (&a.preview, &preview) {
        p.write_png(path, &found)?;
    }
    let scores = match &a.eval {
        Some(p) => Some(evaluate(&read_truth(p)?, &positions, a.radius)),
        None => None,
    };
    let wall = t0.elapsed().as_secs_f64();
    if a.json {
        let v = serde_json::json!({
            "image": {"width": width, "height": height, "gsd": transform.gsd(), "epsg": reader.epsg},
            "frame": frame.describe(),
            "flowers": found.len(),
            "read_seconds": read_seconds,
            "detect_seconds": detect,
            "wall_seconds": wall,
            "megapixels_per_second": mpx / detect.max(1e-9),
            "peak_rss_mb": peak_rss_mb(),
            "eval": scores,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{}: {} × {} px at {:.4} m/px: {} flowers ({:.2} s to read, {:.2} s to detect, {:.1} Mpx/s)",
            a.ortho.display(),
            width,
            height,
            transform.gsd(),
            found.len(),
            read_seconds,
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
        eprintln!(
            "wrote {} flowers to {} ({})",
            found.len(),
            out.display(),
            frame.describe()
        );
    }
    if let Some(p) = &a.preview {
        eprintln!("wrote the preview {}", p.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// The flower map's text: a CSV with a comment naming its frame, or a GeoJSON with a score and
/// diameter per flower.
fn map_text(
    found: &[Detection],
    positions: &[[f64; 2]],
    frame: &Frame,
    a: &MapArgs,
    geojson: bool,
    gsd: f64,
) -> Result<String> {
    let local: Vec<[f64; 2]> = positions.iter().map(|p| frame.local(*p)).collect();
    if !geojson {
        let mut csv = format!(
            "# aps map of {}: x, y in {}\nid,x,y,z,score,diameter\n",
            a.ortho.display(),
            frame.describe()
        );
        for (k, (d, p)) in found.iter().zip(&local).enumerate() {
            csv.push_str(&format!(
                "{k},{:.4},{:.4},{:.3},{:.3},{:.4}\n",
                p[0],
                p[1],
                a.height,
                d.score,
                d.diameter * gsd
            ));
        }
        return Ok(csv);
    }
    let Some(origin) = frame.origin() else {
        bail!("a GeoJSON map needs a geographic origin");
    };
    let flowers: Vec<Flower> = local
        .iter()
        .enumerate()
        .map(|(k, p)| Flower {
            id: k as u32,
            position: nalgebra::Point3::new(p[0], p[1], a.height),
        })
        .collect();
    let map = FlowerMap::new(flowers).context("the detected flowers do not make a valid map")?;
    let mut v: serde_json::Value = serde_json::from_str(&map.to_geojson_string(origin))?;
    if let Some(features) = v.get_mut("features").and_then(|f| f.as_array_mut()) {
        for (f, d) in features.iter_mut().zip(found) {
            if let Some(props) = f.get_mut("properties").and_then(|p| p.as_object_mut()) {
                props.insert(
                    "score".into(),
                    serde_json::json!((d.score * 1e3).round() / 1e3),
                );
                props.insert(
                    "diameter".into(),
                    serde_json::json!((d.diameter * gsd * 1e4).round() / 1e4),
                );
            }
        }
    }
    Ok(serde_json::to_string_pretty(&v)?)
}
