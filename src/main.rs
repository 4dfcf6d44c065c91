//! `aps`: the APS command-line tool.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};

use aps::core::clock::MAX_SECONDS;
use aps::core::flowers::{DEFAULT_FLOWER_HEIGHT, FieldBounds, FlowerMap, GeoOrigin, MapFormat};
use aps::core::vehicle::VehicleParams;

mod mission_cmd;
use aps::plan::{Method, PathProblem, PlanSettings};
use nalgebra::Point3;

/// APS — path planning, flight control and simulation for drone pollination.
#[derive(Parser, Debug)]
#[command(name = "aps", version, about, long_about = None, propagate_version = true)]
struct Cli {
    /// Without a command: fly the default mission (`aps mission` with no options).
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Fly a pollination mission in the simulator: receding-horizon path planning, the flight
    /// MPC and the rapier vehicle, with flowers discovered in flight by the simulated detector.
    ///
    /// Writes mission.mcap (open it in Foxglove), summary.json, field.svg and the effective
    /// mission.toml into the output folder (default: a fresh out/mission-NNN).
    ///
    /// Examples:
    ///   aps mission                           (the default: 100 flowers, 100 m × 10 m, light wind)
    ///   aps mission --flowers 20 --seed 3 --no-perception --wind 0
    ///   aps mission --config my.toml --out runs/a --force
    ///   aps mission --print-config > my.toml  (every setting, documented)
    Mission(MissionArgs),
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
    /// Solve the quadrotor flight-control problem for one hop (3-DoF SOCP, then 6-DoF QP) and
    /// validate it by re-simulating the controls through the nonlinear model.
    ///
    /// Examples:
    ///   aps qfcp                                   (the paper's reference hop, 10 nodes)
    ///   aps qfcp --from 0.3,0.4,1.5 --to 0,0,0 --duration 2 --nodes 400 --json
    ///   aps qfcp --nodes 40 --refine --csv hop.csv --plot hop.svg
    Qfcp(QfcpArgs),
}

#[derive(clap::Args, Debug, Default)]
#[command(allow_negative_numbers = true)]
struct MissionArgs {
    /// Mission configuration (TOML); see --print-config.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Flower map file (.csv or .geojson) instead of the generator.
    #[arg(long)]
    map: Option<PathBuf>,
    /// Number of generated flowers.
    #[arg(long)]
    flowers: Option<usize>,
    /// Seed of every random draw.
    #[arg(long)]
    seed: Option<u64>,
    /// Steady wind across the row (+y), m/s; gusts scale with it (0.3 ×).
    #[arg(long)]
    wind: Option<f64>,
    /// Output folder (default: a fresh out/mission-NNN).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite the files of an existing --out folder.
    #[arg(long)]
    force: bool,
    /// Know the whole map up front (the paper's orthoimage case) instead of detecting in flight.
    #[arg(long)]
    no_perception: bool,
    /// Path planner inside the receding horizon.
    #[arg(long, value_enum)]
    planner: Option<Method>,
    /// QFCP approach: 1 (Problem 2) or 2 (Problem 5).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=2))]
    approach: Option<u8>,
    /// Vehicle: a preset (paper, crazyflie), a .urdf or a .toml file.
    #[arg(long)]
    vehicle: Option<String>,
    /// Record no wall-clock times, so that two runs give byte-identical files.
    #[arg(long)]
    repeatable: bool,
    /// Print the JSON summary instead of the table.
    #[arg(long)]
    json: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Print the documented example configuration (every key, its default) and exit.
    #[arg(long)]
    print_config: bool,
    /// Check the configuration, vehicle and map, print the effective configuration, do not fly.
    #[arg(long)]
    dry_run: bool,
}

