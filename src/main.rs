//! `aps`: the APS command-line tool.

//!
//! This file holds the command-line definition and the dispatch; each command lives in its own
//! module under `src/cmd/`. Every command returns its exit code: 0 on success, 1 on an error
//! (printed with its causes), 2 when `aps qfcp` finds no solution, 3 when a mission crashes or
//! reaches its time limit, 130 when a mission was interrupted (its outputs are complete).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;

use cmd::field::FieldArgs;
use cmd::map::MapArgs;
use cmd::mission::MissionArgs;
use cmd::plan::PlanArgs;
use cmd::qfcp::QfcpArgs;
use cmd::vehicle::VehicleArgs;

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
    #[command(verbatim_doc_comment)]
    Mission(MissionArgs),
    /// Generate a flower map (CSV or GeoJSON) with a seeded generator.
    ///
    /// Examples:
    ///   aps field --count 100 --seed 1 --out field.csv
    ///   aps field --kind beds --count 400 --beds 8 --out beds.geojson --origin 51.98,5.66
    ///   aps field --kind beds --count 80 --beds 2 --length 4 --width 1.6 --ortho beds.tif
    #[command(verbatim_doc_comment)]
    Field(FieldArgs),
    /// Map the flowers of an orthoimage (GeoTIFF; TIFF, PNG or JPEG with a world file) with a
    /// detector, tile by tile in bounded memory: the paper's first module.
    ///
    /// Examples:
    ///   aps map --ortho field.tif --out flowers.geojson --preview found.png
    ///   aps map --ortho beds.tif --out flowers.csv --eval beds.truth.csv
    ///   aps mission --map flowers.geojson --no-perception
    #[command(verbatim_doc_comment)]
    Map(MapArgs),
    /// Load a vehicle (preset, URDF or TOML) and print its parameters and derived figures.
    ///
    /// Examples:
    ///   aps vehicle                 (the paper's vehicle)
    ///   aps vehicle crazyflie
    ///   aps vehicle cf2x.urdf --json
    #[command(verbatim_doc_comment)]
    Vehicle(VehicleArgs),
    /// Plan the order in which to visit the flowers of a map (open path, fixed start).
    ///
    /// The start defaults to the map's first flower (which is then not part of the order); with
    /// no --end the path ends at the last flower visited.
    ///
    /// Examples:
    ///   aps plan --map field.csv
    ///   aps plan --map field.csv --start 0,5 --end 100,5 --method exact --json
    #[command(verbatim_doc_comment)]
    Plan(PlanArgs),
    /// Solve the quadrotor flight-control problem for one hop (3-DoF SOCP, then 6-DoF QP) and
    /// validate it by re-simulating the controls through the nonlinear model.
    ///
    /// Examples:
    ///   aps qfcp                                   (the paper's reference hop, 10 nodes)
    ///   aps qfcp --from 0.3,0.4,1.5 --to 0,0,0 --duration 2 --nodes 400 --json
    ///   aps qfcp --nodes 40 --refine --csv hop.csv --plot hop.svg
    #[command(verbatim_doc_comment)]
    Qfcp(QfcpArgs),
    /// Run one node of a mission flown as processes over shared memory (iceoryx2): `world` or
    /// `autopilot`, with a shared --mission-id and `aps mission`'s options.
    #[command(subcommand)]
    Node(Box<cmd::node::NodeCommand>),
    /// Fly a mission as processes: start `aps node autopilot` and `aps node world` with a fresh
    /// mission id and these options (those of `aps mission`), in lock step; same outputs. With
    /// --drones K: K autopilot nodes (one per drone) and one world.
    ///
    /// Examples:
    ///   aps launch --flowers 20 --seed 3 --out runs/ipc
    ///   aps launch --drones 4 --lose 1@60 --out runs/fleet
    #[command(verbatim_doc_comment)]
    Launch {
        /// `aps mission`'s options.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => cmd::mission::run(MissionArgs::default()),
        Some(Command::Mission(a)) => cmd::mission::run(a),
        Some(Command::Field(a)) => cmd::field::run(a),
        Some(Command::Map(a)) => cmd::map::run(a),
        Some(Command::Vehicle(a)) => cmd::vehicle::run(a),
        Some(Command::Plan(a)) => cmd::plan::run(a),
        Some(Command::Qfcp(a)) => cmd::qfcp::run(a),
        Some(Command::Node(c)) => cmd::node::run(*c),
        Some(Command::Launch { args }) => cmd::launch::launch(&args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}
