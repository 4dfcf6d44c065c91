//! The one mission step ([`aps_sim::step`]) with answerers other than the in-process mission's,
//! and the Gymnasium core ([`aps_sim::env`]) built on it.
// Long because: the fleet's step tests share their set-up (the zones checked on the truth at
// every step, `fly_four_checking_zones`), which a file of their own could not.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::settings;

use nalgebra::{Point3, Vector3};

use aps_core::clock::{MonotonicClock, SteppingClock};
use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_core::vehicle::VehicleParams;
use aps_sim::mission::{MissionEnd, MissionError, NoObserver};

/// An answerer of one's own around the autopilot (what a runtime or a test harness writes):
/// counts the ticks and the frames it was given, and answers with the autopilot's tick.
struct Counting {
    autopilot: aps_autopilot::Autopilot,
    ticks: usize,
    frames: usize,
}

impl aps_sim::step::Answer for Counting {
    type Error = MissionError;

    fn answer(
        &mut self,
        sensed: &aps_sim::mission::Sensed,
        frame: Option<&aps_core::camera::CameraFrame<'_>>,
        clock: &dyn aps_core::clock::Clock,
        tick: &mut aps_autopilot::Tick,
    ) -> Result<aps_sim::step::Answered, MissionError> {
        self.ticks += 1;
        self.frames += usize::from(frame.is_some());
        self.autopilot.answer(sensed, frame, clock, tick)
    }
}

#[test]
fn r25_any_answerer_steps_through_the_one_step_and_gives_the_missions_summary() {
    use aps_sim::mission::{Drone, Lockstep, Mission, SimSide};
    let field = FieldBounds::new(6.0, 6.0);
    let map = FlowerMap::uniform(3, field, 0.2, 2).unwrap();
    let mut s = settings(field, true, 1.0, 2);
    s.record_timings = false;
    let clock = SteppingClock::new(std::time::Duration::from_millis(1));
    let reference = {
        let mut m = Mission::new(&VehicleParams::paper(), &map, &s).unwrap();
        m.start(&mut NoObserver).unwrap();
        let end = loop {
            if let Some(end) = m.step(&clock, false, &mut NoObserver).unwrap() {
                break end;
            }
        };
        m.finish(end, 0.0, &mut NoObserver)
    };
    let v = aps_core::vehicle::Vehicle::new(VehicleParams::paper()).unwrap();
    let period = s.autopilot.pilot.tracker.period();
    let (sim, _, _) = SimSide::new(&v, &map, &s, period).unwrap();
    let mut autopilot = aps_sim::mission::autopilot_of(&v, &map, &s).unwrap();
    autopilot.command(aps_autopilot::Command::Start).unwrap();
    let tick = autopilot.new_tick();
    let counting = Counting {
        autopilot,
        ticks: 0,
        frames: 0,
    };
    let mut l = Lockstep::from_parts(sim, vec![Drone::new(counting, tick)]).unwrap();
    let end = loop {
        if let Some(end) = l.step(&clock, false, &mut NoObserver).unwrap() {
            break end;
        }
    };
    let (ticks, frames) = (
        l.drones()[0].answerer().ticks,
        l.drones()[0].answerer().frames,
    );
    let world_ticks = l.world().ticks() as usize;
    let summary = l.finish(end, 0.0, &mut NoObserver);
    assert_eq!(summary, reference);
    // One answer per world step (and the last, motors off, which ends it); frames at the
    // detector's rate.
    assert_eq!(ticks, world_ticks + 1);
    let rate = (1.0 / s.detector.rate_hz / period).round() as usize;
    assert!(
        frames > 0 && frames <= ticks / rate + 1,
        "{frames} frames in {ticks} ticks"
    );

    // This world flies one vehicle: two drones are refused, and the error says what to give.
    let (sim, _, _) = SimSide::new(&v, &map, &s, period).unwrap();
    let two = (0..2)
        .map(|_| {
            let a = aps_sim::mission::autopilot_of(&v, &map, &s).unwrap();
            let t = a.new_tick();
            Drone::new(a, t)
        })
        .collect();
    let e = Lockstep::from_parts(sim, two).unwrap_err().to_string();
    assert!(e.contains("one drone per vehicle"), "{e}");
}

