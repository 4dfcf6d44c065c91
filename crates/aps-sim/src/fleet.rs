//! A fleet's mission in process ([`FleetMission`]): K autopilots, one per vehicle, in one
//! world (one physics scene: [`crate::airspace`]), each judged by a referee of its own, stepped
//! together by the one mission step ([`crate::step::step`]).
//!
//! **Sharing the field (a known map).** The field is cut across its length into K strips
//! ([`strips`]), each holding as near an equal number of flowers as can be (the flowers sorted
//! along the row, cut into K runs; a boundary halfway between two runs). Each drone takes off
//! from its own pad on the launch point's side of the field (at the launch point's y, its
//! strip's middle x), flies its share and lands back on its pad; it plans the order of its
//! flowers itself, as a single drone does.
//!
//! **Keeping them apart (the deconfliction rule).** Drones never share airspace along x: the
//! rule works with x-ranges of the field's whole width. With `d` = `separation`/2 + `margin`:
//! - *Wave 1*: drone k flies the *interior* of its strip only, [bₖ₋₁ + d, bₖ − d] (its field:
//!   the planner's end of the row is the interior's end). Neighbouring interiors are 2d =
//!   `separation` + 2·`margin` apart.
//! - *Wave 2*, once every drone has landed from wave 1: drone k flies the flowers within d of
//!   the boundary bₖ to its right, the band [bₖ − d, bₖ + d], from its pad and back. While it
//!   does, the nearest other drone, k + 1 (on its way to the band right of its own strip), is
//!   at x ≥ its pad, the middle of strip k + 1: each strip must be at least
//!   2·(d + `separation` + 2·`margin`) wide, else the fleet is refused.
//! - *Guarantee*: two drones' centres stay `separation` apart as long as each stays within
//!   `margin` of the straight lines between its targets (its tracking error; the take-off drift
//!   included): the x-ranges they fly are `separation` + 2·`margin` apart in both waves, and a
//!   hop between two points of a range stays in it. It is enforced by each autopilot from what
//!   it is given before take-off (its ranges) and the one broadcast it needs (every drone landed:
//!   wave 2 starts); the referee checks it on the truth (approaches closer than `separation`,
//!   collisions).
//!
//! **Finding the flowers in flight (perception).** The strips are then of equal width (the
//! flowers are not known onboard); each drone surveys its own strip and plans only what it finds
//! inside it ([`aps_autopilot::MissionArea::claim`]), in one wave. Each drone that pollinates a
//! flower broadcasts where (its candidate as pinned at the pose), and the others take it
//! ([`Autopilot::peer_visited`]): a flower whose estimates fall on both sides of a boundary is
//! flown to by the first to get there, and the second recognises it at the latest at its pose.
//! The separation rule does not hold there: drones at flowers on both sides of a boundary can
//! meet, and two reaching one flower in the same second both pollinate it (the referee counts
//! approaches, collisions and duplicates on the truth).

use nalgebra::Point3;

use aps_autopilot::{Autopilot, Command, MissionArea};
use aps_control::qfcp::rest_state;
use aps_core::clock::Clock;
use aps_core::flowers::{FieldBounds, Flower, FlowerMap};
use aps_core::vehicle::{Vehicle, VehicleSpec};

use crate::SimError;
use crate::event::MissionObserver;
use crate::settings::{MissionError, MissionSettings};
use crate::setup::take_off;
use crate::side::SimSide;
use crate::step::{Drone, Lockstep};
use crate::summary::{FleetSummary, MissionEnd};
use crate::world::World;

/// Settings of a fleet (with the [`MissionSettings`] every drone shares).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FleetSettings {
    /// Vehicles (1–64). Default 2.
    pub drones: usize,
    /// The least distance between neighbouring launch pads (m). Default 2.
    pub pad_spacing: f64,
    /// The separation rule: two vehicles' centres closer than this (m) are a violation the
    /// referee counts. Default 1 (the paper's vehicle's hulls touch at 0.6 m).
    pub separation: f64,
    /// How far a drone may stray from its path (m) within the rule's guarantee. Default 0.5.
    pub margin: f64,
}

impl Default for FleetSettings {
    fn default() -> Self {
        Self {
            drones: 2,
            pad_spacing: 2.0,
            separation: 1.0,
            margin: 0.5,
        }
    }
}

