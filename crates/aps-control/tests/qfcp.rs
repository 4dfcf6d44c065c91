//! Behaviour of the flight controller: constraint satisfaction, re-simulation through the
//! nonlinear model, robust feasibility, infeasibility reporting and the MPC under wind.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use nalgebra::Vector3;

use aps_control::mpc::{FlightMpc, MpcAction, MpcSettings};
use aps_control::prelude::*;
use aps_control::qfcp::rest_to_rest_lower_bound;
use aps_control::workspace::{Outcome, QfcpWorkspace};
use aps_core::clock::MonotonicClock;
use aps_core::model::{QuadModel, State};
use aps_core::vehicle::VehicleParams;

fn paper() -> VehicleParams {
    VehicleParams::paper()
}

/// A seeded stream of uniform numbers in [0, 1) (a 64-bit LCG: reproducible hop sweeps).
fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn reference(nodes: usize) -> QfcpSolution {
    let s = QfcpSettings {
        nodes,
        ..QfcpSettings::paper()
    };
    solve(
        &paper(),
        &rest_state([0.3, 0.4, 1.5]),
        &rest_state([0.0; 3]),
        &s,
    )
    .unwrap()
}

#[test]
fn zero_length_hop_is_hover_with_j_equal_m2g2t() {
    let s = QfcpSettings {
        nodes: 10,
        duration: 2.0,
        ..QfcpSettings::paper()
    };
    let x = rest_state([1.0, 2.0, 3.0]);
    let sol = solve(&paper(), &x, &x, &s).unwrap();
    assert_eq!(sol.status, QfcpStatus::Solved);
    let t = sol.trajectory.as_ref().unwrap();
    let hover = 0.56 * 9.81;
    for u in t.controls() {
        assert!((u[0] - hover).abs() < 1e-5, "{u}");
        assert!(u.fixed_rows::<3>(1).norm() < 1e-5);
    }
    let j = hover * hover * 2.0;
    assert!(
        (sol.objective - j).abs() < 1e-4 * j,
        "{} vs {j}",
        sol.objective
    );
}

#[test]
fn problem4_satisfies_trapezoidal_dynamics_and_the_cone() {
    let n = 20;
    let dt = 2.0 / (n - 1) as f64;
    let mut ws = QfcpWorkspace::new(
        &paper(),
        &QfcpSettings {
            nodes: n,
            ..QfcpSettings::paper()
        },
    )
    .unwrap();
    let (outcome, _) = ws
        .solve(
            &rest_state([0.3, 0.4, 1.5]),
            &rest_state([0.0; 3]),
            &MonotonicClock::new(),
        )
        .unwrap();
    assert_eq!(outcome, Outcome::Solved);
    let (p, v, u) = ws.thrust_vectors();
    struct T<'a> {
        p: &'a [Vector3<f64>],
        v: &'a [Vector3<f64>],
        u: &'a [Vector3<f64>],
    }
    let t = T { p, v, u };
    let g = Vector3::new(0.0, 0.0, -9.81);
    for k in 0..n - 1 {
        let dp = t.p[k + 1] - t.p[k] - (t.v[k] + t.v[k + 1]) * (0.5 * dt);
        let dv: Vector3<f64> =
            t.v[k + 1] - t.v[k] - ((t.u[k] + t.u[k + 1]) / 0.56 + g * 2.0) * (0.5 * dt);
        assert!(
            dp.norm() < 1e-7 && dv.norm() < 1e-7,
            "defects {dp} {dv} at {k}"
        );
    }
    for u in t.u {
        assert!(u.norm() <= 40.0 + 1e-6 && u.z >= -1e-8);
    }
    assert!((t.u[0] - Vector3::new(0.0, 0.0, 0.56 * 9.81)).norm() < 1e-7);
}

