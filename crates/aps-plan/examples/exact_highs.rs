//! Times DFJ on HiGHS, the Held–Karp solver and the `dfj` method (Held–Karp for 1 s, then DFJ)
//! on the paper's row (feature `highs`):
//! `cargo run --release --features aps-plan/highs --example exact_highs -- 100 150`.
#![allow(clippy::unwrap_used, missing_docs)]

use std::time::Duration;

use nalgebra::Point3;

use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_plan::exact::{ExactSettings, HeldKarp, HighsDfj, HighsSettings};
use aps_plan::prelude::*;

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![100, 150]
    } else {
        sizes
    };
    let limit = Some(Duration::from_secs(60));
    let dfj = HighsDfj::new(HighsSettings {
        time_limit: limit,
        ..HighsSettings::default()
    })
    .unwrap();
    let hk = HeldKarp::new(ExactSettings {
        time_limit: limit,
        ..ExactSettings::default()
    })
    .unwrap();
    println!("| N | seed | DFJ on HiGHS | rounds | Held–Karp | `dfj` method | length |");
    println!("|---|---|---|---|---|---|---|");
    for n in sizes {
        for seed in 0..5 {
            let map = FlowerMap::uniform(n, FieldBounds::PAPER_ROW, 0.2, seed).unwrap();
            let p = PathProblem::from_map(&map, Point3::new(0.0, 5.0, 0.2), None).unwrap();
            let d = dfj.solve(&p).unwrap();
            let h = hk.solve(&p).unwrap();
            let settings = PlanSettings {
                time_limit: limit,
                ..PlanSettings::default()
            };
            let both = solve(&p, Method::Dfj, &settings).unwrap();
            println!(
                "| {n} | {seed} | {:.2} s ({:?}) | {} | {:.2} s ({:?}) | {:.2} s ({:?}) | {:.4} / {:.4} / {:.4} |",
                d.stats.seconds,
                d.status,
                d.stats.nodes,
                h.stats.seconds,
                h.status,
                both.stats.seconds,
                both.status,
                d.length,
                h.length,
                both.length
            );
        }
    }
}