#[test]
fn r25_the_env_core_credits_a_hold_at_each_flower_and_charges_the_energy() {
    use aps_sim::env::{ActionMode, Env, EnvSettings};
    let field = FieldBounds::new(6.0, 6.0);
    let map = FlowerMap::uniform(3, field, 0.2, 1).unwrap();
    let s = settings(field, false, 1.0, 1);
    let clock = MonotonicClock::new();
    let mut env = Env::new(&VehicleParams::paper(), &map, &s, EnvSettings::default()).unwrap();
    let mut obs = vec![0.0; env.observation_len()];
    env.observe(&mut obs).unwrap();
    assert_eq!(obs.len(), 12 + 4 * 16);
    assert!(obs[12..].iter().all(|&v| v == 0.0), "nothing seen yet");
    // Hovering over an empty corner: nothing pollinated, the energy charged.
    let away = env.step(&[0.5, 0.5, 2.5], &clock).unwrap();
    assert_eq!(away.pollinated, 0);
    assert!(away.reward < 0.0 && !away.terminated);
    let mut total = away.reward;
    let standoff = s.autopilot.standoff;
    for f in map.flowers() {
        let p = f.position;
        let out = env.step(&[p.x, p.y, p.z + standoff], &clock).unwrap();
        assert_eq!(out.pollinated, 1, "flower {} in {out:?}", f.id);
        total += out.reward;
    }
    assert!(env.is_over() && env.pollinated() == 3 && env.end().is_none());
    let summary = env.summary();
    assert_eq!(
        (summary.pollinated, summary.end.clone()),
        (3, MissionEnd::Completed)
    );
    // One per flower, less energy_weight per N²·s.
    let expected = 3.0 - 1e-4 * env.energy().0;
    assert!((total - expected).abs() < 1e-9, "{total} vs {expected}");
    assert!(
        env.step(&[1.0, 1.0, 1.0], &clock).is_err(),
        "the episode has ended"
    );
    // Reset: a new episode; the camera saw flowers on the way (detections in the observation).
    env.reset(1).unwrap();
    assert_eq!(env.pollinated(), 0);
    let p = map.flowers()[0].position;
    env.step(&[p.x, p.y, 2.5], &clock).unwrap();
    env.observe(&mut obs).unwrap();
    assert!(obs[12 + 3] == 1.0, "a detection row");
    // Bad actions are refused with the reason, motors mode clips to [0, F_max].
    assert!(
        env.step(&[1.0, 2.0], &clock)
            .unwrap_err()
            .to_string()
            .contains("3 finite numbers")
    );
    assert!(env.step(&[f64::NAN, 2.0, 1.0], &clock).is_err());
    let motors = EnvSettings {
        action: ActionMode::Motors,
        ..EnvSettings::default()
    };
    let mut m = Env::new(&VehicleParams::paper(), &map, &s, motors).unwrap();
    let off = m.step(&[-5.0, 0.0, 0.0, 0.0], &clock).unwrap();
    assert!(off.reward <= 0.0 && off.reward > -1e-3 && m.time() > 0.0);
    let bad = EnvSettings {
        max_detections: 0,
        ..EnvSettings::default()
    };
    assert!(
        Env::new(&VehicleParams::paper(), &map, &s, bad)
            .unwrap_err()
            .to_string()
            .contains("max_detections")
    );
}