#[test]
fn reference_scenario_at_400_nodes_resimulates_within_a_centimetre() {
    let sol = reference(400);
    assert_eq!(sol.status, QfcpStatus::Solved, "{:?}", sol.reason);
    let v = sol.validation.unwrap();
    assert!(
        v.final_position_error < 0.01,
        "final error {} m",
        v.final_position_error
    );
    // J can be no lower than the closed-form bound for a rest-to-rest hop.
    let lb = rest_to_rest_lower_bound(0.56, 9.81, Vector3::new(0.3, 0.4, 1.5), 2.0);
    assert!(
        sol.objective >= lb * (1.0 - 1e-3),
        "J {} below bound {lb}",
        sol.objective
    );
    assert!(
        sol.objective <= lb * 1.05,
        "J {} far above bound {lb}",
        sol.objective
    );
}

#[test]
fn the_papers_failing_node_counts_solve() {
    for n in [6, 7, 8, 12, 13, 20, 30] {
        let sol = reference(n);
        assert_eq!(sol.status, QfcpStatus::Solved, "N = {n}: {:?}", sol.reason);
        let t = sol.trajectory.unwrap();
        // Boundary controls are hover.
        assert!((t.controls()[0][0] - 0.56 * 9.81).abs() < 1e-5);
        assert!((t.controls()[n - 1][0] - 0.56 * 9.81).abs() < 1e-5);
    }
}

#[test]
fn approach_one_and_the_full_state_form_solve_too() {
    let x0 = rest_state([0.3, 0.4, 1.5]);
    let xf = rest_state([0.0; 3]);
    for (approach, form) in [
        (Approach::One, DeviationForm::Attitude),
        (Approach::Two, DeviationForm::FullState),
    ] {
        let s = QfcpSettings {
            nodes: 30,
            approach,
            form,
            ..QfcpSettings::paper()
        };
        let sol = solve(&paper(), &x0, &xf, &s).unwrap();
        assert_eq!(
            sol.status,
            QfcpStatus::Solved,
            "{approach:?} {form:?}: {:?}",
            sol.reason
        );
        assert!(sol.validation.unwrap().final_position_error < 0.1);
    }
}

#[test]
fn motor_bounds_keep_every_motor_force_in_range() {
    let v = paper();
    let mixer = v.validate().unwrap();
    let s = QfcpSettings {
        nodes: 40,
        bounds: Bounds::Motor,
        ..QfcpSettings::paper()
    };
    let sol = solve(&v, &rest_state([0.3, 0.4, 1.5]), &rest_state([0.0; 3]), &s).unwrap();
    assert_eq!(sol.status, QfcpStatus::Solved, "{:?}", sol.reason);
    for u in sol.trajectory.unwrap().controls() {
        let f = mixer.forces_from_controls(u);
        assert!(
            f.iter().all(|&fi| (-1e-6..=v.f_max + 1e-6).contains(&fi)),
            "{f}"
        );
    }
}

#[test]
fn refinement_converges_and_reduces_resimulation_error() {
    let x0 = rest_state([0.3, 0.4, 1.5]);
    let xf = rest_state([0.0; 3]);
    let base = QfcpSettings {
        nodes: 40,
        ..QfcpSettings::paper()
    };
    let plain = solve(&paper(), &x0, &xf, &base).unwrap();
    let refined = solve(
        &paper(),
        &x0,
        &xf,
        &QfcpSettings {
            refine_iterations: 8,
            ..base
        },
    )
    .unwrap();
    assert_eq!(refined.status, QfcpStatus::Solved);
    assert!(!refined.refinements.is_empty());
    let last = refined.refinements.last().unwrap();
    assert!(last.change < refined.refinements[0].change.max(1e-6) * 1.0001);
    assert!(
        refined.validation.unwrap().max_deviation <= plain.validation.unwrap().max_deviation * 1.05,
        "refined {:?} vs plain {:?}",
        refined.validation,
        plain.validation
    );
}

