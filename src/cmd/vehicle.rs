//! `aps vehicle`: load a vehicle (preset, URDF or TOML) and print its parameters and derived
//! figures.

use std::io::Write;
use std::process::ExitCode;

use anyhow::Result;

use aps::core::vehicle::VehicleParams;

#[derive(clap::Args, Debug)]
pub struct VehicleArgs {
    /// A preset name (paper, crazyflie), a .urdf file or a .toml file.
    #[arg(default_value = "paper")]
    pub vehicle: String,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: VehicleArgs) -> Result<ExitCode> {
    let (v, notes) = VehicleParams::load(&a.vehicle)?;
    let d = v.derived()?;
    let inertia = v.inertia;
    // The pilot's defaults for this vehicle (a mission configuration may set them).
    let pilot = aps::control::pilot::PilotSettings::default();
    let control = pilot.control_figures(&aps::core::vehicle::Vehicle::new(v.clone())?);
    // The tracker designed for this vehicle.
    let tracker = aps::control::tracker::Tracker::new(&v, pilot.tracker);
    // The envelope in the default mission's wind, and the `--wind` steady wind it holds (the
    // gusts of `aps mission --wind W` are `GUST_PER_WIND`·W).
    let wind = aps::sim::mission::MissionSettings::default().sim.wind;
    let env = v.envelope(wind.steady.norm(), wind.gust_std);
    let max_cli_wind =
        env.max_design_wind / (1.0 + aps::core::vehicle::GUST_SIGMAS * aps::config::GUST_PER_WIND);
    if a.json {
        let obj = serde_json::json!({
            "name": v.name,
            "mass_kg": v.mass,
            "inertia_kg_m2": [[inertia[(0,0)], inertia[(0,1)], inertia[(0,2)]],
                              [inertia[(1,0)], inertia[(1,1)], inertia[(1,2)]],
                              [inertia[(2,0)], inertia[(2,1)], inertia[(2,2)]]],
            "arm_length_m": v.arm_length,
            "rotors": v.rotors.iter().map(|r| serde_json::json!({
                "position_m": [r.position.x, r.position.y, r.position.z], "spin": r.spin })).collect::<Vec<_>>(),
            "f_max_n": v.f_max,
            "kappa_m": v.kappa,
            "motor_time_constant_s": v.motor_time_constant,
            "drag_linear": [v.drag_linear.x, v.drag_linear.y, v.drag_linear.z],
            "drag_quadratic": [v.drag_quadratic.x, v.drag_quadratic.y, v.drag_quadratic.z],
            "weight_n": d.weight,
            "hover_thrust_per_motor_n": d.hover_thrust_per_motor,
            "hover_throttle": d.hover_throttle,
            "thrust_to_weight": d.thrust_to_weight,
            "max_level_tilt_deg": d.max_level_tilt.map(f64::to_degrees),
            "angular_acceleration_rad_s2": d.angular_acceleration,
            "control": control.as_ref().ok().map(|c| serde_json::json!({
                "dt_s": c.dt, "steps_per_solve": c.steps_per_solve,
                "resolve_interval_s": c.dt * c.steps_per_solve as f64,
                "turn_per_node_rad": c.turn_per_node,
                "trust_angle_rad": c.trust_angle, "trust_thrust_n": c.trust_thrust,
                "trust_thrust_derived": c.trust_thrust_derived,
                "reference_authority_rad_s2": c.reference_authority,
                "motor_bounds_n": c.motor_floor.map(|f| [f, v.f_max]) })),
            "tracker": tracker.as_ref().ok().map(|t| serde_json::json!({
                "rate_hz": pilot.tracker.rate_hz,
                "z_gain_n_per_m": t.gain()[(0, 2)],
                "roll_gain_n_per_rad": t.gain()[(1, aps::core::model::ATT)],
                "y_gain_n_per_m": t.gain()[(1, 1)] })),
            "control_error": control.as_ref().err().map(|e| e.to_string()),
            "envelope": {
                "default_wind": env,
                "holds_default_wind": env.holds(),
                "max_design_wind_m_s": env.max_design_wind.is_finite().then_some(env.max_design_wind),
                "max_mission_wind_m_s": max_cli_wind.is_finite().then_some(max_cli_wind),
            },
            "assumptions": notes,
        });
        println!("{}", serde_json::to_string_pretty(&obj)?);
        return Ok(ExitCode::SUCCESS);
    }
    let mut out = std::io::stdout().lock();
    writeln!(out, "vehicle            {}", v.name)?;
    writeln!(out, "mass               {:.6} kg", v.mass)?;
    writeln!(
        out,
        "inertia (diag)     Ix {:.4e}  Iy {:.4e}  Iz {:.4e} kg·m²",
        inertia[(0, 0)],
        inertia[(1, 1)],
        inertia[(2, 2)]
    )?;
    let off = inertia[(0, 1)]
        .abs()
        .max(inertia[(0, 2)].abs())
        .max(inertia[(1, 2)].abs());
    if off > 0.0 {
        writeln!(out, "inertia (off-diag) max |I_ij| {off:.4e} kg·m²")?;
    }
    writeln!(out, "arm length         {:.4} m", v.arm_length)?;
    writeln!(
        out,
        "rotors             #   x (m)     y (m)     z (m)   spin"
    )?;
    for (i, r) in v.rotors.iter().enumerate() {
        writeln!(
            out,
            "                   {}  {:+.4}   {:+.4}   {:+.4}   {:+}",
            i + 1,
            r.position.x,
            r.position.y,
            r.position.z,
            r.spin
        )?;
    }
    writeln!(out, "F_max per motor    {:.4} N", v.f_max)?;
    writeln!(out, "kappa              {:.5} m", v.kappa)?;
    writeln!(out, "motor time const.  {:.4} s", v.motor_time_constant)?;
    writeln!(
        out,
        "drag (linear)      [{:.3}, {:.3}, {:.3}] N·s/m",
        v.drag_linear.x, v.drag_linear.y, v.drag_linear.z
    )?;
    writeln!(out, "--- derived ---")?;
    writeln!(out, "weight             {:.4} N", d.weight)?;
    let h = d.hover_thrust_per_motor;
    writeln!(
        out,
        "hover thrust/motor {:.4} {:.4} {:.4} {:.4} N",
        h[0], h[1], h[2], h[3]
    )?;
    writeln!(
        out,
        "hover throttle     {:.1} % of F_max",
        100.0 * d.hover_throttle
    )?;
    writeln!(out, "thrust-to-weight   {:.3}", d.thrust_to_weight)?;
    match d.max_level_tilt {
        Some(t) => writeln!(out, "max level tilt     {:.1}°", t.to_degrees())?,
        None => writeln!(
            out,
            "WARNING            the motors cannot lift this vehicle (thrust-to-weight < 1)"
        )?,
    }
    writeln!(
        out,
        "attitude authority {:.1} rad/s² (roll/pitch by differential thrust at hover)",
        d.angular_acceleration
    )?;
    writeln!(out, "--- control (defaults for this vehicle) ---")?;
    match &control {
        Ok(c) => {
            let (lo, hi) = aps::control::pilot::DT_RANGE;
            writeln!(
                out,
                "QFCP node step     {:.3} s (the largest in [{lo}, {hi}] s with ½·α·dt² ≤ {} rad: {:.2} rad)",
                c.dt,
                aps::control::pilot::MAX_TURN_PER_NODE,
                c.turn_per_node
            )?;
            writeln!(
                out,
                "re-solve every     {} node steps ({:.2} s; the paper re-solves every {} s)",
                c.steps_per_solve,
                c.dt * c.steps_per_solve as f64,
                aps::control::pilot::RESOLVE_INTERVAL
            )?;
            writeln!(
                out,
                "trust regions      δX = {:.3} rad (the linearisation's accuracy: any vehicle), δU = {:.4} N ({})",
                c.trust_angle,
                c.trust_thrust,
                if c.trust_thrust_derived {
                    "the paper's 1 N per 0.56 kg, scaled by the weight"
                } else {
                    "as set"
                }
            )?;
            if let Some(floor) = c.motor_floor {
                writeln!(
                    out,
                    "plan bounds        each motor in [{floor:.3}, {:.3}] N: what the motors give, above {} × hover thrust (keeps attitude authority)",
                    v.f_max, pilot.qfcp.motor_floor
                )?;
            }
            if let Some([r, p]) = c.reference_authority {
                writeln!(
                    out,
                    "reference reach    roll {r:.1}, pitch {p:.1} rad/s² ({} of what the plan's bounds allow at hover): the 6-DoF reference attitude is kept where this turns the vehicle from the pinned hop ends",
                    aps::control::workspace::REACH_SHARE
                )?;
            }
        }
        Err(e) => writeln!(out, "WARNING            no pilot settings fit: {e}")?,
    }
    match &tracker {
        Ok(t) => {
            let k = t.gain();
            let ts = &pilot.tracker;
            writeln!(
                out,
                "tracker (LQR)      {} Hz on this vehicle's model{}; Bryson weights in its units (thrust {:.3} N = {}·m·g, roll/pitch moment {:.4} N = {}·F_max)",
                ts.rate_hz,
                if ts.motor_lag {
                    format!(" with its {:.3} s motor lag", v.motor_time_constant)
                } else {
                    String::new()
                },
                ts.thrust * d.weight,
                ts.thrust,
                ts.moment * v.f_max,
                ts.moment
            )?;
            writeln!(
                out,
                "                   gains: {:.3} N of thrust per m of height, {:.4} N of u2 per rad of roll, {:.4} N per m sideways",
                k[(0, 2)],
                k[(1, aps::core::model::ATT)],
                k[(1, 1)]
            )?;
        }
        Err(e) => writeln!(out, "WARNING            no tracker fits: {e}")?,
    }
    writeln!(
        out,
        "--- flight envelope (design wind = steady + 3σ gusts) ---"
    )?;
    writeln!(
        out,
        "default wind       {:.1} m/s + 3 × {:.1} m/s = {:.1} m/s: lean {:.1}°, thrust {:.0}% of Σ F_max, gust drift {:.2} mm{}",
        env.steady,
        env.gust_std,
        env.design_wind,
        env.hold_tilt.to_degrees(),
        100.0 * env.hold_throttle,
        // Millimetres: in the default wind the paper's vehicle drifts about 0.2 mm, which a
        // metre figure printed as 0.000.
        1000.0 * env.gust_drift,
        if env.holds() {
            ""
        } else {
            "  (OUTSIDE the envelope)"
        }
    )?;
    match env.limited_by {
        Some(limit) => {
            writeln!(
                out,
                "holds position up to {:.1} m/s of design wind, limited by {}",
                env.max_design_wind,
                limit.describe()
            )?;
            writeln!(
                out,
                "                   i.e. `aps mission --wind` up to {max_cli_wind:.1} m/s (gusts {}× the steady wind)",
                aps::config::GUST_PER_WIND
            )?;
        }
        None => writeln!(out, "holds position in  any wind (no drag in the model)")?,
    }
    for n in &notes {
        writeln!(out, "assumed            {n}")?;
    }
    Ok(ExitCode::SUCCESS)
}