/// A fleet in one world: the flowers shared out, each flown once by one drone, every drone back
/// on its pad; the referee's airspace figures measured from the truth.
#[test]
fn r27_a_fleet_of_three_shares_a_known_map_and_pollinates_every_flower_once() {
    let sum = three_drones_over_three_beds(false, 5);
    assert_eq!(sum.end, MissionEnd::Completed, "{:?}", sum.end);
    assert_eq!(sum.drones.len(), 3);
    assert_eq!(sum.pollinated, 12, "every flower");
    assert_eq!(sum.duplicates, 0);
    // Each flower pollinated by exactly one drone, each drone its own bed's four.
    let mut by = vec![0usize; 12];
    for d in &sum.drones {
        assert_eq!(d.pollinated, 4, "{:?}", d.visit_order);
        for f in &d.flowers {
            if f.outcome == aps_sim::mission::FlowerOutcome::Pollinated {
                by[f.id as usize] += 1;
            }
        }
    }
    assert!(by.iter().all(|&k| k == 1), "{by:?}");
    assert_eq!(sum.drones.iter().map(|d| d.pollinated).sum::<usize>(), 12);
    // The makespan is the last drone's landing, before the mission's own end.
    assert!(sum.makespan > 0.0 && sum.drone_times.iter().all(|&t| t <= sum.makespan));
    // The beds are 5 m apart and each drone keeps to its strip.
    assert_eq!(sum.collisions, 0, "closest {:?}", sum.closest_approach);
    assert_eq!(
        sum.separation_violations, 0,
        "closest {:?}, {:?}",
        sum.closest_approach, sum.drone_times
    );
    let closest = sum.closest_approach.unwrap();
    assert!(closest > 2.0, "closest approach {closest} m");
    eprintln!(
        "fleet of 3: makespan {:.1} s (drones {:?}), closest {closest:.2} m, {} violations of {} m",
        sum.makespan, sum.drone_times, sum.separation_violations, sum.separation
    );
    // The same fleet again: the same answers (one seed).
    let again = three_drones_over_three_beds(false, 5);
    assert_eq!(again, sum);
}

#[test]
fn r27_a_fleet_refuses_what_it_cannot_fly_and_says_why() {
    use aps_sim::fleet::{FleetMission, FleetSettings};
    let field = FieldBounds::new(10.0, 4.0);
    let map = FlowerMap::uniform(4, field, 0.2, 1).unwrap();
    let v = VehicleParams::paper();
    let known = settings(field, false, 0.0, 1);
    for (fleet, want) in [
        (
            FleetSettings {
                drones: 0,
                ..FleetSettings::default()
            },
            "must be 1 to 64",
        ),
        (
            FleetSettings {
                drones: 5,
                ..FleetSettings::default()
            },
            "5 drones for 4 flowers",
        ),
        (
            FleetSettings {
                drones: 4,
                pad_spacing: 5.0,
                ..FleetSettings::default()
            },
            "closer than pad_spacing",
        ),
        (
            FleetSettings {
                separation: f64::NAN,
                ..FleetSettings::default()
            },
            "separation",
        ),
    ] {
        let e = FleetMission::new(&v, &map, &known, &fleet)
            .unwrap_err()
            .to_string();
        assert!(e.contains(want), "{e}");
    }
}

/// Three drones over [`three_beds`] (1 m/s wind, mission seed `seed`, no wall times), flown to
/// the end.
fn three_drones_over_three_beds(perception: bool, seed: u64) -> aps_sim::summary::FleetSummary {
    use aps_sim::fleet::{FleetSettings, fly_fleet};
    let (field, map) = three_beds();
    let mut s = settings(field, perception, 1.0, seed);
    s.record_timings = false;
    let fleet = FleetSettings {
        drones: 3,
        ..FleetSettings::default()
    };
    let (v, clock) = (VehicleParams::paper(), MonotonicClock::new());
    fly_fleet(&v, &map, &s, &fleet, &clock, None, &mut NoObserver).unwrap()
}

/// Three beds of four flowers, 5 m apart along a 24 m × 8 m field.
fn three_beds() -> (FieldBounds, FlowerMap) {
    let field = FieldBounds::new(24.0, 8.0);
    let mut at = Vec::new();
    for bed in 0..3 {
        for k in 0..4 {
            let x = 1.5 + 9.0 * bed as f64 + 1.5 * (k % 2) as f64;
            let y = 2.5 + 3.0 * (k / 2) as f64;
            at.push(nalgebra::Point3::new(x, y, 0.2));
        }
    }
    (field, FlowerMap::from_positions(&at).unwrap())
}

