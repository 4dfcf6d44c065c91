//! `aps`: the APS command-line tool.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};

use aps::core::flowers::{BedsSpec, FieldBounds, FlowerMap, GeoOrigin, MapFormat};
use aps::core::vehicle::VehicleParams;

/// APS — path planning, flight control and simulation for drone pollination.
#[derive(Parser, Debug)]
#[command(name = "aps", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Generate a flower map (CSV or GeoJSON) with a seeded generator.
    ///
    /// Examples:
    ///   aps field --count 100 --seed 1 --out field.csv
    ///   aps field --kind beds --count 400 --beds 8 --out beds.geojson --origin 51.98,5.66
    Field(FieldArgs),
    /// Load a vehicle (preset, URDF or TOML) and print its parameters and derived figures.
    ///
    /// Examples:
    ///   aps vehicle                 (the paper's vehicle)
    ///   aps vehicle crazyflie
    ///   aps vehicle cf2x.urdf --json
    Vehicle(VehicleArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum FieldKind {
    /// Uniform in the rectangle (the paper's test instances).
    Uniform,
    /// Strawberry-like parallel beds with clustered flowers.
    Beds,
}

#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
struct FieldArgs {
    /// Generator.
    #[arg(long, value_enum, default_value_t = FieldKind::Uniform)]
    kind: FieldKind,
    /// Number of flowers.
    #[arg(long, default_value_t = 100)]
    count: usize,
    /// Random seed (same seed, same map).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Field length along the row, x (m).
    #[arg(long, default_value_t = 100.0)]
    length: f64,
    /// Field width across the row, y (m).
    #[arg(long, default_value_t = 10.0)]
    width: f64,
    /// Flower height above ground (m) for the uniform generator; mean height for beds.
    #[arg(long, default_value_t = 0.2)]
    height: f64,
    /// Number of beds (beds generator).
    #[arg(long, default_value_t = 5)]
    beds: usize,
    /// Output file: .csv, .geojson or .json; `-` or omitted prints CSV to standard output.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Geographic origin LAT,LON of the local frame for GeoJSON output (degrees).
    #[arg(long, value_parser = parse_origin)]
    origin: Option<GeoOrigin>,
    /// Overwrite an existing output file.
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args, Debug)]
struct VehicleArgs {
    /// A preset name (paper, crazyflie), a .urdf file or a .toml file.
    #[arg(default_value = "paper")]
    vehicle: String,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

fn parse_origin(s: &str) -> Result<GeoOrigin, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [lat, lon] = parts.as_slice() else {
        return Err(format!("expected LAT,LON in degrees, got `{s}`"));
    };
    let origin = GeoOrigin {
        lat: lat
            .parse()
            .map_err(|_| format!("latitude `{lat}` is not a number"))?,
        lon: lon
            .parse()
            .map_err(|_| format!("longitude `{lon}` is not a number"))?,
    };
    origin.validate().map_err(|e| e.to_string())?;
    Ok(origin)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Field(a) => run_field(a),
        Command::Vehicle(a) => run_vehicle(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}

/// Writes `text` to `path` through a temporary file in the same folder, so an existing file is
/// either replaced whole or left untouched.
fn write_atomically(path: &Path, text: &str, force: bool) -> Result<()> {
    if path.exists() && !force {
        bail!(
            "{} already exists; pass --force to overwrite it",
            path.display()
        );
    }
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .context("the output path has no file name")?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("cannot move the new file to {}", path.display()))?;
    Ok(())
}

fn run_field(a: FieldArgs) -> Result<()> {
    let bounds = FieldBounds::new(a.length, a.width);
    let map = match a.kind {
        FieldKind::Uniform => FlowerMap::uniform(a.count, bounds, a.height, a.seed)?,
        FieldKind::Beds => {
            let spec = BedsSpec {
                bounds,
                beds: a.beds,
                height: a.height,
                height_jitter: BedsSpec::default().height_jitter.min(a.height),
                ..BedsSpec::default()
            };
            FlowerMap::beds(a.count, &spec, a.seed)?
        }
    };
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
    Ok(())
}

