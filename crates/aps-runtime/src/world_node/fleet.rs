//! A fleet's drones over the bus (`aps launch --drones K`): each drone's autopilot is a node of
//! its own (`aps node autopilot --drones K --drone I`) on topics of its own, and the world
//! flies the fleet's mission ([`aps_sim::fleet::FleetMission`], the coordination written once)
//! with a [`FleetLink`] per drone as its pilot.
//!
//! The coordination reads what each autopilot broadcasts of itself after its tick
//! ([`CrewMsg`]: its zones, its part of the field, its frontier, the flowers it finished; its
//! plan comes with its plan messages) and passes its orders on ([`OrdersMsg`], sent ahead of the
//! estimate of the drone's next tick, and carried out by its node before that tick). So the
//! autopilots see their orders at the same ticks as in process, and a fleet flown over the bus
//! ends as `aps mission --drones K` does. An order also updates the link's mirror at once
//! where the coordination reads its effect in the same step (a zone granted, added or moved,
//! a strip's end, a landing point), as the autopilot itself would.
//!
//! A drone whose node dies or hangs is lost for good: the world's failsafe lands it (in lock
//! step: it is not handed back to a restarted node, whose fleet state would be gone) and the
//! others take over its part, as with `--lose`, which stops its node (an order to leave) and
//! hands its vehicle to the failsafe at the time given.

use nalgebra::Point3;

use aps_autopilot::{Autopilot, Tick, Zone};
use aps_core::camera::CameraFrame;
use aps_core::clock::Clock;
use aps_core::flowers::FieldBounds;
use aps_core::vehicle::Vehicle;
use aps_sim::failsafe::FailsafeFlight;
use aps_sim::fleet::{Crew, FleetPilot, LostPilot, Order, Sortie, sortie_autopilot};
use aps_sim::mission::{MissionError, MissionSettings, Sensed};
use aps_sim::step::{Answer, Answered};

use super::{BusLink, RuntimeError, WorldNode};
use crate::bus::{Bus, BusConfig};
use crate::fleet_msg::{
    CrewMsg, MAX_ORDERS, OrderItem, OrdersMsg, leave_item, order_item, sortie_items,
};
use crate::msg::Header;

/// Most [`OrdersMsg`] sent to one drone ahead of one tick (the rest wait for its next tick;
/// its subscriber holds 64).
const MAX_BATCHES: usize = 32;

/// The world nodes of a fleet of `drones` in mission `mission` (one per drone, `world-<i>`, on
/// the drone's topics), each with `failsafe` for a lost autopilot and spinning up to `spin`;
/// with `image_bytes`, each publishes its drone's camera images (`perception = "images"`) of
/// that size ([`aps_sim::world::World::image_bytes`]).
pub fn fleet_nodes(
    mission: u64,
    config: &BusConfig,
    failsafe: super::Failsafe,
    drones: usize,
    spin: std::time::Duration,
    image_bytes: Option<usize>,
) -> Result<Vec<WorldNode>, RuntimeError> {
    (0..drones)
        .map(|i| {
            let bus = Bus::new(mission, &format!("world-{i}"), config)?;
            let mut node = WorldNode::for_drone(bus, failsafe, Some(i))?;
            node.set_spin(spin);
            if let Some(bytes) = image_bytes {
                node.open_images(bytes)?;
            }
            Ok(node)
        })
        .collect()
}

/// What the fleet's coordination knows of a drone's autopilot over the bus: its last broadcast
/// ([`CrewMsg`]) and plan, with the orders it was given since applied where they show (see the
/// module docs), and the orders waiting to be sent.
#[derive(Debug)]
struct Mirror {
    zones: Vec<Zone>,
    field: FieldBounds,
    landing: Point3<f64>,
    frontier: f64,
    committed_x: f64,
    found: usize,
    plan: Vec<Point3<f64>>,
    done: Vec<(u32, Point3<f64>)>,
    queue: Vec<OrderItem>,
    /// Before the first answer: the take-off command is the hand-shake's.
    handshake: bool,
}