#[test]
fn too_few_nodes_and_impossible_hops_are_infeasible_with_a_reason() {
    for n in [2, 3] {
        let sol = reference(n);
        assert_eq!(sol.status, QfcpStatus::Infeasible);
        assert!(sol.reason.unwrap().contains("nodes"));
    }
    // 100 m in half a second needs far more than 40 N.
    let s = QfcpSettings {
        nodes: 10,
        duration: 0.5,
        ..QfcpSettings::paper()
    };
    let sol = solve(
        &paper(),
        &rest_state([0.0; 3]),
        &rest_state([100.0, 0.0, 0.0]),
        &s,
    )
    .unwrap();
    assert_eq!(sol.status, QfcpStatus::Infeasible);
    assert!(sol.reason.unwrap().contains("Problem 4"));
    // A vehicle that cannot hover within the bound.
    let mut heavy = paper();
    heavy.mass = 5.0;
    heavy.inertia *= 10.0;
    let sol = solve(
        &heavy,
        &rest_state([0.0; 3]),
        &rest_state([1.0, 0.0, 0.0]),
        &QfcpSettings::paper(),
    )
    .unwrap();
    assert_eq!(sol.status, QfcpStatus::Infeasible);
    assert!(sol.reason.unwrap().contains("cannot hover"));
}

#[test]
fn bad_settings_and_inputs_are_errors() {
    let x = rest_state([0.0; 3]);
    let mut nan = x;
    nan[4] = f64::NAN;
    assert!(matches!(
        solve(&paper(), &nan, &x, &QfcpSettings::paper()),
        Err(ControlError::Input(_))
    ));
    let s = QfcpSettings {
        duration: -1.0,
        ..QfcpSettings::paper()
    };
    assert!(matches!(
        solve(&paper(), &x, &x, &s),
        Err(ControlError::Setting { .. })
    ));
    let s = QfcpSettings {
        trust_angle: 0.0,
        ..QfcpSettings::paper()
    };
    assert!(matches!(
        solve(&paper(), &x, &x, &s),
        Err(ControlError::Setting { .. })
    ));
    let mut v = paper();
    v.mass = -1.0;
    assert!(matches!(
        solve(&v, &x, &x, &QfcpSettings::paper()),
        Err(ControlError::Vehicle(_))
    ));
}

/// Flies the reference hop closed loop (MPC) on the RK4 model with a steady +y wind force the
/// controller does not know; returns the final position error.
fn fly(wind_force_y: f64, steps_per_solve: usize) -> f64 {
    let v = paper();
    let model = QuadModel::from_vehicle(&v);
    let settings = MpcSettings {
        steps_per_solve,
        ..MpcSettings::default()
    };
    let n = settings.qfcp.nodes;
    let mut mpc = FlightMpc::new(&v, settings).unwrap();
    mpc.start_hop(rest_state([0.0; 3]));
    let accel = Vector3::new(0.0, wind_force_y / model.mass, 0.0);
    let mut x: State = rest_state([0.3, 0.4, 1.5]);
    let settings_m = mpc.settings().steps_per_solve;
    let mut k = 0;
    while k < n - 1 {
        let (action, us) = mpc
            .controls(k, &x, &aps_core::clock::MonotonicClock::new())
            .unwrap();
        assert_ne!(action, MpcAction::Hover);
        for w in us.windows(2) {
            x = model.integrate_interval(&x, &w[0].1, &w[1].1, w[1].0 - w[0].0, 50, &accel);
        }
        k += settings_m;
    }
    x.fixed_rows::<3>(0).norm()
}