fn run_vehicle(a: VehicleArgs) -> Result<()> {
    let (v, notes) = VehicleParams::load(&a.vehicle)?;
    let d = v.derived()?;
    let inertia = v.inertia;
    if a.json {
        let obj = serde_json::json!({
            "name": v.name,
            "mass_kg": v.mass,
            "inertia_kg_m2": [[inertia[(0,0)], inertia[(0,1)], inertia[(0,2)]],
                              [inertia[(1,0)], inertia[(1,1)], inertia[(1,2)]],
                              [inertia[(2,0)], inertia[(2,1)], inertia[(2,2)]]],
            "arm_length_m": v.arm_length,
            "rotors": v.rotors.iter().map(|r| serde_json::json!({
                "position_m": [r.position.x, r.position.y, r.position.z], "spin": r.spin })).collect::<Vec<_>>(),
            "f_max_n": v.f_max,
            "kappa_m": v.kappa,
            "motor_time_constant_s": v.motor_time_constant,
            "drag_linear": [v.drag_linear.x, v.drag_linear.y, v.drag_linear.z],
            "drag_quadratic": [v.drag_quadratic.x, v.drag_quadratic.y, v.drag_quadratic.z],
            "weight_n": d.weight,
            "hover_thrust_per_motor_n": d.hover_thrust_per_motor,
            "hover_throttle": d.hover_throttle,
            "thrust_to_weight": d.thrust_to_weight,
            "max_level_tilt_deg": d.max_level_tilt.map(f64::to_degrees),
            "assumptions": notes,
        });
        println!("{}", serde_json::to_string_pretty(&obj)?);
        return Ok(());
    }
    let mut out = std::io::stdout().lock();
    writeln!(out, "vehicle            {}", v.name)?;
    writeln!(out, "mass               {:.6} kg", v.mass)?;
    writeln!(
        out,
        "inertia (diag)     Ix {:.4e}  Iy {:.4e}  Iz {:.4e} kg·m²",
        inertia[(0, 0)],
        inertia[(1, 1)],
        inertia[(2, 2)]
    )?;
    let off = inertia[(0, 1)]
        .abs()
        .max(inertia[(0, 2)].abs())
        .max(inertia[(1, 2)].abs());
    if off > 0.0 {
        writeln!(out, "inertia (off-diag) max |I_ij| {off:.4e} kg·m²")?;
    }
    writeln!(out, "arm length         {:.4} m", v.arm_length)?;
    writeln!(
        out,
        "rotors             #   x (m)     y (m)     z (m)   spin"
    )?;
    for (i, r) in v.rotors.iter().enumerate() {
        writeln!(
            out,
            "                   {}  {:+.4}   {:+.4}   {:+.4}   {:+}",
            i + 1,
            r.position.x,
            r.position.y,
            r.position.z,
            r.spin
        )?;
    }
    writeln!(out, "F_max per motor    {:.4} N", v.f_max)?;
    writeln!(out, "kappa              {:.5} m", v.kappa)?;
    writeln!(out, "motor time const.  {:.4} s", v.motor_time_constant)?;
    writeln!(
        out,
        "drag (linear)      [{:.3}, {:.3}, {:.3}] N·s/m",
        v.drag_linear.x, v.drag_linear.y, v.drag_linear.z
    )?;
    writeln!(out, "--- derived ---")?;
    writeln!(out, "weight             {:.4} N", d.weight)?;
    let h = d.hover_thrust_per_motor;
    writeln!(
        out,
        "hover thrust/motor {:.4} {:.4} {:.4} {:.4} N",
        h[0], h[1], h[2], h[3]
    )?;
    writeln!(
        out,
        "hover throttle     {:.1} % of F_max",
        100.0 * d.hover_throttle
    )?;
    writeln!(out, "thrust-to-weight   {:.3}", d.thrust_to_weight)?;
    match d.max_level_tilt {
        Some(t) => writeln!(out, "max level tilt     {:.1}°", t.to_degrees())?,
        None => writeln!(
            out,
            "WARNING            the motors cannot lift this vehicle (thrust-to-weight < 1)"
        )?,
    }
    for n in &notes {
        writeln!(out, "assumed            {n}")?;
    }
    Ok(())
}
