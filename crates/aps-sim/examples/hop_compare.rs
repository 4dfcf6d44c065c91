//! One hop, (0, 2, 0.05) → (1.66, 3.4, 0.5) in 2 s, flown by the pilot (MPC re-solving every
//! 0.4 s) on the RK4 model and on the rapier simulator with ideal and full settings (20 ms
//! motor lag, drag, 0.5 m/s wind with gusts), with and without the LQR feedback layer. Prints
//! the final position error and the largest deviation from the plan.
//!
//! `cargo run --release --example hop_compare`
#![allow(clippy::unwrap_used, missing_docs)]

use nalgebra::Vector3;

use aps_control::pilot::{Pilot, PilotSettings};
use aps_control::qfcp::rest_state;
use aps_core::model::{QuadModel, State};
use aps_core::vehicle::VehicleParams;
use aps_sim::vehicle::{QuadSim, SimSettings};
use aps_sim::wind::WindSettings;

fn main() {
    let v = VehicleParams::paper();
    let model = QuadModel::from_vehicle(&v);
    let mixer = v.validate().unwrap();
    let (x0, goal) = (rest_state([0.0, 2.0, 0.05]), rest_state([1.66, 3.40, 0.5]));
    println!("| plant | feedback | final error (m) | max deviation from plan (m) |");
    println!("|---|---|---|---|");
    for plant in ["rk4", "sim-ideal", "sim-full", "sim-full+wind"] {
        for feedback in [false, true] {
            let mut pilot = Pilot::new(
                &v,
                PilotSettings {
                    feedback,
                    ..PilotSettings::default()
                },
            )
            .unwrap();
            let mut sim = match plant {
                "rk4" => None,
                "sim-ideal" => Some(SimSettings::ideal()),
                "sim-full" => Some(SimSettings::calm()),
                _ => Some(SimSettings {
                    wind: WindSettings {
                        steady: Vector3::new(0.0, 0.5, 0.0),
                        gust_std: 0.3,
                        ..WindSettings::calm()
                    },
                    ..SimSettings::calm()
                }),
            }
            .map(|s| QuadSim::new(&v, s, &x0).unwrap());
            let mut x: State = x0;
            let duration = pilot.start_hop(&x, &goal).unwrap();
            let h = pilot.period();
            let mut worst: f64 = 0.0;
            let steps = ((duration + 1.0) / h).round() as usize;
            for i in 0..steps {
                if let Some(s) = &sim {
                    x = s.state();
                }
                let out = pilot
                    .control(i as f64 * h, &x, &aps_core::clock::MonotonicClock::new())
                    .unwrap();
                worst = worst.max((out.reference.fixed_rows::<3>(0) - x.fixed_rows::<3>(0)).norm());
                match &mut sim {
                    None => {
                        x = model.rk4_step(&x, &out.control, &out.control, h, &Vector3::zeros())
                    }
                    Some(s) => {
                        let f = mixer.forces_from_controls(&out.control);
                        for _ in 0..(h / s.dt()).round() as usize {
                            s.step(&f).unwrap();
                        }
                    }
                }
            }
            if let Some(s) = &sim {
                x = s.state();
            }
            let err = (x.fixed_rows::<3>(0) - goal.fixed_rows::<3>(0)).norm();
            println!("| {plant} | {feedback} | {err:.4} | {worst:.4} |");
        }
    }
}