#[test]
fn mpc_reaches_the_target_under_steady_wind_and_open_loop_does_not() {
    let wind = 0.3; // N along +y: 0.54 m/s² on the paper's vehicle
    let open = open_loop_error(wind);
    // The paper's schedule (re-solve every 0.4 s) and a faster one (every 0.2 s).
    let paper_rate = fly(wind, 2);
    let fast = fly(wind, 1);
    assert!(open > 0.5, "open loop should miss by far: {open} m");
    assert!(
        paper_rate < 0.2 && paper_rate < open / 5.0,
        "MPC (m = 2) final error {paper_rate} m, open loop {open} m"
    );
    assert!(fast < 0.1, "MPC (m = 1) final error {fast} m");
    // Without wind the MPC lands on the target.
    assert!(fly(0.0, 2) < 0.02);
}

#[test]
fn re_solve_intervals_that_do_not_divide_the_hop_work() {
    // 10 intervals re-solved every 3 or 4: the last re-solve covers a shorter remainder (this
    // once wrapped an unsigned subtraction while building the workspaces).
    for m in [3, 4, 7] {
        let e = fly(0.0, m);
        assert!(e < 0.05, "m = {m}: final error {e} m");
    }
}

fn open_loop_error(wind_force_y: f64) -> f64 {
    let v = paper();
    let model = QuadModel::from_vehicle(&v);
    let s = MpcSettings::default();
    let sol = solve(
        &v,
        &rest_state([0.3, 0.4, 1.5]),
        &rest_state([0.0; 3]),
        &s.qfcp,
    )
    .unwrap();
    let t = sol.trajectory.unwrap();
    let accel = Vector3::new(0.0, wind_force_y / model.mass, 0.0);
    let mut x = t.states()[0];
    for k in 0..t.len() - 1 {
        x = model.integrate_interval(
            &x,
            &t.controls()[k],
            &t.controls()[k + 1],
            s.dt(),
            50,
            &accel,
        );
    }
    x.fixed_rows::<3>(0).norm()
}

#[test]
fn linearisation_matches_the_nonlinear_model_to_first_order() {
    use aps_control::workspace::linearisation;
    use aps_core::model::Control;
    let model = QuadModel::from_vehicle(&paper());
    let mut x_ref = rest_state([0.1, 0.2, 1.0]);
    x_ref[3] = 0.2;
    x_ref[4] = -0.15;
    x_ref[5] = 0.3;
    let u_ref = Control::new(6.5, 0.1, -0.2, 0.05);
    let (f, g, c) = linearisation(&model, &x_ref, &u_ref);
    // At the reference the linear model is exact.
    assert!((f * x_ref + g * u_ref + c - model.derivative(&x_ref, &u_ref)).norm() < 1e-12);
    // Away from it the error falls with the square of the step (first-order accurate).
    let mut dir_x = State::zeros();
    dir_x[3] = 1.0;
    dir_x[4] = -0.7;
    dir_x[5] = 0.4;
    dir_x[7] = 0.5;
    let dir_u = Control::new(1.0, 0.3, 0.0, -0.2);
    let err = |h: f64| {
        let (x, u) = (x_ref + dir_x * h, u_ref + dir_u * h);
        (f * x + g * u + c - model.derivative(&x, &u)).norm()
    };
    let (e1, e2) = (err(1e-2), err(5e-3));
    let order = (e1 / e2).log2();
    assert!(
        (1.8..2.2).contains(&order),
        "error ratio order {order} ({e1} → {e2})"
    );
}

#[test]
fn random_rest_to_rest_hops_solve_at_every_node_count() {
    // Hops up to 5 m long lasting 1–5 s, at node counts from 6 to 400.
    let v = paper();
    let mut next = uniform(12345u64);
    let counts = [
        6, 7, 8, 9, 10, 11, 12, 13, 16, 20, 25, 30, 40, 60, 100, 200, 400,
    ];
    for hop in 0..8 {
        let dir = Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize();
        let d = dir * (5.0 * next()).max(0.1);
        let duration = 1.0 + 4.0 * next();
        let x0 = rest_state([0.0, 0.0, 3.0]);
        let xf = rest_state([d.x, d.y, 3.0 + d.z]);
        for &n in &counts {
            let s = QfcpSettings {
                nodes: n,
                duration,
                ..QfcpSettings::paper()
            };
            let sol = solve(&v, &x0, &xf, &s).unwrap();
            assert_eq!(
                sol.status,
                QfcpStatus::Solved,
                "hop {hop}: {:.2} m in {duration:.2} s with {n} nodes: {:?}",
                d.norm(),
                sol.reason
            );
        }
    }
}

