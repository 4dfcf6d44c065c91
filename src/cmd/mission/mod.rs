//! `aps mission`: the command-line options over the configuration file, then the run and its
//! outputs ([`run`]).

pub mod fleet;
pub mod run;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use aps::plan::Method;

#[derive(clap::Args, Debug, Default)]
#[command(allow_negative_numbers = true)]
pub struct MissionArgs {
    /// Mission configuration (TOML); see --print-config.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Flower map file (.csv or .geojson) instead of the generator.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Number of generated flowers.
    #[arg(long)]
    pub flowers: Option<usize>,
    /// Seed of every random draw.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Steady wind across the row (+y), m/s; gusts scale with it (0.3 ×).
    #[arg(long)]
    pub wind: Option<f64>,
    /// Output folder (default: a fresh out/mission-NNN).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite the files of an existing --out folder.
    #[arg(long)]
    pub force: bool,
    /// Know the whole map up front (the paper's orthoimage case) instead of detecting in flight.
    #[arg(long, conflicts_with = "perception")]
    pub no_perception: bool,
    /// Perception in flight: off, detections (the statistical camera model) or images (the
    /// onboard detector on the camera's rendered frames; slow: about real time).
    #[arg(long, value_name = "MODE", value_parser = perception_of)]
    pub perception: Option<aps::autopilot::Perception>,
    /// Path planner inside the receding horizon.
    #[arg(long, value_enum)]
    pub planner: Option<Method>,
    /// QFCP approach: 1 (Problem 2) or 2 (Problem 5).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub approach: Option<u8>,
    /// Vehicle: a preset (paper, crazyflie), a .urdf or a .toml file.
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Record no wall-clock times, so that two runs give byte-identical files.
    #[arg(long)]
    pub repeatable: bool,
    /// Print the JSON summary instead of the table.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Print the documented example configuration (every key, its default) and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Check the configuration, vehicle and map, print the effective configuration, do not fly.
    #[arg(long)]
    pub dry_run: bool,
    /// Fly a fleet of this many drones: the field cut into strips, one per drone, each from its
    /// own pad; summary.json is the fleet's, mission.mcap has one topic prefix per drone
    /// (/drone0, /drone1, ...). `aps launch --drones K` flies each autopilot as a process.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub drones: Option<u32>,
    /// With --drones: the least distance between neighbouring launch pads (m).
    #[arg(long, requires = "drones")]
    pub pad_spacing: Option<f64>,
    /// With --drones: the separation the referee holds the fleet to (m): closer approaches are
    /// counted.
    #[arg(long, requires = "drones")]
    pub separation: Option<f64>,
    /// With --drones: how far a drone may stray from its path (m) within the separation
    /// rule's guarantee.
    #[arg(long, requires = "drones")]
    pub margin: Option<f64>,
    /// With --drones: lose drone DRONE at mission time T s (DRONE@T, e.g. 1@200): its
    /// autopilot stops answering, the world's failsafe lands its vehicle, and the others take
    /// its part over.
    #[arg(long, requires = "drones", value_parser = parse_lose)]
    pub lose: Option<aps::sim::fleet::LoseDrone>,
}

/// `DRONE@T` of `--lose`.
fn parse_lose(s: &str) -> Result<aps::sim::fleet::LoseDrone, String> {
    let bad = || {
        format!("expected DRONE@T (a drone number and a mission time in s, e.g. 1@200), got {s:?}")
    };
    let (d, t) = s.split_once('@').ok_or_else(bad)?;
    let drone = d.trim().parse::<usize>().map_err(|_| bad())?;
    let at = t.trim().parse::<f64>().map_err(|_| bad())?;
    if !(at.is_finite() && at >= 0.0) {
        return Err(format!("the time of --lose must be ≥ 0 s, got {t:?}"));
    }
    Ok(aps::sim::fleet::LoseDrone { drone, at })
}

pub fn run(a: MissionArgs) -> Result<ExitCode> {
    if a.print_config {
        print!("{}", aps::config::EXAMPLE_CONFIG);
        return Ok(ExitCode::SUCCESS);
    }
    fly(a, run::Flight::InProcess)
}

