//! Times the exact solver on the paper's uniform row for a few sizes (a quick check beside the
//! criterion benches): `cargo run --release --example exact_timing -- 50 100 150`.
#![allow(clippy::unwrap_used, missing_docs)]

use nalgebra::Point3;

use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_plan::exact::{ExactSettings, HeldKarp};
use aps_plan::prelude::*;

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![20, 50, 100]
    } else {
        sizes
    };
    let exact = HeldKarp::new(ExactSettings::default()).unwrap();
    for n in sizes {
        for seed in 0..3 {
            let map = FlowerMap::uniform(n, FieldBounds::PAPER_ROW, 0.2, seed).unwrap();
            let p = PathProblem::from_map(&map, Point3::new(0.0, 5.0, 0.2), None).unwrap();
            let ga = solve(&p, Method::Ga, &PlanSettings::default()).unwrap();
            let r = exact.solve(&p);
            println!(
                "N={n} seed={seed}: {:?} length {:.4} (ga {:.4}, gap {:.3}%) bound {:.4} in {:.3} s, {} nodes, {} iterations; ga {:.2} ms",
                r.status,
                r.length,
                ga.length,
                100.0 * (ga.length / r.length - 1.0),
                r.lower_bound.unwrap_or(f64::NAN),
                r.stats.seconds,
                r.stats.nodes,
                r.stats.iterations,
                ga.stats.seconds * 1e3
            );
        }
    }
}
