//! `aps node world|autopilot|recorder`: the mission as processes over iceoryx2
//! shared memory, in lock step (the world advances only when the autopilot has answered), giving
//! the same outcome, summary and log as `aps mission`.
//!
//! `aps node world` is the simulator side (vehicle, detector, referee) and writes the mission's
//! outputs (with `--recorder`, all but the MCAP log, which it streams to the recorder);
//! `aps node autopilot` is the onboard side; `aps node recorder` writes the log. All take
//! `aps mission`'s options and configuration, which must agree, and a `--mission-id` shared by
//! them (their services are named after it, so two missions on one machine never meet).
//! `aps launch` ([`super::launch`]) starts them with a fresh mission id and the options it was
//! given, supervises them (restarts, Ctrl-C) and exits with the world's status (non-zero when a
//! node failed for good). With `--drones K` the world flies a fleet and K autopilot nodes
//! (`--drone I`) fly its drones.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result, bail};

use aps::autopilot::Autopilot;
use aps::core::clock::MonotonicClock;
use aps::core::vehicle::{Vehicle, VehicleParams};
use aps::runtime::autopilot_node::{AutopilotNode, NodeEnd, read_checkpoint};
use aps::runtime::bus::{Bus, BusConfig};

use super::mission::{self, MissionArgs, run::Flight};

/// Options of a node.
#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct NodeArgs {
    /// The mission's id on the bus (the same for every node of one mission).
    #[arg(long)]
    pub mission_id: u64,
    /// Longest wait for the other side's answer to a tick (s). Default 10 s in lock step
    /// (a long solve is no fault there), 0.05 s in real time.
    #[arg(long, value_parser = super::parse_seconds)]
    pub deadline: Option<f64>,
    /// World: longest wait for the autopilot (and the recorder) to start and answer the first
    /// tick (s).
    #[arg(long, default_value_t = 30.0, value_parser = super::parse_seconds)]
    pub connect: f64,
    /// World: how the clock runs — `lock-step` (advance only when the autopilot answered; the
    /// outcome equals `aps mission`'s) or `real-time` (pace to the wall clock; late motor
    /// commands are counted).
    #[arg(long, value_enum, default_value_t = ClockArg::LockStep)]
    pub clock: ClockArg,
    /// World, real time: simulated seconds per wall second (e.g. 4 to run four times faster
    /// than real time).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// World: how long the failsafe holds the vehicle when the autopilot is lost before it
    /// lands it (s); an autopilot that comes back meanwhile takes over again.
    #[arg(long, default_value_t = 10.0, value_parser = super::parse_seconds)]
    pub failsafe_hold: f64,
    /// Autopilot: write the progress to this file after each change (atomically), so that a
    /// restarted node can `--resume` from it.
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<std::path::PathBuf>,
    /// World: a recorder node (`aps node recorder`) writes the MCAP log; the world sends it the
    /// log stream and waits for it to connect before take-off.
    #[arg(long)]
    pub recorder: bool,
    /// Recorder: which part of the log this recorder writes — 0: `mission.mcap`; k > 0:
    /// `mission.k.mcap` (a restarted recorder continues into a new file).
    #[arg(long, default_value_t = 0)]
    pub part: u32,
    /// World and autopilot: longest spin for the other side's next message before sleeping on
    /// its event (µs). An answer within the spin is seen at once (a few µs); waking a sleeping
    /// node costs tens of µs. 0: sleep at once (no spinning at all).
    #[arg(long, value_name = "MICROSECONDS", default_value_t = 100,
          value_parser = clap::value_parser!(u64).range(0..=10_000))]
    pub spin_us: u64,
    /// Prefix of the shared-memory objects and files of the mission's services (letters,
    /// digits, `_`, `-`); every node of one mission must use the same.
    #[arg(
        long,
        value_name = "PREFIX",
        default_value = "aps_",
        env = "APS_BUS_PREFIX"
    )]
    pub bus_prefix: String,
    /// Directory of the node and service records (default: iceoryx2's, /tmp/iceoryx2/); every
    /// node of one mission must use the same.
    #[arg(long, value_name = "DIR", env = "APS_BUS_ROOT")]
    pub bus_root: Option<std::path::PathBuf>,
    /// Autopilot: resume the mission from the `--checkpoint` file (a restart after the node
    /// was lost); the vehicle is taken back where the world's failsafe holds it.
    #[arg(long, requires = "checkpoint")]
    pub resume: bool,
    /// Autopilot, for tests of the restart (fault injection): the node kills itself (SIGKILL)
    /// at this moment of a hop — `flying`, `settling`, `dwelling`, `flower-done` (the tick
    /// reporting a flower done, after its checkpoint, before its answer),
    /// `flower-done-events-sent` (that tick, between its events and its motor message),
    /// `flower-done-answered` (after that answer) or `after-flower-done` (the next tick) —
    /// once N flowers were done (`MOMENT:N`, default N = 1). Ignored with `--resume`, so that
    /// `aps launch` restarts the node once.
    #[arg(long, value_name = "MOMENT[:N]", conflicts_with = "hang_at")]
    pub kill_at: Option<aps::runtime::autopilot_node::Fault>,
    /// Autopilot, for tests of the failsafe (fault injection): at this moment (as
    /// `--kill-at`) the node stops answering but goes on beating, as a solve that never ends
    /// (the world notices it after `--deadline`). Ignored with `--resume`.
    #[arg(long, value_name = "MOMENT[:N]")]
    pub hang_at: Option<aps::runtime::autopilot_node::Fault>,
    /// Autopilot of a fleet (`--drones K`): which drone it flies (0 to K − 1, in the order of
    /// the strips along the row).
    #[arg(long, requires = "drones")]
    pub drone: Option<usize>,
    /// A fleet's autopilots, for tests of a lost drone: `--kill-at` and `--hang-at` strike
    /// drone I's node only (`aps launch --drones K` gives every node the same options).
    #[arg(long, value_name = "I", requires = "drones")]
    pub fault_drone: Option<usize>,
    /// The mission's options and configuration (as `aps mission`).
    #[command(flatten)]
    pub mission: MissionArgs,
}

