//! Allocation per autopilot tick after set-up, counted by a global allocator (per thread).
//!
//! The autopilot reserves its buffers in `Autopilot::new`. A tick that only flies (tracks the
//! plan, merges a camera frame into known candidates, checks an arrival) allocates nothing. A
//! tick that re-solves the flight MPC allocates only inside Clarabel (one or two small
//! allocations per solve, 404 B each, pinned in `aps-control`'s allocation tests). Decision ticks — a replan
//! of the path planner, or the first hop of a new length, which builds that length's MPC — are
//! counted and reported but not bounded here.
#![allow(clippy::unwrap_used, unsafe_code, missing_docs)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use aps_autopilot::{Command, Event};
use aps_core::camera::CameraFrame;
use aps_core::clock::MonotonicClock;
use common::Rig;
use nalgebra::Vector3;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
    static BYTES: Cell<u64> = const { Cell::new(0) };
}

fn note(bytes: usize) {
    let _ = ALLOCS.try_with(|a| a.set(a.get() + 1));
    let _ = BYTES.try_with(|b| b.set(b.get() + bytes as u64));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note(l.size());
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, s: usize) -> *mut u8 {
        note(s);
        unsafe { System.realloc(p, l, s) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn count<R>(f: impl FnOnce() -> R) -> (R, u64, u64) {
    let (a0, b0) = (ALLOCS.with(Cell::get), BYTES.with(Cell::get));
    let r = f();
    (r, ALLOCS.with(Cell::get) - a0, BYTES.with(Cell::get) - b0)
}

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
    let h = rig.autopilot.period();
    let (mut flying, mut solving, mut deciding) = (0u64, 0u64, 0u64);
    // Flying ticks whose frame confirmed a candidate (handed to the planner).
    let mut confirming = 0u64;
    let (mut solve_allocs_max, mut decide_allocs) = (0u64, 0u64);
    for _ in 0..200 * 200 {
        let time = rig.ticks as f64 * h;
        let estimate = rig.x;
        let frame = rig.frame();
        let cf = frame.as_ref().map(|(camera, d)| CameraFrame {
            camera: *camera,
            detections: d,
        });
        let (out, allocs, bytes) =
            count(|| rig.autopilot.tick(time, &estimate, cf.as_ref(), &clock));
        let out = out.unwrap();
        let decided = rig
            .autopilot
            .events()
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
            if rig
                .autopilot
                .events()
                .iter()
                .any(|e| matches!(e, Event::Detected { .. }))
            {
                confirming += 1;
            }
            assert_eq!(
                allocs,
                0,
                "a flying tick at t = {time:.3} s made {allocs} allocations ({bytes} B); events {:?}",
                rig.autopilot.events()
            );
        }
        rig.x = rig
            .model
            .rk4_step(&rig.x, &out.control, &out.control, h, &Vector3::zeros());
        rig.ticks += 1;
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