impl FleetSettings {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), MissionError> {
        let bad = |setting, message: String| Err(MissionError::Setting { setting, message });
        if !(1..=64).contains(&self.drones) {
            return bad("drones", format!("must be 1 to 64, got {}", self.drones));
        }
        if !(self.pad_spacing.is_finite() && self.pad_spacing > 0.0) {
            return bad(
                "pad_spacing",
                format!("must be a positive distance in m, got {}", self.pad_spacing),
            );
        }
        for (setting, v) in [("separation", self.separation), ("margin", self.margin)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(setting, format!("must be a distance ≥ 0 m, got {v}"));
            }
        }
        Ok(())
    }

    /// Half the gap the rule keeps between two drones' ranges (m): `separation`/2 + `margin`.
    pub fn buffer(&self) -> f64 {
        0.5 * self.separation + self.margin
    }
}

/// One drone's share of the field ([`strips`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Share {
    /// Its strip: x from, x to (m).
    pub strip: (f64, f64),
    /// Where it flies in wave 1 (x from, x to; m): the strip less the buffers at its
    /// boundaries (the whole strip with perception).
    pub interior: (f64, f64),
    /// Its flowers of wave 1 (ids as in the map).
    pub flowers: Vec<Flower>,
    /// The band at its strip's right boundary it flies in wave 2 (x from, x to; m), if any.
    pub band: Option<(f64, f64)>,
    /// The band's flowers.
    pub border: Vec<Flower>,
    /// Its launch pad (m).
    pub pad: Point3<f64>,
}

/// The field of `map` cut across its length into `fleet.drones` strips of as near equal flower
/// counts as can be, with a pad each at `launch`'s y and height, in the middle of its strip,
/// and each strip's flowers shared between its interior (wave 1) and the bands at its
/// boundaries (wave 2; see the module docs). Refused: more drones than flowers, pads closer
/// than `pad_spacing`, and strips too narrow for the rule.
pub fn strips(
    map: &FlowerMap,
    field: &FieldBounds,
    launch: Point3<f64>,
    fleet: &FleetSettings,
) -> Result<Vec<Share>, MissionError> {
    let (n, drones) = (map.len(), fleet.drones);
    if drones > n {
        return Err(MissionError::Setting {
            setting: "drones",
            message: format!(
                "{drones} drones for {n} flowers: give each drone one flower at least (fewer drones)"
            ),
        });
    }
    let mut order: Vec<&Flower> = map.flowers().iter().collect();
    order.sort_by(|a, b| {
        a.position
            .x
            .total_cmp(&b.position.x)
            .then(a.position.y.total_cmp(&b.position.y))
            .then(a.id.cmp(&b.id))
    });
    let (base, extra) = (n / drones, n % drones);
    let mut runs = Vec::with_capacity(drones);
    let mut from = 0;
    for k in 0..drones {
        let len = base + usize::from(k < extra);
        runs.push(&order[from..from + len]);
        from += len;
    }
    // The boundaries: halfway between two runs.
    let mut bounds = vec![field.x_min];
    for w in runs.windows(2) {
        bounds.push(0.5 * (w[0][w[0].len() - 1].position.x + w[1][0].position.x));
    }
    bounds.push(field.x_max);
    let mut shares = ranges(&bounds, launch, fleet.buffer());
    for run in &runs {
        for f in run.iter() {
            // Its boundary band, if it lies in one (the boundary k between strips k and k + 1
            // is flown by drone k), else the interior of its strip.
            let x = f.position.x;
            let k = bounds[1..drones]
                .iter()
                .position(|b| (x - b).abs() < fleet.buffer());
            match k {
                Some(k) => shares[k].border.push(**f),
                None => {
                    let s = bounds[1..]
                        .iter()
                        .position(|b| x <= *b)
                        .unwrap_or(drones - 1);
                    shares[s].flowers.push(**f);
                }
            }
        }
    }
    check_pads(&shares, fleet.pad_spacing)?;
    check_rule(&shares, fleet)?;
    Ok(shares)
}

/// The shares of the strips between `bounds` (K + 1 of them, increasing), no flower yet.
fn ranges(bounds: &[f64], launch: Point3<f64>, d: f64) -> Vec<Share> {
    let k = bounds.len() - 1;
    (0..k)
        .map(|i| {
            let (left, right) = (bounds[i], bounds[i + 1]);
            let lo = if i == 0 { left } else { left + d };
            let hi = if i + 1 == k { right } else { right - d };
            Share {
                strip: (left, right),
                interior: (lo, hi),
                flowers: Vec::new(),
                band: (i + 1 < k).then_some((right - d, right + d)),
                border: Vec::new(),
                pad: Point3::new(0.5 * (left + right), launch.y, launch.z),
            }
        })
        .collect()
}

