//! Allocation per camera frame after the first (`perception = "images"` onboard), counted by a
//! global allocator (per thread): the frame detector keeps its binning buffers and the
//! classical detector its mask and stack, so once they have grown to a frame's size a frame
//! of that size allocates nothing. (The learned detector runs tract, which allocates its
//! tensors on every run: not bounded here.)
#![allow(clippy::unwrap_used, unsafe_code, missing_docs)]

use aps_vision::{ClassicalDetector, ClassicalSettings, FrameDetector, FrameFlower, RgbView};

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count;

#[global_allocator]
static A: counting_alloc::Counting = counting_alloc::Counting;

/// A `side` px frame of black mulch with white flowers (petals 12 px, yellow centre 4 px in
/// radius) on a grid of `every` px: 1 mm/px from 0.5 m with a 90° field of view.
fn frame(side: usize, every: usize) -> (Vec<u8>, usize) {
    let mut px = vec![0u8; 3 * side * side];
    for (i, p) in px.chunks_exact_mut(3).enumerate() {
        let (x, y) = (i % side, i / side);
        p.copy_from_slice(&[38 + (x * 7 % 5) as u8, 40 + (y * 3 % 4) as u8, 44]);
    }
    let mut n = 0;
    for cy in (every / 2..side).step_by(every) {
        for cx in (every / 2..side).step_by(every) {
            n += 1;
            for y in cy.saturating_sub(13)..(cy + 14).min(side) {
                for x in cx.saturating_sub(13)..(cx + 14).min(side) {
                    let r =
                        ((x as f64 - cx as f64).powi(2) + (y as f64 - cy as f64).powi(2)).sqrt();
                    let c: Option<[u8; 3]> = if r <= 4.0 {
                        Some([232, 196, 40])
                    } else if r <= 12.0 {
                        Some([240, 238, 230])
                    } else {
                        None
                    };
                    if let Some(c) = c {
                        px[3 * (y * side + x)..][..3].copy_from_slice(&c);
                    }
                }
            }
        }
    }
    (px, n)
}

#[test]
fn a_frame_after_the_first_allocates_nothing_with_the_classical_detector() {
    let side = 1000;
    let (px, flowers) = frame(side, 100);
    let image = RgbView::new(side, side, &px).unwrap();
    let classical = ClassicalDetector::new(ClassicalSettings::default()).unwrap();
    // A target of 2 mm/px: the 1 mm/px frame is binned 2 × 2 first.
    let mut d = FrameDetector::new(Box::new(classical), 0.002).unwrap();
    let fov = std::f64::consts::FRAC_PI_2;
    let mut out: Vec<FrameFlower> = Vec::with_capacity(4 * flowers);
    d.detect(&image, 0.5, fov, &mut out).unwrap();
    let first = out.len();
    // The frame's flowers are found (so that the count below is of a detector at work).
    assert!(
        first >= flowers * 9 / 10 && first <= flowers,
        "{first} of {flowers} found"
    );
    let mut worst = 0;
    for _ in 0..3 {
        out.clear();
        let (r, allocs, bytes) = count(|| d.detect(&image, 0.5, fov, &mut out));
        r.unwrap();
        assert_eq!(out.len(), first);
        eprintln!(
            "frame: {allocs} allocations, {bytes} bytes, {} flowers",
            out.len()
        );
        worst = worst.max(allocs);
    }
    assert_eq!(worst, 0, "a frame allocated {worst} times after the first");
}
