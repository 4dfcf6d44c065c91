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
//!
//! **Keeping them apart with perception (boundary zones).** Each boundary bₖ has a *zone*
//! (bₖ − 2d, bₖ + 2d) that one of its two drones holds at a time ([`aps_autopilot::Zone`]): a
//! drone starts no hop whose straight path (in x, from where it believes it is to the target)
//! enters a zone it does not hold; it asks for it and holds where it is until it is given
//! (`Event::Waiting`), and gives a zone back when it starts a hop outside it. The fleet passes
//! the tokens ([`FleetMission::zone_holder`]): a zone given back is free; a waiting drone gets
//! every zone it waits for at once when all are free, the first to ask first (a drone never
//! waits for a zone while its neighbour waits for one it holds: two drones share one zone at
//! most, so no two wait for each other). *Guarantee*: a drone's targets lie in its strip, so the
//! holder's paths stay at x ≤ bₖ (or ≥) while the other's stay 2d = `separation` + 2·`margin`
//! beyond bₖ, and two drones without the zone are 4d apart: centres stay `separation` apart
//! while each stays within `margin` of its paths (a candidate's estimate moving past bₖ after
//! its flight was planned eats into the margin, by at most half the reach tolerance). Strips
//! narrower than 4d are refused (their pads would lie in a zone).
//!
//! **Helping (perception).** A drone whose flight is over helps the nearest live drone on its
//! left while that one has much left (`rebalance.rs`): the helped drone's strip ends sooner,
//! at m ([`Autopilot::set_strip_end`]: the flowers it planned beyond m leave its plan, and it
//! will land inside its strip, [`Autopilot::set_landing`]), the zone between them moves to m
//! ([`Autopilot::move_zone`]), and the helper takes off to survey [m, the old end] again. m
//! evens out the work left (planned flowers, and unsurveyed metres at the fleet's density)
//! and lies 2d + 0.5 m beyond all the helped drone is at or flies to
//! ([`Autopilot::committed_x`]), so that neither is in the zone when it moves: the zones'
//! guarantee holds as before. Help goes leftwards only: a drone surveys along +x, so what a
//! drone has left lies at its far end, beside its right neighbour.
//!
//! **Losing a drone** ([`FleetSettings::lose`], `aps mission --drones K --lose DRONE@T`). At T
//! the drone's autopilot stops answering; the world's failsafe ([`crate::failsafe`], the one
//! the world node flies a lost autopilot process with) takes the vehicle over at its next
//! tick: it brakes to a stop, holds for 10 s and lands where it is, and the vehicle stays
//! there (parked). A drone whose autopilot is lost of itself (its node died or hung, over the
//! bus) or whose vehicle crashed is lost the same way (a crashed one lies below its last
//! estimate). The others know where from its last broadcast estimate (the failsafe's hold
//! point, [`crate::failsafe::Failsafe::hold_point`]) and what it had pollinated from its
//! broadcasts (flower ids with a known map, points with perception). *With perception* its
//! strip is flown again (`rebalance.rs`), cut between its two neighbours where the work left is
//! even, each flying its side as soon as its own work is done (an edge strip's one neighbour
//! flies all of it), surveying it anew: a flower pollinated before is
//! recognised ([`Autopilot::peer_visited`]). *With a known map*, once every other drone has
//! flown its own waves, the lost drone's part is taken over (`takeover.rs`): its nearest
//! live neighbours fly its remaining flowers from their pads, left and right of a band
//! [m − d, m + d] at once (m halving the remaining flowers), then the left one the band
//! alone; an edge strip's single neighbour flies the whole of it. Every live autopilot keeps
//! out of `separation` + `margin` around the wreck ([`Autopilot::keep_out`]): a flower there
//! is left, and a hop whose path would pass lower than that by it goes over it instead. The
//! rule's guarantee holds between the live drones in every wave (the ranges flown at once
//! are 2d apart, or a zone lies between them). The fleet's end is completed when every drone
//! not lost completed; the lost drone's own end (`failsafe`) is in its summary.

