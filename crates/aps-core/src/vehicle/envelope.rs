//! The flight envelope of a vehicle in wind: what holding position against the wind costs it,
//! and the largest wind it holds with margin.
//!
//! **Design wind.** w = |steady| + 3·σ_gust: the wind the vehicle meets about once in a few
//! hundred gust correlation times. **Holding position** against it takes a horizontal force
//! equal to the drag, F = c_lin·w + c_quad·w² (the larger horizontal body axis), so the vehicle
//! leans by θ = atan(F / m·g) and pushes T = √((m·g)² + F²).
//!
//! **Margins.** The lean must stay within [`MAX_HOLD_TILT`] (0.4 rad, 23°): the flight controller
//! linearises about small angles, and the lean adds to every manoeuvre's tilt. The thrust must
//! stay within [`MAX_HOLD_THROTTLE`] (75%) of Σ F_max, leaving the rest for attitude control and
//! manoeuvres. Calibrated on the fleet in `data/vehicles/` (10-flower missions, wind 4 to
//! 20 m/s with gusts 0.3× the steady wind): every vehicle that crashed in a wind it could
//! hold by these figures did so at a design-wind lean of 25° or more, except two crashes at
//! 15–18° that the in-flight recovery is for; 23° leaves margin.
//!
//! **Motor lag** enters the reaction time: a gust step of 3σ needs the thrust vector turned by
//! Δθ, which takes the motor time constant plus √(2·Δθ/α) at attitude authority α; the
//! vehicle drifts ½·(ΔF/m)·t² meanwhile ([`Envelope::gust_drift`], reported, not limited).

use serde::Serialize;

use super::VehicleParams;
use crate::state::GRAVITY;

/// Largest lean (rad) that holding position in the design wind may take: 0.4 rad (23°).
pub const MAX_HOLD_TILT: f64 = 0.4;

/// Largest share of Σ F_max that holding position in the design wind may take.
pub const MAX_HOLD_THROTTLE: f64 = 0.75;

/// Gusts count this many standard deviations in the design wind.
pub const GUST_SIGMAS: f64 = 3.0;

/// What limits a vehicle's envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EnvelopeLimit {
    /// The lean against the drag ([`MAX_HOLD_TILT`]).
    Tilt,
    /// The thrust ([`MAX_HOLD_THROTTLE`]).
    Thrust,
}

impl EnvelopeLimit {
    /// The limit in words.
    pub fn describe(self) -> String {
        match self {
            Self::Tilt => format!(
                "the lean against the drag (at most {:.0}°)",
                MAX_HOLD_TILT.to_degrees()
            ),
            Self::Thrust => format!(
                "the thrust (at most {:.0}% of the motors' total)",
                100.0 * MAX_HOLD_THROTTLE
            ),
        }
    }
}

/// A vehicle's envelope in one wind (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Envelope {
    /// Steady wind speed (m/s).
    pub steady: f64,
    /// Gust standard deviation (m/s).
    pub gust_std: f64,
    /// Design wind |steady| + 3·σ (m/s).
    pub design_wind: f64,
    /// Drag at the design wind (N).
    pub drag: f64,
    /// Lean that holds position against it (rad).
    pub hold_tilt: f64,
    /// Thrust that holds position, as a share of Σ F_max.
    pub hold_throttle: f64,
    /// Position drift while reacting to a 3σ gust step (m).
    pub gust_drift: f64,
    /// The largest design wind within both margins (m/s; infinite without drag).
    pub max_design_wind: f64,
    /// What sets `max_design_wind`, `None` when nothing does (no drag).
    pub limited_by: Option<EnvelopeLimit>,
}

impl Envelope {
    /// Whether holding position in the design wind stays within both margins.
    pub fn holds(&self) -> bool {
        self.exceeded().is_none()
    }

    /// The margin that holding position in the design wind exceeds, if any (the thrust first:
    /// a vehicle that cannot hover with margin exceeds it even in calm air).
    pub fn exceeded(&self) -> Option<EnvelopeLimit> {
        if self.hold_throttle.is_nan() || self.hold_throttle > MAX_HOLD_THROTTLE {
            Some(EnvelopeLimit::Thrust)
        } else if self.hold_tilt.is_nan() || self.hold_tilt > MAX_HOLD_TILT {
            Some(EnvelopeLimit::Tilt)
        } else {
            None
        }
    }
}

impl VehicleParams {
    /// The horizontal drag (N) at air speed `w` (m/s): the larger of the two horizontal body
    /// axes.
    pub fn horizontal_drag(&self, w: f64) -> f64 {
        // A zero coefficient contributes nothing even at an infinite speed (0·∞ is NaN).
        let term = |c: f64, v: f64| if c == 0.0 { 0.0 } else { c * v };
        let axis = |i: usize| {
            let f = term(self.drag_linear[i], w) + term(self.drag_quadratic[i], w * w);
            if f.is_nan() { f64::INFINITY } else { f }
        };
        axis(0).max(axis(1)).max(0.0)
    }

