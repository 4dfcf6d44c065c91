//! A fleet's messages (`aps launch --drones K`): the fleet's orders to one drone's autopilot
//! ([`OrdersMsg`], world → autopilot) and what the autopilot broadcasts of itself after each
//! tick for the fleet's coordination ([`CrewMsg`], autopilot → world), with their conversions
//! from and to [`aps_sim::fleet::Order`] and the autopilot's own state.
//!
//! Each drone of a fleet has topics of its own, `drone<i>/<topic>` ([`drone_topic`]).

// The derive writes `unsafe impl ZeroCopySend`: sound for `#[repr(C)]` types of plain numbers
// and fixed arrays of them, which is all these are.
#![allow(unsafe_code)]

use iceoryx2::prelude::ZeroCopySend;
use nalgebra::Point3;

use aps_autopilot::{Autopilot, Event, MAX_ZONES, Tick, Zone};
use aps_core::flowers::Flower;
use aps_sim::fleet::Order;

use crate::msg::{CandidateItem, Header};

/// Topic of [`OrdersMsg`] (world → a fleet's autopilot).
pub const ORDERS: &str = "orders";
/// Topic of [`CrewMsg`] (a fleet's autopilot → world).
pub const CREW: &str = "crew";
/// Most orders in one [`OrdersMsg`].
pub const MAX_ORDERS: usize = 64;
/// Most flowers done in one tick that a [`CrewMsg`] tells of.
pub const MAX_DONE: usize = 16;

/// The topic `topic` of drone `drone` of a fleet (`None`: the single drone's, `topic` itself).
pub fn drone_topic(drone: Option<usize>, topic: &str) -> String {
    match drone {
        Some(i) => format!("drone{i}/{topic}"),
        None => topic.to_string(),
    }
}

/// The kinds of [`OrderItem`].
pub mod order_kind {
    /// Take off.
    pub const START: u32 = 0;
    /// Another drone pollinated a flower at `v[0..3]`.
    pub const PEER_VISITED: u32 = 1;
    /// Keep out of radius `v[3]` about `v[0..3]`.
    pub const KEEP_OUT: u32 = 2;
    /// Keep to zone `id` over x ∈ (`v[0]`, `v[1]`).
    pub const ADD_ZONE: u32 = 3;
    /// Zone `id` is this drone's.
    pub const GRANT_ZONE: u32 = 4;
    /// Zone `id` moved to x ∈ (`v[0]`, `v[1]`).
    pub const MOVE_ZONE: u32 = 5;
    /// The strip ends at x = `v[0]`.
    pub const SET_STRIP_END: u32 = 6;
    /// Land at `v[0..3]`.
    pub const SET_LANDING: u32 = 7;
    /// A flower of the next sortie: id `id` at `v[0..3]`.
    pub const KNOWN: u32 = 10;
    /// Fly the next sortie (with the flowers of the `KNOWN` items before it): range x ∈
    /// (`v[0]`, `v[1]`), from (`v[2]`, `v[3]`, `v[4]`), landing at (`v[5]`, `v[6]`, `v[7]`).
    pub const SORTIE: u32 = 11;
    /// The fleet is done with this drone: its node stops.
    pub const LEAVE: u32 = 12;
}

/// One order, flattened: `kind` ([`order_kind`]) says what `id` and `v` mean.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("aps::ipc::OrderItem/1")]
#[repr(C)]
pub struct OrderItem {
    /// Which order.
    pub kind: u32,
    /// A zone's or a flower's id, where the order has one.
    pub id: u32,
    /// Its numbers, by kind.
    pub v: [f64; 8],
}

impl OrderItem {
    fn new(kind: u32, id: u32, values: &[f64]) -> Self {
        let mut v = [0.0; 8];
        for (slot, x) in v.iter_mut().zip(values) {
            *slot = *x;
        }
        Self { kind, id, v }
    }

    fn point(&self, at: usize) -> Point3<f64> {
        let p = |k: usize| self.v.get(at + k).copied().unwrap_or(f64::NAN);
        Point3::new(p(0), p(1), p(2))
    }
}

/// What a fleet's autopilot node does with an [`OrderItem`].
#[derive(Debug, Clone, PartialEq)]
pub enum Orderly {
    /// An order to its autopilot.
    Order(Order),
    /// A flower of the next sortie.
    Known(Flower),
    /// Fly the next sortie: range, from, landing (its flowers: the `Known` before it).
    Sortie((f64, f64), Point3<f64>, Point3<f64>),
    /// Stop: the fleet is done with it.
    Leave,
}

