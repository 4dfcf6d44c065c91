//! Where the time of a QFCP solve goes: for the MPC re-solve (N = 11, 9, 7, paper's dt = 0.2 s)
//! and the reference hop end to end (N = 10, 400), the set-up (building both solvers), then per
//! problem its size, interior-point iterations and time per iteration, and the objective J that
//! every formulation change must keep.
//!
//! `cargo run --release --example solve_profile -- 200` (a second argument, `mpc` or `hop`,
//! runs only that part: handy under `valgrind --tool=callgrind`, whose instruction counts do not
//! vary with the machine's load as timings do).
#![allow(clippy::unwrap_used, missing_docs)]

use std::time::Instant;

use aps_control::qfcp::{QfcpSettings, rest_state, solve};
use aps_control::workspace::QfcpWorkspace;
use aps_core::clock::MonotonicClock;
use aps_core::vehicle::VehicleParams;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(100)
        .max(1);
    let only = std::env::args().nth(2).unwrap_or_default();
    if only != "hop" {
        mpc(reps);
    }
    if only != "mpc" {
        hop(reps);
    }
}

fn mpc(reps: usize) {
    let v = VehicleParams::paper();
    let clock = MonotonicClock::new();
    println!("MPC re-solve on its workspace (median of {reps}):");
    let mut x0 = rest_state([0.2, 0.35, 1.1]);
    x0[6] = -0.2;
    x0[8] = -0.8;
    let xf = rest_state([0.0; 3]);
    for n in [11, 9, 7] {
        let s = QfcpSettings {
            nodes: n,
            duration: 0.2 * (n - 1) as f64,
            ..QfcpSettings::paper()
        };
        let t = Instant::now();
        let mut ws = QfcpWorkspace::new(&v, &s).unwrap();
        let setup = t.elapsed().as_secs_f64();
        let (mut total, mut p4, mut p6) = (vec![], vec![], vec![]);
        let mut fig = None;
        for _ in 0..reps {
            let t = Instant::now();
            let (_, f) = ws.solve(&x0, &xf, &clock).unwrap();
            total.push(t.elapsed().as_secs_f64());
            p4.push(f.p4.map_or(0.0, |x| x.2));
            p6.push(f.p6.map_or(0.0, |x| x.2));
            fig = Some(f);
        }
        let fig = fig.unwrap();
        let (it4, it6) = (fig.p4.map_or(0, |x| x.1), fig.p6.map_or(0, |x| x.1));
        let (m4, m6) = (median(p4), median(p6));
        let energy: f64 = {
            let dt = ws.dt();
            let u = ws.controls();
            // Trapezoid rule: J = ∫ u1² dt.
            (0..n)
                .map(|k| {
                    let w = if k == 0 || k == n - 1 { 0.5 } else { 1.0 };
                    w * dt * u[k][0] * u[k][0]
                })
                .sum()
        };
        println!(
            "  N = {n:3}: total {:8.1} µs | set-up {:8.1} µs | P4 {it4:2} it, {:7.1} µs ({:5.1} µs/it) | 6-DoF {it6:2} it, {:7.1} µs ({:5.1} µs/it), {} attempt(s) | J = {energy:.9}",
            median(total) * 1e6,
            setup * 1e6,
            m4 * 1e6,
            m4 * 1e6 / it4.max(1) as f64,
            m6 * 1e6,
            m6 * 1e6 / it6.max(1) as f64,
            fig.attempts,
        );
    }
}

fn hop(reps: usize) {
    let v = VehicleParams::paper();
    println!("Approach 2 end to end, reference hop (0.3, 0.4, 1.5) → origin in 2 s:");
    let (x0, xf) = (rest_state([0.3, 0.4, 1.5]), rest_state([0.0; 3]));
    for n in [10, 400] {
        let s = QfcpSettings {
            nodes: n,
            ..QfcpSettings::paper()
        };
        let r = if n > 100 { reps.div_ceil(20) } else { reps };
        let (mut total, mut setup) = (vec![], vec![]);
        let mut last = None;
        for _ in 0..r {
            let t = Instant::now();
            let ws = QfcpWorkspace::new(&v, &s).unwrap();
            setup.push(t.elapsed().as_secs_f64());
            drop(ws);
            let t = Instant::now();
            last = Some(solve(&v, &x0, &xf, &s).unwrap());
            total.push(t.elapsed().as_secs_f64());
        }
        let sol = last.unwrap();
        let (p4, p6) = (sol.problem4.unwrap(), sol.problem6.unwrap());
        println!(
            "  N = {n:3}: total {:9.1} µs | set-up {:9.1} µs | P4 {:2} it, {:9.1} µs | 6-DoF {:2} it, {:9.1} µs | {:?} J = {:.9}",
            median(total) * 1e6,
            median(setup) * 1e6,
            p4.iterations,
            p4.seconds * 1e6,
            p6.iterations,
            p6.seconds * 1e6,
            sol.status,
            sol.objective,
        );
    }
}
