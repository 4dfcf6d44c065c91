//! Reproduces the paper's path-planning results (its Figures 6 and 7 and Section 6.1) and writes
//! a markdown report with SVG plots.
//!
//! ```sh
//! cargo run --release --example reproduce_planning            # writes out/plan-reproduction/
//! cargo run --release --example reproduce_planning -- --quick # fewer sizes and seeds
//! ```
//!
//! 1. Iterations the paper GA (P = 4) needs to come within 15% of the proven optimum, against N,
//!    with a least-squares fit a·N² + b beside the paper's 0.9·N² + 25.
//! 2. Run time of the paper GA, the default planner, MTZ and the fast exact solver against N.
//! 3. The path-planning MPC of Section 6.1: 100 waypoints in 100 m × 10 m, 20 m distance horizon,
//!    60 s time horizon, planning with the GA against the exact solver: total planning time and
//!    total distance over several seeds (the drone flies the plan at 1 m/s).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;
use nalgebra::Point3;

use aps::core::flowers::{FieldBounds, FlowerMap};
use aps::plan::exact::{ExactSettings, HeldKarp, Mtz, MtzSettings};
use aps::plan::ga::{PaperGa, PaperGaSettings, paper_budget};
use aps::plan::horizon::{HorizonSettings, Next, RecedingHorizon};
use aps::plan::{Method, PathProblem, PlanSettings, Status, solve};
use aps::svg::{Plot, Series, Style, render};

fn instance(n: usize, seed: u64) -> PathProblem {
    let map = FlowerMap::uniform(n, FieldBounds::PAPER_ROW, 0.2, seed).unwrap();
    PathProblem::from_map(&map, Point3::new(0.0, 5.0, 0.2), None).unwrap()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let k = v.len();
    if k % 2 == 1 {
        v[k / 2]
    } else {
        0.5 * (v[k / 2 - 1] + v[k / 2])
    }
}