/// How the world's clock runs.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClockArg {
    /// Advance one period only when the autopilot has answered it.
    LockStep,
    /// Pace to the wall clock (× `--speed`).
    RealTime,
}

impl NodeArgs {
    /// The bus configuration the options give.
    fn bus(&self) -> BusConfig {
        BusConfig {
            prefix: self.bus_prefix.clone(),
            root: self.bus_root.clone(),
        }
    }

    /// The answer deadline: as given, or the clock mode's default.
    fn deadline(&self) -> Duration {
        let default = match self.clock {
            ClockArg::LockStep => 10.0,
            ClockArg::RealTime => 0.05,
        };
        Duration::from_secs_f64(self.deadline.unwrap_or(default))
    }
}

/// Which node.
#[derive(clap::Subcommand, Debug)]
pub enum NodeCommand {
    /// The world: simulator, detector and referee; writes the mission's outputs.
    World(NodeArgs),
    /// The autopilot: planner, flight controller, detection map.
    Autopilot(NodeArgs),
    /// The recorder: writes the MCAP log from the world's log stream (with `aps node world
    /// --recorder`).
    Recorder(NodeArgs),
}

/// The environment variable `aps launch` gives its nodes: its process id.
pub(super) const LAUNCHER_PID: &str = "APS_LAUNCHER_PID";

/// A node started by `aps launch` goes with it: if the launcher dies (even by SIGKILL, with no
/// chance to forward anything), the node sends itself a termination request within
/// [`LAUNCHER_POLL`] and stops cleanly, instead of flying on, orphaned, holding the bus and the
/// terminal. (A thread watches the parent process id; the kernel's PR_SET_PDEATHSIG was
/// tried and delivers the signal once per thread of the node, which the second Ctrl-C rule
/// takes for "stop now, outputs lost".)
fn follow_launcher() -> Result<()> {
    #[cfg(unix)]
    if let Some(pid) = std::env::var_os(LAUNCHER_PID) {
        let pid: i32 = pid
            .to_str()
            .and_then(|p| p.parse().ok())
            .with_context(|| format!("{LAUNCHER_PID}={pid:?} is not a process id"))?;
        if nix::unistd::getppid().as_raw() != pid {
            bail!("`aps launch` (process {pid}) that started this node is gone");
        }
        std::thread::Builder::new()
            .name("launcher-watch".into())
            .spawn(move || {
                while nix::unistd::getppid().as_raw() == pid {
                    std::thread::sleep(LAUNCHER_POLL);
                }
                eprintln!("node: `aps launch` (process {pid}) is gone: stopping");
                let _ = nix::sys::signal::raise(nix::sys::signal::Signal::SIGTERM);
            })
            .context("cannot start the thread that watches `aps launch`")?;
    }
    Ok(())
}

