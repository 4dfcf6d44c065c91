//! `aps qfcp`: one hop's flight-control problem (3-DoF SOCP, then 6-DoF QP), validated by
//! re-simulation through the nonlinear model.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use nalgebra::Point3;

use aps::core::vehicle::VehicleParams;

use super::{parse_point3, parse_seconds, write_atomically};

#[derive(clap::Args, Debug)]
#[command(allow_negative_numbers = true)]
pub struct QfcpArgs {
    /// Start position X,Y,Z (m), at rest.
    #[arg(long, value_parser = parse_point3, default_value = "0.3,0.4,1.5")]
    pub from: Point3<f64>,
    /// End position X,Y,Z (m), at rest.
    #[arg(long, value_parser = parse_point3, default_value = "0,0,0")]
    pub to: Point3<f64>,
    /// Duration of the hop (s, at most 10⁶).
    #[arg(long, default_value_t = 2.0, value_parser = parse_seconds)]
    pub duration: f64,
    /// Number of nodes N.
    #[arg(long, default_value_t = 10)]
    pub nodes: usize,
    /// 1: minimise ∫u1² (Problem 2); 2: stay close to the 3-DoF solution (Problem 5).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub approach: u8,
    /// Vehicle: a preset (paper, crazyflie), a .urdf or a .toml file.
    #[arg(long, default_value = "paper")]
    pub vehicle: String,
    /// Constrain motor forces 0 ≤ F ≤ F_max instead of the paper's control bounds.
    #[arg(long)]
    pub motor_bounds: bool,
    /// Relinearise about the solution until it converges (beyond the paper).
    #[arg(long)]
    pub refine: bool,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write the trajectory (t, states, controls) as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write position, attitude, velocity and control profiles as one SVG sheet.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Overwrite existing --csv/--plot files.
    #[arg(long)]
    pub force: bool,
}

pub fn run(a: QfcpArgs) -> Result<ExitCode> {
    use aps::control::qfcp::{Approach, Bounds, QfcpSettings, QfcpStatus, rest_state};
    let (vehicle, notes) = VehicleParams::load(&a.vehicle)?;
    let settings = QfcpSettings {
        nodes: a.nodes,
        duration: a.duration,
        approach: if a.approach == 1 {
            Approach::One
        } else {
            Approach::Two
        },
        bounds: if a.motor_bounds {
            Bounds::Motor
        } else {
            Bounds::Paper
        },
        refine_iterations: if a.refine { 20 } else { 0 },
        ..QfcpSettings::paper()
    };
    for (path, what) in [(&a.csv, "--csv"), (&a.plot, "--plot")] {
        if let Some(p) = path
            && p.exists()
            && !a.force
        {
            bail!(
                "{} already exists ({what}); pass --force to overwrite it",
                p.display()
            );
        }
    }
    let x0 = rest_state([a.from.x, a.from.y, a.from.z]);
    let xf = rest_state([a.to.x, a.to.y, a.to.z]);
    let sol = aps::control::solve(&vehicle, &x0, &xf, &settings)?;
    let v = sol.validation;
    if a.json {
        let stage = |r: &Option<aps::control::qfcp::StageReport>| {
            r.as_ref().map(|r| serde_json::json!({"seconds": r.seconds, "iterations": r.iterations, "direct": r.direct, "held_rows": r.held_rows, "solver_status": r.solver_status}))
        };
        let obj = serde_json::json!({
            "status": match sol.status { QfcpStatus::Solved => "solved", QfcpStatus::Infeasible => "infeasible", QfcpStatus::SolverFailure => "solver_failure" },
            "reason": sol.reason,
            "objective": if sol.objective.is_finite() { Some(sol.objective) } else { None },
            "nodes": a.nodes,
            "approach": a.approach,
            "seconds": { "total": sol.seconds, "problem4": stage(&sol.problem4), "problem6": stage(&sol.problem6) },
            "trust_angle_used": sol.trust_angle_used,
            "refinements": sol.refinements.len(),
            "resim_final_position_error_m": v.map(|v| v.final_position_error),
            "resim_final_velocity_error_m_s": v.map(|v| v.final_velocity_error),
            "resim_max_deviation_m": v.map(|v| v.max_deviation),
            "assumptions": notes,
        });
        println!("{}", serde_json::to_string(&obj)?);
    } else {
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "hop        ({}, {}, {}) → ({}, {}, {}) in {} s, {} nodes, approach {}",
            a.from.x, a.from.y, a.from.z, a.to.x, a.to.y, a.to.z, a.duration, a.nodes, a.approach
        )?;
        writeln!(out, "status     {:?}", sol.status)?;
        if let Some(r) = &sol.reason {
            writeln!(out, "reason     {r}")?;
        }
        if sol.objective.is_finite() {
            writeln!(out, "J          {:.4} N²·s", sol.objective)?;
        }
        let how = |r: &aps::control::qfcp::StageReport| {
            if r.direct && r.held_rows == 0 {
                "no bound active: one KKT solve".to_string()
            } else if r.direct {
                format!("{} bounds active: active-set KKT solve", r.held_rows)
            } else {
                format!("{} interior-point iterations", r.iterations)
            }
        };
        if let Some(r) = &sol.problem4 {
            writeln!(
                out,
                "problem 4  {} in {:.2} ms ({})",
                r.solver_status,
                r.seconds * 1e3,
                how(r)
            )?;
        }
        if let Some(r) = &sol.problem6 {
            writeln!(
                out,
                "6-DoF      {} in {:.2} ms ({}), δX = {:.3} rad",
                r.solver_status,
                r.seconds * 1e3,
                how(r),
                sol.trust_angle_used
            )?;
        }
        for (i, r) in sol.refinements.iter().enumerate() {
            writeln!(
                out,
                "refine {:>2}  J {:.4}, change {:.2e}, resim final error {:.2e} m",
                i + 1,
                r.objective,
                r.change,
                r.validation.final_position_error
            )?;
        }
        if let Some(v) = v {
            writeln!(
                out,
                "resim      final position error {:.3e} m, velocity {:.3e} m/s, max deviation {:.3e} m",
                v.final_position_error, v.final_velocity_error, v.max_deviation
            )?;
        }
        writeln!(out, "time       {:.2} ms", sol.seconds * 1e3)?;
    }
    if let Some(traj) = &sol.trajectory {
        if let Some(p) = &a.csv {
            write_atomically(p, &traj.to_csv_string(), a.force)?;
            eprintln!("wrote {}", p.display());
        }
        if let Some(p) = &a.plot {
            write_atomically(p, &qfcp_sheet(traj), a.force)?;
            eprintln!("wrote {}", p.display());
        }
    } else if a.csv.is_some() || a.plot.is_some() {
        eprintln!("no trajectory to write: the problem did not solve");
    }
    if sol.status != QfcpStatus::Solved {
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}