/// The item of `order`.
pub fn order_item(order: &Order) -> OrderItem {
    use order_kind as k;
    match *order {
        Order::Start => OrderItem::new(k::START, 0, &[]),
        Order::PeerVisited(p) => OrderItem::new(k::PEER_VISITED, 0, &[p.x, p.y, p.z]),
        Order::KeepOut(p, r) => OrderItem::new(k::KEEP_OUT, 0, &[p.x, p.y, p.z, r]),
        Order::AddZone { id, from, to } => OrderItem::new(k::ADD_ZONE, id, &[from, to]),
        Order::GrantZone(id) => OrderItem::new(k::GRANT_ZONE, id, &[]),
        Order::MoveZone { id, from, to } => OrderItem::new(k::MOVE_ZONE, id, &[from, to]),
        Order::SetStripEnd(x) => OrderItem::new(k::SET_STRIP_END, 0, &[x]),
        Order::SetLanding(p) => OrderItem::new(k::SET_LANDING, 0, &[p.x, p.y, p.z]),
    }
}

/// The items of a sortie: its flowers, then the sortie itself.
pub fn sortie_items(sortie: &aps_sim::fleet::Sortie) -> impl Iterator<Item = OrderItem> + '_ {
    let known = sortie.known.iter().map(|f| {
        let p = f.position;
        OrderItem::new(order_kind::KNOWN, f.id, &[p.x, p.y, p.z])
    });
    let (a, b, h) = (sortie.range, sortie.from, sortie.home);
    known.chain(std::iter::once(OrderItem::new(
        order_kind::SORTIE,
        0,
        &[a.0, a.1, b.x, b.y, b.z, h.x, h.y, h.z],
    )))
}

/// The item to stop a fleet's autopilot node.
pub fn leave_item() -> OrderItem {
    OrderItem::new(order_kind::LEAVE, 0, &[])
}

/// What `item` orders (`None`: an unknown kind, from other code).
pub fn orderly(item: &OrderItem) -> Option<Orderly> {
    use order_kind as k;
    let v = item.v;
    Some(match item.kind {
        k::START => Orderly::Order(Order::Start),
        k::PEER_VISITED => Orderly::Order(Order::PeerVisited(item.point(0))),
        k::KEEP_OUT => Orderly::Order(Order::KeepOut(item.point(0), v[3])),
        k::ADD_ZONE => Orderly::Order(Order::AddZone {
            id: item.id,
            from: v[0],
            to: v[1],
        }),
        k::GRANT_ZONE => Orderly::Order(Order::GrantZone(item.id)),
        k::MOVE_ZONE => Orderly::Order(Order::MoveZone {
            id: item.id,
            from: v[0],
            to: v[1],
        }),
        k::SET_STRIP_END => Orderly::Order(Order::SetStripEnd(v[0])),
        k::SET_LANDING => Orderly::Order(Order::SetLanding(item.point(0))),
        k::KNOWN => Orderly::Known(Flower {
            id: item.id,
            position: item.point(0),
        }),
        k::SORTIE => Orderly::Sortie((v[0], v[1]), item.point(2), item.point(5)),
        k::LEAVE => Orderly::Leave,
        _ => return None,
    })
}

/// Orders to one drone, in the order they are to be carried out (world → autopilot; sent
/// before the estimate of the tick they come before).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("aps::ipc::OrdersMsg/1")]
#[repr(C)]
pub struct OrdersMsg {
    /// Header.
    pub header: Header,
    /// How many of `items` are set.
    pub count: u32,
    /// Reserved (0).
    pub reserved: u32,
    /// The orders.
    pub items: [OrderItem; MAX_ORDERS],
}

impl Default for OrdersMsg {
    fn default() -> Self {
        Self {
            header: Header::default(),
            count: 0,
            reserved: 0,
            items: [OrderItem::default(); MAX_ORDERS],
        }
    }
}

impl OrdersMsg {
    /// The orders set.
    pub fn items(&self) -> &[OrderItem] {
        &self.items[..(self.count as usize).min(MAX_ORDERS)]
    }
}

/// A boundary zone as broadcast.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("aps::ipc::ZoneItem/1")]
#[repr(C)]
pub struct ZoneItem {
    /// Its id.
    pub id: u32,
    /// 1: held; 2: wanted (or both).
    pub flags: u32,
    /// x from (m).
    pub from: f64,
    /// x to (m).
    pub to: f64,
}

/// What a fleet's autopilot tells of itself after a tick (autopilot → world, before its motor
/// command): what the fleet's coordination reads of it ([`aps_sim::fleet::Crew`]).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("aps::ipc::CrewMsg/1")]
#[repr(C)]
pub struct CrewMsg {
    /// Header (the tick's).
    pub header: Header,
    /// x up to which it has surveyed (m).
    pub frontier: f64,
    /// The farthest x it is at or committed to (m).
    pub committed_x: f64,
    /// Its part of the field: x from, x to (m).
    pub x_range: [f64; 2],
    /// Where it will land (m).
    pub landing: [f64; 3],
    /// Flowers its planner knows of.
    pub found: u32,
    /// How many of `zones` are set.
    pub zone_count: u32,
    /// How many of `done` are set.
    pub done_count: u32,
    /// Flowers done this tick that did not fit in `done`.
    pub done_dropped: u32,
    /// Its zones.
    pub zones: [ZoneItem; MAX_ZONES],
    /// The flowers it finished this tick (settled), as its map pins them.
    pub done: [CandidateItem; MAX_DONE],
}

