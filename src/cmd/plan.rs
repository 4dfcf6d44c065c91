//! `aps plan`: the visiting order over the flowers of a map.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use nalgebra::Point3;

use aps::core::flowers::FlowerMap;
use aps::plan::fleet::{FleetPlan, FleetProblem};
use aps::plan::{Effort, Method, PathProblem, PlanSettings};

use super::{parse_duration, parse_point};

#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct PlanArgs {
    /// Flower map (.csv, .geojson or .json).
    #[arg(long)]
    pub map: PathBuf,
    /// Start position X,Y[,Z] (m); default: the first flower of the map.
    #[arg(long, value_parser = parse_point)]
    pub start: Option<Point3<f64>>,
    /// End position X,Y[,Z] (m); default: none (free end).
    #[arg(long, value_parser = parse_point)]
    pub end: Option<Point3<f64>>,
    /// Planning method.
    #[arg(long, value_enum, default_value_t = Method::Ga)]
    pub method: Method,
    /// How hard the ga method searches after its GA: thorough (default: two starts, 6 kicks
    /// per flower each) or quick (one start, 2 kicks per flower: the onboard horizon's).
    #[arg(long, value_enum, conflicts_with = "drones")]
    pub effort: Option<Effort>,
    /// Random seed (GA methods; the exact solvers' first incumbent).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Time limit (s, at most 10⁶); exact methods then report the best path and bound found.
    #[arg(long, value_parser = parse_duration)]
    pub time_limit: Option<std::time::Duration>,
    /// Share the flowers among this many drones from the start point, minimising the makespan
    /// (the longest drone's time; needs --speed and --hover; plans with the ga method).
    #[arg(long, requires_all = ["speed", "hover"], value_parser = clap::value_parser!(u32).range(1..=64))]
    pub drones: Option<u32>,
    /// With --drones: cruise speed (m/s) of the time model (path length / speed).
    #[arg(long)]
    pub speed: Option<f64>,
    /// With --drones: hover time at each flower (s).
    #[arg(long)]
    pub hover: Option<f64>,
    /// With --drones: the longest a sortie may take, flight and hover (s); the drones come
    /// back to the start point for a battery swap between sorties (multi-trip).
    #[arg(long, requires = "drones")]
    pub endurance: Option<f64>,
    /// With --endurance: the time of a battery swap at the start point (s).
    #[arg(long, requires = "endurance", default_value_t = 0.0)]
    pub swap: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: PlanArgs) -> Result<ExitCode> {
    let map = FlowerMap::read(&a.map)
        .with_context(|| format!("cannot load the flower map {}", a.map.display()))?;
    let (start, start_label, flowers) = match a.start {
        Some(p) => (
            p,
            format!("({}, {}, {})", p.x, p.y, p.z),
            map.flowers().to_vec(),
        ),
        None => {
            let first = map.flowers()[0];
            (
                first.position,
                format!("flower {}", first.id),
                map.flowers()[1..].to_vec(),
            )
        }
    };
    let method = a.method;
    let time_limit = a.time_limit;
    if a.effort.is_some() && method != Method::Ga {
        anyhow::bail!(
            "--effort sets how hard the ga method searches; leave it out with --method {}",
            method.name()
        );
    }
    let positions: Vec<Point3<f64>> = flowers.iter().map(|f| f.position).collect();
    if let Some(k) = a.drones {
        if method != Method::Ga {
            anyhow::bail!(
                "--drones plans with the ga method (its single path, cut and improved); leave out --method {}",
                method.name()
            );
        }
        let problem = FleetProblem::new(
            start,
            &positions,
            a.end,
            k as usize,
            a.speed.unwrap_or(f64::NAN),
            a.hover.unwrap_or(f64::NAN),
        )?
        .with_ids(flowers.iter().map(|f| f.id).collect())?;
        let problem = match a.endurance {
            Some(e) => problem.with_batteries(e, a.swap)?,
            None => problem,
        };
        let settings = PlanSettings {
            seed: a.seed,
            time_limit,
            effort: a.effort,
        };
        let t0 = std::time::Instant::now();
        let plan = aps::plan::fleet::plan_fleet(&problem, &settings)?;
        let seconds = t0.elapsed().as_secs_f64();
        return print_fleet(&a, &start_label, &problem, &plan, seconds);
    }
    let problem = PathProblem::from_points(start, &positions, a.end)?
        .with_ids(flowers.iter().map(|f| f.id).collect())?;
    if !a.json && matches!(method, Method::Mtz) && problem.len() > 15 {
        eprintln!(
            "note: MTZ on {} flowers may run to its time limit ({} s); use --method exact for a fast proof",
            problem.len(),
            time_limit.map(|d| d.as_secs_f64()).unwrap_or(60.0)
        );
    }
    let r = aps::plan::solve(
        &problem,
        method,
        &PlanSettings {
            seed: a.seed,
            time_limit,
            effort: a.effort,
        },
    )?;
    if a.json {
        let obj = serde_json::json!({
            "method": method.name(),
            "status": r.status.as_str(),
            "length": r.length,
            "order": r.ids,
            "lower_bound": r.lower_bound,
            "seconds": r.stats.seconds,
            "iterations": r.stats.iterations,
            "nodes": r.stats.nodes,
            "cut_branches": r.stats.cuts,
            "flowers": problem.len(),
        });
        println!("{}", serde_json::to_string(&obj)?);
        return Ok(ExitCode::SUCCESS);
    }
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "map        {} ({} flowers to visit)",
        a.map.display(),
        problem.len()
    )?;
    writeln!(out, "start      {start_label}")?;
    match a.end {
        Some(e) => writeln!(out, "end        ({}, {}, {})", e.x, e.y, e.z)?,
        None => writeln!(out, "end        free (the last flower)")?,
    }
    match method {
        Method::Ga => writeln!(
            out,
            "method     ga ({} effort)",
            match a.effort.unwrap_or_default() {
                Effort::Thorough => "thorough",
                Effort::Quick => "quick",
            }
        )?,
        _ => writeln!(out, "method     {}", method.name())?,
    }
    writeln!(out, "status     {}", r.status.as_str())?;
    writeln!(out, "length     {:.3} m", r.length)?;
    if let Some(lb) = r.lower_bound {
        let gap = if r.length > 0.0 {
            100.0 * (r.length - lb) / r.length
        } else {
            0.0
        };
        writeln!(out, "bound      {lb:.3} m (gap {gap:.3}%)")?;
    }
    writeln!(
        out,
        "time       {:.4} s ({} iterations, {} nodes{})",
        r.stats.seconds,
        r.stats.iterations,
        r.stats.nodes,
        if r.stats.cuts > 0 {
            format!(", {} of them split on a cut", r.stats.cuts)
        } else {
            String::new()
        }
    )?;
    let ids: Vec<String> = r.ids.iter().map(u32::to_string).collect();
    writeln!(out, "order      {}", ids.join(" "))?;
    Ok(ExitCode::SUCCESS)
}

