//! The autopilot's side of the runtime messages ([`crate::msg`]): its events, commands and
//! tick outputs to and from their fixed-size forms. Plain conversions, no transport.

use crate::msg::{self as ipc, CommandMsg, EventItem, Header, MotorMsg};
use aps_control::mpc::MpcAction;
use nalgebra::Point3;

use aps_autopilot::{Command, Event, Tick};

/// Event kinds of [`EventItem::kind`].
pub mod kind {
    /// [`aps_autopilot::Event::TakeOff`].
    pub const TAKE_OFF: u32 = 1;
    /// [`aps_autopilot::Event::Detected`].
    pub const DETECTED: u32 = 2;
    /// [`aps_autopilot::Event::PlanChanged`].
    pub const PLAN_CHANGED: u32 = 3;
    /// [`aps_autopilot::Event::Progress`].
    pub const PROGRESS: u32 = 4;
    /// [`aps_autopilot::Event::Survey`].
    pub const SURVEY: u32 = 5;
    /// [`aps_autopilot::Event::HopStarted`].
    pub const HOP_STARTED: u32 = 6;
    /// [`aps_autopilot::Event::Arrived`].
    pub const ARRIVED: u32 = 7;
    /// [`aps_autopilot::Event::Pollinating`].
    pub const POLLINATING: u32 = 8;
    /// [`aps_autopilot::Event::FlowerDone`].
    pub const FLOWER_DONE: u32 = 9;
    /// [`aps_autopilot::Event::Paused`].
    pub const PAUSED: u32 = 10;
    /// [`aps_autopilot::Event::ReturningHome`].
    pub const RETURNING_HOME: u32 = 11;
    /// [`aps_autopilot::Event::Landing`].
    pub const LANDING: u32 = 12;
    /// [`aps_autopilot::Event::MissionDone`].
    pub const MISSION_DONE: u32 = 13;
    /// [`aps_autopilot::Event::Recovery`].
    pub const RECOVERY: u32 = 14;
    /// [`aps_autopilot::Event::Looking`].
    pub const LOOKING: u32 = 15;
    /// [`aps_autopilot::Event::NotThere`].
    pub const NOT_THERE: u32 = 16;
    /// [`aps_autopilot::Event::Waiting`] (the zone's id in `candidate`).
    pub const WAITING: u32 = 17;
    /// [`aps_autopilot::Event::BatteryLow`] (the state of charge in the fourth value).
    pub const BATTERY_LOW: u32 = 18;
    /// [`aps_autopilot::Event::Swapping`].
    pub const SWAPPING: u32 = 19;
    /// [`aps_autopilot::Event::Resumed`].
    pub const RESUMED: u32 = 20;
}

const NO_DETECTION: u64 = u64::MAX;

/// The fixed-size form of an event.
pub fn event_item(e: &Event) -> EventItem {
    let item = |kind: u32| EventItem {
        kind,
        detection: NO_DETECTION,
        ..EventItem::default()
    };
    let point = |p: &Point3<f64>, w: f64| [p.x, p.y, p.z, w];
    match *e {
        Event::TakeOff => item(kind::TAKE_OFF),
        Event::Detected {
            candidate,
            first_detection,
        } => EventItem {
            candidate,
            detection: first_detection.unwrap_or(NO_DETECTION),
            ..item(kind::DETECTED)
        },
        Event::PlanChanged { seconds } => EventItem {
            values: [seconds, 0.0, 0.0, 0.0],
            ..item(kind::PLAN_CHANGED)
        },
        Event::Progress {
            handled,
            known,
            frontier,
        } => EventItem {
            values: [handled as f64, known as f64, frontier, 0.0],
            ..item(kind::PROGRESS)
        },
        Event::Survey { x } => EventItem {
            values: [x, 0.0, 0.0, 0.0],
            ..item(kind::SURVEY)
        },
        Event::HopStarted { target, duration } => EventItem {
            values: point(&target, duration),
            ..item(kind::HOP_STARTED)
        },
        Event::Arrived { target, settled } => EventItem {
            flag: u32::from(settled),
            values: point(&target, 0.0),
            ..item(kind::ARRIVED)
        },
        Event::Looking { candidate } => EventItem {
            candidate,
            ..item(kind::LOOKING)
        },
        Event::NotThere { candidate } => EventItem {
            candidate,
            ..item(kind::NOT_THERE)
        },
        Event::Waiting { zone } => EventItem {
            candidate: zone,
            ..item(kind::WAITING)
        },
        Event::BatteryLow { soc } => EventItem {
            values: point(&Point3::origin(), soc),
            ..item(kind::BATTERY_LOW)
        },
        Event::Swapping => item(kind::SWAPPING),
        Event::Resumed => item(kind::RESUMED),
        Event::Pollinating { candidate } => EventItem {
            candidate,
            ..item(kind::POLLINATING)
        },
        Event::FlowerDone { candidate, settled } => EventItem {
            candidate,
            flag: u32::from(settled),
            ..item(kind::FLOWER_DONE)
        },
        Event::Recovery { target, reason } => EventItem {
            flag: reason.code(),
            values: point(&target, 0.0),
            ..item(kind::RECOVERY)
        },
        Event::Paused => item(kind::PAUSED),
        Event::ReturningHome => item(kind::RETURNING_HOME),
        Event::Landing => item(kind::LANDING),
        Event::MissionDone => item(kind::MISSION_DONE),
    }
}

