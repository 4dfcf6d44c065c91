//! `aps launch`: a mission's nodes as child processes of this one, supervised — the world, the
//! autopilot and the recorder for one drone; the world and one autopilot per drone for a fleet
//! (`--drones K`).

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result, bail};

use super::node::LAUNCHER_PID;

/// How often `aps launch` restarts an autopilot node that failed while the world flies.
const MAX_RESTARTS: u32 = 3;

/// `aps launch`: the world, autopilot and recorder nodes as child processes of this one,
/// supervised. A node that dies while the world still flies is restarted: the autopilot with
/// `--resume` from the checkpoint it keeps (meanwhile the world's failsafe holds the vehicle),
/// the recorder into the next file (`mission.1.mcap`, …), each at most [`MAX_RESTARTS`] times.
/// Ctrl-C (SIGINT to this process) is forwarded to every node, which stop cleanly; the exit
/// status is the world's (non-zero when a node failed for good).
pub fn launch(args: &[String]) -> Result<ExitCode> {
    if let Some(drones) = drones_of(args)? {
        return launch_fleet(args, drones);
    }
    let exe = std::env::current_exe().context("cannot find the aps executable")?;
    let id = fresh_mission_id();
    let checkpoint = std::env::temp_dir().join(format!("aps-{id}.autopilot.json"));
    let args = with_out_folder(args)?;
    let spawn = |node: &str, extra: &[&std::ffi::OsStr]| spawn_node(&exe, id, &args, node, extra);
    let spawn_autopilot = |resume: bool| {
        let mut extra = vec![std::ffi::OsStr::new("--checkpoint"), checkpoint.as_os_str()];
        if resume {
            extra.push(std::ffi::OsStr::new("--resume"));
        }
        spawn("autopilot", &extra)
    };
    let spawn_recorder = |part: u32| {
        let part = part.to_string();
        spawn("recorder", &[std::ffi::OsStr::new("--part"), part.as_ref()])
    };
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let interrupted = interrupted.clone();
        crate::cmd::on_interrupt(move || interrupted.store(true, Ordering::SeqCst))?;
    }
    let mut nodes: Vec<std::process::Child> = Vec::new();
    let started = (|| -> Result<()> {
        nodes.push(spawn("world", &[std::ffi::OsStr::new("--recorder")])?);
        nodes.push(spawn_autopilot(false)?);
        nodes.push(spawn_recorder(0)?);
        Ok(())
    })();
    if let Err(e) = started {
        for n in &mut nodes {
            let _ = n.kill();
            let _ = n.wait();
        }
        return Err(e);
    }
    let (mut world, mut autopilot, mut recorder) = match <[_; 3]>::try_from(nodes) {
        Ok([w, a, r]) => (w, a, r),
        Err(_) => bail!("the nodes did not start"),
    };
    let mut forwarded = false;
    let (mut autopilot_restarts, mut recorder_parts) = (0, 0);
    let mut autopilot_status = None;
    let mut recorder_status = None;
    let world_status = loop {
        if interrupted.load(Ordering::SeqCst) && !forwarded {
            forwarded = true;
            interrupt(&world);
            if autopilot_status.is_none() {
                interrupt(&autopilot);
            }
            if recorder_status.is_none() {
                interrupt(&recorder);
            }
        }
        if let Some(s) = world.try_wait().context("waiting for the world node")? {
            break s;
        }
        // Exit code 4: the node found the world gone; 5: the recorder finished a log with a
        // hole (the loss is reported at the end). No point in a restart.
        let lost = |s: &std::process::ExitStatus| !s.success() && !matches!(s.code(), Some(4 | 5));
        if autopilot_status.is_none()
            && let Some(s) = autopilot
                .try_wait()
                .context("waiting for the autopilot node")?
        {
            if lost(&s) && !forwarded && autopilot_restarts < MAX_RESTARTS {
                autopilot_restarts += 1;
                aps::runtime::say(&format!(
                    "launch: the autopilot node failed ({s}); restarting it from its checkpoint ({autopilot_restarts} of {MAX_RESTARTS})"
                ));
                autopilot = spawn_autopilot(true)?;
            } else {
                autopilot_status = Some(s);
            }
        }
        if recorder_status.is_none()
            && let Some(s) = recorder
                .try_wait()
                .context("waiting for the recorder node")?
        {
            if lost(&s) && !forwarded && recorder_parts < MAX_RESTARTS {
                recorder_parts += 1;
                aps::runtime::say(&format!(
                    "launch: the recorder node failed ({s}); restarting it into mission.{recorder_parts}.mcap"
                ));
                recorder = spawn_recorder(recorder_parts)?;
            } else {
                recorder_status = Some(s);
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    // What is left of the others once the world is done: the recorder finishes its file (it
    // has the summary), an autopilot waiting for a world that is gone is stopped.
    let finish = finish_child;
    // After a failed world an autopilot would wait for its idle timeout: stop it now.
    let patience = if world_status.success() {
        Duration::from_secs(10)
    } else {
        Duration::ZERO
    };
    let autopilot_status = finish(&mut autopilot, autopilot_status, patience, "autopilot")?;
    let recorder_status = finish(
        &mut recorder,
        recorder_status,
        Duration::from_secs(10),
        "recorder",
    )?;
    for f in [checkpoint.clone(), checkpoint.with_extension("json.tmp")] {
        let _ = std::fs::remove_file(f);
    }
    match world_status.code() {
        Some(0) if !autopilot_status.success() => {
            bail!("the autopilot node failed ({autopilot_status})")
        }
        Some(0) if recorder_status.code() == Some(5) => {
            eprintln!("error: the recorder lost records of the log stream: the log is incomplete");
            Ok(ExitCode::from(5))
        }
        Some(0) if !recorder_status.success() => {
            bail!("the recorder node failed ({recorder_status}); the log may be incomplete")
        }
        Some(code) => Ok(ExitCode::from(u8::try_from(code).unwrap_or(1))),
        None => bail!("the world node was killed ({world_status})"),
    }
}

/// A fresh mission id: this process's id and the time, so that concurrent launches never meet.
fn fresh_mission_id() -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    (u64::from(std::process::id()) << 32) ^ nanos
}

/// `args` with an `--out` folder (a fresh `out/mission-NNN` unless given): every node writes
/// into one folder.
fn with_out_folder(args: &[String]) -> Result<Vec<String>> {
    let mut args = args.to_vec();
    let helps = args
        .iter()
        .any(|a| matches!(a.as_str(), "-h" | "--help" | "--print-config" | "--dry-run"));
    if !helps && !args.iter().any(|a| a == "--out" || a.starts_with("--out=")) {
        let out = super::mission::run::fresh_folder(std::path::Path::new("out"))?;
        args.push("--out".into());
        args.push(out.display().to_string());
    }
    Ok(args)
}

/// Starts `aps node <node>` of mission `id` with `extra` and the launcher's `args`.
fn spawn_node(
    exe: &std::path::Path,
    id: u64,
    args: &[String],
    node: &str,
    extra: &[&std::ffi::OsStr],
) -> Result<std::process::Child> {
    let mut command = std::process::Command::new(exe);
    // A process group of its own: a terminal's Ctrl-C reaches the launcher alone, which
    // forwards it once (the nodes' second interrupt means "stop now, outputs lost").
    #[cfg(unix)]
    std::os::unix::process::CommandExt::process_group(&mut command, 0);
    command
        .env(LAUNCHER_PID, std::process::id().to_string())
        .arg("node")
        .arg(node)
        .arg("--mission-id")
        .arg(id.to_string())
        .args(extra)
        .args(args)
        .spawn()
        .with_context(|| format!("cannot start `aps node {node}`"))
}

/// What is left of a node once the world is done: its status if it ended (`status`), else it
/// is waited for up to `patience`, then killed.
fn finish_child(
    child: &mut std::process::Child,
    status: Option<std::process::ExitStatus>,
    patience: Duration,
    what: &str,
) -> Result<std::process::ExitStatus> {
    if let Some(s) = status {
        return Ok(s);
    }
    let t0 = std::time::Instant::now();
    loop {
        if let Some(s) = child.try_wait()? {
            return Ok(s);
        }
        if t0.elapsed() >= patience {
            if !patience.is_zero() {
                eprintln!("launch: the {what} node did not stop after the world; killing it");
            }
            let _ = child.kill();
            return Ok(child.wait()?);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The fleet's size `--drones K` in `args` asks for, if any (checked as `aps mission` does).
fn drones_of(args: &[String]) -> Result<Option<usize>> {
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let value = match a.strip_prefix("--drones=") {
            Some(v) => v,
            None if a == "--drones" => match it.next() {
                Some(v) => v.as_str(),
                None => bail!("--drones needs a number of drones (1 to 64)"),
            },
            None => continue,
        };
        return match value.parse::<usize>() {
            Ok(k) if (1..=64).contains(&k) => Ok(Some(k)),
            _ => bail!("--drones must be a number of drones from 1 to 64, got `{value}`"),
        };
    }
    Ok(None)
}

/// `aps launch --drones K`: the world node and K autopilot nodes (`--drone 0` … `K − 1`), one
/// mission id, supervised. The world flies the fleet's mission over the bus and writes its
/// outputs (mission.mcap too: no recorder node); a drone's autopilot node that dies is not
/// restarted (a fleet keeps no checkpoints): the world's failsafe lands its vehicle and the
/// others take its part over. Ctrl-C is forwarded to every node; the exit status is the
/// world's (non-zero when an autopilot node failed other than by a loss the fleet took over).
fn launch_fleet(args: &[String], drones: usize) -> Result<ExitCode> {
    let exe = std::env::current_exe().context("cannot find the aps executable")?;
    let id = fresh_mission_id();
    let args = with_out_folder(args)?;
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let interrupted = interrupted.clone();
        crate::cmd::on_interrupt(move || interrupted.store(true, Ordering::SeqCst))?;
    }
    let mut world = spawn_node(&exe, id, &args, "world", &[])?;
    let mut autopilots: Vec<std::process::Child> = Vec::with_capacity(drones);
    for i in 0..drones {
        let drone = i.to_string();
        match spawn_node(
            &exe,
            id,
            &args,
            "autopilot",
            &[std::ffi::OsStr::new("--drone"), drone.as_ref()],
        ) {
            Ok(c) => autopilots.push(c),
            Err(e) => {
                for c in autopilots.iter_mut().chain(std::iter::once(&mut world)) {
                    let _ = c.kill();
                    let _ = c.wait();
                }
                return Err(e);
            }
        }
    }
    let mut status: Vec<Option<std::process::ExitStatus>> = vec![None; drones];
    let mut forwarded = false;
    let world_status = loop {
        if interrupted.load(Ordering::SeqCst) && !forwarded {
            forwarded = true;
            interrupt(&world);
            for (c, s) in autopilots.iter().zip(&status) {
                if s.is_none() {
                    interrupt(c);
                }
            }
        }
        if let Some(s) = world.try_wait().context("waiting for the world node")? {
            break s;
        }
        for (i, (c, s)) in autopilots.iter_mut().zip(status.iter_mut()).enumerate() {
            if s.is_some() {
                continue;
            }
            if let Some(st) = c.try_wait().context("waiting for an autopilot node")? {
                if !st.success() && !forwarded {
                    aps::runtime::say(&format!(
                        "launch: drone {i}'s autopilot node failed ({st}); the world's failsafe lands it and the fleet takes its part over"
                    ));
                }
                *s = Some(st);
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    // The world tells every autopilot to leave when it is done; after a failed world they are
    // stopped at once.
    let patience = if world_status.success() {
        Duration::from_secs(10)
    } else {
        Duration::ZERO
    };
    let mut failed = None;
    for (i, (c, s)) in autopilots.iter_mut().zip(status).enumerate() {
        let what = format!("drone {i}'s autopilot");
        let st = finish_child(c, s, patience, &what)?;
        if !st.success() && failed.is_none() {
            failed = Some((i, st));
        }
    }
    match world_status.code() {
        // A loss the fleet took over ends the mission completed; one it could not is the
        // world's failure.
        Some(0) => {
            if let Some((i, st)) = failed {
                eprintln!(
                    "launch: drone {i}'s autopilot node failed ({st}); the others took its part over"
                );
            }
            Ok(ExitCode::SUCCESS)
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
