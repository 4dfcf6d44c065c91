//! [`Tick`]: everything the autopilot decided in one pilot period — the one value that crosses
//! the seam between the autopilot and whatever flies it (the in-process mission, the world node
//! over the bus, the Python bindings).

use aps_control::mpc::MpcAction;
use aps_core::model::{Control, State};
use nalgebra::{Point3, Vector4};

use crate::Event;

/// Everything the autopilot decided in one tick ([`crate::Autopilot::tick`]): the motor
/// commands and what is behind them, the events, and the plan when it changed.
///
/// A caller keeps one and hands it to every tick: its buffers are reserved when it is made
/// ([`Self::with_capacity`], [`crate::Autopilot::new_tick`]) and reused, so a tick allocates
/// nothing for its answer. A world that runs the autopilot in another process fills one from
/// the messages it received (`aps_runtime::autopilot_msg::read_motor_msg`, [`Self::push_event`],
/// [`Self::set_plan`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Tick {
    /// Motor thrust commands (N) until the next tick, saturated to [0, F_max].
    pub motors: Vector4<f64>,
    /// The controls [u1..u4] behind them.
    pub control: Control,
    /// The reference state being tracked.
    pub reference: State,
    /// When this tick re-solved the flight MPC: what it did and the wall time of the control
    /// step (s, by the clock passed to the tick).
    pub solve: Option<(MpcAction, f64)>,
    /// The motors are off and the mission is over.
    pub done: bool,
    events: Vec<Event>,
    replanned: bool,
    plan: Vec<Point3<f64>>,
    candidates: Vec<(u32, Point3<f64>)>,
}

/// A new plan ([`Tick::plan`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanUpdate<'a> {
    /// The points ahead, in the order they will be flown to (m).
    pub points: &'a [Point3<f64>],
    /// The candidates confirmed when it was made: id and estimated position (m).
    pub candidates: &'a [(u32, Point3<f64>)],
}

impl Default for Tick {
    fn default() -> Self {
        Self::with_capacity(0, 0)
    }
}

impl Tick {
    /// A tick with room for `events` events and a plan over `candidates` candidates before it
    /// grows; motors off.
    pub fn with_capacity(events: usize, candidates: usize) -> Self {
        Self {
            motors: Vector4::zeros(),
            control: Control::zeros(),
            reference: State::zeros(),
            solve: None,
            done: false,
            events: Vec::with_capacity(events),
            replanned: false,
            plan: Vec::with_capacity(candidates),
            candidates: Vec::with_capacity(candidates),
        }
    }

    /// What happened in the tick, in order.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// The new plan, if the tick replanned (`None` otherwise: the plan is unchanged).
    pub fn plan(&self) -> Option<PlanUpdate<'_>> {
        self.replanned.then_some(PlanUpdate {
            points: &self.plan,
            candidates: &self.candidates,
        })
    }

    /// Empties the events and forgets the plan update (the buffers keep their room); the motor
    /// fields are left for the tick to set.
    pub fn clear(&mut self) {
        self.events.clear();
        self.replanned = false;
    }

    /// Appends an event.
    pub fn push_event(&mut self, e: Event) {
        self.events.push(e);
    }

    /// Sets the new plan: its points ahead and the candidates confirmed when it was made.
    pub fn set_plan(
        &mut self,
        points: impl IntoIterator<Item = Point3<f64>>,
        candidates: impl IntoIterator<Item = (u32, Point3<f64>)>,
    ) {
        self.plan.clear();
        self.plan.extend(points);
        self.candidates.clear();
        self.candidates.extend(candidates);
        self.replanned = true;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_is_reported_only_by_the_tick_that_set_it() {
        let mut t = Tick::with_capacity(4, 4);
        assert!(t.plan().is_none());
        t.set_plan(
            [Point3::new(1.0, 2.0, 0.5)],
            [(7, Point3::new(1.0, 2.0, 0.2))],
        );
        t.push_event(Event::TakeOff);
        let p = t.plan().unwrap();
        assert_eq!((p.points.len(), p.candidates[0].0), (1, 7));
        assert_eq!(t.events(), &[Event::TakeOff]);
        t.clear();
        assert!(t.plan().is_none() && t.events().is_empty());
    }
}