impl Mirror {
    fn of(a: &Autopilot) -> Self {
        let mut m = Self {
            zones: Vec::new(),
            field: a.area().field,
            landing: a.area().end,
            frontier: 0.0,
            committed_x: 0.0,
            found: 0,
            plan: Vec::new(),
            done: Vec::new(),
            queue: Vec::new(),
            handshake: true,
        };
        m.reset(a);
        m
    }

    /// What a new autopilot `a` tells of itself before its first tick: what its node would
    /// broadcast ([`CrewMsg::new`]), and its plan.
    fn reset(&mut self, a: &Autopilot) {
        self.update(&CrewMsg::new(Header::default(), a, &Tick::default()));
        self.plan.clear();
        self.plan.extend_from_slice(a.plan());
    }

    fn update(&mut self, m: &CrewMsg) {
        self.zones.clear();
        self.zones.extend(m.zones());
        self.field.x_min = m.x_range[0];
        self.field.x_max = m.x_range[1];
        self.landing = Point3::from(m.landing);
        self.frontier = m.frontier;
        self.committed_x = m.committed_x;
        self.found = m.found as usize;
        self.done.clear();
        self.done.extend(m.done());
    }
}

impl Crew for Mirror {
    fn zones(&self) -> &[Zone] {
        &self.zones
    }
    fn field(&self) -> FieldBounds {
        self.field
    }
    fn landing(&self) -> Point3<f64> {
        self.landing
    }
    fn frontier(&self) -> f64 {
        self.frontier
    }
    fn committed_x(&self) -> f64 {
        self.committed_x
    }
    fn found(&self) -> usize {
        self.found
    }
    fn plan(&self) -> &[Point3<f64>] {
        &self.plan
    }
    fn pinned(&self, id: u32) -> Option<Point3<f64>> {
        self.done.iter().find(|(c, _)| *c == id).map(|(_, p)| *p)
    }
    fn order(&mut self, order: Order) -> Result<(), MissionError> {
        match order {
            // The first take-off is commanded by the hand-shake.
            Order::Start if self.handshake => return Ok(()),
            Order::GrantZone(id) => {
                if let Some(z) = self.zones.iter_mut().find(|z| z.id == id) {
                    z.held = true;
                    z.wanted = false;
                }
            }
            Order::AddZone { id, from, to } => self.zones.push(Zone {
                id,
                from,
                to,
                held: false,
                wanted: false,
            }),
            Order::MoveZone { id, from, to } => {
                if let Some(z) = self.zones.iter_mut().find(|z| z.id == id) {
                    z.from = from;
                    z.to = to;
                }
            }
            Order::SetStripEnd(x) => {
                self.field.x_max = x;
                self.frontier = self.frontier.min(x);
            }
            Order::SetLanding(p) => self.landing = p,
            Order::Start | Order::PeerVisited(_) | Order::KeepOut(..) => {}
        }
        self.queue.push(order_item(&order));
        Ok(())
    }
}

/// One drone of a fleet flown over the bus: the link to its autopilot node (with the world's
/// failsafe while it is lost) as the fleet's pilot of that drone (see the module docs).
#[derive(Debug)]
pub struct FleetLink {
    link: BusLink<Box<WorldNode>>,
    mirror: Mirror,
    /// Lost on purpose (`--lose`): the failsafe in its place.
    lost: Option<LostPilot>,
}

impl std::fmt::Debug for BusLink<Box<WorldNode>> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BusLink")
            .field("drone", &self.node().drone)
            .finish()
    }
}

impl FleetLink {
    /// The link through `node` (of [`fleet_nodes`]) to the autopilot node that flies `first`
    /// (the autopilot of the drone's first flight, [`aps_sim::fleet::first_autopilot`]: the
    /// node builds the same) in a vehicle of `(period, vehicle, ground)` (see
    /// [`WorldNode::run`]); `deadline` and `connect` as there.
    pub fn new(
        node: WorldNode,
        first: &Autopilot,
        vehicle: (f64, Vehicle, f64),
        deadline: std::time::Duration,
        connect: std::time::Duration,
    ) -> Self {
        let mut link = BusLink::new(Box::new(node), vehicle, deadline, connect);
        link.never_hand_back();
        Self {
            link,
            mirror: Mirror::of(first),
            lost: None,
        }
    }