/// The referee counts what happens in the shared airspace: a drone knocked onto another is a
/// collision and a separation violation, measured on the truth.
#[test]
fn r27_a_fleets_referee_counts_collisions_and_separation_violations() {
    use aps_sim::fleet::{FleetMission, FleetSettings};
    let (field, map) = three_beds();
    let mut s = settings(field, false, 0.0, 3);
    s.record_timings = false;
    let v = VehicleParams::paper();
    let fleet = FleetSettings {
        drones: 2,
        ..FleetSettings::default()
    };
    let clock = MonotonicClock::new();
    let mut m = FleetMission::new(&v, &map, &s, &fleet).unwrap();
    m.start(&mut NoObserver).unwrap();
    let mut end = None;
    for k in 0..40_000 {
        if k == 1200 {
            // 6 s in: vehicle 1 put right beside vehicle 0 (their centres 0.4 m apart).
            let gap = m.world().position(0) - m.world().position(1);
            let offset = gap + Vector3::new(0.0, 0.4, 0.0);
            m.world_mut().displace(1, &offset).unwrap();
        }
        if let Some(e) = m.step(&clock, false, &mut NoObserver).unwrap() {
            end = Some(e);
            break;
        }
    }
    let sum = m.finish(end.expect("the mission ended"), 0.0, &mut NoObserver);
    assert!(sum.collisions >= 1, "{sum:?}");
    assert!(sum.separation_violations >= 1, "{sum:?}");
    assert!(sum.closest_approach.unwrap() < 0.6 + 1e-3);
}

/// A perception fleet: each drone surveys its own strip and plans what it finds there.
#[test]
fn r27_a_perception_fleet_finds_and_pollinates_each_strips_flowers() {
    let sum = three_drones_over_three_beds(true, 7);
    // Each drone finds the four flowers of its bed and pollinates them; nothing is flown twice.
    for d in &sum.drones {
        assert_eq!(d.pollinated, 4, "{:?}", d.visit_order);
    }
    assert_eq!(sum.pollinated, 12);
    assert_eq!(sum.duplicates, 0);
    assert_eq!((sum.collisions, sum.separation_violations), (0, 0));
    assert_eq!(sum.end, MissionEnd::Completed);
}

/// The deconfliction rule (a known map): flowers near the strips' boundaries are flown in a
/// second wave, once every drone has landed; the drones keep their ranges apart and none meets
/// another, while every flower is pollinated once.
#[test]
fn r27_the_second_wave_flies_the_boundaries_and_the_separation_holds() {
    use aps_sim::fleet::{FleetMission, FleetSettings, fly_fleet};
    let field = FieldBounds::new(40.0, 10.0);
    let map = FlowerMap::uniform(40, field, 0.2, 0).unwrap();
    let mut s = settings(field, false, 1.0, 0);
    s.record_timings = false;
    let v = VehicleParams::paper();
    let fleet = FleetSettings {
        drones: 4,
        ..FleetSettings::default()
    };
    let m = FleetMission::new(&v, &map, &s, &fleet).unwrap();
    let border: usize = m.shares().iter().map(|sh| sh.border.len()).sum();
    assert!(border >= 4, "flowers near the boundaries: {border}");
    let clock = MonotonicClock::new();
    let sum = fly_fleet(&v, &map, &s, &fleet, &clock, None, &mut NoObserver).unwrap();
    assert_eq!(sum.end, MissionEnd::Completed, "{:?}", sum.end);
    assert_eq!(sum.pollinated, 40);
    assert_eq!(sum.duplicates, 0);
    assert_eq!((sum.collisions, sum.separation_violations), (0, 0));
    assert!(sum.closest_approach.unwrap() >= fleet.separation);
    // The drones with a band flew a second time: their time is past every drone's first wave.
    let first_wave = sum
        .drones
        .iter()
        .zip(&sum.drone_times)
        .filter(|(d, _)| d.pollinated > 0)
        .map(|(_, t)| *t)
        .fold(f64::INFINITY, f64::min);
    assert!(sum.makespan > first_wave);
}