/// How often a node started by `aps launch` checks that its launcher lives.
const LAUNCHER_POLL: Duration = Duration::from_millis(50);

/// Runs a node.
pub fn run(c: NodeCommand) -> Result<ExitCode> {
    follow_launcher()?;
    match c {
        NodeCommand::World(a) => {
            let deadline = a.deadline();
            if !(a.speed.is_finite() && a.speed > 0.0) {
                bail!(
                    "--speed must be a positive number of simulated seconds per wall second, got {}",
                    a.speed
                );
            }
            let clock = match a.clock {
                ClockArg::LockStep => aps::runtime::world_node::ClockMode::LockStep,
                ClockArg::RealTime => {
                    aps::runtime::world_node::ClockMode::RealTime { speed: a.speed }
                }
            };
            let bus = a.bus();
            mission::fly(
                a.mission,
                Flight::World {
                    mission: a.mission_id,
                    bus,
                    deadline,
                    connect: Duration::from_secs_f64(a.connect),
                    clock,
                    failsafe: aps::runtime::world_node::Failsafe {
                        hold: Duration::from_secs_f64(a.failsafe_hold),
                        ..Default::default()
                    },
                    recorder: a.recorder,
                    spin: Duration::from_micros(a.spin_us),
                },
            )
        }
        NodeCommand::Autopilot(a) => autopilot(a),
        NodeCommand::Recorder(a) => recorder(a),
    }
}