/// The field cut across its length into `drones` strips of equal width, with a pad each at
/// `launch`'s y and height, in the middle of its strip, and no flower known: a perception
/// fleet's shares (each drone finds the flowers of its strip, in one wave). Refused: pads
/// closer than `pad_spacing`.
pub fn equal_strips(
    field: &FieldBounds,
    launch: Point3<f64>,
    drones: usize,
    pad_spacing: f64,
) -> Result<Vec<Share>, MissionError> {
    let width = field.length() / drones as f64;
    let mut bounds: Vec<f64> = (0..drones)
        .map(|k| field.x_min + width * k as f64)
        .collect();
    bounds.push(field.x_max);
    let mut shares = ranges(&bounds, launch, 0.0);
    for s in &mut shares {
        s.band = None;
    }
    check_pads(&shares, pad_spacing)?;
    Ok(shares)
}

fn check_pads(shares: &[Share], pad_spacing: f64) -> Result<(), MissionError> {
    match shares
        .windows(2)
        .find(|w| w[1].pad.x - w[0].pad.x < pad_spacing)
    {
        Some(w) => Err(MissionError::Setting {
            setting: "pad_spacing",
            message: format!(
                "the pads of two neighbouring strips, at x = {:.2} and {:.2} m, are closer than pad_spacing = {pad_spacing} m; use fewer drones or a smaller pad_spacing",
                w[0].pad.x, w[1].pad.x
            ),
        }),
        None => Ok(()),
    }
}

/// Each strip wide enough for the rule (see the module docs).
fn check_rule(shares: &[Share], fleet: &FleetSettings) -> Result<(), MissionError> {
    if shares.len() < 2 {
        return Ok(());
    }
    let need = 2.0 * (fleet.buffer() + fleet.separation + 2.0 * fleet.margin);
    match shares.iter().find(|s| s.strip.1 - s.strip.0 < need) {
        Some(s) => Err(MissionError::Setting {
            setting: "drones",
            message: format!(
                "the strip x ∈ [{:.2}, {:.2}] m is narrower than the {need:.2} m the separation rule needs (separation {} m, margin {} m); use fewer drones",
                s.strip.0, s.strip.1, fleet.separation, fleet.margin
            ),
        }),
        None => Ok(()),
    }
}

/// A fleet's mission in progress (see the module docs): the drones in lock step
/// ([`Lockstep`]) and the waves still to fly.
#[derive(Debug)]
pub struct FleetMission {
    lockstep: Lockstep<Autopilot>,
    vehicle: Vehicle,
    settings: MissionSettings,
    field: FieldBounds,
    shares: Vec<Share>,
    /// The wave being flown (1 or 2).
    wave: u8,
    /// This step's broadcasts: the drone and where it pollinated a flower (scratch).
    broadcast: Vec<(usize, Point3<f64>)>,
}

impl FleetMission {
    /// Builds and checks a fleet's mission over the true flowers of `map`, `fleet.drones`
    /// vehicles of `vehicle` (see the module docs).
    pub fn new(
        vehicle: &impl VehicleSpec,
        map: &FlowerMap,
        settings: &MissionSettings,
        fleet: &FleetSettings,
    ) -> Result<Self, MissionError> {
        settings.validate()?;
        fleet.validate()?;
        let vehicle = vehicle.checked().map_err(SimError::from)?.into_owned();
        let period = settings.autopilot.pilot.tracker.period();
        let (area, _) = take_off(map, settings)?;
        let perception = settings.autopilot.perception.is_on();
        let shares = if perception {
            // The flowers are not known onboard: strips of equal width.
            equal_strips(&area.field, area.start, fleet.drones, fleet.pad_spacing)?
        } else {
            strips(map, &area.field, area.start, fleet)?
        };
        let starts: Vec<_> = shares
            .iter()
            .map(|s| rest_state([s.pad.x, s.pad.y, s.pad.z.max(0.05)]))
            .collect();
        let (sim, _) = SimSide::fleet(&vehicle, map, settings, period, &starts, fleet.separation)?;
        let mut drones = Vec::with_capacity(fleet.drones);
        for share in &shares {
            let range = share.interior;
            let a = autopilot(
                &vehicle,
                settings,
                &area.field,
                range,
                share,
                &share.flowers,
            )?;
            let tick = a.new_tick();
            drones.push(Drone::new(a, tick));
        }
        Ok(Self {
            lockstep: Lockstep::from_parts(sim, drones)?,
            vehicle,
            settings: settings.clone(),
            field: area.field,
            shares,
            wave: 1,
            broadcast: Vec::with_capacity(fleet.drones),
        })
    }