/// A perception fleet's drones broadcast where they pollinated: each drone holds, as its
/// peers' visits, every flower the others pollinated, where they pollinated it.
#[test]
fn r27_a_perception_fleets_drones_hear_where_the_others_pollinated() {
    use aps_sim::fleet::{FleetMission, FleetSettings};
    let (field, map) = three_beds();
    let mut s = settings(field, true, 1.0, 7);
    s.record_timings = false;
    let fleet = FleetSettings {
        drones: 3,
        ..FleetSettings::default()
    };
    let (v, clock) = (VehicleParams::paper(), MonotonicClock::new());
    let mut m = FleetMission::new(&v, &map, &s, &fleet).unwrap();
    m.start(&mut NoObserver).unwrap();
    // Each drone's pollinated points (its settled reports, its candidates as pinned).
    let mut done: Vec<Vec<nalgebra::Point3<f64>>> = vec![Vec::new(); 3];
    let end = loop {
        let end = m.step(&clock, false, &mut NoObserver).unwrap();
        for (i, d) in m.drones().iter().enumerate() {
            for e in d.last_tick().events() {
                if let aps_autopilot::Event::FlowerDone {
                    candidate,
                    settled: true,
                } = *e
                {
                    let a = d.answerer().autopilot().unwrap();
                    done[i].push(a.map().get(candidate).unwrap().position);
                }
            }
        }
        if let Some(end) = end {
            break end;
        }
    };
    assert_eq!(end, MissionEnd::Completed);
    for (j, d) in m.drones().iter().enumerate() {
        let heard = d.answerer().autopilot().unwrap().peer_visits();
        let said: Vec<_> = (0..3)
            .filter(|&i| i != j)
            .flat_map(|i| done[i].clone())
            .collect();
        // (The others pollinated 4 each; a settled report can also be a false positive's.)
        assert!(said.len() >= 8, "drone {j}: {said:?}");
        let mut heard_sorted = heard.to_vec();
        let mut said_sorted = said.clone();
        let key = |p: &nalgebra::Point3<f64>| (p.x, p.y);
        heard_sorted.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
        said_sorted.sort_by(|a, b| key(a).partial_cmp(&key(b)).unwrap());
        assert_eq!(heard_sorted, said_sorted, "drone {j}");
        // The others' 8 flowers are among the points heard, within the reach tolerance.
        let near = |p: &nalgebra::Point3<f64>| {
            map.flowers()
                .iter()
                .any(|f| (f.position.xy() - p.xy()).norm() <= 0.15)
        };
        assert!(
            heard.iter().filter(|p| near(p)).count() >= 8,
            "drone {j}: {heard:?}"
        );
    }
}

/// A drone lost mid-mission (a known map): the world's failsafe lands its vehicle where it
/// was, the others take its remaining flowers over after their own waves, the flowers kept
/// out around its vehicle aside, and no flower is pollinated twice, no drone meets another.
#[test]
fn r27_a_lost_drones_flowers_are_taken_over_by_the_others() {
    use aps_sim::fleet::{FleetMission, FleetSettings, LoseDrone, Pilot};
    let field = FieldBounds::new(40.0, 10.0);
    let map = FlowerMap::uniform(40, field, 0.2, 0).unwrap();
    let mut s = settings(field, false, 1.0, 0);
    s.record_timings = false;
    let v = VehicleParams::paper();
    let fleet = FleetSettings {
        drones: 3,
        lose: Some(LoseDrone { drone: 1, at: 12.0 }),
        ..FleetSettings::default()
    };
    let clock = MonotonicClock::new();
    let mut m = FleetMission::new(&v, &map, &s, &fleet).unwrap();
    let mut waves = Told::default();
    m.start(&mut waves).unwrap();
    let end = loop {
        if let Some(end) = m.step(&clock, false, &mut waves).unwrap() {
            break end;
        }
    };
    let (lost, wreck) = m.lost().expect("drone 1 was lost");
    assert_eq!(lost, 1);
    assert!(matches!(m.drones()[1].answerer(), Pilot::Lost(_)));
    // Its vehicle is where the failsafe landed it, below the hold point the others used.
    let at = m.world().position(1);
    assert!((at.xy() - wreck.xy()).norm() < 0.5, "{at} vs {wreck}");
    assert!(at.z < 0.2, "{at}");
    let sum = m.finish(end, 0.0, &mut NoObserver);
    assert_eq!(sum.end, MissionEnd::Completed, "{:?}", sum.end);
    assert!(
        matches!(&sum.drones[1].end, MissionEnd::Failsafe(why) if why.contains("lost at t = 12.00 s")),
        "{:?}",
        sum.drones[1].end
    );
    // The takeover flew as waves of its own, by drones 0 and 2, after drone 1 was lost.
    let takeovers: Vec<_> = waves
        .0
        .iter()
        .filter_map(|(t, i, e)| match e {
            aps_sim::mission::Event::Wave { takeover_of, .. } => Some((*t, *i, *takeover_of)),
            _ => None,
        })
        .filter(|w| w.2 == Some(1))
        .collect();
    assert!(
        !takeovers.is_empty(),
        "{:?} {:?} {:?} {:?}",
        waves.0,
        sum.drones
            .iter()
            .map(|d| (&d.end, d.pollinated))
            .collect::<Vec<_>>(),
        sum.drone_times,
        sum.pollinated
    );
    assert!(
        takeovers.iter().all(|w| w.1 != 1 && w.0 > 12.0),
        "{:?}",
        waves.0
    );
    // Every flower but those within separation + margin of the wreck is pollinated, once.
    let clear = fleet.separation + fleet.margin;
    let kept_out = map
        .flowers()
        .iter()
        .filter(|f| (f.position.xy() - wreck.xy()).norm() <= clear)
        .count();
    assert!(
        sum.pollinated + kept_out >= 40,
        "{} pollinated, {kept_out} kept out",
        sum.pollinated
    );
    assert_eq!(sum.duplicates, 0);
    assert_eq!((sum.collisions, sum.separation_violations), (0, 0));
    // The lost drone stopped at 12 s; the others flew on past their own parts.
    assert!(sum.drone_times[1] < 40.0, "{:?}", sum.drone_times);
    assert!(sum.drone_times[0].max(sum.drone_times[2]) > sum.drone_times[1]);
}

