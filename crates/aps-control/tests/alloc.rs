//! Allocation in a flight-MPC re-solve after set-up, counted by a global allocator.
//!
//! APS's own re-solve path only overwrites preallocated buffers. Clarabel 0.11 still makes one
//! small allocation per `solve` (measured here: 1 allocation of about 400 B; an 11-node QFCP
//! re-solve, Problem 4 plus the 6-DoF QP, makes 2 allocations, 808 B). The tests pin those
//! measured figures as upper bounds so that any growth is caught.
#![allow(clippy::unwrap_used, unsafe_code, missing_docs)]

use aps_control::mpc::{FlightMpc, MpcAction, MpcSettings};
use aps_control::qfcp::{QfcpSettings, rest_state};
use aps_control::workspace::{Outcome, QfcpWorkspace};
use aps_core::clock::MonotonicClock;
use aps_core::model::Control;
use aps_core::vehicle::VehicleParams;

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count;

#[global_allocator]
static A: counting_alloc::Counting = counting_alloc::Counting;

/// The worst (allocations, bytes) of five 11-node workspace re-solves after a first one;
/// `relaxation_first: false` sends every solve through Clarabel's interior point.
fn workspace_re_solves(relaxation_first: bool) -> (u64, u64) {
    let v = VehicleParams::paper();
    let mut ws = QfcpWorkspace::new(
        &v,
        &QfcpSettings {
            nodes: 11,
            relaxation_first,
            ..QfcpSettings::paper()
        },
    )
    .unwrap();
    let clock = MonotonicClock::new();
    let xf = rest_state([0.0; 3]);
    // The first solve may size Clarabel's internals; every later one must not allocate.
    ws.solve(&rest_state([0.3, 0.4, 1.5]), &xf, &clock).unwrap();
    let mut worst = (0, 0);
    for i in 0..5 {
        let x0 = rest_state([0.3 - 0.05 * i as f64, 0.4, 1.5 - 0.1 * i as f64]);
        let ((outcome, _), allocs, bytes) = count(|| ws.solve(&x0, &xf, &clock).unwrap());
        assert_eq!(outcome, Outcome::Solved);
        worst = (worst.0.max(allocs), worst.1.max(bytes));
    }
    worst
}

#[test]
fn workspace_re_solve_allocates_nothing_and_clarabel_only_what_the_readme_says() {
    // The default path (the relaxation and the active set on one factorisation) allocates
    // nothing at all.
    let direct = workspace_re_solves(true);
    eprintln!(
        "QFCP re-solve (N = 11): at most {} allocations, {} bytes",
        direct.0, direct.1
    );
    assert_eq!(direct, (0, 0), "a re-solve allocated");
    // Through Clarabel's interior point (README: "an 11-node re-solve: 2 allocations, 808 B"):
    // Clarabel's own, at most 2 allocations and 808 bytes.
    let ip = workspace_re_solves(false);
    eprintln!(
        "QFCP re-solve (N = 11) through Clarabel: at most {} allocations, {} bytes",
        ip.0, ip.1
    );
    assert!(
        ip.0 <= 2 && ip.1 <= 808,
        "a re-solve through Clarabel allocated {} times ({} bytes)",
        ip.0,
        ip.1
    );
}

/// The worst (allocations, bytes) of the MPC's re-solves over three hops (after the first);
/// `relaxation_first: false` sends every solve through Clarabel's interior point.
fn mpc_re_solves(relaxation_first: bool) -> (u64, u64) {
    use aps_core::model::QuadModel;
    let v = VehicleParams::paper();
    let model = QuadModel::from_vehicle(&v);
    let mut settings = MpcSettings::default();
    settings.qfcp.relaxation_first = relaxation_first;
    let (n, m) = (settings.qfcp.nodes, settings.steps_per_solve);
    let mut mpc = FlightMpc::new(&v, settings).unwrap();
    let clock = MonotonicClock::new();
    let mut out: Vec<(f64, Control)> = Vec::with_capacity(n + 2);
    let accel = nalgebra::Vector3::new(0.0, 0.3, 0.0);
    let mut worst = (0u64, 0u64);
    for hop in 0..3 {
        mpc.start_hop(rest_state([0.0; 3]));
        let mut x = rest_state([0.3, 0.4, 1.5]);
        let mut k = 0;
        while k < n - 1 {
            let (action, a, b) = count(|| mpc.controls_into(k, &x, &mut out, &clock).unwrap());
            assert_ne!(action, MpcAction::Hover);
            if hop > 0 {
                worst = (worst.0.max(a), worst.1.max(b)); // the first hop warms every workspace up
            }
            for w in out.windows(2) {
                x = model.integrate_interval(&x, &w[0].1, &w[1].1, w[1].0 - w[0].0, 20, &accel);
            }
            k += m;
        }
        assert!(x.fixed_rows::<3>(0).norm() < 0.2);
    }
    worst
}