#[test]
fn r9_mpc_solve_times_restart_with_every_hop() {
    // They used to be capped at the first hop's capacity and never cleared, so the pilot's
    // reported solve time stopped updating after the first hops.
    let v = paper();
    let settings = MpcSettings::default();
    let (n, m) = (settings.qfcp.nodes, settings.steps_per_solve);
    let mut mpc = FlightMpc::new(&v, settings).unwrap();
    let mut x: State = rest_state([0.3, 0.4, 1.5]);
    for hop in 0..4 {
        let target = rest_state([0.5 * hop as f64, 0.0, 1.0]);
        mpc.start_hop(target);
        assert!(mpc.solve_times().is_empty(), "hop {hop}");
        let mut solves = 0;
        let mut k = 0;
        while k < n - 1 {
            let (action, _) = mpc
                .controls(k, &x, &aps_core::clock::MonotonicClock::new())
                .unwrap();
            // Every action but keeping the plan at the hop's end is a solve.
            if action != MpcAction::KeptPlan {
                solves += 1;
            }
            k += m;
        }
        assert!(solves >= 3, "hop {hop}: {solves} solves");
        assert_eq!(mpc.solve_times().len(), solves, "hop {hop}");
        assert!(mpc.solve_times().iter().all(|&s| s > 0.0), "hop {hop}");
        assert_eq!(mpc.non_finite_solutions(), 0);
        x = target;
    }
}

#[test]
fn relaxation_first_gives_the_interior_point_answer_on_both_paths() {
    // Rest-to-rest and mid-flight hops, short (bounds and trust regions active: the active-set
    // solve holds them) and long (none active: the equality relaxation settles the problem),
    // with paper and motor bounds: the direct path must give the interior-point solver's plan
    // and outcome (infeasible hops included), and both of its kinds must be taken.
    let v = paper();
    let clock = MonotonicClock::new();
    let mut next = uniform(99u64);
    // 6-DoF plans settled with no bound held, with some held; interior-point runs.
    let (mut free, mut held, mut full) = (0usize, 0usize, 0usize);
    for hop in 0..40 {
        let d = Vector3::new(next() - 0.5, next() - 0.5, next() - 0.5) * 8.0;
        let duration = 0.8 + 3.0 * next();
        let mut x0 = rest_state([0.0, 0.0, 5.0]);
        if hop % 2 == 1 {
            // Mid-flight: moving and tilted.
            x0[3] = 0.3 * (next() - 0.5);
            x0[4] = 0.3 * (next() - 0.5);
            x0[6] = 2.0 * (next() - 0.5);
            x0[8] = 2.0 * (next() - 0.5);
        }
        let xf = rest_state([d.x, d.y, 5.0 + d.z]);
        let bounds = if hop % 4 < 2 {
            aps_control::qfcp::Bounds::Paper
        } else {
            aps_control::qfcp::Bounds::Motor
        };
        let base = QfcpSettings {
            nodes: 6 + hop % 9,
            duration,
            bounds,
            ..QfcpSettings::paper()
        };
        let mut fast = QfcpWorkspace::new(&v, &base).unwrap();
        // The interior-point path at a tighter tolerance, so that its answer is close to the
        // exact optimum the direct solves give.
        let mut slow = QfcpWorkspace::new(
            &v,
            &QfcpSettings {
                relaxation_first: false,
                tolerance: 1e-11,
                ..base.clone()
            },
        )
        .unwrap();
        let (a, fa) = fast.solve(&x0, &xf, &clock).unwrap();
        let (b, fb) = slow.solve(&x0, &xf, &clock).unwrap();
        assert_eq!(a, b, "hop {hop}: outcomes differ");
        assert!(!fb.p4_relaxed && !fb.p6_relaxed);
        assert_eq!(
            fa.attempts, fb.attempts,
            "hop {hop}: trust-region attempts differ"
        );
        if a != Outcome::Solved {
            continue;
        }
        match (fa.p6_relaxed, fa.p6_held) {
            (true, 0) => free += 1,
            (true, _) => held += 1,
            (false, _) => full += 1,
        }
        // The interior-point answer is accurate to its tolerance (1e-11 on the gap): in the
        // weakly penalised torques that leaves differences of up to ~1e-5 from the exact
        // optimum the direct solves give (2e-4 at the default 1e-8).
        for (k, (xa, xb)) in fast.states().iter().zip(slow.states()).enumerate() {
            let e = (xa - xb).amax();
            assert!(e < 5e-5, "hop {hop}, node {k}: states differ by {e}");
        }
        for (k, (ua, ub)) in fast.controls().iter().zip(slow.controls()).enumerate() {
            let e = (ua - ub).amax();
            assert!(e < 5e-5, "hop {hop}, node {k}: controls differ by {e}");
        }
    }
    eprintln!(
        "6-DoF plans: {free} with no bound active, {held} with bounds held, {full} by the interior-point solver"
    );
    assert!(free >= 3 && held >= 3, "{free} {held} {full}");
}