impl CrewMsg {
    /// What `autopilot` tells after the tick `tick` (`header`: the tick's).
    pub fn new(header: Header, autopilot: &Autopilot, tick: &Tick) -> Self {
        let area = autopilot.area();
        let mut m = Self {
            header,
            frontier: autopilot.frontier(),
            committed_x: autopilot.committed_x(),
            x_range: [area.field.x_min, area.field.x_max],
            landing: [area.end.x, area.end.y, area.end.z],
            found: u32::try_from(autopilot.planner().counts().0).unwrap_or(u32::MAX),
            zone_count: 0,
            done_count: 0,
            done_dropped: 0,
            zones: [ZoneItem::default(); MAX_ZONES],
            done: [CandidateItem::default(); MAX_DONE],
        };
        for (slot, z) in m.zones.iter_mut().zip(autopilot.zones()) {
            *slot = ZoneItem {
                id: z.id,
                flags: u32::from(z.held) | (u32::from(z.wanted) << 1),
                from: z.from,
                to: z.to,
            };
            m.zone_count += 1;
        }
        for e in tick.events() {
            let Event::FlowerDone {
                candidate,
                settled: true,
            } = *e
            else {
                continue;
            };
            let Some(c) = autopilot.map().get(candidate) else {
                continue;
            };
            match m.done.get_mut(m.done_count as usize) {
                Some(slot) => {
                    let p = c.position;
                    *slot = CandidateItem {
                        id: candidate,
                        reserved: 0,
                        position: [p.x, p.y, p.z],
                    };
                    m.done_count += 1;
                }
                None => m.done_dropped += 1,
            }
        }
        m
    }

    /// The zones set.
    pub fn zones(&self) -> impl Iterator<Item = Zone> + '_ {
        self.zones[..(self.zone_count as usize).min(MAX_ZONES)]
            .iter()
            .map(|z| Zone {
                id: z.id,
                from: z.from,
                to: z.to,
                held: z.flags & 1 != 0,
                wanted: z.flags & 2 != 0,
            })
    }

    /// The flowers done, as (candidate id, where).
    pub fn done(&self) -> impl Iterator<Item = (u32, Point3<f64>)> + '_ {
        self.done[..(self.done_count as usize).min(MAX_DONE)]
            .iter()
            .map(|c| (c.id, Point3::from(c.position)))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn fleet_messages_have_a_stable_layout() {
        use std::mem::size_of;
        assert_eq!(size_of::<OrderItem>(), 8 + 64);
        assert_eq!(size_of::<OrdersMsg>(), 24 + 8 + 72 * MAX_ORDERS);
        assert_eq!(size_of::<ZoneItem>(), 24);
        assert_eq!(
            size_of::<CrewMsg>(),
            24 + 16 + 16 + 24 + 16 + 24 * MAX_ZONES + 32 * MAX_DONE
        );
    }

    #[test]
    fn every_order_survives_its_item() {
        let p = Point3::new(1.5, -2.0, 0.25);
        for o in [
            Order::Start,
            Order::PeerVisited(p),
            Order::KeepOut(p, 1.5),
            Order::AddZone {
                id: 3,
                from: 1.0,
                to: 2.0,
            },
            Order::GrantZone(7),
            Order::MoveZone {
                id: 2,
                from: -1.0,
                to: 4.0,
            },
            Order::SetStripEnd(12.5),
            Order::SetLanding(p),
        ] {
            assert_eq!(orderly(&order_item(&o)), Some(Orderly::Order(o)));
        }
        let sortie = aps_sim::fleet::Sortie {
            range: (2.0, 9.0),
            from: Point3::new(5.0, -1.0, 0.0),
            home: p,
            known: vec![Flower { id: 4, position: p }],
        };
        let items: Vec<_> = sortie_items(&sortie).collect();
        assert_eq!(
            items.iter().map(orderly).collect::<Vec<_>>(),
            vec![
                Some(Orderly::Known(sortie.known[0])),
                Some(Orderly::Sortie(sortie.range, sortie.from, sortie.home)),
            ]
        );
        assert_eq!(orderly(&leave_item()), Some(Orderly::Leave));
        assert_eq!(orderly(&OrderItem::new(99, 0, &[])), None);
    }
}