#[test]
fn mpc_re_solves_allocate_nothing_and_clarabel_only_what_the_readme_says() {
    let direct = mpc_re_solves(true);
    eprintln!(
        "MPC re-solve: at most {} allocations, {} bytes",
        direct.0, direct.1
    );
    assert_eq!(direct, (0, 0), "an MPC re-solve allocated");
    // README: through Clarabel, "at most 5 allocations, 2.0 kB" (two solves per re-solve,
    // more when the trust region has to be widened).
    let ip = mpc_re_solves(false);
    eprintln!(
        "MPC re-solve through Clarabel: at most {} allocations, {} bytes",
        ip.0, ip.1
    );
    assert!(ip.0 <= 5 && ip.1 <= 2048, "{ip:?}");
}

#[test]
fn problem4_re_solve_allocates_at_most_once_in_clarabel() {
    let v = VehicleParams::paper();
    let mut ws = QfcpWorkspace::new(
        &v,
        &QfcpSettings {
            nodes: 5,
            ..QfcpSettings::paper()
        },
    )
    .unwrap();
    let clock = MonotonicClock::new();
    let xf = rest_state([0.0; 3]);
    ws.solve(&rest_state([0.3, 0.4, 1.5]), &xf, &clock).unwrap();
    let ((outcome, _), a, b) =
        count(|| ws.solve(&rest_state([0.2, 0.4, 1.5]), &xf, &clock).unwrap());
    assert_eq!(
        outcome,
        Outcome::TooFewNodesFor6Dof,
        "5 nodes: Problem 4 only"
    );
    eprintln!("Problem 4 re-solve: {a} allocations, {b} bytes");
    assert!(a <= 1 && b <= 512, "{a} allocations, {b} bytes");
}

#[test]
fn pilot_control_steps_allocate_only_inside_clarabel_re_solves() {
    use aps_control::pilot::{Pilot, PilotSettings};
    use aps_core::model::QuadModel;
    let v = VehicleParams::paper();
    let model = QuadModel::from_vehicle(&v);
    let mut pilot = Pilot::new(&v, PilotSettings::default()).unwrap();
    let clock = MonotonicClock::new();
    let h = pilot.period();
    let accel = nalgebra::Vector3::new(0.0, 0.3, 0.0);
    let (mut tracking_allocs, mut worst_solve) = (0u64, (0u64, 0u64));
    for hop in 0..3 {
        let mut x = rest_state([0.0, 0.0, 1.0]);
        // Same distance every hop: the same node count, so the same prebuilt MPC.
        let target = rest_state([1.0, 0.5, 1.2]);
        let duration = pilot.start_hop(&x, &target).unwrap();
        for i in 0..((duration + 0.5) / h).round() as usize {
            let (out, a, b) = count(|| pilot.control(i as f64 * h, &x, &clock).unwrap());
            if hop > 0 {
                if out.solve.is_some() {
                    worst_solve = (worst_solve.0.max(a), worst_solve.1.max(b));
                } else {
                    tracking_allocs += a;
                }
            }
            x = model.rk4_step(&x, &out.control, &out.control, h, &accel);
        }
        let e = (x.fixed_rows::<3>(0) - target.fixed_rows::<3>(0)).norm();
        assert!(e < 0.05, "hop {hop} ends {e} m off");
    }
    eprintln!(
        "pilot: tracking steps {tracking_allocs} allocations; re-solves at most {worst_solve:?}"
    );
    // The 200 Hz tracking steps allocate nothing, nor do re-solves settled by the direct KKT
    // solve (all of these: no infeasible trust region to hand to Clarabel).
    assert_eq!(tracking_allocs, 0);
    assert_eq!(worst_solve, (0, 0), "a pilot re-solve allocated");
}