#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
struct QfcpArgs {
    /// Start position X,Y,Z (m), at rest.
    #[arg(long, value_parser = parse_point3, default_value = "0.3,0.4,1.5")]
    from: Point3<f64>,
    /// End position X,Y,Z (m), at rest.
    #[arg(long, value_parser = parse_point3, default_value = "0,0,0")]
    to: Point3<f64>,
    /// Duration of the hop (s, at most 10⁶).
    #[arg(long, default_value_t = 2.0, value_parser = parse_seconds)]
    duration: f64,
    /// Number of nodes N.
    #[arg(long, default_value_t = 10)]
    nodes: usize,
    /// 1: minimise ∫u1² (Problem 2); 2: stay close to the 3-DoF solution (Problem 5).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=2))]
    approach: u8,
    /// Vehicle: a preset (paper, crazyflie), a .urdf or a .toml file.
    #[arg(long, default_value = "paper")]
    vehicle: String,
    /// Constrain motor forces 0 ≤ F ≤ F_max instead of the paper's control bounds.
    #[arg(long)]
    motor_bounds: bool,
    /// Relinearise about the solution until it converges (beyond the paper).
    #[arg(long)]
    refine: bool,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Write the trajectory (t, states, controls) as CSV.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write position, attitude, velocity and control profiles as one SVG sheet.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Overwrite existing --csv/--plot files.
    #[arg(long)]
    force: bool,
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
    #[arg(long, value_enum, default_value_t = Method::Ga)]
    method: Method,
    /// Random seed (GA methods; the exact solvers' first incumbent).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Time limit (s, at most 10⁶); exact methods then report the best path and bound found.
    #[arg(long, value_parser = parse_duration)]
    time_limit: Option<std::time::Duration>,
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

/// A duration option in seconds: finite, positive and at most [`MAX_SECONDS`].
fn parse_seconds(s: &str) -> Result<f64, String> {
    let t: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if !(t.is_finite() && t > 0.0 && t <= MAX_SECONDS) {
        return Err(format!(
            "must be a positive number of seconds up to {MAX_SECONDS:e}, got `{s}`"
        ));
    }
    Ok(t)
}

/// A duration option as a [`std::time::Duration`] (see [`parse_seconds`]).
fn parse_duration(s: &str) -> Result<std::time::Duration, String> {
    let t = parse_seconds(s)?;
    std::time::Duration::try_from_secs_f64(t).map_err(|e| format!("`{s}`: {e}"))
}

fn parse_point3(s: &str) -> Result<Point3<f64>, String> {
    let p = parse_point(s)?;
    if s.split(',').count() != 3 {
        return Err(format!("expected X,Y,Z in metres, got `{s}`"));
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
        None => run_mission(MissionArgs::default()),
        Some(Command::Mission(a)) => run_mission(a),
        Some(Command::Field(a)) => run_field(a),
        Some(Command::Vehicle(a)) => run_vehicle(a),
        Some(Command::Plan(a)) => run_plan(a),
        Some(Command::Qfcp(a)) => run_qfcp(a),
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

fn run_mission(a: MissionArgs) -> Result<()> {
    if a.print_config {
        print!("{}", aps::config::EXAMPLE_CONFIG);
        return Ok(());
    }
    let mut config = match &a.config {
        Some(p) => aps::config::MissionConfig::read(p)?,
        None => aps::config::MissionConfig::default(),
    };
    if let Some(m) = &a.map {
        config.field.map = Some(m.clone());
    }
    if let Some(n) = a.flowers {
        if a.map.is_some() || config.field.map.is_some() {
            bail!("--flowers sets the generator's count; it cannot be used with a map file");
        }
        config.field.flowers = n;
    }
    if let Some(s) = a.seed {
        config.seed = s;
    }
    if let Some(w) = a.wind {
        if !w.is_finite() {
            bail!("--wind must be a finite speed in m/s, got {w}");
        }
        config.mission.sim.wind.steady = nalgebra::Vector3::new(0.0, w, 0.0);
        config.mission.sim.wind.gust_std = 0.3 * w.abs();
    }
    if a.no_perception {
        config.mission.autopilot.perception = false;
    }
    if let Some(m) = a.planner {
        config.mission.autopilot.planner.method = m;
    }
    if let Some(ap) = a.approach {
        config.mission.autopilot.pilot.qfcp.approach = match ap {
            1 => aps::control::qfcp::Approach::One,
            _ => aps::control::qfcp::Approach::Two,
        };
    }
    if let Some(v) = &a.vehicle {
        config.vehicle.spec = v.clone();
    }
    if a.repeatable {
        config.log.timings = false;
    }
    let summary = mission_cmd::run(mission_cmd::MissionRun {
        config,
        out: a.out,
        force: a.force,
        json: a.json,
        quiet: a.quiet,
        dry_run: a.dry_run,
    })?;
    let Some(summary) = summary else {
        return Ok(());
    };
    match summary.end {
        aps::sim::mission::MissionEnd::Completed | aps::sim::mission::MissionEnd::Interrupted => {
            Ok(())
        }
        aps::sim::mission::MissionEnd::Crashed(why) => bail!(
            "the vehicle crashed: {why}. A small, fast vehicle (e.g. the Crazyflie) needs a finer \
             QFCP node step: try dt = 0.1 with steps_per_solve = 4 in [mission.autopilot.pilot]"
        ),
        aps::sim::mission::MissionEnd::TimeLimit => {
            bail!("the mission reached its time limit (mission.max_time) before the end of the row")
        }
    }
}

fn run_field(a: FieldArgs) -> Result<()> {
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
    let method = a.method;
    let time_limit = a.time_limit;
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

fn run_qfcp(a: QfcpArgs) -> Result<()> {
    use aps::control::qfcp::{Approach, Bounds, QfcpSettings, QfcpStatus, rest_state};
    let (vehicle, notes) = VehicleParams::load(&a.vehicle)?;
    let settings = QfcpSettings {
        nodes: a.nodes,
        duration: a.duration,
        approach: if a.approach == 1 {
            Approach::One
        } else {
            Approach::Two
        },
        bounds: if a.motor_bounds {
            Bounds::Motor
        } else {
            Bounds::Paper
        },
        refine_iterations: if a.refine { 20 } else { 0 },
        ..QfcpSettings::default()
    };
    for (path, what) in [(&a.csv, "--csv"), (&a.plot, "--plot")] {
        if let Some(p) = path
            && p.exists()
            && !a.force
        {
            bail!(
                "{} already exists ({what}); pass --force to overwrite it",
                p.display()
            );
        }
    }
    let x0 = rest_state([a.from.x, a.from.y, a.from.z]);
    let xf = rest_state([a.to.x, a.to.y, a.to.z]);
    let sol = aps::control::solve(&vehicle, &x0, &xf, &settings)?;
    let v = sol.validation;
    if a.json {
        let stage = |r: &Option<aps::control::qfcp::StageReport>| {
            r.as_ref().map(|r| serde_json::json!({"seconds": r.seconds, "iterations": r.iterations, "solver_status": r.solver_status}))
        };
        let obj = serde_json::json!({
            "status": match sol.status { QfcpStatus::Solved => "solved", QfcpStatus::Infeasible => "infeasible", QfcpStatus::SolverFailure => "solver_failure" },
            "reason": sol.reason,
            "objective": if sol.objective.is_finite() { Some(sol.objective) } else { None },
            "nodes": a.nodes,
            "approach": a.approach,
            "seconds": { "total": sol.seconds, "problem4": stage(&sol.problem4), "problem6": stage(&sol.problem6) },
            "trust_angle_used": sol.trust_angle_used,
            "refinements": sol.refinements.len(),
            "resim_final_position_error_m": v.map(|v| v.final_position_error),
            "resim_final_velocity_error_m_s": v.map(|v| v.final_velocity_error),
            "resim_max_deviation_m": v.map(|v| v.max_deviation),
            "assumptions": notes,
        });
        println!("{}", serde_json::to_string(&obj)?);
    } else {
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "hop        ({}, {}, {}) → ({}, {}, {}) in {} s, {} nodes, approach {}",
            a.from.x, a.from.y, a.from.z, a.to.x, a.to.y, a.to.z, a.duration, a.nodes, a.approach
        )?;
        writeln!(out, "status     {:?}", sol.status)?;
        if let Some(r) = &sol.reason {
            writeln!(out, "reason     {r}")?;
        }
        if sol.objective.is_finite() {
            writeln!(out, "J          {:.4} N²·s", sol.objective)?;
        }
        if let Some(r) = &sol.problem4 {
            writeln!(
                out,
                "problem 4  {} in {:.2} ms ({} iterations)",
                r.solver_status,
                r.seconds * 1e3,
                r.iterations
            )?;
        }
        if let Some(r) = &sol.problem6 {
            writeln!(
                out,
                "6-DoF      {} in {:.2} ms ({} iterations), δX = {:.3} rad",
                r.solver_status,
                r.seconds * 1e3,
                r.iterations,
                sol.trust_angle_used
            )?;
        }
        for (i, r) in sol.refinements.iter().enumerate() {
            writeln!(
                out,
                "refine {:>2}  J {:.4}, change {:.2e}, resim final error {:.2e} m",
                i + 1,
                r.objective,
                r.change,
                r.validation.final_position_error
            )?;
        }
        if let Some(v) = v {
            writeln!(
                out,
                "resim      final position error {:.3e} m, velocity {:.3e} m/s, max deviation {:.3e} m",
                v.final_position_error, v.final_velocity_error, v.max_deviation
            )?;
        }
        writeln!(out, "time       {:.2} ms", sol.seconds * 1e3)?;
    }
    if let Some(traj) = &sol.trajectory {
        if let Some(p) = &a.csv {
            write_atomically(p, &traj.to_csv_string(), a.force)?;
            eprintln!("wrote {}", p.display());
        }
        if let Some(p) = &a.plot {
            write_atomically(p, &qfcp_sheet(traj), a.force)?;
            eprintln!("wrote {}", p.display());
        }
    } else if a.csv.is_some() || a.plot.is_some() {
        eprintln!("no trajectory to write: the problem did not solve");
    }
    if sol.status != QfcpStatus::Solved {
        std::process::exit(2);
    }
    Ok(())
}

/// Position, attitude, velocity and control profiles in one SVG sheet.
fn qfcp_sheet(t: &aps::core::trajectory::Trajectory) -> String {
    use aps::svg::{Plot, Series, Style, render};
    let colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];
    let series = |names: &[&str], f: &dyn Fn(usize, usize) -> f64| -> Vec<Series> {
        names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                Series::new(
                    *n,
                    (0..t.len()).map(|k| (t.times()[k], f(k, i))).collect(),
                    colors[i],
                    Style::Line,
                )
            })
            .collect()
    };
    let s = t.states();
    let u = t.controls();
    let plots = vec![
        Plot {
            title: "Position".into(),
            x_label: "t (s)".into(),
            y_label: "m".into(),
            log_y: false,
            series: series(&["x", "y", "z"], &|k, i| s[k][i]),
        },
        Plot {
            title: "Attitude".into(),
            x_label: "t (s)".into(),
            y_label: "rad".into(),
            log_y: false,
            series: series(&["φ", "θ", "ψ"], &|k, i| s[k][3 + i]),
        },
        Plot {
            title: "Velocity".into(),
            x_label: "t (s)".into(),
            y_label: "m/s".into(),
            log_y: false,
            series: series(&["ẋ", "ẏ", "ż"], &|k, i| s[k][6 + i]),
        },
        Plot {
            title: "Body rates".into(),
            x_label: "t (s)".into(),
            y_label: "rad/s".into(),
            log_y: false,
            series: series(&["φ̇", "θ̇", "ψ̇"], &|k, i| s[k][9 + i]),
        },
        Plot {
            title: "Thrust u1".into(),
            x_label: "t (s)".into(),
            y_label: "N".into(),
            log_y: false,
            series: series(&["u1"], &|k, _| u[k][0]),
        },
        Plot {
            title: "Moments u2..u4".into(),
            x_label: "t (s)".into(),
            y_label: "N".into(),
            log_y: false,
            series: series(&["u2", "u3", "u4"], &|k, i| u[k][1 + i]),
        },
    ];
    render(&plots, 2)
}