/// `aps plan --drones`'s output: per drone its flowers (the map's ids) and time, the makespan
/// and the bound.
fn print_fleet(
    a: &PlanArgs,
    start_label: &str,
    problem: &FleetProblem,
    plan: &FleetPlan,
    seconds: f64,
) -> Result<ExitCode> {
    let ids = |r: &[usize]| -> Vec<u32> { r.iter().map(|&i| problem.ids()[i]).collect() };
    let sortie_times = |d: &[Vec<usize>]| -> Vec<f64> {
        d.iter()
            .enumerate()
            .map(|(i, s)| problem.sortie_time(s, i + 1 == d.len()))
            .collect()
    };
    let length = |d: &[Vec<usize>]| -> f64 {
        d.iter()
            .enumerate()
            .map(|(i, s)| problem.sortie_length(s, i + 1 == d.len()))
            .sum()
    };
    if a.json {
        let drones: Vec<serde_json::Value> = plan
            .sorties
            .iter()
            .zip(&plan.times)
            .enumerate()
            .map(|(d, (s, t))| {
                let sorties: Vec<Vec<u32>> = s.iter().map(|r| ids(r)).collect();
                serde_json::json!({
                    "drone": d,
                    "sorties": sorties,
                    "sortie_times": sortie_times(s),
                    "flowers": s.iter().map(Vec::len).sum::<usize>(),
                    "length": length(s),
                    "time": t,
                })
            })
            .collect();
        let batteries = problem
            .batteries()
            .map(|b| serde_json::json!({ "endurance": b.endurance, "swap": b.swap }));
        let obj = serde_json::json!({
            "method": "ga",
            "drones": drones,
            "batteries": batteries,
            "makespan": plan.makespan,
            "lower_bound": plan.lower_bound,
            "gap": plan.gap(),
            "seconds": seconds,
            "flowers": problem.len(),
        });
        println!("{}", serde_json::to_string(&obj)?);
        return Ok(ExitCode::SUCCESS);
    }
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "map        {} ({} flowers, {} drones)",
        a.map.display(),
        problem.len(),
        problem.drones()
    )?;
    writeln!(out, "start      {start_label}")?;
    if let Some(b) = problem.batteries() {
        writeln!(
            out,
            "batteries  {} s a sortie, {} s a swap (sorties between |)",
            b.endurance, b.swap
        )?;
    }
    for (d, (s, t)) in plan.sorties.iter().zip(&plan.times).enumerate() {
        let list: Vec<String> = s
            .iter()
            .map(|r| {
                ids(r)
                    .iter()
                    .map(u32::to_string)
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .collect();
        writeln!(
            out,
            "drone {d:<3}  {t:8.1} s  {:4} flowers  {}",
            s.iter().map(Vec::len).sum::<usize>(),
            list.join(" | ")
        )?;
    }
    writeln!(out, "makespan   {:.1} s", plan.makespan)?;
    writeln!(
        out,
        "bound      {:.1} s (gap {:.1}%)",
        plan.lower_bound,
        100.0 * plan.gap()
    )?;
    writeln!(out, "time       {seconds:.3} s")?;
    Ok(ExitCode::SUCCESS)
}
