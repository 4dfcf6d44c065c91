//! Gap and time of the default planner against its kick budget (a tuning aid):
//! `cargo run --release --example ga_tuning -- 100`.
#![allow(clippy::unwrap_used, missing_docs)]

use nalgebra::Point3;

use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_plan::exact::{ExactSettings, HeldKarp};
use aps_plan::ga::{Memetic, MemeticSettings, PaperGa, PaperGaSettings};
use aps_plan::prelude::*;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(100);
    let exact = HeldKarp::new(ExactSettings {
        time_limit: Some(std::time::Duration::from_secs(20)),
        ..ExactSettings::default()
    })
    .unwrap();
    let problems: Vec<(PathProblem, f64)> = (0..11)
        .filter_map(|seed| {
            let map = FlowerMap::uniform(n, FieldBounds::PAPER_ROW, 0.2, 100 + seed).unwrap();
            let p = PathProblem::from_map(&map, Point3::new(0.0, 5.0, 0.2), None).unwrap();
            let r = exact.solve(&p).unwrap();
            (r.status == Status::Optimal).then_some((p, r.length))
        })
        .collect();
    println!("{} proven instances at N = {n}", problems.len());
    let t_ga: f64 = problems
        .iter()
        .map(|(p, _)| {
            PaperGa::new(PaperGaSettings::default())
                .unwrap()
                .solve(p)
                .unwrap()
                .stats
                .seconds
        })
        .sum::<f64>()
        / problems.len() as f64;
    println!("paper GA alone: mean {:.2} ms", t_ga * 1e3);
    for per in [0u64, 1, 2, 3, 5, 10] {
        let mut gaps = Vec::new();
        let mut times = Vec::new();
        for (p, opt) in &problems {
            let r = Memetic::new(MemeticSettings {
                kicks: Some(per * n as u64),
                ..MemeticSettings::default()
            })
            .unwrap()
            .solve(p)
            .unwrap();
            gaps.push(100.0 * (r.length / opt - 1.0));
            times.push(r.stats.seconds * 1e3);
        }
        gaps.sort_by(f64::total_cmp);
        times.sort_by(f64::total_cmp);
        let k = gaps.len() / 2;
        println!(
            "kicks {per}·N: median gap {:.3}% (max {:.3}%), median time {:.2} ms",
            gaps[k],
            gaps[gaps.len() - 1],
            times[k]
        );
    }
}