#[test]
fn the_reference_fit_is_a_mission_setting_and_leaves_the_coarse_reference_hop_alone() {
    // The library's defaults are the paper's method; missions fit the reference.
    assert!(!QfcpSettings::paper().fit_reference);
    assert!(PilotSettings::default().qfcp.fit_reference);
    // With the paper's bounds (282 rad/s² of authority) the 10-node reference is within reach
    // everywhere: the same J to the last bit. At 41 nodes the first node step is 0.05 s and the
    // fit trims the first tilt, changing J by less than 0.01%.
    for (nodes, change) in [(10, 0.0), (41, 1e-4)] {
        let off = reference(nodes);
        let on = solve(
            &paper(),
            &rest_state([0.3, 0.4, 1.5]),
            &rest_state([0.0; 3]),
            &QfcpSettings {
                nodes,
                fit_reference: true,
                ..QfcpSettings::paper()
            },
        )
        .unwrap();
        assert_eq!(on.status, QfcpStatus::Solved);
        let rel = (on.objective - off.objective).abs() / off.objective;
        assert!(
            rel <= change,
            "N = {nodes}: J {} vs {}",
            on.objective,
            off.objective
        );
    }
}

#[test]
fn a_reachable_reference_cuts_the_widening_re_solves() {
    // Hops as a mission flies them with motor bounds: 2 s over 0.5–3 m at dt = 0.2 s, from rest
    // or mid-flight (moving, tilted, turning). Problem 4's attitudes next to the pinned ends
    // often step faster than the vehicle can turn; fitting them into reach must cut the 6-DoF
    // attempts. The fit also moves the linearisation point, so a single hop can go either way
    // (here one 7-node hop solves only unfitted, at δX = 0.8): the solved count may differ by one.
    let v = paper();
    let clock = MonotonicClock::new();
    let mut next = uniform(7u64);
    let (mut solved, mut attempts) = ([0usize; 2], [0u32; 2]);
    for hop in 0..40 {
        let (r, a) = (0.5 + 2.5 * next(), std::f64::consts::TAU * next());
        let mut x0 = rest_state([0.0, 0.0, 2.0]);
        if hop % 2 == 1 {
            x0[3] = 0.6 * (next() - 0.5);
            x0[4] = 0.6 * (next() - 0.5);
            x0[6] = 0.2 * (next() - 0.5);
            x0[7] = 0.2 * (next() - 0.5);
            x0[9] = 1.0 * (next() - 0.5);
            x0[10] = 1.0 * (next() - 0.5);
        }
        let xf = rest_state([r * a.cos(), r * a.sin(), 2.0]);
        let nodes = 7 + 2 * (hop % 3);
        for (i, fit) in [true, false].into_iter().enumerate() {
            let s = QfcpSettings {
                nodes,
                duration: 0.2 * (nodes - 1) as f64,
                bounds: aps_control::qfcp::Bounds::Motor,
                fit_reference: fit,
                ..QfcpSettings::paper()
            };
            let mut ws = QfcpWorkspace::new(&v, &s).unwrap();
            let (outcome, fig) = ws.solve(&x0, &xf, &clock).unwrap();
            attempts[i] += fig.attempts;
            if outcome == Outcome::Solved {
                solved[i] += 1;
            }
        }
    }
    eprintln!("solved (fit, no fit): {solved:?}; 6-DoF attempts: {attempts:?}");
    assert!(solved[0] + 1 >= solved[1] && solved[0] >= 25, "{solved:?}");
    assert!(10 * attempts[0] <= 9 * attempts[1], "{attempts:?}");
}