    /// The envelope in a steady wind of speed `steady` with gusts of standard deviation
    /// `gust_std` (m/s; negative or non-finite values count as their magnitude, NaN as 0).
    pub fn envelope(&self, steady: f64, gust_std: f64) -> Envelope {
        let clean = |v: f64| if v.is_nan() { 0.0 } else { v.abs() };
        let (steady, gust_std) = (clean(steady), clean(gust_std));
        let weight = self.mass * GRAVITY;
        let total = 4.0 * self.f_max;
        let design_wind = steady + GUST_SIGMAS * gust_std;
        let drag = self.horizontal_drag(design_wind);
        let hold_tilt = drag.atan2(weight);
        let hold_throttle = weight.hypot(drag) / total;
        // The largest drag each margin allows, then the wind that makes it.
        let by_tilt = weight * MAX_HOLD_TILT.tan();
        let by_thrust = ((MAX_HOLD_THROTTLE * total).powi(2) - weight * weight)
            .max(0.0)
            .sqrt();
        let (allowed, limit) = if by_tilt <= by_thrust {
            (by_tilt, EnvelopeLimit::Tilt)
        } else {
            (by_thrust, EnvelopeLimit::Thrust)
        };
        let (max_design_wind, limited_by) = if weight > MAX_HOLD_THROTTLE * total {
            (0.0, Some(EnvelopeLimit::Thrust))
        } else {
            match self.wind_for_drag(allowed) {
                Some(w) => (w, Some(limit)),
                None => (f64::INFINITY, None),
            }
        };
        let delta_f = self.horizontal_drag(design_wind) - self.horizontal_drag(steady);
        let delta_theta = (hold_tilt - self.horizontal_drag(steady).atan2(weight)).max(0.0);
        let alpha = self
            .derived()
            .map(|d| d.angular_acceleration)
            .unwrap_or(0.0);
        let reaction = self.motor_time_constant
            + if alpha > 0.0 {
                (2.0 * delta_theta / alpha).sqrt()
            } else {
                f64::INFINITY
            };
        let gust_drift = if delta_f > 0.0 {
            0.5 * delta_f / self.mass * reaction * reaction
        } else {
            0.0
        };
        Envelope {
            steady,
            gust_std,
            design_wind,
            drag,
            hold_tilt,
            hold_throttle,
            gust_drift,
            max_design_wind,
            limited_by,
        }
    }

    /// The air speed at which the horizontal drag reaches `force` (N), `None` if it never
    /// does (no drag).
    fn wind_for_drag(&self, force: f64) -> Option<f64> {
        (0..2)
            .filter_map(|i| {
                let (a, b) = (self.drag_quadratic[i], self.drag_linear[i]);
                if a > 0.0 {
                    Some((-b + (b * b + 4.0 * a * force).sqrt()) / (2.0 * a))
                } else if b > 0.0 {
                    Some(force / b)
                } else {
                    None
                }
            })
            .min_by(f64::total_cmp)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_vehicle_holds_the_default_breeze_and_not_a_gale() {
        let v = VehicleParams::paper();
        let calm = v.envelope(1.0, 0.3);
        assert!(calm.holds());
        assert!((calm.design_wind - 1.9).abs() < 1e-12);
        // Linear drag 0.1 N·s/m, weight 5.49 N: the 23° lean is reached at 23.2 m/s.
        let w = 0.56 * GRAVITY * MAX_HOLD_TILT.tan() / 0.1;
        assert!((calm.max_design_wind - w).abs() < 1e-9);
        assert_eq!(calm.limited_by, Some(EnvelopeLimit::Tilt));
        let gale = v.envelope(16.0, 4.8);
        assert!(!gale.holds());
        assert_eq!(gale.exceeded(), Some(EnvelopeLimit::Tilt));
        assert!(gale.hold_tilt > MAX_HOLD_TILT);
    }

    #[test]
    fn a_heavy_weak_vehicle_is_limited_by_thrust() {
        let mut v = VehicleParams::paper();
        v.f_max = 1.5; // Σ F_max 6 N against 5.49 N: 92% to hover
        let e = v.envelope(0.0, 0.0);
        assert!(!e.holds());
        assert_eq!(e.exceeded(), Some(EnvelopeLimit::Thrust));
        assert_eq!(e.max_design_wind, 0.0);
    }

    #[test]
    fn quadratic_drag_is_solved_and_no_drag_has_no_limit() {
        let mut v = VehicleParams::paper();
        v.drag_linear = nalgebra::Vector3::zeros();
        v.drag_quadratic = nalgebra::Vector3::new(0.01, 0.02, 0.0);
        let e = v.envelope(5.0, 1.0);
        assert!(
            (v.horizontal_drag(e.max_design_wind) - 0.56 * GRAVITY * MAX_HOLD_TILT.tan()).abs()
                < 1e-9
        );
        v.drag_quadratic = nalgebra::Vector3::zeros();
        let e = v.envelope(30.0, 10.0);
        assert!(e.holds() && e.max_design_wind.is_infinite() && e.limited_by.is_none());
        assert_eq!(e.gust_drift, 0.0);
        // Bad numbers do not panic.
        let e = VehicleParams::paper().envelope(f64::NAN, f64::INFINITY);
        assert!(!e.holds());
    }
}
