//! The paper's flight-MPC demonstration: the reference hop ((0.3, 0.4, 1.5) → origin in 2 s,
//! dt = 0.2 s, re-solve every 0.4 s) flown on the RK4 nonlinear model with a steady wind force
//! along +y that the controller's model does not include, against the same hop flown open loop
//! on the first plan. Prints both final errors.
//!
//! `cargo run --release --example mpc_wind -- 0.3`   (wind force in N; default 0.3)
#![allow(clippy::unwrap_used, missing_docs)]

use nalgebra::Vector3;

use aps_control::mpc::{FlightMpc, MpcSettings};
use aps_control::qfcp::{rest_state, solve};
use aps_core::model::{Control, QuadModel};
use aps_core::vehicle::VehicleParams;

fn main() {
    let wind: f64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(0.3);
    let v = VehicleParams::paper();
    let model = QuadModel::from_vehicle(&v);
    let accel = Vector3::new(0.0, wind / model.mass, 0.0);
    let (x0, target) = (rest_state([0.3, 0.4, 1.5]), rest_state([0.0; 3]));

    for m in [2, 1] {
        let settings = MpcSettings {
            steps_per_solve: m,
            ..MpcSettings::default()
        };
        let n = settings.qfcp.nodes;
        let mut mpc = FlightMpc::new(&v, settings).unwrap();
        mpc.start_hop(target);
        let mut out: Vec<(f64, Control)> = Vec::with_capacity(n + 2);
        let mut x = x0;
        let mut k = 0;
        while k < n - 1 {
            let action = mpc
                .controls_into(k, &x, &mut out, &aps_core::clock::MonotonicClock::new())
                .unwrap();
            for w in out.windows(2) {
                x = model.integrate_interval(&x, &w[0].1, &w[1].1, w[1].0 - w[0].0, 50, &accel);
            }
            println!(
                "  m = {m}, t = {:.1} s: {action:?}, position ({:+.3}, {:+.3}, {:+.3}) m",
                (k + m).min(n - 1) as f64 * 0.2,
                x[0],
                x[1],
                x[2]
            );
            k += m;
        }
        let times = mpc.solve_times();
        let worst = times.iter().cloned().fold(0.0, f64::max);
        println!(
            "closed loop (re-solve every {:.1} s): final position error {:.4} m; {} solves, slowest {:.2} ms\n",
            0.2 * m as f64,
            x.fixed_rows::<3>(0).norm(),
            times.len(),
            worst * 1e3
        );
    }

    let s = MpcSettings::default();
    let plan = solve(&v, &x0, &target, &s.qfcp)
        .unwrap()
        .trajectory
        .unwrap();
    let mut x = x0;
    for k in 0..plan.len() - 1 {
        x = model.integrate_interval(
            &x,
            &plan.controls()[k],
            &plan.controls()[k + 1],
            s.dt(),
            50,
            &accel,
        );
    }
    println!(
        "open loop (first plan only):          final position error {:.4} m",
        x.fixed_rows::<3>(0).norm()
    );
}