/// A drone that crashes mid-mission (a known map; here it is thrown out of the field, which
/// the referee ends as a crash) is lost as a killed one is: its remaining flowers are taken
/// over by the others, none twice, and the fleet completes.
#[test]
fn r27_a_crashed_drones_part_is_taken_over_by_the_others() {
    use aps_sim::fleet::{FleetMission, FleetSettings};
    let field = FieldBounds::new(40.0, 10.0);
    let map = FlowerMap::uniform(40, field, 0.2, 0).unwrap();
    let mut s = settings(field, false, 1.0, 0);
    s.record_timings = false;
    let v = VehicleParams::paper();
    let fleet = FleetSettings {
        drones: 3,
        ..FleetSettings::default()
    };
    let clock = MonotonicClock::new();
    let mut m = FleetMission::new(&v, &map, &s, &fleet).unwrap();
    let mut waves = Told::default();
    m.start(&mut waves).unwrap();
    let mut thrown = false;
    let end = loop {
        if !thrown && m.world().time() >= 12.0 {
            m.world_mut()
                .displace(1, &nalgebra::Vector3::new(0.0, 30.0, 0.0))
                .unwrap();
            thrown = true;
        }
        if let Some(end) = m.step(&clock, false, &mut waves).unwrap() {
            break end;
        }
    };
    assert_eq!(m.lost().map(|l| l.0), Some(1));
    let sum = m.finish(end, 0.0, &mut NoObserver);
    assert!(
        matches!(&sum.drones[1].end, MissionEnd::Crashed(why) if why.contains("left the field")),
        "{:?}",
        sum.drones[1].end
    );
    assert_eq!(sum.end, MissionEnd::Completed, "{:?}", sum.end);
    let takeovers = waves
        .0
        .iter()
        .filter(|(_, i, e)| {
            *i != 1
                && matches!(
                    e,
                    aps_sim::mission::Event::Wave {
                        takeover_of: Some(1),
                        ..
                    }
                )
        })
        .count();
    assert!(takeovers > 0, "{:?}", waves.0);
    assert_eq!(sum.pollinated, 40, "{:?}", sum.drone_times);
    assert_eq!(sum.duplicates, 0);
    assert_eq!((sum.collisions, sum.separation_violations), (0, 0));
}

#[test]
fn r27_a_fleet_refuses_a_lost_drone_it_has_not_got() {
    use aps_sim::fleet::{FleetMission, FleetSettings, LoseDrone};
    let field = FieldBounds::new(40.0, 10.0);
    let map = FlowerMap::uniform(10, field, 0.2, 0).unwrap();
    let s = settings(field, false, 0.0, 0);
    let v = VehicleParams::paper();
    for (drones, lose, want) in [
        (
            3,
            LoseDrone { drone: 3, at: 1.0 },
            "there is no drone 3 in a fleet of 3",
        ),
        (1, LoseDrone { drone: 0, at: 1.0 }, "fly 2 drones or more"),
        (
            2,
            LoseDrone {
                drone: 0,
                at: f64::NAN,
            },
            "must be ≥ 0 s",
        ),
    ] {
        let fleet = FleetSettings {
            drones,
            lose: Some(lose),
            ..FleetSettings::default()
        };
        let e = FleetMission::new(&v, &map, &s, &fleet)
            .unwrap_err()
            .to_string();
        assert!(e.contains(want), "{e}");
    }
}