#[test]
fn the_thrust_trust_region_scales_with_the_weight_unless_set() {
    use aps_control::qfcp::trust_thrust_for;
    assert_eq!(trust_thrust_for(0.56), 1.0);
    let cf = VehicleParams::crazyflie();
    let derived = QfcpWorkspace::new(&cf, &QfcpSettings::paper()).unwrap();
    assert!((derived.trust_thrust() - 0.027 / 0.56).abs() < 1e-12);
    let set = QfcpWorkspace::new(
        &cf,
        &QfcpSettings {
            trust_thrust: Some(0.2),
            ..QfcpSettings::paper()
        },
    )
    .unwrap();
    assert_eq!(set.trust_thrust(), 0.2);
    let bad = QfcpSettings {
        trust_thrust: Some(-1.0),
        ..QfcpSettings::paper()
    };
    assert!(bad.validate().unwrap_err().to_string().contains("δU"));
}

#[test]
fn the_last_re_solve_interval_is_flown_on_the_last_plan_unless_asked() {
    // N = 11, m = 2: re-solve instants k = 0, 2, 4, 6, 8. With `replan_last_interval` off the
    // one at k = 8 (two intervals, 0.4 s, left) keeps the plan; the hop still ends at the target
    // on the plan made at k = 6, and the workspace for 3 nodes left is never built or used.
    let v = paper();
    let clock = MonotonicClock::new();
    for (replan, expected) in [(true, 5), (false, 4)] {
        let settings = MpcSettings {
            replan_last_interval: replan,
            ..MpcSettings::default()
        };
        let (n, m) = (settings.qfcp.nodes, settings.steps_per_solve);
        let mut mpc = FlightMpc::new(&v, settings).unwrap();
        let target = rest_state([0.0; 3]);
        mpc.start_hop(target);
        let mut k = 0;
        let mut actions = Vec::new();
        while k < n - 1 {
            let (x, _) = mpc.reference(k as f64 * mpc.settings().dt());
            let x = if k == 0 {
                rest_state([0.3, 0.4, 1.5])
            } else {
                x
            };
            let (action, _) = mpc.controls(k, &x, &clock).unwrap();
            actions.push(action);
            k += m;
        }
        assert_eq!(mpc.solve_times().len(), expected, "{actions:?}");
        if !replan {
            assert_eq!(actions.last(), Some(&MpcAction::KeptPlan), "{actions:?}");
        }
        // The plan in force at the end still ends at the target.
        let (end, _) = mpc.reference(mpc.duration() - 1e-3);
        let miss = (end.fixed_rows::<3>(0) - target.fixed_rows::<3>(0)).norm();
        assert!(miss < 0.01, "{miss}");
    }
}
