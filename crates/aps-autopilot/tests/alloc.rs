//! Allocation per autopilot tick after set-up, counted by a global allocator (per thread).
//!
//! The autopilot reserves its buffers in `Autopilot::new`. A tick that only flies (tracks the
//! plan, merges a camera frame into known candidates, checks an arrival) allocates nothing. A
//! tick that re-solves the flight MPC allocates only inside Clarabel (one or two small
//! allocations per solve, 404 B each, pinned in `aps-control`'s allocation tests). Decision
//! ticks — a replan of the path planner, or the first hop of a new length, which builds the MPC
//! workspaces that length still lacks — are counted and reported but not bounded here.
#![allow(clippy::unwrap_used, unsafe_code, missing_docs)]

mod common;

use aps_autopilot::{Command, Event};
use aps_core::clock::MonotonicClock;
use common::Rig;

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count;

#[global_allocator]
static A: counting_alloc::Counting = counting_alloc::Counting;

#[test]
fn flying_ticks_allocate_nothing_and_re_solves_only_inside_clarabel() {
    // Sixteen flowers on a jittered grid: candidates are confirmed on many flying ticks, so a
    // buffer that grew on confirmation would show.
    let flowers = (0..16)
        .map(|i| {
            let (c, r) = ((i % 8) as f64, (i / 8) as f64);
            nalgebra::Point3::new(0.4 + 0.7 * c, 1.0 + 2.0 * r + 0.2 * (c % 3.0), 0.2)
        })
        .collect();
    let mut rig = Rig::with_flowers(true, flowers);
    rig.autopilot.command(Command::Start).unwrap();
    let clock = MonotonicClock::new();
    let (mut flying, mut solving, mut deciding) = (0u64, 0u64, 0u64);
    // Flying ticks whose frame confirmed a candidate (handed to the planner).
    let mut confirming = 0u64;
    let (mut solve_allocs_max, mut decide_allocs) = (0u64, 0u64);
    for _ in 0..200 * 200 {
        // The rig's own bookkeeping (frames, the log) allocates; only the tick is counted.
        let (mut allocs, mut bytes, mut time) = (0, 0, 0.0);
        let out = rig
            .step_with(|autopilot, t, estimate, frame, tick| {
                let (out, a, b) = count(|| autopilot.tick(t, estimate, frame, &clock, tick));
                (allocs, bytes, time) = (a, b, t);
                out
            })
            .unwrap();
        let events = out.events();
        let decided = events
            .iter()
            .any(|e| matches!(e, Event::PlanChanged { .. } | Event::HopStarted { .. }));
        if decided {
            deciding += 1;
            decide_allocs += allocs;
        } else if out.solve.is_some() {
            solving += 1;
            solve_allocs_max = solve_allocs_max.max(allocs);
            // Clarabel 0.11 allocates 404 B once per solve; a re-solve is Problem 4 plus the
            // 6-DoF QP, and each trust-region retry (at most 5) solves the QP once more.
            assert!(
                allocs <= 2 * (1 + 5) && bytes <= 404 * allocs,
                "a re-solve tick at t = {time:.3} s made {allocs} allocations ({bytes} B)"
            );
        } else {
            flying += 1;
            if events.iter().any(|e| matches!(e, Event::Detected { .. })) {
                confirming += 1;
            }
            assert_eq!(
                allocs, 0,
                "a flying tick at t = {time:.3} s made {allocs} allocations ({bytes} B); events {events:?}"
            );
        }
        if out.done {
            break;
        }
    }
    assert!(rig.autopilot.is_done());
    assert!(
        flying > 2_000 && solving > 20,
        "{flying} flying, {solving} solving ticks"
    );
    assert!(
        confirming >= 3,
        "{confirming} flying ticks confirmed a candidate"
    );
    println!(
        "{flying} flying ticks ({confirming} confirming candidates): 0 allocations; \
         {solving} re-solve ticks: at most {solve_allocs_max}; \
         {deciding} decision ticks: {decide_allocs} allocations in all"
    );
}
