//! `aps plan`: the visiting order over the flowers of a map.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use nalgebra::Point3;

use aps::core::flowers::FlowerMap;
use aps::plan::{Method, PathProblem, PlanSettings};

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
    /// Random seed (GA methods; the exact solvers' first incumbent).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Time limit (s, at most 10⁶); exact methods then report the best path and bound found.
    #[arg(long, value_parser = parse_duration)]
    pub time_limit: Option<std::time::Duration>,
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
    let positions: Vec<Point3<f64>> = flowers.iter().map(|f| f.position).collect();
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
    writeln!(out, "method     {}", method.name())?;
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