/// The judged events a fleet's observer was told, each with its time and drone.
#[derive(Default)]
struct Told(Vec<(f64, usize, aps_sim::mission::Event)>, usize);

impl aps_sim::mission::MissionObserver for Told {
    fn drone(&mut self, vehicle: usize) {
        self.1 = vehicle;
    }
    fn event(&mut self, t: f64, e: &aps_sim::mission::Event) {
        self.0.push((t, self.1, e.clone()));
    }
}

/// No drone is within 2d − margin (d = separation/2 + margin) of a zone it keeps to and does
/// not hold (each zone where the drone's autopilot has it now: a help moves it), on the truth;
/// counts the steps each zone was held.
fn assert_zones_kept(m: &aps_sim::fleet::FleetMission, d: f64, margin: f64, held: &mut [u64]) {
    for (k, h) in held.iter_mut().enumerate() {
        if m.zone_holder(k).is_some() {
            *h += 1;
        }
    }
    for (i, drone) in m.drones().iter().enumerate() {
        let Some(a) = drone.answerer().autopilot() else {
            continue;
        };
        let x = m.world().position(i).x;
        for z in a.zones() {
            let (b, holder) = (0.5 * (z.from + z.to), m.zone_holder(z.id as usize));
            if holder != Some(i) {
                assert!(
                    (x - b).abs() >= 2.0 * d - margin,
                    "t = {:.2} s: drone {i} at x = {x:.2} by zone {} at {b:.2} without it (holder {holder:?})",
                    m.world().time(),
                    z.id
                );
            }
        }
    }
}

/// A perception fleet's boundary zones, measured on the truth at every step: a drone never
/// comes within 2d − margin (d = separation/2 + margin) of a zone it does not hold, no zone is
/// held by two, the zones were used, and no two drones came closer than the separation.
/// Four drones with perception over `map` on `field`, the zones checked at every step
/// ([`assert_zones_kept`]): the mission at its end, what it told, how it ended, and the steps
/// each zone was held.
fn fly_four_checking_zones(
    field: FieldBounds,
    map: &FlowerMap,
    lose: Option<aps_sim::fleet::LoseDrone>,
) -> (aps_sim::fleet::FleetMission, Told, MissionEnd, Vec<u64>) {
    use aps_sim::fleet::{FleetMission, FleetSettings};
    let mut s = settings(field, true, 1.0, 0);
    s.record_timings = false;
    let v = VehicleParams::paper();
    let fleet = FleetSettings {
        drones: 4,
        lose,
        ..FleetSettings::default()
    };
    let clock = MonotonicClock::new();
    let mut m = FleetMission::new(&v, map, &s, &fleet).unwrap();
    let mut told = Told::default();
    m.start(&mut told).unwrap();
    let mut held = vec![0u64; fleet.drones - 1];
    let end = loop {
        let end = m.step(&clock, false, &mut told).unwrap();
        assert_zones_kept(&m, fleet.buffer(), fleet.margin, &mut held);
        if let Some(end) = end {
            break end;
        }
    };
    (m, told, end, held)
}

#[test]
fn r27_a_perception_fleet_keeps_out_of_the_zones_it_does_not_hold() {
    let field = FieldBounds::new(40.0, 10.0);
    let map = FlowerMap::uniform(40, field, 0.2, 0).unwrap();
    let (m, told, end, held) = fly_four_checking_zones(field, &map, None);
    assert!(held.iter().all(|&n| n > 0), "zones held (steps): {held:?}");
    // Every wait is told (the log's `waiting` events), of a zone beside the drone's strip.
    let waits: Vec<(usize, u32)> = told
        .0
        .iter()
        .filter_map(|(_, i, e)| match e {
            aps_sim::mission::Event::Waiting { zone } => Some((*i, *zone)),
            _ => None,
        })
        .collect();
    // (Measured: 8 waits on this field.)
    assert!(!waits.is_empty(), "no drone waited for a zone");
    for &(drone, zone) in &waits {
        assert!(
            zone as usize == drone || zone as usize + 1 == drone,
            "{waits:?}"
        );
    }
    let sum = m.finish(end, 0.0, &mut NoObserver);
    assert_eq!(sum.end, MissionEnd::Completed, "{:?}", sum.end);
    assert_eq!((sum.collisions, sum.separation_violations), (0, 0));
    assert_eq!(sum.duplicates, 0);
    assert!(sum.pollinated >= 36, "{} of 40", sum.pollinated);
}

