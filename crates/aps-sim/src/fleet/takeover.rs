//! A lost drone and the takeover of its part of the field (see the [module docs](super)).

use std::time::Duration;

use aps_autopilot::{Autopilot, Tick};
use aps_core::camera::CameraFrame;
use aps_core::clock::Clock;
use aps_core::flowers::Flower;
use aps_core::vehicle::Vehicle;

use crate::failsafe::{Failsafe, FailsafeFlight};
use crate::settings::MissionError;
use crate::side::Sensed;
use crate::step::{Answer, Answered};

/// A drone lost mid-mission: a fault the fleet's mission injects to fly its takeover against
/// (`aps mission --drones K --lose DRONE@T`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoseDrone {
    /// The drone (0-based, in the order of the strips along the row).
    pub drone: usize,
    /// When its autopilot stops answering (mission time, s): the world's failsafe takes its
    /// vehicle over at the next tick (holds it, then lands it where it is).
    pub at: f64,
}

/// What flies one of a fleet's vehicles: its autopilot, or the world's failsafe once the
/// autopilot is lost.
#[derive(Debug)]
pub enum Pilot {
    /// Its autopilot.
    Autopilot(Box<Autopilot>),
    /// Its autopilot is lost: the world's failsafe flies the vehicle.
    Lost(Box<LostPilot>),
}

impl Pilot {
    /// Its autopilot, unless it was lost.
    pub fn autopilot(&self) -> Option<&Autopilot> {
        match self {
            Pilot::Autopilot(a) => Some(a),
            Pilot::Lost(_) => None,
        }
    }

    /// Its autopilot, to command it, unless it was lost.
    pub fn autopilot_mut(&mut self) -> Option<&mut Autopilot> {
        match self {
            Pilot::Autopilot(a) => Some(a),
            Pilot::Lost(_) => None,
        }
    }

    /// The failsafe's flight, once it has taken the vehicle over.
    pub fn failsafe(&self) -> Option<&FailsafeFlight> {
        match self {
            Pilot::Lost(l) => l.flight.as_ref(),
            Pilot::Autopilot(_) => None,
        }
    }
}

/// The world's failsafe in a lost autopilot's place: it takes the vehicle over at the first
/// tick it answers.
#[derive(Debug)]
pub struct LostPilot {
    vehicle: Vehicle,
    settings: Failsafe,
    ground: f64,
    lost_at: f64,
    flight: Option<FailsafeFlight>,
}

impl LostPilot {
    /// The failsafe of `vehicle` over a ground at `ground` (m), for an autopilot lost at
    /// `lost_at` (mission time, s).
    pub fn new(vehicle: &Vehicle, settings: Failsafe, ground: f64, lost_at: f64) -> Self {
        Self {
            vehicle: vehicle.clone(),
            settings,
            ground,
            lost_at,
            flight: None,
        }
    }

    /// The failsafe's flight, once it has taken the vehicle over.
    pub fn flight(&self) -> Option<&FailsafeFlight> {
        self.flight.as_ref()
    }
}

impl Answer for Pilot {
    type Error = MissionError;

    fn answer(
        &mut self,
        sensed: &Sensed,
        frame: Option<&CameraFrame<'_>>,
        clock: &dyn Clock,
        tick: &mut Tick,
    ) -> Result<Answered, MissionError> {
        match self {
            Pilot::Autopilot(a) => a.answer(sensed, frame, clock, tick),
            Pilot::Lost(l) => l.answer(sensed, frame, clock, tick),
        }
    }
}

/// The failsafe answers each tick: it takes the vehicle over at the first.
impl Answer for LostPilot {
    type Error = MissionError;

    fn answer(
        &mut self,
        sensed: &Sensed,
        _frame: Option<&CameraFrame<'_>>,
        _clock: &dyn Clock,
        tick: &mut Tick,
    ) -> Result<Answered, MissionError> {
        let l = self;
        let mut answered = Answered::default();
        let flight = match &mut l.flight {
            Some(f) => f,
            None => {
                let reaction = Duration::from_secs_f64((sensed.time - l.lost_at).max(0.0));
                let (f, took) = FailsafeFlight::take_over(
                    &l.vehicle,
                    l.settings,
                    sensed,
                    l.ground,
                    format!(
                        "the autopilot was lost at t = {:.2} s (it stopped answering)",
                        l.lost_at
                    ),
                    reaction,
                )?;
                answered.took_over = Some(took);
                l.flight.insert(f)
            }
        };
        answered.landing = flight.command(sensed, tick)?;
        Ok(answered)
    }
}

/// One drone's flight in a wave: the x-range of the field's whole width it flies (its field,
/// and with perception its claim), with a known map its flowers, and the zones it keeps to.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Task {
    pub drone: usize,
    pub range: (f64, f64),
    pub known: Vec<Flower>,
    /// Boundary zones it keeps to: (id, x from, x to).
    pub zones: Vec<(u32, f64, f64)>,
    /// The lost drone whose part it takes over, if any.
    pub takeover_of: Option<usize>,
}