/// `aps node recorder`: the log stream of mission `a.mission_id` into `mission.mcap` (or
/// `mission.<part>.mcap`) in the mission's `--out` folder. The file is the one the in-process
/// mission writes: the same logger, fed the same observer calls in the same order, with the
/// scene built here from the same options and seed. Its chunks close every 10 s of mission
/// time, so a killed recorder loses at most the records since the last one (a stream reader
/// recovers the rest); a restarted one (`--part k`) writes the mission from where it joined
/// into a new file. It ends when the world sends the summary, or when the world is gone.
fn recorder(a: NodeArgs) -> Result<ExitCode> {
    use aps::runtime::records::{Record, RecordReceiver};
    use aps::sim::log::McapLogger;
    let Some(out) = a.mission.out.clone() else {
        bail!("the recorder needs the mission's --out folder (the world node's)");
    };
    let cfg = mission::config_of(&a.mission)?;
    if !cfg.log.mcap {
        eprintln!("recorder: log.mcap = false in the configuration: nothing to record");
        return Ok(ExitCode::SUCCESS);
    }
    let effective = cfg.to_toml()?;
    let bus = Bus::new(a.mission_id, "recorder", &a.bus())?;
    super::report_clean_up(&bus, "recorder");
    // Subscribe first: the world waits for a recorder before take-off.
    let mut stream = RecordReceiver::new(&bus)?;
    let (params, _notes) = VehicleParams::load(&cfg.vehicle.spec)?;
    let vehicle = Vehicle::new(params)?;
    let (map, field) = cfg.flower_map()?;
    let settings = cfg.settings(field)?;
    let period = settings.autopilot.pilot.tracker.period();
    // The scene as the world has it (same options, same seed).
    let (scene, _, _) = aps::sim::mission::SimSide::new(&vehicle, &map, &settings, period)?;
    let name = if a.part == 0 {
        "mission.mcap".to_string()
    } else {
        format!("mission.{}.mcap", a.part)
    };
    let path = out.join(&name);
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        crate::cmd::on_interrupt(move || stop.store(true, Ordering::SeqCst))?;
    }
    let idle = a.deadline().max(Duration::from_secs(30));
    let mut logger: Option<McapLogger<std::io::BufWriter<std::fs::File>>> = None;
    let mut silent = Duration::ZERO;
    let poll = Duration::from_millis(50);
    let mut finished = false;
    let mut seen_world = false;
    let mut records = 0u64;
    loop {
        let Some(record) = stream.try_recv()? else {
            // Interrupted: the world ends the mission and sends its summary; wait for it while
            // the world lives.
            if stream.wait(poll)? {
                silent = Duration::ZERO;
                continue;
            }
            silent += poll;
            let world = bus.alive("world-records")?;
            seen_world |= world;
            if (seen_world && !world) || silent >= idle {
                break;
            }
            if stop.load(Ordering::SeqCst) && silent >= Duration::from_secs(2) {
                break;
            }
            continue;
        };
        silent = Duration::ZERO;
        records += 1;
        // The file is created with the first record: the world has checked its --out folder.
        let log = match &mut logger {
            Some(l) => l,
            None => {
                let file = std::fs::File::create(&path)
                    .with_context(|| format!("cannot create {}", path.display()))?;
                let mut l = McapLogger::new(std::io::BufWriter::new(file), 10.0)?;
                l.attach_config("mission.toml", "application/toml", &effective);
                if record != Record::Start {
                    // Joined mid-mission: the scene first, as a file of its own needs it.
                    aps::sim::mission::MissionObserver::start(
                        &mut l,
                        scene.world().detector(),
                        &settings,
                        &field,
                    );
                }
                logger.insert(l)
            }
        };
        let record = match record {
            // The summary in the file counts what this recorder lost of the stream too.
            Record::Finish(mut s) => {
                s.log_records_lost += stream.lost_parts();
                Record::Finish(s)
            }
            other => other,
        };
        record.replay(log, (scene.world().detector(), &settings, &field));
        if matches!(record, Record::Finish(_)) {
            finished = true;
            break;
        }
    }
    let (lost, skipped) = (stream.lost_parts(), stream.skipped_parts());
    let Some(mut log) = logger else {
        bail!(
            "no record arrived in {idle:?}: is `aps node world --recorder --mission-id {}` running?",
            a.mission_id
        );
    };
    if lost > 0 || skipped > 0 {
        // In the file too: a reader of this log alone learns that it is not whole.
        log.metadata(
            "aps.log_loss",
            &[
                ("lost_parts", lost.to_string()),
                ("skipped_parts", skipped.to_string()),
                ("records", records.to_string()),
            ],
        );
    }
    let w = log.finish()?;
    w.into_inner()
        .map_err(|e| anyhow::anyhow!("cannot finish {}: {}", path.display(), e))?;
    if skipped > 0 {
        eprintln!(
            "recorder: joined mid-record: {skipped} parts of a record begun before it were skipped (the world sends its recent records again to a new recorder)"
        );
    }
    if lost > 0 {
        eprintln!(
            "error: the recorder fell behind and lost {lost} parts of the log stream ({records} records written); {} says so (metadata aps.log_loss)",
            path.display()
        );
        // For the world, which writes summary.json once this recorder has left.
        let report = out.join(format!("{name}.loss.json"));
        std::fs::write(&report, format!("{{\"lost_parts\": {lost}}}\n"))
            .with_context(|| format!("cannot write {}", report.display()))?;
        // A log with a hole is not a success (exit status 5: the log is incomplete).
        return Ok(ExitCode::from(5));
    }
    if finished {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "recorder: the world ended without a summary; {} holds the {records} records received",
            path.display()
        );
        Ok(ExitCode::from(4))
    }
}

fn autopilot(a: NodeArgs) -> Result<ExitCode> {
    let cfg = mission::config_of(&a.mission)?;
    let (params, _notes) = VehicleParams::load(&cfg.vehicle.spec)?;
    let vehicle = Vehicle::new(params)?;
    let (map, field) = cfg.flower_map()?;
    let settings = cfg.settings(field)?;
    if let Some(fleet) = mission::fleet_settings(&a.mission) {
        return fleet_autopilot(&a, fleet, vehicle, &map, settings, field);
    }
    if a.drone.is_some() {
        bail!("--drone names a drone of a fleet: give --drones K too");
    }
    let bus = Bus::new(a.mission_id, "autopilot", &a.bus())?;
    super::report_clean_up(&bus, "autopilot");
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
                .wait_estimate(a.deadline().max(Duration::from_secs(10)))?
                .with_context(|| {
                    format!(
                        "no state estimate arrived in {:?}: is the world node of mission {} running?",
                        a.deadline().max(Duration::from_secs(10)),
                        a.mission_id
                    )
                })?;
            eprintln!(
                "resuming from {} ({} candidates, {} handled, t = {:.1} s)",
                path.display(),
                checkpoint.candidates.len(),
                checkpoint.visited.len(),
                checkpoint.time
            );
            let (area, _) = aps::sim::mission::take_off(&map, &settings)?;
            Autopilot::resume(
                &vehicle,
                settings.autopilot.clone(),
                settings.onboard_camera(),
                area,
                aps::sim::mission::known_flowers(&map, &settings),
                &checkpoint,
                &estimate,
            )?
        }
        _ => aps::sim::mission::autopilot_of(&vehicle, &map, &settings)?,
    };
    if let Some(path) = &a.checkpoint {
        node.checkpoint_to(path);
    }
    fly_node(&a, node, &mut pilot, !a.resume, "the world node is gone")
}