mod crew;
mod layout;
mod rebalance;
mod shares;
mod takeover;
mod zones;

use std::collections::{BTreeSet, VecDeque};

use nalgebra::Point3;

use aps_autopilot::Autopilot;
use aps_control::qfcp::rest_state;
use aps_core::clock::Clock;
use aps_core::flowers::{FieldBounds, Flower, FlowerMap};
use aps_core::vehicle::{Vehicle, VehicleSpec};

use crate::SimError;
use crate::event::{Event, MissionObserver};
use crate::settings::{MissionError, MissionSettings};
use crate::side::SimSide;
use crate::step::{Drone, Lockstep};
use crate::summary::{FleetSummary, MissionEnd};
use crate::world::World;

use crate::failsafe::Failsafe;
pub use crew::{Crew, FleetPilot, Order, Sortie, sortie_autopilot};
use layout::Layout;
pub use layout::first_autopilot;
pub use shares::{Share, equal_strips, strips};
pub use takeover::{LoseDrone, LostPilot, Pilot};
use takeover::{Task, takeover_waves};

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
    /// Lose this drone mid-mission (a fault, to fly the takeover of its part against).
    /// Default none.
    pub lose: Option<LoseDrone>,
}

impl Default for FleetSettings {
    fn default() -> Self {
        Self {
            drones: 2,
            pad_spacing: 2.0,
            separation: 1.0,
            margin: 0.5,
            lose: None,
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
        if let Some(l) = self.lose {
            if self.drones < 2 {
                return bad(
                    "lose",
                    "a lost drone's part is taken over by the others: fly 2 drones or more".into(),
                );
            }
            if l.drone >= self.drones {
                return bad(
                    "lose",
                    format!(
                        "there is no drone {} in a fleet of {} (drones are 0 to {})",
                        l.drone,
                        self.drones,
                        self.drones - 1
                    ),
                );
            }
            if !(l.at.is_finite() && l.at >= 0.0) {
                return bad("lose", format!("the time must be ≥ 0 s, got {}", l.at));
            }
        }
        Ok(())
    }

    /// Half the gap the rule keeps between two drones' ranges (m): `separation`/2 + `margin`.
    pub fn buffer(&self) -> f64 {
        0.5 * self.separation + self.margin
    }
}

/// A fleet's mission in progress (see the module docs): the drones in lock step
/// ([`Lockstep`]) and the waves still to fly. Its pilots are [`Pilot`]s in process
/// ([`Self::new`]), or any [`FleetPilot`] ([`Self::with_pilots`]: the autopilots of a fleet's
/// processes over the bus).
#[derive(Debug)]
pub struct FleetMission<P = Pilot> {
    lockstep: Lockstep<P>,
    vehicle: Vehicle,
    settings: MissionSettings,
    fleet: FleetSettings,
    field: FieldBounds,
    shares: Vec<Share>,
    /// Waves begun (1: the interiors; 2: the bands; then the takeovers of a lost drone).
    wave: u8,
    /// Waves still to fly after the one being flown.
    queue: VecDeque<Vec<Task>>,
    /// Each drone's flowers (known map): its share's, and any it took over.
    owned: Vec<Vec<Flower>>,
    /// Flowers pollinated (known map: candidate ids are flower ids).
    done: BTreeSet<u32>,
    /// Every point a drone said it pollinated (perception; given to a takeover's autopilots).
    visited: Vec<Point3<f64>>,
    /// The lost drone, once lost, and whether its part was taken over.
    lost: Option<(usize, bool)>,
    /// This step's broadcasts: the drone and where it pollinated a flower (scratch).
    broadcast: Vec<(usize, Point3<f64>)>,
    /// The boundary zones' tokens (perception).
    tokens: Option<zones::Tokens>,
    /// The live drones were told to keep out of the lost drone's vehicle.
    told_wreck: bool,
    /// Perception: flights a drone takes off for once its own is over (a lost drone's part).
    pending: Vec<Task>,
}

impl FleetMission {
    /// Builds and checks a fleet's mission over the true flowers of `map`, `fleet.drones`
    /// vehicles of `vehicle` (see the module docs), each flown by an autopilot in this process.
    pub fn new(
        vehicle: &impl VehicleSpec,
        map: &FlowerMap,
        settings: &MissionSettings,
        fleet: &FleetSettings,
    ) -> Result<Self, MissionError> {
        Self::with_pilots(vehicle, map, settings, fleet, |_, a| {
            Ok(Pilot::Autopilot(Box::new(a)))
        })
    }
}

impl<P: FleetPilot> FleetMission<P>
where
    P::Error: From<MissionError>,
{
    /// [`FleetMission::new`] with pilots of one's own: `pilot(i, autopilot)` makes drone `i`'s
    /// pilot from the autopilot of its first flight ([`first_autopilot`]; e.g. the link to an
    /// autopilot node that built the same, keeping what it needs to know of it).
    pub fn with_pilots(
        vehicle: &impl VehicleSpec,
        map: &FlowerMap,
        settings: &MissionSettings,
        fleet: &FleetSettings,
        mut pilot: impl FnMut(usize, Autopilot) -> Result<P, MissionError>,
    ) -> Result<Self, MissionError> {
        let vehicle = vehicle.checked().map_err(SimError::from)?.into_owned();
        let period = settings.autopilot.pilot.tracker.period();
        let layout = Layout::new(map, settings, fleet)?;
        let starts: Vec<_> = layout
            .shares
            .iter()
            .map(|s| rest_state([s.pad.x, s.pad.y, s.pad.z.max(0.05)]))
            .collect();
        let (sim, _) = SimSide::fleet(&vehicle, map, settings, period, &starts, fleet.separation)?;
        let mut drones = Vec::with_capacity(fleet.drones);
        for i in 0..layout.shares.len() {
            let a = layout.first_autopilot(&vehicle, settings, fleet, i)?;
            let tick = a.new_tick();
            drones.push(Drone::new(pilot(i, a)?, tick));
        }
        let Layout {
            field,
            shares,
            perception,
            ..
        } = layout;
        let owned = shares
            .iter()
            .map(|s| s.flowers.iter().chain(&s.border).copied().collect())
            .collect();
        let mut queue = VecDeque::new();
        if !perception {
            // Wave 2: each drone's band, from its pad and back.
            queue.push_back(
                shares
                    .iter()
                    .enumerate()
                    .filter_map(|(i, s)| {
                        let band = s.band?;
                        (!s.border.is_empty()).then(|| Task {
                            drone: i,
                            range: band,
                            known: s.border.clone(),
                            zones: Vec::new(),
                            takeover_of: None,
                        })
                    })
                    .collect(),
            );
        }
        Ok(Self {
            lockstep: Lockstep::from_parts(sim, drones)?,
            vehicle,
            settings: settings.clone(),
            fleet: *fleet,
            field,
            shares,
            wave: 1,
            queue,
            owned,
            done: BTreeSet::new(),
            visited: Vec::new(),
            lost: None,
            broadcast: Vec::with_capacity(fleet.drones),
            tokens: perception.then(|| zones::Tokens::new(fleet.drones)),
            told_wreck: false,
            pending: Vec::new(),
        })
    }

    /// Tells the observer what the scene is and commands every drone's take-off.
    pub fn start(&mut self, observer: &mut dyn MissionObserver) -> Result<(), MissionError> {
        self.lockstep.sim.start(observer);
        for d in &mut self.lockstep.drones {
            if let Some(a) = d.answerer_mut().crew_mut() {
                a.order(Order::Start)?;
            }
        }
        Ok(())
    }

    /// One pilot period of every drone ([`crate::step::step`]). When every drone's flight has
    /// ended, the next wave takes off (the bands, then a lost drone's takeover). Returns how
    /// the mission ended, once it has (`stop`: a stop request): completed when every drone
    /// not lost completed its part.
    pub fn step(
        &mut self,
        clock: &dyn Clock,
        stop: bool,
        observer: &mut dyn MissionObserver,
    ) -> Result<Option<MissionEnd>, P::Error> {
        self.lose_if_due()?;
        let end = self.lockstep.step(clock, stop, observer)?;
        self.notice_loss();
        self.share_visits()?;
        self.tell_wreck()?;
        self.share_lost_part()?;
        if let Some(t) = &mut self.tokens {
            let sim = &self.lockstep.sim;
            t.pass(&mut self.lockstep.drones, &|i| sim.is_over(i))?;
        }
        if !stop && (self.launch_pending(observer)? || self.help_neighbours(observer)?) {
            return Ok(None);
        }
        let Some(end) = end else {
            return Ok(None);
        };
        if stop || !self.live_ends_completed() {
            return Ok(Some(self.fleet_end(end)));
        }
        while let Some(wave) = self.next_wave()? {
            if self.launch(wave, observer)? {
                return Ok(None);
            }
        }
        Ok(Some(self.fleet_end(end)))
    }

    /// The lost drone's autopilot stops answering once its time has come (the world's failsafe
    /// takes its vehicle over at its next tick); one whose part is over is lost on its pad.
    fn lose_if_due(&mut self) -> Result<(), MissionError> {
        let Some(lose) = self.fleet.lose else {
            return Ok(());
        };
        if self.lost.is_some() || self.lockstep.world().time() < lose.at - 1e-9 {
            return Ok(());
        }
        let i = lose.drone;
        let sim = &self.lockstep.sim;
        let failsafe = LostPilot::new(sim.vehicle(), Failsafe::default(), sim.ground(), lose.at);
        // A perception drone that had flown its strip leaves nothing to take over (with a
        // known map its band may be left: the takeover flies what is not done).
        let done = self.settings.autopilot.perception.is_on()
            && sim.ended(i) == Some(&MissionEnd::Completed);
        self.lockstep.drones[i].answerer_mut().lose(failsafe)?;
        self.lost = Some((i, done));
        Ok(())
    }

    /// A drone whose autopilot was lost of itself (its process died or hung: the world's
    /// failsafe flies its vehicle) or whose vehicle crashed is the lost drone, as one lost on
    /// purpose is; the fleet takes over the part of one such drone (a second one lost is
    /// landed by the failsafe, or lies where it crashed, and its part is left).
    fn notice_loss(&mut self) {
        if self.lost.is_some() {
            return;
        }
        if let Some(i) = (0..self.lockstep.drones.len())
            .find(|&i| self.lockstep.drones[i].answerer().crew().is_none() || self.crashed(i))
        {
            self.lost = Some((i, false));
        }
    }

    /// Whether drone `i`'s vehicle crashed.
    fn crashed(&self, i: usize) -> bool {
        matches!(self.lockstep.sim().ended(i), Some(MissionEnd::Crashed(_)))
    }

    /// Once the lost drone's failsafe has it: every live drone keeps `separation` + `margin`
    /// clear of where its vehicle will be ([`Autopilot::keep_out`]; they know from its last
    /// broadcast estimate).
    fn tell_wreck(&mut self) -> Result<(), MissionError> {
        let Some((j, _)) = self.lost else {
            return Ok(());
        };
        let down = self.lockstep.drones[j].answerer().failsafe().is_some() || self.crashed(j);
        if self.told_wreck || !down {
            return Ok(());
        }
        self.told_wreck = true;
        let Some(wreck) = self.wreck() else {
            return Ok(());
        };
        let clear = self.fleet.separation + self.fleet.margin;
        for d in &mut self.lockstep.drones {
            if let Some(a) = d.answerer_mut().crew_mut() {
                a.order(Order::KeepOut(wreck, clear))?;
            }
        }
        Ok(())
    }

    /// Who holds the zone about boundary `k` (between drones k and k + 1; perception), if
    /// anyone.
    pub fn zone_holder(&self, k: usize) -> Option<usize> {
        self.tokens.as_ref().and_then(|t| t.holder(k))
    }

    /// Whether every drone not lost ended its flight completed.
    fn live_ends_completed(&self) -> bool {
        let sim = self.lockstep.sim();
        (0..self.shares.len())
            .filter(|i| !self.is_lost(*i))
            .all(|i| sim.ended(i) == Some(&MissionEnd::Completed))
    }

    fn is_lost(&self, i: usize) -> bool {
        self.lost.is_some_and(|(j, _)| j == i)
    }

    /// Where the lost drone's vehicle is, as the others know it: below the failsafe's hold
    /// point, which they compute from its last broadcast estimate
    /// ([`Failsafe::hold_point`]), once the failsafe has it; on the ground below its last
    /// estimate if it crashed; on its pad if it was lost on the ground.
    fn wreck(&self) -> Option<Point3<f64>> {
        let (j, _) = self.lost?;
        let pad = self.shares[j].pad;
        if let Some(f) = self.lockstep.drones[j].answerer().failsafe() {
            return Some(f.hold_point());
        }
        let fell = self.crashed(j).then(|| self.lockstep.sim().last_sensed(j));
        Some(match fell.flatten() {
            Some(p) => Point3::new(p.x, p.y, pad.z),
            None => pad,
        })
    }

    /// The fleet's end: completed when every drone not lost completed (a lost drone's own end
    /// is in its summary), else the first other end.
    fn fleet_end(&self, end: MissionEnd) -> MissionEnd {
        let sim = self.lockstep.sim();
        let other = (0..self.shares.len())
            .filter(|i| !self.is_lost(*i))
            .filter_map(|i| sim.ended(i))
            .find(|e| **e != MissionEnd::Completed);
        match (other, self.lost) {
            (Some(e), _) => e.clone(),
            (None, Some(_)) => MissionEnd::Completed,
            (None, None) => end,
        }
    }

    /// The next wave to fly: the queue's, else (known map) the takeover of the lost drone's
    /// remaining flowers; with perception its strip is a pending flight (`rebalance.rs`).
    fn next_wave(&mut self) -> Result<Option<Vec<Task>>, MissionError> {
        if let Some(w) = self.queue.pop_front() {
            return Ok(Some(w));
        }
        let Some((j, false)) = self.lost else {
            return Ok(None);
        };
        if self.settings.autopilot.perception.is_on() {
            return Ok(None);
        }
        self.lost = Some((j, true));
        let share = &self.shares[j];
        let region = (
            share.interior.0,
            share.band.map_or(share.interior.1, |b| b.1),
        );
        let remaining: Vec<Flower> = self.owned[j]
            .iter()
            .filter(|f| !self.done.contains(&f.id))
            .copied()
            .collect();
        let left = (0..j).rev().find(|i| !self.is_lost(*i));
        let right = (j + 1..self.shares.len()).find(|i| !self.is_lost(*i));
        let mut waves = takeover_waves(region, &remaining, (left, right), self.fleet.buffer());
        for t in waves.iter_mut().flatten() {
            t.takeover_of = Some(j);
        }
        self.queue.extend(waves);
        Ok(self.queue.pop_front())
    }

    /// Launches `wave`'s drones that are not lost, each with a new autopilot on its pad;
    /// returns whether any took off. A lost drone's task is left for its takeover.
    fn launch(
        &mut self,
        wave: Vec<Task>,
        observer: &mut dyn MissionObserver,
    ) -> Result<bool, MissionError> {
        let mut any = false;
        for task in wave {
            let i = task.drone;
            if self.is_lost(i) {
                continue;
            }
            let known: Vec<Flower> = task
                .known
                .iter()
                .filter(|f| !self.done.contains(&f.id))
                .copied()
                .collect();
            if !self.settings.autopilot.perception.is_on() && known.is_empty() {
                continue;
            }
            // It takes off from where it landed (its estimate: landings end near the pad, not
            // on it) and lands back on its pad; with perception back where it took off from,
            // which may be short of its pad: a helped drone lands inside what is left of its
            // strip, and its way to the pad could cross the range of the drone that helped it.
            let pad = self.shares[i].pad;
            let from = self
                .lockstep
                .sim()
                .last_sensed(i)
                .map_or(pad, |p| Point3::new(p.x, p.y, pad.z));
            let home = if self.settings.autopilot.perception.is_on() {
                from
            } else {
                pad
            };
            let sortie = Sortie {
                range: task.range,
                from,
                home,
                known,
            };
            let wreck = self.wreck();
            let clear = self.fleet.separation + self.fleet.margin;
            let pilot = self.lockstep.drones[i].answerer_mut();
            pilot.fly(&self.vehicle, &self.settings, &self.field, &sortie)?;
            let a = pilot.crew_mut().ok_or_else(|| MissionError::Setting {
                setting: "drones",
                message: format!("drone {i} has no autopilot to fly its next flight with"),
            })?;
            if let Some(wreck) = wreck {
                a.order(Order::KeepOut(wreck, clear))?;
            }
            for &(id, from, to) in &task.zones {
                a.order(Order::AddZone { id, from, to })?;
            }
            for p in &self.visited {
                a.order(Order::PeerVisited(*p))?;
            }
            a.order(Order::Start)?;
            observer.drone(i);
            observer.event(
                self.lockstep.world().time(),
                &Event::Wave {
                    wave: self.wave.saturating_add(1),
                    from: task.range.0,
                    to: task.range.1,
                    takeover_of: task.takeover_of,
                },
            );
            self.lockstep.sim.relaunch(i)?;
            any = true;
        }
        if any {
            self.wave = self.wave.saturating_add(1);
        }
        Ok(any)
    }

    /// The broadcast of the flowers pollinated in this step: each drone that finished a
    /// flower's dwell tells the others (known map: its id; perception: where, its candidate as
    /// pinned, [`aps_autopilot::DetectionMap::pin`]) and they take it
    /// ([`Autopilot::peer_visited`]): a flower seen from both sides of a boundary is pollinated
    /// once, and a lost drone's takeover knows what it did.
    fn share_visits(&mut self) -> Result<(), MissionError> {
        let perception = self.settings.autopilot.perception.is_on();
        self.broadcast.clear();
        for (i, d) in self.lockstep.drones().iter().enumerate() {
            let Some(a) = d.answerer().crew() else {
                continue;
            };
            for e in d.last_tick().events() {
                if let aps_autopilot::Event::FlowerDone {
                    candidate,
                    settled: true,
                } = *e
                {
                    if !perception {
                        self.done.insert(candidate);
                    } else if let Some(at) = a.pinned(candidate) {
                        self.broadcast.push((i, at));
                    }
                }
            }
        }
        for &(from, at) in &self.broadcast {
            self.visited.push(at);
            for (j, d) in self.lockstep.drones.iter_mut().enumerate() {
                if let (true, Some(a)) = (j != from, d.answerer_mut().crew_mut()) {
                    a.order(Order::PeerVisited(at))?;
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

    /// Waves begun: 1 while the interiors are flown, 2 for the bands, more for a lost drone's
    /// takeover.
    pub fn wave(&self) -> u8 {
        self.wave
    }

    /// The lost drone, once lost, and where the others take its vehicle to be (m).
    pub fn lost(&self) -> Option<(usize, Point3<f64>)> {
        Some((self.lost?.0, self.wreck()?))
    }

    /// The drones.
    pub fn drones(&self) -> &[Drone<P>] {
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

impl<P: FleetPilot> FleetMission<P>
where
    P::Error: From<MissionError>,
{
    /// Flies the mission to its end (start, steps, finish; see [`fly_fleet`]): `t_wall`
    /// (`clock`'s) is when its wall time began; `stop` ends it at the next control step.
    pub fn fly(
        mut self,
        clock: &dyn Clock,
        t_wall: std::time::Duration,
        stop: Option<&std::sync::atomic::AtomicBool>,
        observer: &mut dyn MissionObserver,
    ) -> Result<FleetSummary, P::Error> {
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