    /// Tells the observer what the scene is and commands every drone's take-off.
    pub fn start(&mut self, observer: &mut dyn MissionObserver) -> Result<(), MissionError> {
        self.lockstep.start(observer)
    }

    /// One pilot period of every drone ([`crate::step::step`]). When every drone has landed
    /// from wave 1, the drones with a band to fly take off for wave 2. Returns how the mission
    /// ended, once it has (`stop`: a stop request).
    pub fn step(
        &mut self,
        clock: &dyn Clock,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, MissionError> {
        let end = self.lockstep.step(clock, stop, observer)?;
        self.share_visits()?;
        if end != Some(MissionEnd::Completed) || self.wave != 1 {
            return Ok(end);
        }
        self.wave = 2;
        let mut any = false;
        for (i, share) in self.shares.iter().enumerate() {
            let (Some(band), false) = (share.band, share.border.is_empty()) else {
                continue;
            };
            let mut a = autopilot(
                &self.vehicle,
                &self.settings,
                &self.field,
                band,
                share,
                &share.border,
            )?;
            a.command(Command::Start)?;
            let tick = a.new_tick();
            self.lockstep.drones[i] = Drone::new(a, tick);
            self.lockstep.sim.relaunch(i)?;
            any = true;
        }
        Ok((!any).then_some(MissionEnd::Completed))
    }

    /// The broadcast of the flowers pollinated in this step (perception): each drone that
    /// finished a flower's dwell tells the others where (its candidate as pinned,
    /// [`aps_autopilot::DetectionMap::pin`]), and they take it ([`Autopilot::peer_visited`]):
    /// a flower seen from both sides of a boundary is pollinated once.
    fn share_visits(&mut self) -> Result<(), MissionError> {
        if !self.settings.autopilot.perception.is_on() {
            return Ok(());
        }
        self.broadcast.clear();
        for (i, d) in self.lockstep.drones().iter().enumerate() {
            for e in d.last_tick().events() {
                if let aps_autopilot::Event::FlowerDone {
                    candidate,
                    settled: true,
                } = *e
                    && let Some(c) = d.answerer().map().get(candidate)
                {
                    self.broadcast.push((i, c.position));
                }
            }
        }
        for &(from, at) in &self.broadcast {
            for (j, d) in self.lockstep.drones.iter_mut().enumerate() {
                if j != from {
                    d.answerer_mut().peer_visited(at)?;
                }
            }
        }
        Ok(())
    }

    /// Ends the mission that ended with `end`: each vehicle's summary and the fleet's figures
    /// ([`SimSide::finish_fleet`]); `wall` is the wall time it took (s).
    pub fn finish(
        self,
        end: MissionEnd,
        wall: f64,
        observer: &mut dyn MissionObserver,
    ) -> FleetSummary {
        self.lockstep.finish_fleet(end, wall, observer)
    }

    /// A wall time as recorded: 0 when timings are off.
    pub fn timed(&self, seconds: f64) -> f64 {
        self.lockstep.timed(seconds)
    }

    /// The shares of the field.
    pub fn shares(&self) -> &[Share] {
        &self.shares
    }

    /// The wave being flown (1, then 2).
    pub fn wave(&self) -> u8 {
        self.wave
    }

    /// The drones.
    pub fn drones(&self) -> &[Drone<Autopilot>] {
        self.lockstep.drones()
    }

    /// The simulated world (truth included).
    pub fn world(&self) -> &World {
        self.lockstep.world()
    }

    /// The world, to disturb it (e.g. [`World::displace`]).
    pub fn world_mut(&mut self) -> &mut World {
        self.lockstep.world_mut()
    }
}

/// The autopilot of `share`'s drone flying `range` (x from, x to) of the field's whole width
/// over `known` from its pad and back: its field is the range (the planner's end of the row is
/// the range's end; the survey covers it) and, with perception, so is its claim.
fn autopilot(
    vehicle: &Vehicle,
    settings: &MissionSettings,
    field: &FieldBounds,
    range: (f64, f64),
    share: &Share,
    known: &[Flower],
) -> Result<Autopilot, MissionError> {
    let own = FieldBounds {
        x_min: range.0,
        x_max: range.1,
        ..*field
    };
    let area = MissionArea {
        field: own,
        start: share.pad,
        end: share.pad,
        claim: settings.autopilot.perception.is_on().then_some(own),
    };
    let pad = share.pad;
    Ok(Autopilot::new(
        vehicle,
        settings.autopilot.clone(),
        settings.onboard_camera(),
        area,
        known,
        &rest_state([pad.x, pad.y, pad.z.max(0.05)]),
    )?)
}

/// Flies a fleet's mission over the true flowers of `map` to its end (see the module docs):
/// `clock` measures wall time only; `stop` ends it at the next control step.
pub fn fly_fleet(
    vehicle: &impl VehicleSpec,
    map: &FlowerMap,
    settings: &MissionSettings,
    fleet: &FleetSettings,
    clock: &dyn Clock,
    stop: Option<&std::sync::atomic::AtomicBool>,
    observer: &mut dyn MissionObserver,
) -> Result<FleetSummary, MissionError> {
    let t_wall = clock.now();
    FleetMission::new(vehicle, map, settings, fleet)?.fly(clock, t_wall, stop, observer)
}

impl FleetMission {
    /// Flies the mission to its end (start, steps, finish; see [`fly_fleet`]): `t_wall`
    /// (`clock`'s) is when its wall time began; `stop` ends it at the next control step.
    pub fn fly(
        mut self,
        clock: &dyn Clock,
        t_wall: std::time::Duration,
        stop: Option<&std::sync::atomic::AtomicBool>,
        observer: &mut dyn MissionObserver,
    ) -> Result<FleetSummary, MissionError> {
        self.start(observer)?;
        let end: MissionEnd = loop {
            let stop = stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed));
            if let Some(end) = self.step(clock, stop, observer)? {
                break end;
            }
        };
        let wall = self.timed((clock.now() - t_wall).as_secs_f64());
        Ok(self.finish(end, wall, observer))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use aps_core::flowers::FieldBounds;
    use proptest::prelude::*;

