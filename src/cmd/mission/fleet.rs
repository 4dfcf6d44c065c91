//! `aps mission --drones K`: a fleet's mission in process ([`aps::sim::fleet`]), or as the world
//! node of K autopilot nodes (`aps node world --drones K`, [`aps::runtime::world_node::FleetLink`]),
//! and its outputs
//! (the fleet's table or JSON summary, summary.json, field.svg with one colour per drone,
//! mission.toml, and mission.mcap with one topic prefix per drone: [`aps::sim::log::McapLogger::fleet`]).

use anyhow::{Result, bail};

use aps::config::MissionConfig;
use aps::core::clock::{Clock, MonotonicClock};
use aps::core::flowers::FieldBounds;
use aps::core::vehicle::Vehicle;
use aps::runtime::world_node::{ClockMode, FleetLink, WorldNode, fleet_nodes};
use aps::sim::fleet::{FleetMission, FleetPilot, FleetSettings};
use aps::sim::mission::{Event, FlowerOutcome, MissionEnd, MissionError, MissionObserver, Sample};
use aps::sim::summary::FleetSummary;
use aps::svg::{Plot, Series, Style};

use super::run::{
    Flight, Outputs, Prepared, Tee, field_outline, outcome_series, prepare, progress_bar,
    stop_on_interrupt, write_log,
};

/// Colours of the drones' paths, in turn.
const COLOURS: [&str; 8] = [
    "#3060d0", "#d06020", "#20a0a0", "#a030a0", "#808000", "#d02060", "#2080d0", "#606060",
];

/// What the plot and the progress bar need, per drone.
struct FleetRecorder {
    drone: usize,
    flown: Vec<Vec<(f64, f64)>>,
    pollinated: usize,
    progress: Option<indicatif::ProgressBar>,
    flowers: usize,
}

impl MissionObserver for FleetRecorder {
    fn drone(&mut self, vehicle: usize) {
        self.drone = vehicle;
    }
    fn sample(&mut self, s: &Sample) {
        let Some(path) = self.flown.get_mut(self.drone) else {
            return;
        };
        if path.is_empty() || (s.time * 5.0).fract() < 0.1 {
            path.push((s.state[0], s.state[1]));
        }
        if let Some(p) = &self.progress
            && self.drone == 0
        {
            p.set_prefix(format!(
                "t = {:4.0} s  {:3}/{} flowers pollinated",
                s.time, self.pollinated, self.flowers
            ));
        }
    }
    fn event(&mut self, _t: f64, e: &Event) {
        if let Event::Pollinated { .. } = e {
            self.pollinated += 1;
            if let Some(p) = &self.progress {
                let done = self.pollinated as f64 / self.flowers.max(1) as f64;
                p.set_position((done.min(1.0) * 1000.0) as u64);
                p.set_message(format!("drone {} pollinated", self.drone));
            }
        }
    }
}

/// What the command needs from the command line.
pub struct FleetRun {
    /// The configuration (every drone's).
    pub config: MissionConfig,
    /// The fleet.
    pub fleet: FleetSettings,
    /// Where and how the outputs are written.
    pub outputs: Outputs,
    /// How it is flown: in process, or as the world node of autopilot nodes (one per drone).
    pub flight: Flight,
}

/// Flies a fleet's mission and writes its outputs; returns the summary (`None` for a dry
/// run).
pub fn run(r: FleetRun) -> Result<Option<FleetSummary>> {
    let p = prepare(&r.config)?;
    // Everything the fleet needs is checked before take-off (pads, shares, settings): the
    // mission is built here, and flown below.
    let clock = MonotonicClock::new();
    let t_wall = clock.now();
    match &r.flight {
        Flight::InProcess => {
            let mission = FleetMission::new(&p.vehicle, &p.map, &p.settings, &r.fleet)?;
            fly_and_write(mission, p, &r, &clock, t_wall)
        }
        Flight::World {
            mission,
            bus,
            deadline,
            connect,
            failsafe,
            recorder,
            clock: mode,
            spin,
        } => {
            if *recorder {
                bail!(
                    "a fleet's world node writes mission.mcap itself: drop --recorder (aps launch --drones K starts no recorder)"
                );
            }
            if *mode != ClockMode::LockStep {
                bail!(
                    "a fleet flies over the bus in lock step only for now: drop --clock real-time (or fly one drone)"
                );
            }
            let vehicle = Vehicle::new(p.vehicle.clone())?;
            let ground = aps::sim::mission::take_off(&p.map, &p.settings)?.0.start.z;
            let period = p.settings.autopilot.pilot.tracker.period();
            // Camera images (`perception = "images"`): each world node publishes its drone's.
            let images = (p.settings.autopilot.perception == aps::autopilot::Perception::Images)
                .then(|| {
                    let side = p.settings.images_or_default().pixels;
                    3 * side * side
                });
            let nodes = fleet_nodes(*mission, bus, *failsafe, r.fleet.drones, *spin, images)?;
            for (i, n) in nodes.iter().enumerate() {
                crate::cmd::report_clean_up(n.bus(), &format!("world-{i}"));
            }
            let mut nodes: Vec<Option<WorldNode>> = nodes.into_iter().map(Some).collect();
            let fleet =
                FleetMission::with_pilots(&vehicle, &p.map, &p.settings, &r.fleet, |i, a| {
                    let node = nodes.get_mut(i).and_then(Option::take).ok_or_else(|| {
                        MissionError::Setting {
                            setting: "drones",
                            message: format!("no world node for drone {i}"),
                        }
                    })?;
                    Ok(FleetLink::new(
                        node,
                        &a,
                        (period, vehicle.clone(), ground),
                        *deadline,
                        *connect,
                    ))
                })?;
            fly_and_write(fleet, p, &r, &clock, t_wall)
        }
    }
}

