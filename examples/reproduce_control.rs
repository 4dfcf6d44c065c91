//! Reproduces the paper's flight-control results (Section 5.5) and writes a markdown table:
//! the reference hop at N = 10 and 400 with Approach 1 and 2, and a sweep N = 5..60, 100, 200,
//! 400, each checked against the closed-form lower bound J ≥ m²(g²T + 12‖d‖²/T³).
//!
//! ```sh
//! cargo run --release --example reproduce_control    # writes out/control-reproduction/README.md
//! ```
#![allow(clippy::unwrap_used, missing_docs)]

use std::fmt::Write as _;

use anyhow::Result;
use nalgebra::Vector3;

use aps::control::qfcp::{
    Approach, QfcpSettings, QfcpStatus, rest_state, rest_to_rest_lower_bound, solve,
};
use aps::core::vehicle::VehicleParams;

fn main() -> Result<()> {
    let v = VehicleParams::paper();
    let (x0, xf) = (rest_state([0.3, 0.4, 1.5]), rest_state([0.0; 3]));
    let lb = rest_to_rest_lower_bound(v.mass, 9.81, Vector3::new(0.3, 0.4, 1.5), 2.0);
    let mut md = String::new();
    writeln!(md, "# Flight-control reproduction (paper Section 5.5)\n")?;
    writeln!(
        md,
        "Reference hop: (0.3, 0.4, 1.5) at rest → origin at rest in 2 s, paper vehicle and bounds."
    )?;
    writeln!(
        md,
        "Closed-form lower bound J ≥ m²(g²T + 12‖d‖²/T³) = **{lb:.4} N²·s**.\n"
    )?;
    writeln!(md, "## N = 10 and 400, Approach 1 vs 2\n")?;
    writeln!(
        md,
        "| N | approach | status | J (N²·s) | J / bound | t P4 (ms) | t 6-DoF (ms) | total (ms) | resim final error (m) | max deviation (m) |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|---|")?;
    for n in [10, 400] {
        for (name, approach) in [("1", Approach::One), ("2", Approach::Two)] {
            let s = QfcpSettings {
                nodes: n,
                approach,
                ..QfcpSettings::paper()
            };
            let sol = solve(&v, &x0, &xf, &s)?;
            let val = sol.validation.unwrap();
            writeln!(
                md,
                "| {n} | {name} | {:?} | {:.4} | {:.4} | {:.2} | {:.2} | {:.2} | {:.2e} | {:.2e} |",
                sol.status,
                sol.objective,
                sol.objective / lb,
                sol.problem4.as_ref().map_or(f64::NAN, |r| r.seconds * 1e3),
                sol.problem6.as_ref().map_or(f64::NAN, |r| r.seconds * 1e3),
                sol.seconds * 1e3,
                val.final_position_error,
                val.max_deviation
            )?;
        }
    }
    writeln!(md, "\n## Sweep (Approach 2)\n")?;
    writeln!(
        md,
        "| N | status | δX used (rad) | J (N²·s) | J / bound | resim final error (m) | max deviation (m) | time (ms) |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|")?;
    let sizes: Vec<usize> = (5..=60).chain([100, 200, 400]).collect();
    for n in sizes {
        let s = QfcpSettings {
            nodes: n,
            ..QfcpSettings::paper()
        };
        let sol = solve(&v, &x0, &xf, &s)?;
        match (sol.status, sol.validation) {
            (QfcpStatus::Solved, Some(val)) => writeln!(
                md,
                "| {n} | solved | {:.2} | {:.4} | {:.4} | {:.2e} | {:.2e} | {:.2} |",
                sol.trust_angle_used,
                sol.objective,
                sol.objective / lb,
                val.final_position_error,
                val.max_deviation,
                sol.seconds * 1e3
            )?,
            _ => writeln!(
                md,
                "| {n} | {:?}: {} | | | | | | |",
                sol.status,
                sol.reason.unwrap_or_default()
            )?,
        }
    }
    let dir = std::path::Path::new("out/control-reproduction");
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join("README.md"), &md)?;
    println!("{md}");
    Ok(())
}