/// Runs the mission of `a` as `flight` says, writes its outputs, and says how it ended.
pub fn fly(a: MissionArgs, flight: run::Flight) -> Result<ExitCode> {
    let config = config_of(&a)?;
    let fleet = fleet_settings(&a);
    let outputs = run::Outputs {
        out: a.out,
        force: a.force,
        json: a.json,
        quiet: a.quiet,
        dry_run: a.dry_run,
    };
    if let Some(fleet) = fleet {
        let summary = fleet::run(fleet::FleetRun {
            config,
            fleet,
            outputs,
            flight,
        })?;
        return match summary {
            Some(s) => exit_code(&s.end),
            None => Ok(ExitCode::SUCCESS),
        };
    }
    let summary = run::run(run::MissionRun {
        config,
        outputs,
        flight,
    })?;
    let Some(summary) = summary else {
        return Ok(ExitCode::SUCCESS);
    };
    if summary.end == aps::sim::mission::MissionEnd::Completed && summary.log_records_lost > 0 {
        // Completed, but its log is not whole: not a success.
        return Ok(ExitCode::from(5));
    }
    exit_code(&summary.end)
}

/// The fleet `--drones` and its options ask for, if any.
pub fn fleet_settings(a: &MissionArgs) -> Option<aps::sim::fleet::FleetSettings> {
    let defaults = aps::sim::fleet::FleetSettings::default();
    Some(aps::sim::fleet::FleetSettings {
        drones: a.drones? as usize,
        pad_spacing: a.pad_spacing.unwrap_or(defaults.pad_spacing),
        separation: a.separation.unwrap_or(defaults.separation),
        margin: a.margin.unwrap_or(defaults.margin),
        lose: a.lose,
    })
}

/// `--perception`'s value: one of the perception modes' names.
fn perception_of(s: &str) -> std::result::Result<aps::autopilot::Perception, String> {
    aps::autopilot::Perception::from_name(s).ok_or_else(|| {
        let names: Vec<_> = aps::autopilot::Perception::ALL
            .iter()
            .map(|p| p.name())
            .collect();
        format!("`{s}` is not a perception mode: use {}", names.join(", "))
    })
}

/// The configuration of `a`: its file (or the defaults) with the options over it.
pub fn config_of(a: &MissionArgs) -> Result<aps::config::MissionConfig> {
    let mut config = match &a.config {
        Some(p) => aps::config::MissionConfig::read(p)?,
        None => aps::config::MissionConfig::default(),
    };
    let overrides = aps::config::Overrides {
        map: a.map.clone(),
        flowers: a.flowers,
        seed: a.seed,
        wind: a.wind,
        perception: if a.no_perception {
            Some(aps::autopilot::Perception::Off)
        } else {
            a.perception
        },
        planner: a.planner,
        approach: a.approach.map(|ap| match ap {
            1 => aps::control::qfcp::Approach::One,
            _ => aps::control::qfcp::Approach::Two,
        }),
        vehicle: a.vehicle.clone(),
        repeatable: a.repeatable,
    };
    overrides.apply(&mut config)?;
    Ok(config)
}

/// The exit code of a mission that ended with `end`.
fn exit_code(end: &aps::sim::mission::MissionEnd) -> Result<ExitCode> {
    // The outputs are written whatever the end; the exit code says how it ended.
    use aps::sim::mission::MissionEnd;
    match end {
        MissionEnd::Completed => Ok(ExitCode::SUCCESS),
        MissionEnd::Interrupted => Ok(ExitCode::from(130)),
        MissionEnd::Crashed(why) => {
            eprintln!(
                "error: the vehicle crashed: {why}. `aps vehicle` prints the QFCP node step \
                 derived for the vehicle; a finer one (dt, with steps_per_solve keeping about \
                 0.4 s between re-solves, in [mission.autopilot.pilot]) or less wind may fly it"
            );
            Ok(ExitCode::from(3))
        }
        MissionEnd::Failsafe(what) => {
            eprintln!("error: the autopilot was lost; the failsafe took over: {what}");
            Ok(ExitCode::from(3))
        }
        MissionEnd::TimeLimit => {
            eprintln!(
                "error: the mission reached its time limit (mission.max_time) before the end of \
                 the row"
            );
            Ok(ExitCode::from(3))
        }
    }
}