    /// Sends the orders waiting, ahead of the next estimate.
    fn flush(&mut self) -> Result<(), RuntimeError> {
        let node = self.link.node();
        let Some((_, orders)) = &node.fleet else {
            return Ok(());
        };
        let header = Header {
            mission: node.mission,
            seq: 0,
            time: 0.0,
        };
        for _ in 0..MAX_BATCHES {
            if self.mirror.queue.is_empty() {
                break;
            }
            let n = self.mirror.queue.len().min(MAX_ORDERS);
            let mut msg = OrdersMsg {
                header,
                ..OrdersMsg::default()
            };
            for (slot, item) in msg.items.iter_mut().zip(self.mirror.queue.drain(..n)) {
                *slot = item;
            }
            msg.count = n as u32;
            orders.send(msg)?;
        }
        Ok(())
    }

    /// Tells the drone's node to stop (best effort: it may be gone).
    fn leave(&mut self) {
        self.mirror.queue.clear();
        self.mirror.queue.push(leave_item());
        if let Err(e) = self.flush() {
            crate::say(&format!(
                "warning: drone {:?}'s autopilot node was not told to stop: {e}",
                self.link.node().drone
            ));
        }
    }
}

impl Drop for FleetLink {
    /// The fleet is done with the drone: its node stops (one lost on purpose was told so).
    fn drop(&mut self) {
        if self.lost.is_none() {
            self.leave();
        }
    }
}

impl Answer for FleetLink {
    type Error = RuntimeError;

    fn answer(
        &mut self,
        sensed: &Sensed,
        frame: Option<&CameraFrame<'_>>,
        clock: &dyn Clock,
        tick: &mut Tick,
    ) -> Result<Answered, RuntimeError> {
        if let Some(l) = &mut self.lost {
            return Ok(l.answer(sensed, frame, clock, tick)?);
        }
        self.flush()?;
        let answered = self.link.answer(sensed, frame, clock, tick)?;
        self.mirror.handshake = false;
        self.mirror.done.clear();
        if self.link.failsafe().is_none() {
            let mut latest = None;
            if let Some((crew, _)) = &self.link.node().fleet {
                while let Some(m) = crew.try_recv()? {
                    latest = Some(m);
                }
            }
            if let Some(m) = latest {
                self.mirror.update(&m);
            }
            if let Some(p) = tick.plan() {
                self.mirror.plan.clear();
                self.mirror.plan.extend_from_slice(p.points);
            }
        }
        Ok(answered)
    }
}

impl FleetLink {
    /// Its autopilot answers: neither lost on purpose nor taken over by the failsafe.
    fn live(&self) -> bool {
        self.lost.is_none() && self.link.failsafe().is_none()
    }
}

impl FleetPilot for FleetLink {
    fn crew(&self) -> Option<&dyn Crew> {
        self.live().then_some(&self.mirror as &dyn Crew)
    }
    fn crew_mut(&mut self) -> Option<&mut dyn Crew> {
        self.live().then_some(&mut self.mirror as &mut dyn Crew)
    }
    fn failsafe(&self) -> Option<&FailsafeFlight> {
        match &self.lost {
            Some(l) => l.flight(),
            None => self.link.failsafe(),
        }
    }
    fn lose(&mut self, failsafe: LostPilot) -> Result<(), MissionError> {
        self.leave();
        self.lost = Some(failsafe);
        Ok(())
    }
    fn fly(
        &mut self,
        vehicle: &Vehicle,
        settings: &MissionSettings,
        field: &FieldBounds,
        sortie: &Sortie,
    ) -> Result<(), MissionError> {
        // What the node's new autopilot will tell before its first tick: the same one, built
        // here too.
        let a = sortie_autopilot(vehicle, settings, field, sortie)?;
        self.mirror.reset(&a);
        self.mirror.queue.extend(sortie_items(sortie));
        Ok(())
    }
}