/// Flies `pilot` as the autopilot node `node` until the mission is done, stopped (Ctrl-C) or
/// its world is gone (`gone` says so then: exit status 4); with `strike`, the fault of
/// `--kill-at` / `--hang-at` is injected.
fn fly_node(
    a: &NodeArgs,
    mut node: AutopilotNode,
    pilot: &mut Autopilot,
    strike: bool,
    gone: &str,
) -> Result<ExitCode> {
    let hang = a.hang_at.map(|f| aps::runtime::autopilot_node::Fault {
        action: aps::runtime::autopilot_node::FaultAction::Hang,
        ..f
    });
    if let Some(fault) = a.kill_at.or(hang)
        && strike
    {
        node.inject_fault(fault, die);
    }
    node.set_spin(Duration::from_micros(a.spin_us));
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        crate::cmd::on_interrupt(move || stop.store(true, Ordering::SeqCst))?;
    }
    let idle = a.deadline().max(Duration::from_secs(30));
    match node.run(
        pilot,
        &MonotonicClock::new(),
        &stop,
        idle,
        Duration::from_millis(50),
    )? {
        NodeEnd::Done | NodeEnd::Stopped => Ok(ExitCode::SUCCESS),
        NodeEnd::WorldSilent => {
            eprintln!("error: no state estimate arrived for {idle:?}: {gone}");
            Ok(ExitCode::from(4))
        }
    }
}

/// `aps node autopilot --drones K --drone I`: drone I's autopilot in a fleet flown over the
/// bus. It builds the autopilot of its first flight as the fleet does
/// ([`aps::sim::fleet::first_autopilot`]) and flies what the fleet orders until the world tells
/// it to leave (or is gone). No checkpoint: a fleet's drone that is lost stays lost, and the
/// others take its part over.
fn fleet_autopilot(
    a: &NodeArgs,
    fleet: aps::sim::fleet::FleetSettings,
    vehicle: Vehicle,
    map: &aps::core::flowers::FlowerMap,
    settings: aps::sim::mission::MissionSettings,
    field: aps::core::flowers::FieldBounds,
) -> Result<ExitCode> {
    let Some(drone) = a.drone else {
        bail!(
            "an autopilot of a fleet (--drones {}) needs --drone I: which drone it flies (0 to {})",
            fleet.drones,
            fleet.drones.saturating_sub(1)
        );
    };
    if a.checkpoint.is_some() || a.resume {
        bail!(
            "a fleet's autopilot keeps no checkpoint (its fleet state would not be in it): drop --checkpoint and --resume"
        );
    }
    let mut pilot = aps::sim::fleet::first_autopilot(&vehicle, map, &settings, &fleet, drone)?;
    let name = aps::runtime::world_node::autopilot_node_name(Some(drone));
    let bus = Bus::new(a.mission_id, &name, &a.bus())?;
    super::report_clean_up(&bus, &name);
    let sorties = aps::runtime::autopilot_node::Sorties {
        vehicle,
        settings,
        field,
    };
    let node = AutopilotNode::for_drone(&bus, drone, sorties)?;
    let strike = a.fault_drone.is_none_or(|d| d == drone);
    fly_node(
        a,
        node,
        &mut pilot,
        strike,
        &format!("{name}'s world node is gone"),
    )
}

/// Dies as a killed process does (SIGKILL to itself): no unwinding, no clean-up, nothing
/// flushed.
fn die() -> ! {
    #[cfg(unix)]
    {
        let _ = nix::sys::signal::raise(nix::sys::signal::Signal::SIGKILL);
    }
    std::process::abort()
}
