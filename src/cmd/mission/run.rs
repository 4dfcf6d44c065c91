//! `aps mission`: the run and its outputs (summary table, JSON summary, MCAP log, SVG plot of
//! the field); the configuration file is [`aps::config`].

use std::io::{BufWriter, IsTerminal};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use nalgebra::Point3;

use aps::config::MissionConfig;
use aps::core::clock::MonotonicClock;
use aps::core::flowers::FieldBounds;
use aps::core::vehicle::VehicleParams;
use aps::sim::detector::{Detector, Source};
use aps::sim::log::McapLogger;
use aps::sim::mission::{
    Event, FlowerOutcome, MissionEnd, MissionObserver, MissionSettings, MissionSummary, Sample,
    Solver, check_map_in_field, fly_mission,
};
use aps::svg::{Plot, Series, Style};

use crate::cmd::{temporary_path, write_atomically};

/// Records what the SVG plot and the progress bar need.
struct Recorder {
    flown: Vec<(f64, f64)>,
    progress: Option<indicatif::ProgressBar>,
    x0: f64,
    x_max: f64,
    length: f64,
    last_plan: Vec<(f64, f64)>,
    clutter: Vec<(f64, f64)>,
    visited_fp: Vec<(f64, f64)>,
    candidates: Vec<(u32, Point3<f64>)>,
}

impl MissionObserver for Recorder {
    fn start(&mut self, detector: &Detector, _s: &MissionSettings, field: &FieldBounds) {
        self.x0 = field.x_min;
        self.clutter = detector
            .objects()
            .iter()
            .filter(|o| matches!(o.1, Source::Clutter(_)))
            .map(|o| (o.0.x, o.0.y))
            .collect();
    }
    fn sample(&mut self, s: &Sample) {
        // Every 0.2 s is plenty for a plot of a 100 m row.
        if self.flown.is_empty() || (s.time * 5.0).fract() < 0.1 {
            self.flown.push((s.state[0], s.state[1]));
        }
        self.x_max = self.x_max.max(s.state[0]);
        if let Some(p) = &self.progress {
            let done = ((self.x_max - self.x0) / self.length.max(1e-9)).clamp(0.0, 1.0);
            p.set_position((done * 1000.0) as u64);
        }
    }
    fn plan(&mut self, _t: f64, candidates: &[(u32, Point3<f64>)], order: &[Point3<f64>]) {
        self.last_plan = order.iter().map(|p| (p.x, p.y)).collect();
        self.candidates = candidates.to_vec();
    }
    fn event(&mut self, _t: f64, e: &Event) {
        if let Event::FalsePositive { candidate } = e
            && let Some(c) = self.candidates.iter().find(|c| c.0 == *candidate)
        {
            self.visited_fp.push((c.1.x, c.1.y));
        }
        if let Some(p) = &self.progress {
            match e {
                Event::Pollinated { flower, .. } => p.set_message(format!("pollinated {flower}")),
                Event::Survey { x } => p.set_message(format!("survey at x = {x:.0} m")),
                Event::Landed => p.set_message("landed"),
                _ => {}
            }
        }
    }
    fn progress(&mut self, t: f64, handled: usize, known: usize, _frontier: f64) {
        if let Some(p) = &self.progress {
            p.set_prefix(format!(
                "t = {t:4.0} s  x = {:5.1}/{:.0} m  {handled:3}/{known} flowers",
                self.x_max - self.x0,
                self.length
            ));
        }
    }
}

/// Forwards every call to two observers.
pub(crate) struct Tee<'a>(
    pub(crate) &'a mut dyn MissionObserver,
    pub(crate) &'a mut dyn MissionObserver,
);