/// Helping: on a field whose first strip holds most of the flowers (72 of 78), the drones that finish
/// first take over the far part of their left neighbour's strip (waves of their own, told as
/// such), the zones' guarantee holds on the truth at every step (their zones moved), every
/// flower is pollinated once, and the first drone pollinates fewer than its strip held.
#[test]
fn r27_drones_that_are_done_help_their_left_neighbour() {
    let field = FieldBounds::new(40.0, 10.0);
    // 72 flowers in x ∈ [0.5, 9.3] (strip 0), 2 in each other strip.
    let mut pts: Vec<Point3<f64>> = (0..72)
        .map(|k| {
            let (i, j) = (k % 9, k / 9);
            Point3::new(0.5 + 1.1 * i as f64, 0.8 + 1.2 * j as f64, 0.2)
        })
        .collect();
    for x in [14.0, 16.0, 24.0, 26.0, 34.0, 36.0] {
        pts.push(Point3::new(x, 5.0, 0.2));
    }
    let map = FlowerMap::from_positions(&pts).unwrap();
    let (m, told, end, _) = fly_four_checking_zones(field, &map, None);
    let helps: Vec<(usize, f64, f64)> = told
        .0
        .iter()
        .filter_map(|(_, i, e)| match e {
            aps_sim::mission::Event::Wave {
                from,
                to,
                takeover_of: None,
                ..
            } => Some((*i, *from, *to)),
            _ => None,
        })
        .collect();
    assert!(!helps.is_empty(), "no drone helped");
    // Drone 1 helps drone 0 with the far part of strip 0.
    assert!(
        helps
            .iter()
            .any(|&(i, from, to)| i == 1 && from < 10.0 && to <= 10.0 + 1e-9),
        "{helps:?}"
    );
    let sum = m.finish(end, 0.0, &mut NoObserver);
    assert_eq!(sum.end, MissionEnd::Completed, "{:?}", sum.end);
    assert_eq!((sum.collisions, sum.separation_violations), (0, 0));
    assert_eq!(sum.duplicates, 0);
    assert!(
        sum.pollinated >= 74,
        "{} of 78: {helps:?} {:?}",
        sum.pollinated,
        sum.drones.iter().map(|d| d.pollinated).collect::<Vec<_>>()
    );
    // (Measured: drone 0 pollinates 48 of its strip's 72.)
    assert!(
        sum.drones[0].pollinated < 66,
        "{}",
        sum.drones[0].pollinated
    );
}

/// A perception drone lost mid-mission: its strip is cut between both its neighbours, each
/// flying its side once its own work is done, keeping to the zone about the cut (checked on the
/// truth at every step, as every zone); every flower but a few is pollinated, none twice.
#[test]
fn r27_a_lost_perception_drones_strip_is_cut_between_its_neighbours() {
    let field = FieldBounds::new(40.0, 10.0);
    let map = FlowerMap::uniform(40, field, 0.2, 0).unwrap();
    let lose = aps_sim::fleet::LoseDrone { drone: 1, at: 20.0 };
    let (m, told, end, _) = fly_four_checking_zones(field, &map, Some(lose));
    let takeovers: std::collections::BTreeSet<usize> = told
        .0
        .iter()
        .filter_map(|(_, i, e)| match e {
            aps_sim::mission::Event::Wave {
                takeover_of: Some(1),
                ..
            } => Some(*i),
            _ => None,
        })
        .collect();
    assert_eq!(takeovers, [0, 2].into(), "{:?}", told.0);
    let sum = m.finish(end, 0.0, &mut NoObserver);
    assert_eq!(sum.end, MissionEnd::Completed, "{:?}", sum.end);
    assert!(sum.pollinated >= 36, "{} of 40", sum.pollinated);
    assert_eq!(sum.duplicates, 0);
    assert_eq!((sum.collisions, sum.separation_violations), (0, 0));
}
