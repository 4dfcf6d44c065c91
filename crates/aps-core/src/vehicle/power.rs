//! The electrical power a vehicle draws for its rotors' thrust (momentum theory), for the
//! battery of a mission (the state of charge, the reserve to return at).
//!
//! Each rotor producing thrust T ≥ 0 through a disc of area A = π r² draws
//! P = T^{3/2} / (FM · √(2 ρ A)) (ideal induced power T·√(T / (2ρA)) over the figure of merit
//! FM). It is applied to the thrust each motor actually gives, in hover and in forward flight
//! alike: forward flight costs through the thrust it takes to tilt and beat the drag (the
//! induced-power relief of forward speed is neglected, which overstates cruise power by a few
//! per cent at the speeds flown here). The constants: sea-level air, [`AIR_DENSITY`]; a figure
//! of merit of [`FIGURE_OF_MERIT`] (small fixed-pitch propellers measure 0.5–0.7, Leishman,
//! *Principles of Helicopter Aerodynamics*, 2006, ch. 2); the rotor radius
//! [`ROTOR_REACH`] × the hub's distance from the centre of mass (a 10-inch propeller on the
//! paper's 0.2 m arms; the Crazyflie's 23 mm propellers on its 40 mm arms). Motor and
//! speed-controller losses are in the figure of merit. The paper's vehicle hovers at 38.7 W.

use nalgebra::Vector4;

use super::VehicleParams;

/// Air density (kg/m³): sea level, 15 °C.
pub const AIR_DENSITY: f64 = 1.225;

/// The rotors' figure of merit (ideal over actual power), motor losses included.
pub const FIGURE_OF_MERIT: f64 = 0.6;

/// How far a rotor disc reaches beyond its hub, as a fraction of the farthest hub's distance
/// from the centre of mass (the propeller radius).
pub const ROTOR_REACH: f64 = 0.5;

/// The farthest rotor hub's distance from the centre of mass (m).
pub fn farthest_hub(v: &VehicleParams) -> f64 {
    v.rotors
        .iter()
        .map(|r| r.position.norm())
        .fold(0.0, f64::max)
}

/// A rotor's radius (m): [`ROTOR_REACH`] × the farthest hub's distance from the centre of mass.
pub fn rotor_radius(v: &VehicleParams) -> f64 {
    farthest_hub(v) * ROTOR_REACH
}

/// The power one rotor of radius `radius` (m) draws for thrust `thrust` (N): W.
pub fn rotor_power(thrust: f64, radius: f64) -> f64 {
    let area = std::f64::consts::PI * radius * radius;
    let t = thrust.max(0.0);
    t * t.sqrt() / (FIGURE_OF_MERIT * (2.0 * AIR_DENSITY * area).sqrt())
}

/// The power the vehicle draws for the motor forces `forces` (N): W.
pub fn electric_power(v: &VehicleParams, forces: &Vector4<f64>) -> f64 {
    let r = rotor_radius(v);
    forces.iter().map(|f| rotor_power(*f, r)).sum()
}

/// The power the vehicle draws in hover (its weight shared by its four rotors): W.
pub fn hover_power(v: &VehicleParams) -> f64 {
    let per = v.mass * crate::state::GRAVITY / 4.0;
    4.0 * rotor_power(per, rotor_radius(v))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_vehicle_hovers_at_about_39_w_and_power_grows_as_thrust_to_the_1_5() {
        let v = VehicleParams::paper();
        let p = hover_power(&v);
        assert!((p - 38.7).abs() < 0.05, "{p} W");
        let r = rotor_radius(&v);
        // Twice the thrust: 2^1.5 the power; none for none (or a negative command).
        let ratio = rotor_power(2.0, r) / rotor_power(1.0, r);
        assert!((ratio - 2f64.powf(1.5)).abs() < 1e-12);
        assert_eq!(rotor_power(0.0, r), 0.0);
        assert_eq!(rotor_power(-1.0, r), 0.0);
        let hover = Vector4::repeat(v.mass * crate::state::GRAVITY / 4.0);
        assert!((electric_power(&v, &hover) - p).abs() < 1e-9);
    }
}
