//! `aps node world|autopilot` and `aps launch`: the mission as processes over iceoryx2 shared
//! memory, in lock step (the world advances only when the autopilot has answered), giving the
//! same outcome, summary and log as `aps mission`.
//!
//! `aps node world` is the simulator side (vehicle, detector, referee) and writes the mission's
//! outputs; `aps node autopilot` is the onboard side. Both take `aps mission`'s options and
//! configuration, which must agree, and a `--mission-id` shared by the two (their services are
//! named after it, so two missions on one machine never meet). `aps launch` starts both with a
//! fresh mission id and the options it was given, waits for them and exits with the world's
//! status (non-zero when either failed).

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result, bail};

use aps::autopilot::Autopilot;
use aps::autopilot::node::{AutopilotNode, NodeEnd};
use aps::core::clock::MonotonicClock;
use aps::core::ipc::bus::{Bus, BusConfig};
use aps::core::vehicle::{Vehicle, VehicleParams};

use super::mission::{self, MissionArgs, run::Flight};

/// Options of a node.
#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct NodeArgs {
    /// The mission's id on the bus (the same for every node of one mission).
    #[arg(long)]
    pub mission_id: u64,
    /// Longest wait for the other side's answer to a tick (s); three times as long for the
    /// first.
    #[arg(long, default_value_t = 10.0, value_parser = super::parse_seconds)]
    pub deadline: f64,
    /// The mission's options and configuration (as `aps mission`).
    #[command(flatten)]
    pub mission: MissionArgs,
}

/// Which node.
#[derive(clap::Subcommand, Debug)]
pub enum NodeCommand {
    /// The world: simulator, detector and referee; writes the mission's outputs.
    World(NodeArgs),
    /// The autopilot: planner, flight controller, detection map.
    Autopilot(NodeArgs),
}

/// Runs a node.
pub fn run(c: NodeCommand) -> Result<ExitCode> {
    match c {
        NodeCommand::World(a) => {
            let deadline = Duration::from_secs_f64(a.deadline);
            mission::fly(
                a.mission,
                Flight::World {
                    mission: a.mission_id,
                    bus: BusConfig::default(),
                    deadline,
                    connect: 3 * deadline,
                },
            )
        }
        NodeCommand::Autopilot(a) => autopilot(a),
    }
}

fn autopilot(a: NodeArgs) -> Result<ExitCode> {
    let cfg = mission::config_of(&a.mission)?;
    let (params, _notes) = VehicleParams::load(&cfg.vehicle.spec)?;
    let vehicle = Vehicle::new(params)?;
    let (map, field) = cfg.flower_map()?;
    let settings = cfg.settings(field)?;
    let (area, x0) = aps::sim::mission::take_off(&map, &settings)?;
    // Without perception the map is known up front; with it, the autopilot knows no flower.
    let known = if settings.autopilot.perception {
        Vec::new()
    } else {
        map.flowers().to_vec()
    };
    let mut pilot = Autopilot::new(
        &vehicle,
        settings.autopilot.clone(),
        &settings.detector,
        area,
        &known,
        &x0,
    )?;
    let bus = Bus::new(a.mission_id, "autopilot", &BusConfig::default())?;
    let mut node = AutopilotNode::new(&bus)?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }
    let idle = Duration::from_secs_f64(a.deadline).max(Duration::from_secs(30));
    match node.run(
        &mut pilot,
        &MonotonicClock::new(),
        &stop,
        idle,
        Duration::from_millis(50),
    )? {
        NodeEnd::Done | NodeEnd::Stopped => Ok(ExitCode::SUCCESS),
        NodeEnd::WorldSilent => {
            eprintln!("error: no state estimate arrived for {idle:?}: the world node is gone");
            Ok(ExitCode::from(4))
        }
    }
}

/// `aps launch`: both nodes as child processes of this one.
pub fn launch(args: &[String]) -> Result<ExitCode> {
    let exe = std::env::current_exe().context("cannot find the aps executable")?;
    // A fresh id: this process's id and the time, so that concurrent launches never meet.
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    let id = (u64::from(std::process::id()) << 32) ^ nanos;
    let spawn = |node: &str| {
        std::process::Command::new(&exe)
            .arg("node")
            .arg(node)
            .arg("--mission-id")
            .arg(id.to_string())
            .args(args)
            .spawn()
            .with_context(|| format!("cannot start `aps node {node}`"))
    };
    // Ctrl-C reaches the children through the terminal's process group; this process only
    // waits for them.
    let _ = ctrlc::set_handler(|| {});
    let mut autopilot = spawn("autopilot")?;
    let mut world = match spawn("world") {
        Ok(w) => w,
        Err(e) => {
            let _ = autopilot.kill();
            let _ = autopilot.wait();
            return Err(e);
        }
    };
    let world_status = world.wait().context("waiting for the world node")?;
    if !world_status.success() {
        // The autopilot may be waiting for a world that is gone: it gives up after its idle
        // timeout, but there is no reason to wait for that.
        let _ = autopilot.kill();
    }
    let autopilot_status = autopilot.wait().context("waiting for the autopilot node")?;
    match world_status.code() {
        Some(0) if !autopilot_status.success() => {
            bail!("the autopilot node failed ({autopilot_status})")
        }
        Some(code) => Ok(ExitCode::from(u8::try_from(code).unwrap_or(1))),
        None => bail!("the world node was killed ({world_status})"),
    }
}