impl MissionObserver for Tee<'_> {
    fn drone(&mut self, vehicle: usize) {
        self.0.drone(vehicle);
        self.1.drone(vehicle);
    }
    fn start(&mut self, d: &Detector, s: &MissionSettings, f: &FieldBounds) {
        self.0.start(d, s, f);
        self.1.start(d, s, f);
    }
    fn sample(&mut self, s: &Sample) {
        self.0.sample(s);
        self.1.sample(s);
    }
    fn detections(&mut self, t: f64, d: &[aps::sim::detector::TrueDetection]) {
        self.0.detections(t, d);
        self.1.detections(t, d);
    }
    fn plan(&mut self, t: f64, m: &[(u32, Point3<f64>)], o: &[Point3<f64>]) {
        self.0.plan(t, m, o);
        self.1.plan(t, m, o);
    }
    fn solve(&mut self, t: f64, s: Solver, sec: f64, st: &str) {
        self.0.solve(t, s, sec, st);
        self.1.solve(t, s, sec, st);
    }
    fn event(&mut self, t: f64, e: &Event) {
        self.0.event(t, e);
        self.1.event(t, e);
    }
    fn progress(&mut self, t: f64, h: usize, k: usize, f: f64) {
        self.0.progress(t, h, k, f);
        self.1.progress(t, h, k, f);
    }
    fn finish(&mut self, s: &MissionSummary) {
        self.0.finish(s);
        self.1.finish(s);
    }
}

/// Writes the MCAP log `path` while `record` flies the mission into its recorder (a single
/// drone's, or a fleet's of `drones`; `effective` attached as mission.toml): to a temporary
/// file beside it, moved into place once finished, so that an earlier log in a `--force`
/// folder is replaced whole or kept. Returns what `record` returned.
pub(crate) fn write_log<T>(
    path: &Path,
    effective: &str,
    drones: Option<usize>,
    record: impl FnOnce(&mut McapLogger<BufWriter<std::fs::File>>) -> Result<T>,
) -> Result<T> {
    let tmp = temporary_path(path)?;
    let logged = (|| -> Result<T> {
        let file = std::fs::File::create(&tmp)
            .with_context(|| format!("cannot create {}", tmp.display()))?;
        let w = BufWriter::new(file);
        let mut logger = match drones {
            None => McapLogger::new(w, 10.0)?,
            Some(n) => McapLogger::fleet(w, 10.0, n)?,
        };
        logger.attach_config("mission.toml", "application/toml", effective);
        let value = record(&mut logger)?;
        let w = logger.finish()?;
        w.into_inner()
            .map_err(|e| anyhow::anyhow!("cannot finish {}: {}", tmp.display(), e))?;
        std::fs::rename(&tmp, path)
            .with_context(|| format!("cannot move the log to {}", path.display()))?;
        Ok(value)
    })();
    if logged.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    logged
}

/// The output folder: `out` (refused when it holds files, unless `force`) or a fresh
/// `out/mission-NNN`, created.
pub(crate) fn output_folder(out: Option<&Path>, force: bool) -> Result<PathBuf> {
    let out = match out {
        Some(p) => {
            if p.exists() && !force {
                let busy = std::fs::read_dir(p)
                    .map(|mut d| d.next().is_some())
                    .unwrap_or(true);
                if busy {
                    bail!(
                        "{} already exists and is not empty; pass --force to overwrite its files, or choose another --out",
                        p.display()
                    );
                }
            }
            p.to_path_buf()
        }
        None => fresh_folder(Path::new("out"))?,
    };
    std::fs::create_dir_all(&out)
        .with_context(|| format!("cannot create the output folder {}", out.display()))?;
    Ok(out)
}

/// The stop flag a Ctrl-C sets. The first Ctrl-C stops the mission at its next step and the
/// outputs are finished (exit code 130). A second one, while a long solve holds the step up,
/// ends the process at once: the one exit that cannot return through `main`, from a signal
/// handler.
pub(crate) fn stop_on_interrupt() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    crate::cmd::on_interrupt(move || {
        if flag.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
    })?;
    Ok(stop)
}

/// A progress bar on a terminal unless `quiet`.
pub(crate) fn progress_bar(quiet: bool) -> Option<indicatif::ProgressBar> {
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let p = indicatif::ProgressBar::new(1000);
    p.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {elapsed} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    Some(p)
}

/// A fresh output folder: `out/mission-NNN` with the first free number.
pub(crate) fn fresh_folder(base: &Path) -> Result<PathBuf> {
    for i in 1..10_000 {
        let p = base.join(format!("mission-{i:03}"));
        if !p.exists() {
            return Ok(p);
        }
    }
    bail!(
        "{} holds 9999 mission folders; clean it up or pass --out",
        base.display()
    )
}

