//! Times the exact solver on the paper's instances: N flowers uniform in the 100 m × 10 m row,
//! start at the row's entry (0, 5), with a free end and with the fixed end (100, 5); every
//! instance is printed, then the median and the slowest per size and end.
//!
//! ```sh
//! cargo run --release --example exact_timing                 # N = 100 and 150, seeds 0..5
//! cargo run --release --example exact_timing -- 50 100 --seeds 10 --limit 60
//! cargo run --release --example exact_timing -- 150 --first-seed 1 --seeds 1 --end fixed
//! ```
//!
//! Every `optimal` is re-checked here against the default planner from three more seeds: none
//! may be shorter (a cheap independent check; the CI tests do the thorough one).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::time::Duration;

use nalgebra::Point3;

use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_plan::exact::{ExactSettings, HeldKarp};
use aps_plan::prelude::*;

fn main() {
    let mut sizes = Vec::new();
    let mut seeds = 5u64;
    let mut limit = 60.0f64;
    let mut first = 0u64;
    let mut cuts = true;
    let mut ends = vec![None, Some(Point3::new(100.0, 5.0, 0.2))];
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seeds" => seeds = args.next().and_then(|s| s.parse().ok()).expect("--seeds N"),
            "--limit" => limit = args.next().and_then(|s| s.parse().ok()).expect("--limit S"),
            "--no-cuts" => cuts = false,
            "--first-seed" => {
                first = args
                    .next()
                    .and_then(|s| s.parse().ok())
                    .expect("--first-seed S")
            }
            "--end" => {
                let e = args.next();
                ends.retain(|end: &Option<Point3<f64>>| match e.as_deref() {
                    Some("free") => end.is_none(),
                    Some("fixed") => end.is_some(),
                    _ => true,
                });
                assert!(
                    matches!(e.as_deref(), Some("free" | "fixed")),
                    "--end free|fixed"
                );
            }
            s => sizes.push(s.parse::<usize>().expect("sizes are integers")),
        }
    }
    if sizes.is_empty() {
        sizes = vec![100, 150];
    }
    let exact = HeldKarp::new(ExactSettings {
        time_limit: Some(Duration::from_secs_f64(limit)),
        cut_branching: cuts,
        ..ExactSettings::default()
    })
    .unwrap();
    println!("exact (Held–Karp) on the paper's row, time limit {limit} s per instance");
    for n in sizes {
        for &end in &ends {
            let label = if end.is_some() {
                "fixed end"
            } else {
                "free end"
            };
            let mut times = Vec::new();
            for seed in first..first + seeds {
                let map = FlowerMap::uniform(n, FieldBounds::PAPER_ROW, 0.2, seed).unwrap();
                let p = PathProblem::from_map(&map, Point3::new(0.0, 5.0, 0.2), end).unwrap();
                let r = exact.solve(&p).unwrap();
                let best_ga = (1..4)
                    .map(|s| {
                        solve(
                            &p,
                            Method::Ga,
                            &PlanSettings {
                                seed: s,
                                time_limit: None,
                                effort: None,
                            },
                        )
                        .unwrap()
                        .length
                    })
                    .fold(f64::INFINITY, f64::min);
                let lb = r.lower_bound.unwrap_or(f64::NAN);
                println!(
                    "N={n} {label} seed={seed}: {} length {:.4} bound {:.4} (gap {:.2e}) in {:.3} s, {} nodes ({} on cuts), {} 1-trees; best ga {:.4}",
                    r.status.as_str(),
                    r.length,
                    lb,
                    (r.length - lb) / r.length,
                    r.stats.seconds,
                    r.stats.nodes,
                    r.stats.cuts,
                    r.stats.iterations,
                    best_ga,
                );
                if r.status == Status::Optimal {
                    assert!(
                        best_ga >= r.length - 1e-9 * r.length,
                        "a GA path is shorter than the `optimal` one"
                    );
                    times.push(r.stats.seconds);
                } else {
                    times.push(f64::INFINITY);
                }
            }
            times.sort_by(f64::total_cmp);
            println!(
                "N={n} {label}: median {:.3} s, slowest {:.3} s over {} seeds (inf = not proven in {limit} s)",
                times[times.len() / 2],
                times[times.len() - 1],
                times.len()
            );
        }
    }
}
