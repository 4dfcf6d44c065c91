//! What a fleet's coordination reads of a drone and orders it to do, whatever flies it: the
//! autopilot in this process ([`Pilot`]), or one in a process of its own over the bus
//! (`aps_runtime`'s fleet link, which mirrors what the autopilot broadcasts and passes the
//! orders on). The coordination ([`super::FleetMission`]) is written once, against
//! [`FleetPilot`] and [`Crew`].

use nalgebra::Point3;

use aps_autopilot::{Autopilot, Command, MissionArea, Zone};
use aps_control::qfcp::rest_state;
use aps_core::flowers::{FieldBounds, Flower};
use aps_core::vehicle::Vehicle;

use super::Pilot;
use super::takeover::LostPilot;
use crate::failsafe::FailsafeFlight;
use crate::settings::{MissionError, MissionSettings};
use crate::step::Answer;

/// An order of the fleet to one drone's autopilot (each is an [`Autopilot`] call of the same
/// name; over the bus, a message item).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Order {
    /// Take off ([`Command::Start`]).
    Start,
    /// Another drone pollinated a flower here ([`Autopilot::peer_visited`]).
    PeerVisited(Point3<f64>),
    /// Keep out of this radius about a place ([`Autopilot::keep_out`]).
    KeepOut(Point3<f64>, f64),
    /// Keep to a boundary zone ([`Autopilot::add_zone`]).
    AddZone {
        /// The zone's id.
        id: u32,
        /// x from (m).
        from: f64,
        /// x to (m).
        to: f64,
    },
    /// The zone is this drone's now ([`Autopilot::grant_zone`]).
    GrantZone(u32),
    /// The zone moved ([`Autopilot::move_zone`]).
    MoveZone {
        /// The zone's id.
        id: u32,
        /// x from (m).
        from: f64,
        /// x to (m).
        to: f64,
    },
    /// The strip ends here now ([`Autopilot::set_strip_end`]).
    SetStripEnd(f64),
    /// Land here instead ([`Autopilot::set_landing`]).
    SetLanding(Point3<f64>),
}

/// A flight a drone of the fleet takes off for once its last is over: the x-range of the
/// field's whole width it flies (its field, and with perception its claim), from where (on the
/// ground) to where it lands, and the flowers known (a known map).
#[derive(Debug, Clone, PartialEq)]
pub struct Sortie {
    /// x from, x to (m).
    pub range: (f64, f64),
    /// Where it takes off (m; on the ground).
    pub from: Point3<f64>,
    /// Where it lands (m).
    pub home: Point3<f64>,
    /// The flowers known up front (a known map; none with perception).
    pub known: Vec<Flower>,
}

/// What the fleet reads of a drone's live autopilot and orders it to do (see the module docs):
/// what the autopilot itself would tell, in process, or its last broadcast, over the bus.
pub trait Crew {
    /// The boundary zones it keeps to, with whether each is held and wanted.
    fn zones(&self) -> &[Zone];
    /// Its part of the field.
    fn field(&self) -> FieldBounds;
    /// Where it will land (m).
    fn landing(&self) -> Point3<f64>;
    /// x up to which it has surveyed (m).
    fn frontier(&self) -> f64;
    /// The farthest x it is at or committed to ([`Autopilot::committed_x`]).
    fn committed_x(&self) -> f64;
    /// The flowers its planner knows of (found, or given).
    fn found(&self) -> usize;
    /// Its plan as positions, in visiting order.
    fn plan(&self) -> &[Point3<f64>];
    /// Where its map pins candidate `id` (perception: what it broadcasts of a flower done).
    fn pinned(&self, id: u32) -> Option<Point3<f64>>;
    /// Carries out `order`.
    fn order(&mut self, order: Order) -> Result<(), MissionError>;
}