/// How the mission is flown.
#[derive(Debug, Clone, Default)]
pub enum Flight {
    /// The autopilot in this process (`aps mission`).
    #[default]
    InProcess,
    /// This process is the world node; the autopilot is another process on the bus (`aps node
    /// world`, `aps launch`), in lock step.
    World {
        /// The mission id on the bus.
        mission: u64,
        /// The bus configuration.
        bus: aps::runtime::bus::BusConfig,
        /// Longest wait for the autopilot's answer to a tick.
        deadline: std::time::Duration,
        /// Longest wait for the autopilot to answer the first tick (start-up).
        connect: std::time::Duration,
        /// What the world does when the autopilot is lost.
        failsafe: aps::runtime::world_node::Failsafe,
        /// A recorder node writes the MCAP log: send it the log stream instead of writing it.
        recorder: bool,
        /// How the world's clock runs.
        clock: aps::runtime::world_node::ClockMode,
        /// Longest spin for an answer before sleeping on its event.
        spin: std::time::Duration,
    },
}

/// Flies the mission as `flight` says.
fn fly(
    flight: &Flight,
    vehicle: &VehicleParams,
    map: &aps::core::flowers::FlowerMap,
    settings: &aps::sim::mission::MissionSettings,
    clock: &MonotonicClock,
    stop: &AtomicBool,
    observer: &mut dyn MissionObserver,
) -> Result<MissionSummary> {
    match flight {
        Flight::InProcess => Ok(fly_mission(
            vehicle,
            map,
            settings,
            clock,
            Some(stop),
            observer,
        )?),
        Flight::World {
            mission,
            bus,
            deadline,
            connect,
            failsafe,
            clock: mode,
            spin,
            ..
        } => {
            use aps::core::clock::Clock;
            let t0 = clock.now();
            let vehicle = aps::core::vehicle::Vehicle::new(vehicle.clone())?;
            let period = settings.autopilot.pilot.tracker.period();
            let (mut sim, _, _) = aps::sim::mission::SimSide::new(&vehicle, map, settings, period)?;
            let bus = aps::runtime::bus::Bus::new(*mission, "world", bus)?;
            crate::cmd::report_clean_up(&bus, "world");
            let mut node = aps::runtime::world_node::WorldNode::new(bus, *failsafe)?;
            node.set_clock(*mode)?;
            node.set_spin(*spin);
            let end = node.run(&mut sim, stop, *deadline, *connect, observer)?;
            let wall = sim.timed((clock.now() - t0).as_secs_f64());
            Ok(sim.finish(end, wall, observer))
        }
    }
}

/// How a mission's outputs are written (the single drone's and the fleet's).
#[derive(Debug, Default)]
pub struct Outputs {
    /// Output folder (None: a fresh `out/mission-NNN`).
    pub out: Option<PathBuf>,
    /// Overwrite files in an existing --out folder.
    pub force: bool,
    /// Print the JSON summary instead of the table.
    pub json: bool,
    /// No progress bar.
    pub quiet: bool,
    /// Check everything and print the effective configuration; do not fly.
    pub dry_run: bool,
}

/// A configuration's parts, checked as they are before any take-off.
pub struct Prepared {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// What loading the vehicle noted (printed when the mission flies).
    pub notes: Vec<String>,
    /// The flowers.
    pub map: aps::core::flowers::FlowerMap,
    /// The field they are in.
    pub field: FieldBounds,
    /// The mission's settings.
    pub settings: MissionSettings,
    /// The effective configuration as TOML (written as `mission.toml`).
    pub effective: String,
}

/// Loads and checks what a configuration names: the vehicle, the map in its field, the
/// settings.
pub fn prepare(cfg: &MissionConfig) -> Result<Prepared> {
    let (vehicle, notes) = VehicleParams::load(&cfg.vehicle.spec)?;
    let (map, field) = cfg.flower_map()?;
    check_map_in_field(&map, &field)?;
    let settings = cfg.settings(field)?;
    let effective = cfg.to_toml()?;
    Ok(Prepared {
        vehicle,
        notes,
        map,
        field,
        settings,
        effective,
    })
}