/// The event of a fixed-size form (`None` for an unknown kind or a count that is not one).
pub fn event_from_item(i: &EventItem) -> Option<Event> {
    let [a, b, c, d] = i.values;
    let count =
        |v: f64| (v.is_finite() && v >= 0.0 && v <= usize::MAX as f64).then_some(v as usize);
    Some(match i.kind {
        kind::TAKE_OFF => Event::TakeOff,
        kind::DETECTED => Event::Detected {
            candidate: i.candidate,
            first_detection: (i.detection != NO_DETECTION).then_some(i.detection),
        },
        kind::PLAN_CHANGED => Event::PlanChanged { seconds: a },
        kind::PROGRESS => Event::Progress {
            handled: count(a)?,
            known: count(b)?,
            frontier: c,
        },
        kind::SURVEY => Event::Survey { x: a },
        kind::HOP_STARTED => Event::HopStarted {
            target: Point3::new(a, b, c),
            duration: d,
        },
        kind::ARRIVED => Event::Arrived {
            target: Point3::new(a, b, c),
            settled: i.flag != 0,
        },
        kind::LOOKING => Event::Looking {
            candidate: i.candidate,
        },
        kind::NOT_THERE => Event::NotThere {
            candidate: i.candidate,
        },
        kind::WAITING => Event::Waiting { zone: i.candidate },
        kind::BATTERY_LOW => Event::BatteryLow { soc: d },
        kind::SWAPPING => Event::Swapping,
        kind::RESUMED => Event::Resumed,
        kind::POLLINATING => Event::Pollinating {
            candidate: i.candidate,
        },
        kind::FLOWER_DONE => Event::FlowerDone {
            candidate: i.candidate,
            settled: i.flag != 0,
        },
        kind::RECOVERY => Event::Recovery {
            target: Point3::new(a, b, c),
            reason: aps_autopilot::RecoveryReason::from_code(i.flag)?,
        },
        kind::PAUSED => Event::Paused,
        kind::RETURNING_HOME => Event::ReturningHome,
        kind::LANDING => Event::Landing,
        kind::MISSION_DONE => Event::MissionDone,
        _ => return None,
    })
}

/// The code of a command ([`crate::msg::command`]).
pub fn command_code(c: Command) -> u32 {
    match c {
        Command::Start => ipc::command::START,
        Command::Pause => ipc::command::PAUSE,
        Command::ReturnHome => ipc::command::RETURN_HOME,
        Command::Land => ipc::command::LAND,
    }
}

/// The command of a message (`None` for an unknown code).
pub fn command_from_msg(m: &CommandMsg) -> Option<Command> {
    Some(match m.command {
        ipc::command::START => Command::Start,
        ipc::command::PAUSE => Command::Pause,
        ipc::command::RETURN_HOME => Command::ReturnHome,
        ipc::command::LAND => Command::Land,
        _ => return None,
    })
}

/// The code of what the flight-control step did ([`crate::msg::solve`]).
pub fn solve_code(a: Option<MpcAction>) -> u32 {
    use crate::msg::solve;
    match a {
        None => solve::NONE,
        Some(MpcAction::Solved) => solve::SOLVED,
        Some(MpcAction::SolveFailedKeptPlan) => solve::FAILED_KEPT_PLAN,
        Some(MpcAction::KeptPlan) => solve::KEPT_PLAN,
        Some(MpcAction::Hover) => solve::HOVER,
        Some(MpcAction::NonFiniteDiscarded) => solve::NON_FINITE_DISCARDED,
    }
}

/// What the flight-control step did, from its code (`None`: no re-solve, or an unknown code).
pub fn solve_action(code: u32) -> Option<MpcAction> {
    use crate::msg::solve;
    match code {
        solve::SOLVED => Some(MpcAction::Solved),
        solve::FAILED_KEPT_PLAN => Some(MpcAction::SolveFailedKeptPlan),
        solve::KEPT_PLAN => Some(MpcAction::KeptPlan),
        solve::HOVER => Some(MpcAction::Hover),
        solve::NON_FINITE_DISCARDED => Some(MpcAction::NonFiniteDiscarded),
        _ => None,
    }
}

/// The motor message of a tick (its motor part: motors, control, reference, solve, done).
pub fn motor_msg(header: Header, out: &Tick) -> MotorMsg {
    let mut reference = [0.0; 12];
    reference.copy_from_slice(out.reference.as_slice());
    MotorMsg {
        header,
        motors: [out.motors[0], out.motors[1], out.motors[2], out.motors[3]],
        control: [
            out.control[0],
            out.control[1],
            out.control[2],
            out.control[3],
        ],
        reference,
        solve_seconds: out.solve.map_or(0.0, |(_, s)| s),
        solve: solve_code(out.solve.map(|(a, _)| a)),
        done: u32::from(out.done),
    }
}