impl Crew for Autopilot {
    fn zones(&self) -> &[Zone] {
        Autopilot::zones(self)
    }
    fn field(&self) -> FieldBounds {
        self.area().field
    }
    fn landing(&self) -> Point3<f64> {
        self.area().end
    }
    fn frontier(&self) -> f64 {
        Autopilot::frontier(self)
    }
    fn committed_x(&self) -> f64 {
        Autopilot::committed_x(self)
    }
    fn found(&self) -> usize {
        self.planner().counts().0
    }
    fn plan(&self) -> &[Point3<f64>] {
        Autopilot::plan(self)
    }
    fn pinned(&self, id: u32) -> Option<Point3<f64>> {
        self.map().get(id).map(|c| c.position)
    }
    fn order(&mut self, order: Order) -> Result<(), MissionError> {
        match order {
            Order::Start => self.command(Command::Start)?,
            Order::PeerVisited(p) => self.peer_visited(p)?,
            Order::KeepOut(p, r) => self.keep_out(p, r)?,
            Order::AddZone { id, from, to } => self.add_zone(id, from, to)?,
            Order::GrantZone(id) => self.grant_zone(id)?,
            Order::MoveZone { id, from, to } => self.move_zone(id, from, to)?,
            Order::SetStripEnd(x) => self.set_strip_end(x)?,
            Order::SetLanding(p) => self.set_landing(p)?,
        }
        Ok(())
    }
}

/// What flies one of a fleet's vehicles, as the fleet's coordination sees it: a live autopilot
/// it reads and orders ([`Crew`]), or the world's failsafe once the autopilot is lost.
pub trait FleetPilot: Answer + std::fmt::Debug {
    /// Its live autopilot, unless it was lost.
    fn crew(&self) -> Option<&dyn Crew>;
    /// Its live autopilot, to order it, unless it was lost.
    fn crew_mut(&mut self) -> Option<&mut dyn Crew>;
    /// The failsafe's flight, once it has taken the vehicle over.
    fn failsafe(&self) -> Option<&FailsafeFlight>;
    /// Its autopilot is lost for good: `failsafe` flies the vehicle from its next tick (the
    /// fleet's injected loss, [`super::FleetSettings::lose`]).
    fn lose(&mut self, failsafe: LostPilot) -> Result<(), MissionError>;
    /// Flies `sortie` next, with a new autopilot for it (`vehicle`, `settings` and the whole
    /// `field` are the fleet's); it takes off once ordered to ([`Order::Start`]).
    fn fly(
        &mut self,
        vehicle: &Vehicle,
        settings: &MissionSettings,
        field: &FieldBounds,
        sortie: &Sortie,
    ) -> Result<(), MissionError>;
}

impl FleetPilot for Pilot {
    fn crew(&self) -> Option<&dyn Crew> {
        self.autopilot().map(|a| a as &dyn Crew)
    }
    fn crew_mut(&mut self) -> Option<&mut dyn Crew> {
        self.autopilot_mut().map(|a| a as &mut dyn Crew)
    }
    fn failsafe(&self) -> Option<&FailsafeFlight> {
        Pilot::failsafe(self)
    }
    fn lose(&mut self, failsafe: LostPilot) -> Result<(), MissionError> {
        *self = Pilot::Lost(Box::new(failsafe));
        Ok(())
    }
    fn fly(
        &mut self,
        vehicle: &Vehicle,
        settings: &MissionSettings,
        field: &FieldBounds,
        sortie: &Sortie,
    ) -> Result<(), MissionError> {
        *self = Pilot::Autopilot(Box::new(sortie_autopilot(
            vehicle, settings, field, sortie,
        )?));
        Ok(())
    }
}

/// The autopilot of a drone flying `sortie` over the whole `field`: its field is the sortie's
/// range of the field's whole width (the planner's end of the row is the range's end; the
/// survey covers it) and, with perception, so is its claim. The fleet's in-process pilots and
/// an autopilot node of a fleet build their autopilots with it, so that both fly the same.
pub fn sortie_autopilot(
    vehicle: &Vehicle,
    settings: &MissionSettings,
    field: &FieldBounds,
    sortie: &Sortie,
) -> Result<Autopilot, MissionError> {
    let own = FieldBounds {
        x_min: sortie.range.0,
        x_max: sortie.range.1,
        ..*field
    };
    let from = sortie.from;
    let area = MissionArea {
        field: own,
        start: from,
        end: sortie.home,
        claim: settings.autopilot.perception.is_on().then_some(own),
    };
    Ok(Autopilot::new(
        vehicle,
        settings.autopilot.clone(),
        settings.onboard_camera(),
        area,
        &sortie.known,
        &rest_state([from.x, from.y, from.z.max(0.05)]),
    )?)
}