fn main() -> Result<()> {
    let quick = std::env::args().any(|a| a == "--quick");
    let out_dir = PathBuf::from("out/plan-reproduction");
    std::fs::create_dir_all(&out_dir)?;
    let sizes: Vec<usize> = if quick {
        vec![4, 8, 12, 20, 30, 50]
    } else {
        vec![4, 6, 8, 10, 12, 15, 20, 30, 40, 50, 60, 80, 100, 125, 150]
    };
    let seeds: u64 = if quick { 3 } else { 5 };
    // Optima; an instance not proven in 30 s uses the best path found as its reference and is
    // counted in the table.
    let exact = HeldKarp::new(ExactSettings {
        time_limit: Some(Duration::from_secs(30)),
        ..ExactSettings::default()
    })?;
    let mut md = String::new();
    writeln!(
        md,
        "# Path-planning reproduction (paper Figures 6–7, Section 6.1)\n"
    )?;
    writeln!(
        md,
        "Instances: N flowers uniform in the 100 m × 10 m row (seeded), start (0, 5), free end; {seeds} seeds per size.\n"
    )?;

    // 1 + 2: iterations to 15% and run times.
    writeln!(
        md,
        "## GA iterations to within 15% of the optimum, and run times\n"
    )?;
    writeln!(
        md,
        "| N | proven | GA iters to 15% (median) | paper 0.9N²+25 | paper GA budget | GA gap at budget (median) | default `ga` gap (median) | t paper GA (ms) | t default (ms) | t exact (ms) | t MTZ (ms) |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|")?;
    let mut fit_pts = Vec::new();
    let mut times: [Vec<(f64, f64)>; 4] = Default::default();
    for &n in &sizes {
        let mut iters = Vec::new();
        let (mut g_paper, mut g_ours) = (Vec::new(), Vec::new());
        let (mut t_paper, mut t_ours, mut t_exact, mut t_mtz) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut proven = 0;
        for seed in 0..seeds {
            let p = instance(n, seed);
            let opt = exact.solve(&p)?;
            proven += usize::from(opt.status == Status::Optimal);
            t_exact.push(opt.stats.seconds * 1e3);
            // Long run, recording when the best first comes within 15%.
            let mut first = None;
            let target = 1.15 * opt.length;
            let mut ga = PaperGa::new(PaperGaSettings {
                seed,
                iterations: Some(20 * paper_budget(n)),
                ..PaperGaSettings::default()
            })?;
            ga.solve_observed(&p, &aps::core::clock::MonotonicClock::new(), &mut |g, l| {
                if first.is_none() && l <= target + 1e-9 {
                    first = Some(g);
                }
            })?;
            iters.push(first.map(|g| g as f64).unwrap_or(f64::NAN));
            let paper = solve(
                &p,
                Method::PaperGa,
                &PlanSettings {
                    seed,
                    time_limit: None,
                    effort: None,
                },
            )?;
            g_paper.push(100.0 * (paper.length / opt.length - 1.0));
            t_paper.push(paper.stats.seconds * 1e3);
            let ours = solve(
                &p,
                Method::Ga,
                &PlanSettings {
                    seed,
                    time_limit: None,
                    effort: None,
                },
            )?;
            g_ours.push(100.0 * (ours.length / opt.length - 1.0));
            t_ours.push(ours.stats.seconds * 1e3);
            if n <= 15 {
                let mtz = Mtz::new(MtzSettings {
                    time_limit: Some(Duration::from_secs(20)),
                    ..MtzSettings::default()
                })?
                .solve(&p)?;
                t_mtz.push(mtz.stats.seconds * 1e3);
            }
        }
        let it = median(&mut iters);
        fit_pts.push((n as f64, it));
        let mt = if t_mtz.is_empty() {
            f64::NAN
        } else {
            median(&mut t_mtz)
        };
        let row = [
            median(&mut t_paper),
            median(&mut t_ours),
            median(&mut t_exact),
            mt,
        ];
        for (k, v) in row.iter().enumerate() {
            times[k].push((n as f64, *v));
        }
        writeln!(
            md,
            "| {n} | {proven}/{seeds} | {it:.0} | {:.0} | {} | {:.1}% | {:.2}% | {:.2} | {:.2} | {:.1} | {} |",
            0.9 * (n * n) as f64 + 25.0,
            paper_budget(n),
            median(&mut g_paper),
            median(&mut g_ours),
            row[0],
            row[1],
            row[2],
            if mt.is_nan() {
                "—".to_string()
            } else {
                format!("{mt:.1}")
            }
        )?;
        eprintln!("N = {n}: done");
    }
    // Least squares for iters = a·N² + b.
    let ok: Vec<(f64, f64)> = fit_pts
        .iter()
        .copied()
        .filter(|p| p.1.is_finite())
        .collect();
    let k = ok.len() as f64;
    let (sx, sy) = ok
        .iter()
        .fold((0.0, 0.0), |(a, b), (n, y)| (a + n * n, b + y));
    let (sxx, sxy) = ok
        .iter()
        .fold((0.0, 0.0), |(a, b), (n, y)| (a + n.powi(4), b + n * n * y));
    let a = (k * sxy - sx * sy) / (k * sxx - sx * sx);
    let b = (sy - a * sx) / k;
    writeln!(
        md,
        "\nLeast-squares fit of the median iterations: **I ≈ {a:.3}·N² + {b:.1}** (paper: 0.9·N² + 25).\n"
    )?;
    writeln!(
        md,
        "MTZ was run for N ≤ 15 (20 s limit); beyond that it does not finish in useful time.\n"
    )?;

    let nmax = *sizes.last().unwrap_or(&50) as f64;
    let curve = |f: &dyn Fn(f64) -> f64| {
        (4..=nmax as usize)
            .map(|n| (n as f64, f(n as f64)))
            .collect::<Vec<_>>()
    };
    let fig6 = Plot {
        title: "Paper GA (P = 4): iterations to within 15% of optimum".into(),
        x_label: "N (waypoints)".into(),
        y_label: "iterations".into(),
        log_y: false,
        series: vec![
            Series::new(
                "measured median",
                fit_pts.clone(),
                "#1f77b4",
                Style::Markers,
            ),
            Series::new(
                format!("fit {a:.2}·N² + {b:.0}"),
                curve(&|n| a * n * n + b),
                "#1f77b4",
                Style::Line,
            ),
            Series::new(
                "paper 0.9·N² + 25",
                curve(&|n| 0.9 * n * n + 25.0),
                "#d62728",
                Style::Dashed,
            ),
        ],
    };
    let fig7 = Plot {
        title: "Run time against N".into(),
        x_label: "N (waypoints)".into(),
        y_label: "median time (ms)".into(),
        log_y: true,
        series: vec![
            Series::new(
                "paper GA (budget)",
                times[0].clone(),
                "#1f77b4",
                Style::Line,
            ),
            Series::new("default ga", times[1].clone(), "#2ca02c", Style::Line),
            Series::new(
                "exact (Held–Karp B&B)",
                times[2].clone(),
                "#9467bd",
                Style::Line,
            ),
            Series::new("MTZ (microlp)", times[3].clone(), "#d62728", Style::Line),
        ],
    };
    std::fs::write(out_dir.join("planning.svg"), render(&[fig6, fig7], 2))?;

    // 3: receding-horizon planning over the row.
    writeln!(
        md,
        "## Path-planning MPC (Section 6.1): 100 waypoints, 20 m horizon, 60 s time horizon\n"
    )?;
    writeln!(
        md,
        "| seed | inner solver | replans | planning time (ms) | max solve (ms) | total distance (m) |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|")?;
    let mpc_seeds = if quick { 2 } else { 5 };
    let mut totals = [(0.0, 0.0), (0.0, 0.0)];
    for seed in 0..mpc_seeds {
        let map = FlowerMap::uniform(100, FieldBounds::PAPER_ROW, 0.2, 1000 + seed)?;
        for (k, method) in [Method::Ga, Method::Exact].into_iter().enumerate() {
            let settings = HorizonSettings {
                method,
                plan: PlanSettings {
                    seed,
                    time_limit: None,
                    effort: None,
                },
                ..HorizonSettings::default()
            };
            let mut planner = RecedingHorizon::new(settings, map.flowers())?;
            let mut pos = Point3::new(0.0, 5.0, 0.2);
            let (mut t, mut dist) = (0.0, 0.0);
            loop {
                match planner.next(pos, t, &aps::core::clock::MonotonicClock::new())? {
                    Next::Waypoint { id, position } => {
                        let d = (position - pos).norm();
                        dist += d;
                        t += d; // 1 m/s
                        pos = position;
                        planner.mark_visited(id);
                    }
                    Next::Transit(p) => {
                        let d = (p - pos).norm();
                        dist += d;
                        t += d;
                        pos = p;
                    }
                    Next::Done => break,
                }
            }
            let s = planner.stats();
            totals[k].0 += s.solve_seconds * 1e3;
            totals[k].1 += dist;
            writeln!(
                md,
                "| {seed} | {} | {} | {:.1} | {:.2} | {:.2} |",
                method.name(),
                s.replans,
                s.solve_seconds * 1e3,
                s.max_solve_seconds * 1e3,
                dist
            )?;
        }
    }
    let ms = mpc_seeds as f64;
    writeln!(
        md,
        "\nMean over {mpc_seeds} seeds: GA {:.1} ms planning, {:.2} m; exact {:.1} ms planning, {:.2} m.\n",
        totals[0].0 / ms,
        totals[0].1 / ms,
        totals[1].0 / ms,
        totals[1].1 / ms
    )?;
    writeln!(md, "![planning figures](planning.svg)")?;
    std::fs::write(out_dir.join("README.md"), &md)?;
    println!("{md}");
    eprintln!("wrote {}", out_dir.join("README.md").display());
    Ok(())
}