/// Sets the motor part of `out` (motors, control, reference, solve, done) from a motor
/// message; its events and plan are left as they are.
pub fn read_motor_msg(m: &MotorMsg, out: &mut Tick) {
    out.motors = m.motors();
    out.control = nalgebra::Vector4::from(m.control);
    out.reference = aps_core::model::State::from_column_slice(&m.reference);
    out.solve = solve_action(m.solve).map(|a| (a, m.solve_seconds));
    out.done = m.done != 0;
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn every_event_round_trips() {
        let p = Point3::new(1.5, -2.0, 0.5);
        let all = [
            Event::TakeOff,
            Event::Detected {
                candidate: 4,
                first_detection: Some(99),
            },
            Event::Detected {
                candidate: 5,
                first_detection: None,
            },
            Event::PlanChanged { seconds: 0.25 },
            Event::Progress {
                handled: 3,
                known: 9,
                frontier: f64::INFINITY,
            },
            Event::Survey { x: 4.75 },
            Event::HopStarted {
                target: p,
                duration: 2.2,
            },
            Event::Arrived {
                target: p,
                settled: true,
            },
            Event::Looking { candidate: 6 },
            Event::Pollinating { candidate: 7 },
            Event::FlowerDone {
                candidate: 7,
                settled: false,
            },
            Event::Recovery {
                target: Point3::new(1.0, 2.0, 3.0),
                reason: aps_autopilot::RecoveryReason::Saturated,
            },
            Event::Paused,
            Event::ReturningHome,
            Event::Landing,
            Event::MissionDone,
            Event::NotThere { candidate: 8 },
            Event::Waiting { zone: 2 },
            Event::BatteryLow { soc: 0.25 },
            Event::Swapping,
            Event::Resumed,
        ];
        for e in all {
            assert_eq!(event_from_item(&event_item(&e)), Some(e));
            // The JSON spelling (Python, logs) round-trips too.
            let json = serde_json::to_string(&e).unwrap();
            assert_eq!(serde_json::from_str::<Event>(&json).unwrap(), e, "{json}");
        }
        assert_eq!(
            serde_json::to_value(all[7]).unwrap(),
            serde_json::json!({"kind": "arrived", "target": [1.5, -2.0, 0.5], "settled": true})
        );
        assert_eq!(
            serde_json::to_value(all[4]).unwrap(),
            serde_json::json!({"kind": "progress", "handled": 3, "known": 9, "frontier": null})
        );
        let recovery: Event = serde_json::from_value(serde_json::json!(
            {"kind": "recovery", "target": [1, 2, 3], "reason": "saturated"}
        ))
        .unwrap();
        assert_eq!(recovery, all[11]);
        for bad in [
            serde_json::json!({"kind": "landed"}),
            serde_json::json!({"kind": "flower_done", "candidate": 1}),
            serde_json::json!({"kind": "looking", "candidate": -1}),
            serde_json::json!({"kind": "recovery", "target": [1, 2], "reason": "tilted"}),
        ] {
            assert!(
                serde_json::from_value::<Event>(bad.clone()).is_err(),
                "{bad}"
            );
        }
        let unknown = EventItem {
            kind: 999,
            ..EventItem::default()
        };
        assert_eq!(event_from_item(&unknown), None);
        let bad_count = EventItem {
            kind: kind::PROGRESS,
            values: [f64::NAN, 1.0, 0.0, 0.0],
            ..EventItem::default()
        };
        assert_eq!(event_from_item(&bad_count), None);
    }

    #[test]
    fn commands_solves_and_outputs_round_trip() {
        for c in [
            Command::Start,
            Command::Pause,
            Command::ReturnHome,
            Command::Land,
        ] {
            let m = CommandMsg {
                command: command_code(c),
                ..CommandMsg::default()
            };
            assert_eq!(command_from_msg(&m), Some(c));
        }
        for a in [
            None,
            Some(MpcAction::Solved),
            Some(MpcAction::SolveFailedKeptPlan),
            Some(MpcAction::KeptPlan),
            Some(MpcAction::Hover),
            Some(MpcAction::NonFiniteDiscarded),
        ] {
            assert_eq!(solve_action(solve_code(a)), a);
        }
        let mut out = Tick::with_capacity(0, 0);
        out.motors = nalgebra::Vector4::new(1.0, 2.0, 3.0, 4.0);
        out.control = nalgebra::Vector4::new(5.0, 0.1, -0.1, 0.0);
        out.reference = aps_core::model::State::from_fn(|i, _| i as f64);
        out.solve = Some((MpcAction::Solved, 0.003));
        let mut back = Tick::with_capacity(0, 0);
        read_motor_msg(&motor_msg(Header::default(), &out), &mut back);
        assert_eq!(back, out);
    }
}