/// The narrowest range a takeover's task is given (m), about its flowers.
const MIN_RANGE: f64 = 0.05;

/// The waves that take over a lost drone's remaining flowers with a known map (see the module
/// docs; with perception its strip is flown again instead, `rebalance.rs`): `region` (x from,
/// x to; m) is the part of the field it flew, `remaining` its flowers not yet pollinated,
/// `wreck` where its vehicle is, `left` and `right` the nearest live drones on either side,
/// and `d` the rule's buffer (separation/2 + margin). With both neighbours they fly the flowers
/// left and right of a band [m − d, m + d] at once (their ranges 2d apart), then the left one
/// the band alone; m halves the remaining flowers. With one neighbour it flies them all alone.
/// Waves with nothing to fly are left out.
pub(super) fn takeover_waves(
    region: (f64, f64),
    remaining: &[Flower],
    (left, right): (Option<usize>, Option<usize>),
    d: f64,
) -> Vec<Vec<Task>> {
    let task = |drone: usize, range: (f64, f64), keep: &dyn Fn(f64) -> bool| {
        let known: Vec<Flower> = remaining
            .iter()
            .filter(|f| keep(f.position.x))
            .copied()
            .collect();
        // The range is its flowers' (the planner's end of the row), at least MIN_RANGE wide
        // within what it was given.
        let (a, b) = known
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |r, f| {
                (r.0.min(f.position.x), r.1.max(f.position.x))
            });
        let pad = 0.5 * (MIN_RANGE - (b - a)).max(0.0);
        let range = ((a - pad).max(range.0.min(a)), (b + pad).min(range.1.max(b)));
        (!known.is_empty()).then_some(Task {
            drone,
            range,
            known,
            zones: Vec::new(),
            takeover_of: None,
        })
    };
    let (lo, hi) = region;
    let waves: Vec<Vec<Task>> = match (left, right) {
        (Some(l), Some(r)) => {
            let mut xs: Vec<f64> = remaining.iter().map(|f| f.position.x).collect();
            xs.sort_by(f64::total_cmp);
            let m = match xs.len() {
                0 => 0.5 * (lo + hi),
                n => 0.5 * (xs[(n - 1) / 2] + xs[n / 2]),
            };
            let (a, b) = (m - d, m + d);
            let both = [
                task(l, (lo, a.min(hi)), &|x| x < a),
                task(r, (b.max(lo), hi), &|x| x > b),
            ];
            let band = task(l, (a.max(lo), b.min(hi)), &|x| (a..=b).contains(&x));
            vec![
                both.into_iter().flatten().collect(),
                band.into_iter().collect(),
            ]
        }
        (Some(n), None) | (None, Some(n)) => vec![task(n, region, &|_| true).into_iter().collect()],
        (None, None) => Vec::new(),
    };
    waves.into_iter().filter(|w| !w.is_empty()).collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Point3;
    use proptest::prelude::*;

    fn flowers(xs: &[f64]) -> Vec<Flower> {
        xs.iter()
            .enumerate()
            .map(|(i, &x)| Flower {
                id: i as u32,
                position: Point3::new(x, 5.0, 0.3),
            })
            .collect()
    }

    proptest! {
        /// Every remaining flower is given once; two drones flying at once fly ranges 2d
        /// apart (the rule's gap); a wave of one drone is alone.
        #[test]
        fn a_takeover_gives_every_flower_once_and_keeps_its_drones_apart(
            xs in proptest::collection::vec(10.0f64..20.0, 0..40),
            sides in 0usize..3,
        ) {
            let remaining = flowers(&xs);
            let d = 1.0;
            let (left, right) = match sides {
                0 => (Some(1), Some(3)),
                1 => (Some(1), None),
                _ => (None, Some(3)),
            };
            let waves = takeover_waves((10.0, 20.0), &remaining, (left, right), d);
            let mut given: Vec<u32> = waves.iter().flatten().flat_map(|t| t.known.iter().map(|f| f.id)).collect();
            given.sort_unstable();
            prop_assert_eq!(given, (0..xs.len() as u32).collect::<Vec<_>>());
            for wave in &waves {
                prop_assert!(!wave.is_empty() && wave.len() <= 2);
                if let [a, b] = &wave[..] {
                    prop_assert!(a.drone != b.drone);
                    let (l, r) = if a.range.1 <= b.range.0 { (a, b) } else { (b, a) };
                    prop_assert!(r.range.0 - l.range.1 >= 2.0 * d - 1e-9, "{:?} {:?}", l, r);
                }
                for t in wave {
                    prop_assert!(t.range.0 <= t.range.1);
                    for f in &t.known {
                        prop_assert!(t.range.0 <= f.position.x && f.position.x <= t.range.1);
                    }
                }
            }
        }
    }

    #[test]
    fn with_no_live_neighbour_nothing_is_taken_over() {
        let remaining = flowers(&[12.0, 15.0]);
        assert!(takeover_waves((10.0, 20.0), &remaining, (None, None), 1.0).is_empty());
    }
}
