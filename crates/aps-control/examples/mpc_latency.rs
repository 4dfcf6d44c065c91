//! Worst-case timing of MPC re-solves: p50 / p99 / max over many re-solves of the paper's MPC
//! (dt = 0.2 s) for each node count it uses, from perturbed states.
//!
//! `cargo run --release --example mpc_latency -- 2000`
#![allow(clippy::unwrap_used, missing_docs)]

use aps_control::qfcp::{QfcpSettings, rest_state};
use aps_control::workspace::{Outcome, QfcpWorkspace};
use aps_core::clock::{Clock, MonotonicClock};
use aps_core::vehicle::VehicleParams;

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1000);
    let v = VehicleParams::paper();
    let clock = MonotonicClock::new();
    let xf = rest_state([0.0; 3]);
    for n in [11, 9, 7] {
        let s = QfcpSettings {
            nodes: n,
            duration: 0.2 * (n - 1) as f64,
            ..QfcpSettings::paper()
        };
        let mut ws = QfcpWorkspace::new(&v, &s).unwrap();
        let mut times = Vec::with_capacity(reps);
        let mut failures = 0;
        let mut widened = 0;
        for i in 0..reps {
            // Deterministic spread of start states around the nominal trajectory.
            let a = (i as f64 * 0.618_034).fract();
            let b = (i as f64 * 0.414_214).fract();
            let mut x0 = rest_state([0.3 * a, 0.4 * b, 0.5 + a]);
            x0[6] = -0.3 * b;
            x0[8] = -0.8 * a;
            let t = clock.now();
            let (outcome, fig) = ws.solve(&x0, &xf, &clock).unwrap();
            times.push((clock.now() - t).as_secs_f64() * 1e3);
            widened += usize::from(fig.attempts > 1);
            failures += usize::from(outcome != Outcome::Solved);
        }
        times.sort_by(f64::total_cmp);
        let q = |p: f64| times[((p * (reps - 1) as f64).round() as usize).min(reps - 1)];
        println!(
            "N = {n:2}: p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms  ({reps} re-solves, {failures} not solved, {widened} widened the trust region)",
            q(0.5),
            q(0.99),
            times[reps - 1]
        );
    }
}