impl Outputs {
    /// For a dry run, prints the effective configuration and `valid` and returns `None`;
    /// else the output folder, made, with the vehicle's notes printed and `mission.toml`
    /// written.
    pub fn open(&self, p: &Prepared, valid: &str) -> Result<Option<PathBuf>> {
        if self.dry_run {
            print!("{}", p.effective);
            eprintln!("{valid}");
            return Ok(None);
        }
        let out = output_folder(self.out.as_deref(), self.force)?;
        for n in &p.notes {
            eprintln!("note: {n}");
        }
        write_atomically(&out.join("mission.toml"), &p.effective, true)?;
        Ok(Some(out))
    }
}

impl Outputs {
    /// Writes `summary.json` and the field plot `svg` into `out`, and prints the summary: as
    /// JSON with `--json`, else `table`.
    pub fn write_summary(
        &self,
        out: &Path,
        summary: &impl serde::Serialize,
        svg: &str,
        table: impl FnOnce(),
    ) -> Result<()> {
        let json = serde_json::to_string_pretty(summary)?;
        write_atomically(&out.join("summary.json"), &format!("{json}\n"), true)?;
        write_atomically(&out.join("field.svg"), svg, true)?;
        if self.json {
            println!("{json}");
        } else {
            table();
        }
        Ok(())
    }
}

/// What the command needs from the command line.
#[derive(Debug, Default)]
pub struct MissionRun {
    /// The configuration.
    pub config: MissionConfig,
    /// Where and how the outputs are written.
    pub outputs: Outputs,
    /// How the mission is flown.
    pub flight: Flight,
}