    proptest! {
        /// The strips share out every flower once, the interiors' between the drones' wave-1
        /// ranges and the bands' in wave 2; every range is `separation` + 2 `margin` from its
        /// neighbours'; the strips tile the field and hold their pads.
        #[test]
        fn strips_share_every_flower_once_and_keep_the_ranges_apart(
            n in 1usize..60,
            drones in 1usize..6,
            seed in 0u64..1000,
        ) {
            prop_assume!(drones <= n);
            let field = FieldBounds::new(40.0, 20.0);
            let map = FlowerMap::uniform(n, field, 0.2, seed).unwrap();
            let launch = Point3::new(0.0, 10.0, 0.0);
            let fleet = FleetSettings { drones, separation: 0.4, margin: 0.1, pad_spacing: 0.1 };
            let shares = match strips(&map, &field, launch, &fleet) {
                Ok(s) => s,
                // Strips of few flowers can be narrower than the rule allows: refused, said so.
                Err(e) => {
                    prop_assert!(e.to_string().contains("narrower than"), "{}", e);
                    return Ok(());
                }
            };
            prop_assert_eq!(shares.len(), drones);
            let mut ids: Vec<u32> = shares
                .iter()
                .flat_map(|s| s.flowers.iter().chain(&s.border).map(|f| f.id))
                .collect();
            ids.sort_unstable();
            prop_assert_eq!(ids, (0..n as u32).collect::<Vec<_>>());
            prop_assert_eq!(shares[0].strip.0, field.x_min);
            prop_assert_eq!(shares[drones - 1].strip.1, field.x_max);
            let gap = fleet.separation + 2.0 * fleet.margin - 1e-9;
            for w in shares.windows(2) {
                prop_assert_eq!(w[0].strip.1, w[1].strip.0);
                // Wave 1: the interiors apart.
                prop_assert!(w[1].interior.0 - w[0].interior.1 >= gap);
                // Wave 2: drone k's band apart from where drone k + 1 flies (its pad onwards).
                let band = w[0].band.unwrap();
                prop_assert!(w[1].pad.x - band.1 >= gap);
            }
            for s in &shares {
                prop_assert!(s.interior.0 <= s.pad.x && s.pad.x <= s.interior.1);
                prop_assert_eq!(s.pad.y, launch.y);
                for f in &s.flowers {
                    prop_assert!(s.interior.0 <= f.position.x && f.position.x <= s.interior.1);
                }
                for f in &s.border {
                    let (lo, hi) = s.band.unwrap();
                    prop_assert!(lo <= f.position.x && f.position.x <= hi);
                }
            }
        }
    }
}
