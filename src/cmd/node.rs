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
use aps::autopilot::node::{AutopilotNode, NodeEnd, read_checkpoint};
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
    /// World: how long the failsafe holds the vehicle when the autopilot is lost before it
    /// lands it (s); an autopilot that comes back meanwhile takes over again.
    #[arg(long, default_value_t = 10.0, value_parser = super::parse_seconds)]
    pub failsafe_hold: f64,
    /// Autopilot: write the progress to this file after each change (atomically), so that a
    /// restarted node can `--resume` from it.
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<std::path::PathBuf>,
    /// Autopilot: resume the mission from the `--checkpoint` file (a restart after the node
    /// was lost); the vehicle is taken back where the world's failsafe holds it.
    #[arg(long, requires = "checkpoint")]
    pub resume: bool,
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
                    failsafe: aps::sim::runtime::Failsafe {
                        hold: Duration::from_secs_f64(a.failsafe_hold),
                        ..Default::default()
                    },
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
    let bus = Bus::new(a.mission_id, "autopilot", &BusConfig::default())?;
    let mut node = AutopilotNode::new(&bus)?;
    let mut pilot = match (&a.checkpoint, a.resume) {
        (Some(path), true) => {
            let checkpoint = read_checkpoint(path).with_context(|| {
                format!(
                    "cannot read the checkpoint {} to resume from (drop --resume to start afresh)",
                    path.display()
                )
            })?;
            // Where the vehicle is now: the latest estimate the world offers.
            let estimate = node
                .wait_estimate(Duration::from_secs_f64(a.deadline))?
                .with_context(|| {
                    format!(
                        "no state estimate arrived in {} s: is the world node of mission {} running?",
                        a.deadline, a.mission_id
                    )
                })?;
            eprintln!(
                "resuming from {} ({} candidates, {} handled, t = {:.1} s)",
                path.display(),
                checkpoint.candidates.len(),
                checkpoint.visited.len(),
                checkpoint.time
            );
            Autopilot::resume(
                &vehicle,
                settings.autopilot.clone(),
                &settings.detector,
                area,
                &known,
                &checkpoint,
                &estimate,
            )?
        }
        _ => Autopilot::new(
            &vehicle,
            settings.autopilot.clone(),
            &settings.detector,
            area,
            &known,
            &x0,
        )?,
    };
    if let Some(path) = &a.checkpoint {
        node.checkpoint_to(path);
    }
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

/// How often `aps launch` restarts an autopilot node that failed while the world flies.
const MAX_RESTARTS: u32 = 3;

/// `aps launch`: both nodes as child processes of this one, supervised. An autopilot node that
/// dies while the world still flies (killed, crashed) is restarted with `--resume` from the
/// checkpoint it keeps (at most [`MAX_RESTARTS`] times): meanwhile the world's failsafe holds
/// the vehicle. Ctrl-C (SIGINT to this process) is forwarded to both nodes, which
/// stop cleanly; the exit status is the world's (non-zero when either node failed).
pub fn launch(args: &[String]) -> Result<ExitCode> {
    let exe = std::env::current_exe().context("cannot find the aps executable")?;
    // A fresh id: this process's id and the time, so that concurrent launches never meet.
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    let id = (u64::from(std::process::id()) << 32) ^ nanos;
    let checkpoint = std::env::temp_dir().join(format!("aps-{id}.autopilot.json"));
    let spawn = |node: &str, extra: &[&std::ffi::OsStr]| {
        std::process::Command::new(&exe)
            .arg("node")
            .arg(node)
            .arg("--mission-id")
            .arg(id.to_string())
            .args(extra)
            .args(args)
            .spawn()
            .with_context(|| format!("cannot start `aps node {node}`"))
    };
    let spawn_autopilot = |resume: bool| {
        let mut extra = vec![std::ffi::OsStr::new("--checkpoint"), checkpoint.as_os_str()];
        if resume {
            extra.push(std::ffi::OsStr::new("--resume"));
        }
        spawn("autopilot", &extra)
    };
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let interrupted = interrupted.clone();
        let _ = ctrlc::set_handler(move || interrupted.store(true, Ordering::SeqCst));
    }
    let mut autopilot = spawn_autopilot(false)?;
    let mut world = match spawn("world", &[]) {
        Ok(w) => w,
        Err(e) => {
            let _ = autopilot.kill();
            let _ = autopilot.wait();
            return Err(e);
        }
    };
    let mut forwarded = false;
    let mut restarts = 0;
    let mut autopilot_status = None;
    let world_status = loop {
        if interrupted.load(Ordering::SeqCst) && !forwarded {
            forwarded = true;
            interrupt(&world);
            if autopilot_status.is_none() {
                interrupt(&autopilot);
            }
        }
        if let Some(s) = world.try_wait().context("waiting for the world node")? {
            break s;
        }
        if autopilot_status.is_none()
            && let Some(s) = autopilot
                .try_wait()
                .context("waiting for the autopilot node")?
        {
            // Exit code 4: the autopilot found the world gone; no point in a restart.
            let lost = !s.success() && s.code() != Some(4) && !forwarded;
            if lost && restarts < MAX_RESTARTS {
                restarts += 1;
                eprintln!(
                    "launch: the autopilot node failed ({s}); restarting it from its checkpoint ({restarts} of {MAX_RESTARTS})"
                );
                autopilot = spawn_autopilot(true)?;
            } else {
                autopilot_status = Some(s);
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    if autopilot_status.is_none() && !world_status.success() {
        // The autopilot may be waiting for a world that is gone: it gives up after its idle
        // timeout, but there is no reason to wait for that.
        let _ = autopilot.kill();
    }
    let autopilot_status = match autopilot_status {
        Some(s) => s,
        None => autopilot.wait().context("waiting for the autopilot node")?,
    };
    for f in [checkpoint.clone(), checkpoint.with_extension("json.tmp")] {
        let _ = std::fs::remove_file(f);
    }
    match world_status.code() {
        Some(0) if !autopilot_status.success() => {
            bail!("the autopilot node failed ({autopilot_status})")
        }
        Some(code) => Ok(ExitCode::from(u8::try_from(code).unwrap_or(1))),
        None => bail!("the world node was killed ({world_status})"),
    }
}

/// Forwards an interrupt (SIGINT) to a child node.
fn interrupt(child: &std::process::Child) {
    #[cfg(unix)]
    {
        use nix::sys::signal::{Signal, kill};
        use nix::unistd::Pid;
        if let Ok(pid) = i32::try_from(child.id()) {
            let _ = kill(Pid::from_raw(pid), Signal::SIGINT);
        }
    }
    #[cfg(not(unix))]
    let _ = child;
}
