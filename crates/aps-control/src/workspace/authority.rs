//! What a plan may ask of the vehicle: the roll and pitch authority at hover under the plan's
//! bounds, and the motor floors.

use super::*;

/// The share of the torque authority the fitted reference may call on
/// ([`QfcpSettings::fit_reference`]); the rest is left to the feedback and the wind. With the
/// whole authority the 2 kg frame of `data/vehicles/` crashed in a 100-flower mission (seed
/// 0, 61 flowers); with half, every vehicle there pollinates 98–100.
pub const REACH_SHARE: f64 = 0.5;

/// The roll and pitch angular accelerations (rad/s²) a plan for `vehicle` under `settings`'
/// bounds can command at hover (see [`QfcpWorkspace::torque_authority`]).
pub fn plan_torque_authority(
    vehicle: &impl VehicleSpec,
    settings: &QfcpSettings,
) -> Result<[f64; 2], ControlError> {
    let vehicle = vehicle.checked()?;
    let mixer = *vehicle.mixer();
    let vehicle: &VehicleParams = &vehicle;
    let model = QuadModel::from_vehicle(vehicle);
    let (f_min, _) = plan_floors(&model, &mixer, settings);
    Ok(torque_authority(
        &model,
        &mixer,
        vehicle.f_max,
        &f_min,
        settings.bounds,
    ))
}

/// The least thrust (N) a plan for `vehicle` under `settings` gives any motor: the smallest of
/// the motor floors with [`Bounds::Motor`], `None` with [`Bounds::Paper`].
pub fn plan_motor_floor(
    vehicle: &impl VehicleSpec,
    settings: &QfcpSettings,
) -> Result<Option<f64>, ControlError> {
    let vehicle = vehicle.checked()?;
    let mixer = *vehicle.mixer();
    let model = QuadModel::from_vehicle(&vehicle);
    let (f_min, _) = plan_floors(&model, &mixer, settings);
    Ok((settings.bounds == Bounds::Motor).then(|| f_min.min()))
}

/// Each motor's thrust at hover (N), from the inverse mixer.
pub(super) fn hover_forces(model: &QuadModel, mixer: &aps_core::vehicle::Mixer) -> Vector4<f64> {
    mixer.forces_from_controls(&Control::new(model.mass * model.gravity, 0.0, 0.0, 0.0))
}

/// The least motor thrusts of the 6-DoF plan and the least vertical thrust of Problem 4.
pub(super) fn plan_floors(
    model: &QuadModel,
    mixer: &aps_core::vehicle::Mixer,
    settings: &QfcpSettings,
) -> (Vector4<f64>, f64) {
    match settings.bounds {
        Bounds::Motor => (
            hover_forces(model, mixer).map(|h| settings.motor_floor * h.max(0.0)),
            settings.motor_floor * model.mass * model.gravity,
        ),
        Bounds::Paper => (Vector4::zeros(), 0.0),
    }
}

/// Roll and pitch angular accelerations (rad/s²) available at hover within the plan's bounds,
/// total thrust unchanged: with motor bounds each motor moves by up to the smaller of its
/// margins to F_max and to its floor, and u2 (u3) gains Σ|M₂ᵢ|·δᵢ (Σ|M₃ᵢ|·δᵢ) of the mixer
/// rows; with the paper's bounds |u2|, |u3| ≤ 20 N. φ̈ = l·u2/Ix, θ̈ = l·u3/Iy.
pub(super) fn torque_authority(
    model: &QuadModel,
    mixer: &aps_core::vehicle::Mixer,
    f_max: f64,
    f_min: &Vector4<f64>,
    bounds: Bounds,
) -> [f64; 2] {
    let (u2, u3) = match bounds {
        Bounds::Paper => (20.0, 20.0),
        Bounds::Motor => {
            let hover = hover_forces(model, mixer);
            let m = mixer.matrix();
            let (mut u2, mut u3) = (0.0, 0.0);
            for i in 0..4 {
                let d = (f_max - hover[i]).min(hover[i] - f_min[i]).max(0.0);
                u2 += m[(1, i)].abs() * d;
                u3 += m[(2, i)].abs() * d;
            }
            (u2, u3)
        }
    };
    let l = model.arm_length;
    [l * u2 / model.ix, l * u3 / model.iy]
}