/// Runs a mission and writes its outputs; returns the summary (`None` for a dry run).
pub fn run(r: MissionRun) -> Result<Option<MissionSummary>> {
    let cfg = &r.config;
    // Everything that can be wrong with the input is checked before take-off.
    let p = prepare(cfg)?;
    let valid = format!(
        "configuration, vehicle and map are valid: {} flowers over {} m × {} m",
        p.map.len(),
        p.field.length(),
        p.field.width()
    );
    let Some(out) = r.outputs.open(&p, &valid)? else {
        return Ok(None);
    };
    let Prepared {
        vehicle,
        map,
        field,
        settings,
        effective,
        ..
    } = p;

    let stop = stop_on_interrupt()?;
    let progress = progress_bar(r.outputs.quiet);
    let mut rec = Recorder {
        flown: Vec::new(),
        progress,
        x0: field.x_min,
        x_max: field.x_min,
        length: field.length(),
        last_plan: Vec::new(),
        clutter: Vec::new(),
        visited_fp: Vec::new(),
        candidates: Vec::new(),
    };
    let clock = MonotonicClock::new();
    let mcap_path = out.join("mission.mcap");
    let recorder = match &r.flight {
        Flight::World {
            recorder: true,
            mission,
            bus,
            connect,
            ..
        } if cfg.log.mcap => Some((*mission, bus.clone(), *connect)),
        _ => None,
    };
    let summary = if let Some((mission, bus, connect)) = recorder.clone() {
        // The recorder node writes mission.mcap from the log stream.
        let watch = aps::runtime::bus::Bus::new(mission, "world-records-watch", &bus)?;
        let bus = aps::runtime::bus::Bus::new(mission, "world-records", &bus)?;
        let mut sender = aps::runtime::records::RecordSender::new(&bus)?;
        // In lock step the mission pauses for a restarted recorder; in real time it cannot.
        let lock_step = matches!(
            &r.flight,
            Flight::World {
                clock: aps::runtime::world_node::ClockMode::LockStep,
                ..
            }
        );
        sender.watch_recorder(watch, lock_step.then_some(connect));
        let t0 = std::time::Instant::now();
        while sender.recorders() == 0 {
            if t0.elapsed() > connect {
                bail!(
                    "no recorder connected in {connect:?}: start `aps node recorder --mission-id {mission}` (or drop --recorder to write the log here)"
                );
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        let mut summary = {
            let mut tee = Tee(&mut sender, &mut rec);
            fly(
                &r.flight, &vehicle, &map, &settings, &clock, &stop, &mut tee,
            )?
        };
        summary.log_records_lost += sender.lost_records();
        if let Some(e) = sender.error() {
            eprintln!("error: the log stream to the recorder failed: {e}");
        }
        if summary.log_records_lost > 0 {
            eprintln!(
                "error: {} records of the log were lost (no recorder took them); summary.json counts them (log_records_lost)",
                summary.log_records_lost
            );
        }
        // The recorder reads the last records, writes the file and leaves: wait for it (the
        // records live in this process's shared memory).
        let t0 = std::time::Instant::now();
        while bus.alive("recorder")? && t0.elapsed() < std::time::Duration::from_secs(30) {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        // What a recorder lost when it fell behind, as it reported it (`<file>.loss.json`).
        for entry in std::fs::read_dir(&out)
            .with_context(|| format!("cannot read {}", out.display()))?
            .flatten()
        {
            let p = entry.path();
            if !p.to_string_lossy().ends_with(".loss.json") {
                continue;
            }
            let lost = std::fs::read(&p)
                .ok()
                .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
                .and_then(|v| v["lost_parts"].as_u64())
                .with_context(|| format!("{} is not a recorder's loss report", p.display()))?;
            summary.log_records_lost += lost;
            eprintln!(
                "error: the recorder lost {lost} parts of the log stream ({})",
                p.display()
            );
            let _ = std::fs::remove_file(&p);
        }
        summary
    } else if cfg.log.mcap {
        write_log(&mcap_path, &effective, None, |logger| {
            let mut tee = Tee(logger, &mut rec);
            fly(
                &r.flight, &vehicle, &map, &settings, &clock, &stop, &mut tee,
            )
        })?
    } else {
        fly(
            &r.flight, &vehicle, &map, &settings, &clock, &stop, &mut rec,
        )?
    };
    if let Some(p) = &rec.progress {
        p.finish_and_clear();
    }
    let svg = field_svg(&summary, &rec, &field);
    r.outputs.write_summary(&out, &summary, &svg, || {
        print_table(&summary, &cfg.vehicle.spec)
    })?;
    eprintln!(
        "wrote {}/: {}summary.json, field.svg, mission.toml",
        out.display(),
        if recorder.is_some() {
            "(the recorder: mission.mcap), "
        } else if cfg.log.mcap {
            "mission.mcap, "
        } else {
            ""
        }
    );
    Ok(Some(summary))
}

fn ms(s: f64) -> String {
    format!("{:.3}", s * 1e3)
}

fn print_table(s: &MissionSummary, vehicle: &str) {
    let end = match &s.end {
        MissionEnd::Completed => "completed (landed at the end of the row)".to_string(),
        MissionEnd::Crashed(why) => format!("CRASHED: {why}"),
        MissionEnd::TimeLimit => "stopped at the time limit".into(),
        MissionEnd::Interrupted => "interrupted (Ctrl-C): partial summary".into(),
        MissionEnd::Failsafe(what) => format!("AUTOPILOT LOST, failsafe: {what}"),
    };
    let pct = |n: usize| 100.0 * n as f64 / s.flowers_in_field.max(1) as f64;
    let undetected = s
        .flowers
        .iter()
        .filter(|f| f.outcome == FlowerOutcome::Undetected)
        .count();
    println!(
        "APS mission — seed {}, vehicle {vehicle}, {}",
        s.seed,
        match (s.perception, s.camera_images) {
            (aps::autopilot::Perception::Off, _) => "whole map known".to_string(),
            (aps::autopilot::Perception::Images, n) =>
                format!("flowers found in camera images ({} frames)", n.unwrap_or(0)),
            _ => "flowers discovered in flight".to_string(),
        }
    );
    println!("  outcome                  {end}");
    println!("  flowers in field         {}", s.flowers_in_field);
    println!(
        "  detected                 {} ({} candidates, {} clutter objects in the field)",
        s.detected, s.candidates, s.clutter_in_field
    );
    println!(
        "  pollinated               {} ({:.1}%)",
        s.pollinated,
        pct(s.pollinated)
    );
    println!("  missed / undetected      {} / {}", s.missed, undetected);
    println!(
        "  false positives visited  {} (+{} duplicate candidates of pollinated flowers)",
        s.false_positives_visited, s.duplicates_visited
    );
    println!(
        "  path length              {:.1} m in {} hops",
        s.path_length, s.hops
    );
    if s.late_commands > 0 {
        println!(
            "  late motor commands      {} (real time: the previous command was held)",
            s.late_commands
        );
    }
    if s.failsafe_takeovers > 0 {
        println!(
            "  failsafe takeovers       {} (the autopilot was lost and came back)",
            s.failsafe_takeovers
        );
    }
    println!("  mission time             {:.1} s", s.mission_time);
    println!(
        "  energy ∫u1² dt           {:.0} N²·s",
        s.energy_thrust_squared
    );
    println!(
        "  energy ∫ΣFᵢ dt           {:.0} N·s",
        s.energy_thrust_impulse
    );
    println!(
        "  tracking error           mean {:.3} m, p99 {:.3} m, max {:.3} m",
        s.tracking_error.mean, s.tracking_error.p99, s.tracking_error.max
    );
    println!(
        "  arrival error            mean {:.3} m, max {:.3} m",
        s.arrival_error.mean, s.arrival_error.max
    );
    println!(
        "  planner solves           {} × p50 {} ms, p99 {} ms, max {} ms",
        s.planner_seconds.count,
        ms(s.planner_seconds.p50),
        ms(s.planner_seconds.p99),
        ms(s.planner_seconds.max)
    );
    println!(
        "  control solves           {} × p50 {} ms, p99 {} ms, max {} ms",
        s.control_seconds.count,
        ms(s.control_seconds.p50),
        ms(s.control_seconds.p99),
        ms(s.control_seconds.max)
    );
    println!("  physics steps            {}", s.physics_steps);
    if s.wall_seconds > 0.0 {
        println!(
            "  wall time                {:.2} s ({:.0}× real time)",
            s.wall_seconds, s.real_time_factor
        );
    } else {
        println!("  wall time                not recorded (log.timings = false)");
    }
}

/// The field's outline as a plot series.
pub(crate) fn field_outline(field: &FieldBounds) -> Series {
    let outline = vec![
        (field.x_min, field.y_min),
        (field.x_max, field.y_min),
        (field.x_max, field.y_max),
        (field.x_min, field.y_max),
        (field.x_min, field.y_min),
    ];
    Series::new("field", outline, "#4a7c3f", Style::Dashed)
}

/// A marker series per flower outcome that has flowers (`by`: the flowers of an outcome, x and
/// y), named with its count.
pub(crate) fn outcome_series(by: impl Fn(FlowerOutcome) -> Vec<(f64, f64)>) -> Vec<Series> {
    let mut series = Vec::new();
    for (name, o, c) in [
        ("pollinated", FlowerOutcome::Pollinated, "#20a040"),
        ("missed", FlowerOutcome::Missed, "#d02020"),
        ("undetected", FlowerOutcome::Undetected, "#909090"),
        ("not visited", FlowerOutcome::NotVisited, "#e0a000"),
    ] {
        let pts = by(o);
        if !pts.is_empty() {
            series.push(Series::new(
                format!("{name} ({})", pts.len()),
                pts,
                c,
                Style::Markers,
            ));
        }
    }
    series
}

fn field_svg(s: &MissionSummary, rec: &Recorder, field: &FieldBounds) -> String {
    let by = |o: FlowerOutcome| -> Vec<(f64, f64)> {
        s.flowers
            .iter()
            .filter(|f| f.outcome == o)
            .map(|f| (f.position[0], f.position[1]))
            .collect()
    };
    let mut series = vec![
        field_outline(field),
        Series::new("flown path", rec.flown.clone(), "#3060d0", Style::Line),
    ];
    if !rec.last_plan.is_empty() {
        series.push(Series::new(
            "last plan",
            rec.last_plan.clone(),
            "#9040c0",
            Style::Dashed,
        ));
    }
    series.extend(outcome_series(by));
    if !rec.clutter.is_empty() {
        series.push(Series::new(
            format!("clutter ({})", rec.clutter.len()),
            rec.clutter.clone(),
            "#c8c8c8",
            Style::Markers,
        ));
    }
    if !rec.visited_fp.is_empty() {
        series.push(Series::new(
            format!("false positives visited ({})", rec.visited_fp.len()),
            rec.visited_fp.clone(),
            "#ff7f0e",
            Style::Markers,
        ));
    }
    let plot = Plot {
        title: format!(
            "Seed {}: {}/{} pollinated, {:.0} m, {:.0} s",
            s.seed, s.pollinated, s.flowers_in_field, s.path_length, s.mission_time
        ),
        x_label: "x along the row (m)".into(),
        y_label: "y (m)".into(),
        log_y: false,
        series,
    };
    aps::svg::render(&[plot], 1)
}