/// Flies `mission` (prepared as `p`) and writes its outputs; returns the summary (`None` for a
/// dry run).
fn fly_and_write<P>(
    mission: FleetMission<P>,
    p: Prepared,
    r: &FleetRun,
    clock: &MonotonicClock,
    t_wall: std::time::Duration,
) -> Result<Option<FleetSummary>>
where
    P: FleetPilot,
    P::Error: From<MissionError> + std::error::Error + Send + Sync + 'static,
{
    let valid = format!(
        "configuration, vehicle, map and fleet are valid: {} drones, {} flowers over {} m × {} m",
        r.fleet.drones,
        p.map.len(),
        p.field.length(),
        p.field.width()
    );
    let Some(out) = r.outputs.open(&p, &valid)? else {
        return Ok(None);
    };
    let (map, field) = (p.map, p.field);
    let stop = stop_on_interrupt()?;
    let mut rec = FleetRecorder {
        drone: 0,
        flown: vec![Vec::new(); r.fleet.drones],
        pollinated: 0,
        progress: progress_bar(r.outputs.quiet),
        flowers: map.len(),
    };
    let mcap = r.config.log.mcap;
    let summary = if mcap {
        write_log(
            &out.join("mission.mcap"),
            &p.effective,
            Some(r.fleet.drones),
            |logger| {
                let s = {
                    let mut tee = Tee(logger, &mut rec);
                    mission.fly(clock, t_wall, Some(&stop), &mut tee)?
                };
                logger.metadata("aps.fleet", &[("json", serde_json::to_string(&s)?)]);
                Ok(s)
            },
        )?
    } else {
        mission.fly(clock, t_wall, Some(&stop), &mut rec)?
    };
    if let Some(p) = &rec.progress {
        p.finish_and_clear();
    }
    let svg = field_svg(&summary, &rec, &field);
    r.outputs
        .write_summary(&out, &summary, &svg, || print_table(&summary))?;
    eprintln!(
        "wrote {}/: {}summary.json, field.svg, mission.toml",
        out.display(),
        if mcap { "mission.mcap, " } else { "" }
    );
    Ok(Some(summary))
}

fn print_table(s: &FleetSummary) {
    let end = match &s.end {
        MissionEnd::Completed => "completed (every drone landed on its pad)".to_string(),
        other => format!("{other:?}"),
    };
    println!("fleet of {}: {end}", s.drones.len());
    println!(
        "  pollinated      {}/{} (duplicates {})",
        s.pollinated, s.flowers_in_field, s.duplicates
    );
    println!("  makespan        {:.1} s", s.makespan);
    println!(
        "  airspace        {} collisions, {} approaches under {} m, closest {}",
        s.collisions,
        s.separation_violations,
        s.separation,
        s.closest_approach
            .map_or("-".to_string(), |d| format!("{d:.2} m"))
    );
    println!("  drone  end         pollinated  time (s)  path (m)  ∫u1² dt (N²s)");
    for (i, (d, t)) in s.drones.iter().zip(&s.drone_times).enumerate() {
        let end = match &d.end {
            MissionEnd::Completed => "completed".to_string(),
            MissionEnd::Crashed(_) => "CRASHED".into(),
            other => format!("{other:?}"),
        };
        println!(
            "  {i:>5}  {end:<10}  {:>10}  {t:>8.1}  {:>8.1}  {:>13.1}",
            d.pollinated, d.path_length, d.energy_thrust_squared
        );
    }
}

fn field_svg(s: &FleetSummary, rec: &FleetRecorder, field: &FieldBounds) -> String {
    let mut series = vec![field_outline(field)];
    for (i, path) in rec.flown.iter().enumerate() {
        series.push(Series::new(
            format!("drone {i}"),
            path.clone(),
            COLOURS[i % COLOURS.len()],
            Style::Line,
        ));
    }
    // A flower's outcome over the fleet: pollinated by any drone, else the first drone's.
    let mut outcome: Vec<(f64, f64, FlowerOutcome)> = Vec::new();
    if let Some(first) = s.drones.first() {
        for (k, f) in first.flowers.iter().enumerate() {
            let done = s.drones.iter().any(|d| {
                d.flowers
                    .get(k)
                    .is_some_and(|g| g.outcome == FlowerOutcome::Pollinated)
            });
            let o = if done {
                FlowerOutcome::Pollinated
            } else {
                s.drones
                    .iter()
                    .filter_map(|d| d.flowers.get(k))
                    .map(|g| g.outcome)
                    .find(|o| *o == FlowerOutcome::Missed)
                    .unwrap_or(f.outcome)
            };
            outcome.push((f.position[0], f.position[1], o));
        }
    }
    series.extend(outcome_series(|o| {
        outcome
            .iter()
            .filter(|f| f.2 == o)
            .map(|f| (f.0, f.1))
            .collect()
    }));
    let plot = Plot {
        title: format!(
            "Fleet of {}: {}/{} pollinated, makespan {:.0} s",
            s.drones.len(),
            s.pollinated,
            s.flowers_in_field,
            s.makespan
        ),
        x_label: "x along the row (m)".into(),
        y_label: "y (m)".into(),
        log_y: false,
        series,
    };
    aps::svg::render(&[plot], 1)
}