/// Position, attitude, velocity and control profiles in one SVG sheet.
fn qfcp_sheet(t: &aps::core::trajectory::Trajectory) -> String {
    use aps::svg::{Plot, Series, Style, render};
    let colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];
    let series = |names: &[&str], f: &dyn Fn(usize, usize) -> f64| -> Vec<Series> {
        names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                Series::new(
                    *n,
                    (0..t.len()).map(|k| (t.times()[k], f(k, i))).collect(),
                    colors[i],
                    Style::Line,
                )
            })
            .collect()
    };
    let s = t.states();
    let u = t.controls();
    let plots = vec![
        Plot {
            title: "Position".into(),
            x_label: "t (s)".into(),
            y_label: "m".into(),
            log_y: false,
            series: series(&["x", "y", "z"], &|k, i| s[k][i]),
        },
        Plot {
            title: "Attitude".into(),
            x_label: "t (s)".into(),
            y_label: "rad".into(),
            log_y: false,
            series: series(&["φ", "θ", "ψ"], &|k, i| s[k][3 + i]),
        },
        Plot {
            title: "Velocity".into(),
            x_label: "t (s)".into(),
            y_label: "m/s".into(),
            log_y: false,
            series: series(&["ẋ", "ẏ", "ż"], &|k, i| s[k][6 + i]),
        },
        Plot {
            title: "Body rates".into(),
            x_label: "t (s)".into(),
            y_label: "rad/s".into(),
            log_y: false,
            series: series(&["φ̇", "θ̇", "ψ̇"], &|k, i| s[k][9 + i]),
        },
        Plot {
            title: "Thrust u1".into(),
            x_label: "t (s)".into(),
            y_label: "N".into(),
            log_y: false,
            series: series(&["u1"], &|k, _| u[k][0]),
        },
        Plot {
            title: "Moments u2..u4".into(),
            x_label: "t (s)".into(),
            y_label: "N".into(),
            log_y: false,
            series: series(&["u2", "u3", "u4"], &|k, i| u[k][1 + i]),
        },
    ];
    render(&plots, 2)
}
