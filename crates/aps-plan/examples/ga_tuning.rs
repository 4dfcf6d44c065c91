//! Gap and time of the default planner against its kick budget (a tuning aid), on proven
//! optima of the paper's row (N flowers uniform in 100 m × 10 m, start (0, 5)).
//!
//! ```sh
//! cargo run --release --example ga_tuning -- 100                    # seeds 100..111, free end
//! cargo run --release --example ga_tuning -- 150 --timing-set        # the exact solver's set:
//! #   seeds 0..10, free end and fixed end (100, 5), as `exact_timing -- 150 --seeds 10`
//! cargo run --release --example ga_tuning -- 150 --timing-set --kicks 2,20,50
//! cargo run --release --example ga_tuning -- 150 --timing-set --kicks default --effort quick
//! ```
//! Every row's gap is printed for the last budget, then per budget the median and worst.
//! `--effort thorough` (default) or `quick` picks the starts ([`aps_plan::Effort`]); `--kicks`
//! counts kicks per start.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use nalgebra::Point3;

use aps_core::flowers::{FieldBounds, FlowerMap};
use aps_plan::Effort;
use aps_plan::exact::{ExactSettings, HeldKarp};
use aps_plan::ga::{Memetic, MemeticSettings, PaperGa, PaperGaSettings};
use aps_plan::prelude::*;

fn main() {
    let mut n = 100usize;
    let mut timing_set = false;
    let mut effort = Effort::Thorough;
    let mut per_n: Vec<Option<u64>> = vec![Some(0), Some(1), Some(2), Some(3), Some(5), Some(10)];
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--timing-set" => timing_set = true,
            "--effort" => {
                effort = match args.next().as_deref() {
                    Some("quick") => Effort::Quick,
                    Some("thorough") => Effort::Thorough,
                    other => {
                        eprintln!("--effort thorough|quick, got {other:?}");
                        std::process::exit(2)
                    }
                }
            }
            "--kicks" => {
                per_n = args
                    .next()
                    .expect("--kicks A,B,…")
                    .split(',')
                    .map(|s| match s {
                        "default" => None,
                        s => Some(s.parse().expect("kicks per flower are integers")),
                    })
                    .collect()
            }
            s => n = s.parse().expect("N is an integer"),
        }
    }
    let exact = HeldKarp::new(ExactSettings {
        time_limit: Some(std::time::Duration::from_secs(60)),
        ..ExactSettings::default()
    })
    .unwrap();
    let rows: Vec<(u64, Option<Point3<f64>>)> = if timing_set {
        [None, Some(Point3::new(100.0, 5.0, 0.2))]
            .into_iter()
            .flat_map(|end| (0..10).map(move |s| (s, end)))
            .collect()
    } else {
        (100..111).map(|s| (s, None)).collect()
    };
    let problems: Vec<(String, PathProblem, f64)> = rows
        .iter()
        .filter_map(|&(seed, end)| {
            let map = FlowerMap::uniform(n, FieldBounds::PAPER_ROW, 0.2, seed).unwrap();
            let p = PathProblem::from_map(&map, Point3::new(0.0, 5.0, 0.2), end).unwrap();
            let r = exact.solve(&p).unwrap();
            let label = format!(
                "{} seed {seed}",
                if end.is_some() { "fixed" } else { "free" }
            );
            if r.status != Status::Optimal {
                println!("{label}: not proven in 60 s, left out");
            }
            (r.status == Status::Optimal).then_some((label, p, r.length))
        })
        .collect();
    println!("{} proven instances at N = {n}", problems.len());
    let t_ga: f64 = problems
        .iter()
        .map(|(_, p, _)| {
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
    for (b, per) in per_n.iter().enumerate() {
        let mut gaps = Vec::new();
        let mut times = Vec::new();
        for (label, p, opt) in &problems {
            let r = Memetic::new(MemeticSettings {
                kicks: per.map(|k| k * n as u64),
                effort,
                ..MemeticSettings::default()
            })
            .unwrap()
            .solve(p)
            .unwrap();
            let gap = 100.0 * (r.length / opt - 1.0);
            if b + 1 == per_n.len() {
                println!(
                    "  {label}: optimum {opt:.4}, planner {:.4}, gap {gap:.3}%",
                    r.length
                );
            }
            gaps.push(gap);
            times.push(r.stats.seconds * 1e3);
        }
        gaps.sort_by(f64::total_cmp);
        times.sort_by(f64::total_cmp);
        let k = gaps.len() / 2;
        let name = per.map_or("default".to_string(), |k| format!("{k}·N"));
        println!(
            "kicks {name}: median gap {:.3}% (max {:.3}%), median time {:.2} ms",
            gaps[k],
            gaps[gaps.len() - 1],
            times[k]
        );
    }
}
