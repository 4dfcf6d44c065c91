//! `aps`: the APS command-line tool.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};

use aps::core::flowers::{
    BedsSpec, DEFAULT_FLOWER_HEIGHT, FieldBounds, FlowerMap, GeoOrigin, MapFormat,
};
use aps::core::vehicle::VehicleParams;
use aps::plan::{Method, PathProblem, PlanSettings};
use nalgebra::Point3;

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
    /// Plan the order in which to visit the flowers of a map (open path, fixed start).
    ///
    /// The start defaults to the map's first flower (which is then not part of the order); with
    /// no --end the path ends at the last flower visited.
    ///
    /// Examples:
    ///   aps plan --map field.csv
    ///   aps plan --map field.csv --start 0,5 --end 100,5 --method exact --json
    Plan(PlanArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum MethodArg {
    /// The paper's genetic algorithm, exactly.
    PaperGa,
    /// The default planner: paper GA + iterated 2-opt/Or-opt local search.
    Ga,
    /// The paper's MTZ mixed-integer program (slow beyond ~15 flowers; that is the point).
    Mtz,
    /// The fast exact solver (Held–Karp branch and bound): a proven optimum.
    Exact,
}

#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
struct PlanArgs {
    /// Flower map (.csv, .geojson or .json).
    #[arg(long)]
    map: PathBuf,
    /// Start position X,Y[,Z] (m); default: the first flower of the map.
    #[arg(long, value_parser = parse_point)]
    start: Option<Point3<f64>>,
    /// End position X,Y[,Z] (m); default: none (free end).
    #[arg(long, value_parser = parse_point)]
    end: Option<Point3<f64>>,
    /// Planning method.
    #[arg(long, value_enum, default_value_t = MethodArg::Ga)]
    method: MethodArg,
    /// Random seed (GA methods; the exact solvers' first incumbent).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Time limit (s); exact methods then report the best path and bound found.
    #[arg(long)]
    time_limit: Option<f64>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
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

fn parse_point(s: &str) -> Result<Point3<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{t}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    let p = match v.as_slice() {
        [x, y] => Point3::new(*x, *y, DEFAULT_FLOWER_HEIGHT),
        [x, y, z] => Point3::new(*x, *y, *z),
        _ => return Err(format!("expected X,Y or X,Y,Z in metres, got `{s}`")),
    };
    if p.iter().any(|c| !c.is_finite()) {
        return Err(format!("coordinates must be finite, got `{s}`"));
    }
    Ok(p)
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
        Command::Plan(a) => run_plan(a),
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

fn run_plan(a: PlanArgs) -> Result<()> {
    let map = FlowerMap::read(&a.map)
        .with_context(|| format!("cannot load the flower map {}", a.map.display()))?;
    let (start, start_label, flowers) = match a.start {
        Some(p) => (
            p,
            format!("({}, {}, {})", p.x, p.y, p.z),
            map.flowers().to_vec(),
        ),
        None => {
            let first = map.flowers()[0];
            (
                first.position,
                format!("flower {}", first.id),
                map.flowers()[1..].to_vec(),
            )
        }
    };
    let method = match a.method {
        MethodArg::PaperGa => Method::PaperGa,
        MethodArg::Ga => Method::Ga,
        MethodArg::Mtz => Method::Mtz,
        MethodArg::Exact => Method::Exact,
    };
    let time_limit = match a.time_limit {
        Some(t) if t.is_finite() && t > 0.0 => Some(std::time::Duration::from_secs_f64(t)),
        Some(t) => bail!("--time-limit must be a positive number of seconds, got {t}"),
        None => None,
    };
    let positions: Vec<Point3<f64>> = flowers.iter().map(|f| f.position).collect();
    let problem = PathProblem::from_points(start, &positions, a.end)?
        .with_ids(flowers.iter().map(|f| f.id).collect())?;
    if !a.json && matches!(method, Method::Mtz) && problem.len() > 15 {
        eprintln!(
            "note: MTZ on {} flowers may run to its time limit ({} s); use --method exact for a fast proof",
            problem.len(),
            time_limit.map(|d| d.as_secs_f64()).unwrap_or(60.0)
        );
    }
    let r = aps::plan::solve(
        &problem,
        method,
        &PlanSettings {
            seed: a.seed,
            time_limit,
        },
    )?;
    if a.json {
        let obj = serde_json::json!({
            "method": method.name(),
            "status": r.status.as_str(),
            "length": r.length,
            "order": r.ids,
            "lower_bound": r.lower_bound,
            "seconds": r.stats.seconds,
            "iterations": r.stats.iterations,
            "nodes": r.stats.nodes,
            "flowers": problem.len(),
        });
        println!("{}", serde_json::to_string(&obj)?);
        return Ok(());
    }
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "map        {} ({} flowers to visit)",
        a.map.display(),
        problem.len()
    )?;
    writeln!(out, "start      {start_label}")?;
    match a.end {
        Some(e) => writeln!(out, "end        ({}, {}, {})", e.x, e.y, e.z)?,
        None => writeln!(out, "end        free (the last flower)")?,
    }
    writeln!(out, "method     {}", method.name())?;
    writeln!(out, "status     {}", r.status.as_str())?;
    writeln!(out, "length     {:.3} m", r.length)?;
    if let Some(lb) = r.lower_bound {
        let gap = if r.length > 0.0 {
            100.0 * (r.length - lb) / r.length
        } else {
            0.0
        };
        writeln!(out, "bound      {lb:.3} m (gap {gap:.3}%)")?;
    }
    writeln!(
        out,
        "time       {:.4} s ({} iterations, {} nodes)",
        r.stats.seconds, r.stats.iterations, r.stats.nodes
    )?;
    let ids: Vec<String> = r.ids.iter().map(u32::to_string).collect();
    writeln!(out, "order      {}", ids.join(" "))?;
    Ok(())
}
