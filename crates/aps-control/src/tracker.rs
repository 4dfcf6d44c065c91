//! A fast feedback layer under the flight MPC: a discrete-time LQR about hover that tracks the
//! MPC's planned trajectory between re-solves.
//!
//! The MPC re-plans only every `m·dt` (0.4 s in the paper's demo) and applies its plan open loop
//! in between. On a real or fully simulated vehicle (motor lag, drag, gusts) that open-loop
//! interval is long enough for the attitude to wander. The tracker closes the loop at the
//! controller rate (default 200 Hz):
//!
//! ```text
//! U = U_ref(t) + K · (X_ref(t) − X) + K_I · ∫ (p_ref − p) dt
//! ```
//!
//! with `X_ref`, `U_ref` sampled from the current plan ([`crate::mpc::FlightMpc::reference`])
//! and `[K K_I]` the infinite-horizon discrete LQR gain of the model linearised at hover and
//! augmented with the integral of the position error (Bryson-rule weights), computed once in
//! [`Tracker::new`]. The integral removes the steady offset a constant push (wind, drag, a mass
//! error) would leave; it is clamped (anti-windup).
//!
//! **Motor lag.** Motors follow their commands with a first-order lag τ (the vehicle's motor
//! time constant). With `motor_lag` on (the default) the design model is augmented with what
//! the motors produce, U_a⁺ = φ·U_a + (1 − φ)·U_c with φ = exp(−h/τ), and the law gains a term
//! K_U · (U_ref − Û_a), Û_a predicted from the commands as the motors take them (each force
//! within [0, F_max]). Without it a 2 kg frame with 40 ms motors oscillates in attitude and
//! crashes in about half of its 100-flower missions; with it, 99/100 (`data/vehicles/`).
//!
//! A call of [`Tracker::control`] is a few small matrix–vector products: no allocation,
//! bounded time.

use nalgebra::{SMatrix, SVector};

use aps_core::model::{ATT, Control, QuadModel, State};
use aps_core::vehicle::{VehicleParams, VehicleSpec};

use crate::ControlError;

/// Settings of the tracker: its rate and the largest deviations one would accept (Bryson's rule:
/// each weight is 1 / deviation²). The control deviations are relative to the vehicle, so one
/// set of defaults suits a 0.5 kg quadrotor and a 27 g Crazyflie alike.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerSettings {
    /// Rate of the feedback loop (Hz). Default 200.
    pub rate_hz: f64,
    /// Acceptable position deviation (m). Default 0.1.
    pub position: f64,
    /// Acceptable attitude deviation (rad). Default 0.3.
    pub attitude: f64,
    /// Acceptable velocity deviation (m/s). Default 0.3.
    pub velocity: f64,
    /// Acceptable angular-rate deviation (rad/s). Default 3.
    pub rate: f64,
    /// Acceptable thrust correction, as a fraction of the weight m·g. Default 0.35.
    pub thrust: f64,
    /// Acceptable roll and pitch input correction, as a fraction of one motor's F_max.
    /// Default 0.05.
    pub moment: f64,
    /// Acceptable yaw input correction, as a fraction of κ·F_max. Default 0.3.
    pub yaw_moment: f64,
    /// Acceptable integral of the position error (m·s); 0 turns integral action off.
    /// Default 0.1.
    pub integral: f64,
    /// Largest magnitude of each integral state (m·s, anti-windup). Default 0.5.
    pub integral_limit: f64,
    /// Design the gains for the motors' first-order lag (the vehicle's motor time constant)
    /// and compensate it: the loop then knows that a command takes effect over τ, not at once.
    /// Default on; off (or τ = 0) designs for instantaneous motors.
    pub motor_lag: bool,
}

impl Default for TrackerSettings {
    fn default() -> Self {
        Self {
            rate_hz: 200.0,
            position: 0.1,
            attitude: 0.3,
            velocity: 0.3,
            rate: 3.0,
            thrust: 0.35,
            moment: 0.05,
            yaw_moment: 0.3,
            integral: 0.1,
            integral_limit: 0.5,
            motor_lag: true,
        }
    }
}

impl TrackerSettings {
    /// Checks the settings: every figure positive and finite, the rate at most 10 kHz.
    pub fn validate(&self) -> Result<(), ControlError> {
        for (setting, v) in [
            ("tracker.rate_hz", self.rate_hz),
            ("tracker.position", self.position),
            ("tracker.attitude", self.attitude),
            ("tracker.velocity", self.velocity),
            ("tracker.rate", self.rate),
            ("tracker.thrust", self.thrust),
            ("tracker.moment", self.moment),
            ("tracker.yaw_moment", self.yaw_moment),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::Setting {
                    setting,
                    message: format!("must be positive and finite, got {v}"),
                });
            }
        }
        for (setting, v) in [
            ("tracker.integral", self.integral),
            ("tracker.integral_limit", self.integral_limit),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ControlError::Setting {
                    setting,
                    message: format!("must be ≥ 0 and finite, got {v}"),
                });
            }
        }
        if self.rate_hz > 10_000.0 {
            return Err(ControlError::Setting {
                setting: "tracker.rate_hz",
                message: format!("at most 10000 Hz, got {}", self.rate_hz),
            });
        }
        Ok(())
    }

    /// The period of the feedback loop (s).
    pub fn period(&self) -> f64 {
        1.0 / self.rate_hz
    }
}

/// The hover LQR tracker of one vehicle.
#[derive(Debug, Clone)]
pub struct Tracker {
    settings: TrackerSettings,
    gain: SMatrix<f64, 4, 12>,
    gain_i: SMatrix<f64, 4, 3>,
    /// Gain on the motors' lag: U_ref − (the controls the motors produce now, estimated).
    gain_u: SMatrix<f64, 4, 4>,
    /// exp(−h/τ) of the motor lag (0: no lag modelled).
    phi: f64,
    /// The controls the lagging motors produce now, predicted from the commands as the motors
    /// take them, within [0, F_max] (`None` until the first call, or after a reset).
    produced: Option<Control>,
    /// The vehicle's mixer and motor limit, to saturate the commands as the motors do.
    mixer: aps_core::vehicle::Mixer,
    f_max: f64,
    integral: nalgebra::Vector3<f64>,
}

/// The infinite-horizon discrete LQR gain of (ad, bd, q, r) by Riccati iteration, and the
/// spectral radius of its closed loop (over the first `active` states).
#[allow(clippy::type_complexity)]
fn lqr<const N: usize>(
    ad: &SMatrix<f64, N, N>,
    bd: &SMatrix<f64, N, 4>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, 4, 4>,
) -> Result<(SMatrix<f64, 4, N>, SMatrix<f64, N, N>), ControlError> {
    let mut p = *q;
    let mut gain = SMatrix::<f64, 4, N>::zeros();
    let mut converged = false;
    for _ in 0..200_000 {
        let btp = bd.transpose() * p;
        let Some(inv) = (r + btp * bd).try_inverse() else {
            break;
        };
        let k = inv * btp * ad;
        let next = q + ad.transpose() * p * (ad - bd * k);
        let next = (next + next.transpose()) * 0.5;
        let change = (next - p).abs().max() / next.abs().max().max(1e-300);
        p = next;
        gain = k;
        if !p.iter().all(|v| v.is_finite()) {
            break;
        }
        if change < 1e-11 {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(ControlError::Setting {
            setting: "tracker",
            message: "the LQR Riccati iteration did not converge for this vehicle and these \
                      weights; try a lower rate_hz or larger acceptable deviations"
                .into(),
        });
    }
    Ok((gain, ad - bd * gain))
}

fn spectral_radius<const N: usize>(m: SMatrix<f64, N, N>) -> f64 {
    // (Dynamic size: the fixed-size decomposition wants a typenum size.) Bounded iterations:
    // the unbounded Schur decomposition need not end on extreme inputs.
    let m = nalgebra::DMatrix::from_iterator(N, N, m.iter().copied());
    nalgebra::Schur::try_new(m, f64::EPSILON, 10_000)
        .map(|schur| {
            schur
                .complex_eigenvalues()
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max)
        })
        .unwrap_or(f64::NAN)
}

/// exp of the block matrix [[A h, B h], [0, 0]] by scaling and squaring of a Taylor series:
/// returns (A_d, B_d) of the zero-order-hold discretisation.
fn discretise(
    a: &SMatrix<f64, 12, 12>,
    b: &SMatrix<f64, 12, 4>,
    h: f64,
) -> (SMatrix<f64, 12, 12>, SMatrix<f64, 12, 4>) {
    let mut m = SMatrix::<f64, 16, 16>::zeros();
    m.fixed_view_mut::<12, 12>(0, 0).copy_from(&(a * h));
    m.fixed_view_mut::<12, 4>(0, 12).copy_from(&(b * h));
    // Scale so that the norm is below 0.5, then square back.
    let norm = m.abs().row_sum().max();
    let mut squarings = 0;
    let mut scale = 1.0;
    while norm * scale > 0.5 && squarings < 60 {
        scale *= 0.5;
        squarings += 1;
    }
    let ms = m * scale;
    let mut e = SMatrix::<f64, 16, 16>::identity();
    let mut term = SMatrix::<f64, 16, 16>::identity();
    for k in 1..=20 {
        term = term * ms / k as f64;
        e += term;
    }
    for _ in 0..squarings {
        e = e * e;
    }
    (
        e.fixed_view::<12, 12>(0, 0).into_owned(),
        e.fixed_view::<12, 4>(0, 12).into_owned(),
    )
}

impl Tracker {
    /// The tracker of `vehicle`: linearises the model at hover, discretises it at the tracker's
    /// period and solves the discrete algebraic Riccati equation by iteration.
    pub fn new(
        vehicle: &impl VehicleSpec,
        settings: TrackerSettings,
    ) -> Result<Self, ControlError> {
        settings.validate()?;
        let checked = vehicle.checked()?;
        let mixer = *checked.mixer();
        let vehicle: &VehicleParams = &checked;
        let model = QuadModel::from_vehicle(vehicle);
        let hover = model.hover_control();
        let x0 = State::zeros();
        let a = model.A() + model.df_NL_dX(&x0, &hover);
        let b = model.B_L() + model.df_NL_dU(&x0);
        let h = settings.period();
        let (ad12, bd12) = discretise(&a, &b, h);
        let s = &settings;
        let with_integral = s.integral > 0.0;
        // Augmented with z = ∫ e_p dt: z⁺ = z + h·e_p, where e = X − X_ref (the error dynamics;
        // the sign is flipped back in the control law).
        let mut ad = SMatrix::<f64, 15, 15>::identity();
        ad.fixed_view_mut::<12, 12>(0, 0).copy_from(&ad12);
        let mut bd = SMatrix::<f64, 15, 4>::zeros();
        bd.fixed_view_mut::<12, 4>(0, 0).copy_from(&bd12);
        if with_integral {
            for i in 0..3 {
                ad[(12 + i, i)] = h;
            }
        }
        let mut q = SVector::<f64, 15>::zeros();
        for i in 0..3 {
            q[i] = 1.0 / (s.position * s.position);
            q[3 + i] = 1.0 / (s.attitude * s.attitude);
            q[6 + i] = 1.0 / (s.velocity * s.velocity);
            q[9 + i] = 1.0 / (s.rate * s.rate);
            // Without integral action the integral states are uncontrolled but also unweighted
            // and stable-free: give them a tiny weight and no coupling (they stay at zero).
            q[12 + i] = if with_integral {
                1.0 / (s.integral * s.integral)
            } else {
                0.0
            };
        }
        let q = SMatrix::<f64, 15, 15>::from_diagonal(&q);
        let du1 = s.thrust * vehicle.mass * aps_core::model::GRAVITY;
        let du2 = s.moment * vehicle.f_max;
        let du4 = s.yaw_moment * vehicle.kappa.max(1e-6) * vehicle.f_max;
        let r = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(
            1.0 / (du1 * du1),
            1.0 / (du2 * du2),
            1.0 / (du2 * du2),
            1.0 / (du4 * du4),
        ));
        let tau = vehicle.motor_time_constant;
        let lagged = s.motor_lag && tau > 0.0;
        let unstable = |radius: f64| ControlError::Setting {
            setting: "tracker",
            message: format!(
                "the LQR closed loop is not stable (spectral radius {radius:.4}); change the weights"
            ),
        };
        let (gain, gain_u, phi) = if lagged {
            // Augmented with the controls the motors produce, U_a⁺ = φ·U_a + (1 − φ)·U_c: the
            // plant is driven by U_a, the loop commands U_c.
            let phi = (-h / tau).exp();
            let mut ad19 = SMatrix::<f64, 19, 19>::zeros();
            ad19.fixed_view_mut::<15, 15>(0, 0).copy_from(&ad);
            ad19.fixed_view_mut::<15, 4>(0, 15).copy_from(&bd);
            for i in 0..4 {
                ad19[(15 + i, 15 + i)] = phi;
            }
            let mut bd19 = SMatrix::<f64, 19, 4>::zeros();
            for i in 0..4 {
                bd19[(15 + i, i)] = 1.0 - phi;
            }
            let mut q19 = SMatrix::<f64, 19, 19>::zeros();
            q19.fixed_view_mut::<15, 15>(0, 0).copy_from(&q);
            let (k, closed) = lqr(&ad19, &bd19, &q19, &r)?;
            let mut active = closed;
            if !with_integral {
                for i in 12..15 {
                    for j in 0..19 {
                        active[(i, j)] = 0.0;
                        active[(j, i)] = 0.0;
                    }
                }
            }
            let radius = spectral_radius(active);
            if radius.is_nan() || radius >= 1.0 {
                return Err(unstable(radius));
            }
            (
                k.fixed_view::<4, 15>(0, 0).into_owned(),
                k.fixed_view::<4, 4>(0, 15).into_owned(),
                phi,
            )
        } else {
            let (k, _) = lqr(&ad, &bd, &q, &r)?;
            // The closed loop must be stable (spectral radius < 1); without integral action only
            // the 12 physical states count (the integral states then stay at zero).
            let closed12 = ad12 - bd12 * k.fixed_view::<4, 12>(0, 0);
            let closed = if with_integral {
                ad - bd * k
            } else {
                let mut c = SMatrix::<f64, 15, 15>::zeros();
                c.fixed_view_mut::<12, 12>(0, 0).copy_from(&closed12);
                c
            };
            let radius = spectral_radius(closed);
            if radius.is_nan() || radius >= 1.0 {
                return Err(unstable(radius));
            }
            (k, SMatrix::<f64, 4, 4>::zeros(), 0.0)
        };
        let gain_i = if with_integral {
            gain.fixed_view::<4, 3>(0, 12).into_owned()
        } else {
            SMatrix::zeros()
        };
        Ok(Self {
            settings,
            gain: gain.fixed_view::<4, 12>(0, 0).into_owned(),
            gain_i,
            gain_u,
            phi,
            produced: None,
            mixer,
            f_max: vehicle.f_max,
            integral: nalgebra::Vector3::zeros(),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &TrackerSettings {
        &self.settings
    }

    /// The state gain K (4 × 12).
    pub fn gain(&self) -> &SMatrix<f64, 4, 12> {
        &self.gain
    }

    /// The integral gain K_I (4 × 3; zero without integral action).
    pub fn integral_gain(&self) -> &SMatrix<f64, 4, 3> {
        &self.gain_i
    }

    /// The integral of the position error so far (m·s).
    pub fn integral(&self) -> &nalgebra::Vector3<f64> {
        &self.integral
    }

    /// Forgets the integral and the motors' predicted output (e.g. on the ground, motors off).
    pub fn reset(&mut self) {
        self.integral = nalgebra::Vector3::zeros();
        self.produced = None;
    }

    /// One step of the feedback law (see the module docs), to be called once per period; the
    /// yaw error is wrapped to (−π, π]. A non-finite state, reference or result is an error
    /// (and leaves the integral unchanged).
    #[inline]
    pub fn control(
        &mut self,
        x: &State,
        x_ref: &State,
        u_ref: &Control,
    ) -> Result<Control, ControlError> {
        // The gain was designed for e = X − X_ref and δU = −K·e; here e = X_ref − X.
        let mut e = x_ref - x;
        let yaw = e[ATT + 2];
        e[ATT + 2] =
            yaw - (2.0 * std::f64::consts::PI) * ((yaw / (2.0 * std::f64::consts::PI)).round());
        if !e.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFinite {
                what: "the tracking error (state or reference)",
            });
        }
        if !u_ref.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFinite {
                what: "the reference control",
            });
        }
        let lim = self.settings.integral_limit;
        let h = self.settings.period();
        for i in 0..3 {
            self.integral[i] = (self.integral[i] + h * e[i]).clamp(-lim, lim);
        }
        let mut u = u_ref + self.gain * e + self.gain_i * self.integral;
        // What the lagging motors produce now (predicted from the commands).
        let produced = self.produced.unwrap_or(*u_ref);
        if self.phi > 0.0 {
            // The lag: steer what the motors produce to U_ref.
            u += self.gain_u * (u_ref - produced);
        }
        if !u.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFinite {
                what: "the tracker's control",
            });
        }
        if self.phi > 0.0 {
            // What the motors take: each force within [0, F_max].
            let f_max = self.f_max;
            let taken = self.mixer.controls_from_forces(
                &self
                    .mixer
                    .forces_from_controls(&u)
                    .map(|f| f.clamp(0.0, f_max)),
            );
            self.produced = Some(produced * self.phi + taken * (1.0 - self.phi));
        }
        Ok(u)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn discretisation_matches_euler_for_a_small_step() {
        let v = VehicleParams::paper();
        let model = QuadModel::from_vehicle(&v);
        let a = model.A();
        let b = model.B_L();
        let h = 1e-6;
        let (ad, bd) = discretise(&a, &b, h);
        let id = SMatrix::<f64, 12, 12>::identity();
        assert!((ad - (id + a * h)).abs().max() < 1e-10);
        assert!((bd - b * h).abs().max() < 1e-9);
    }

    #[test]
    fn closed_loop_hover_model_converges_from_an_offset() {
        // Fly the nonlinear model (RK4) at the tracker rate from 0.5 m and 0.2 rad off.
        let v = VehicleParams::paper();
        let mut tracker = Tracker::new(&v, TrackerSettings::default()).unwrap();
        let model = QuadModel::from_vehicle(&v);
        let hover = model.hover_control();
        let mut x = State::zeros();
        x[0] = 0.5;
        x[1] = -0.3;
        x[2] = 0.2;
        x[ATT] = 0.2;
        x[ATT + 2] = 0.3;
        let target = State::zeros();
        let h = tracker.settings().period();
        for _ in 0..(5.0 / h) as usize {
            let u = tracker.control(&x, &target, &hover).unwrap();
            x = model.rk4_step(&x, &u, &u, h, &nalgebra::Vector3::zeros());
        }
        assert!(
            x.fixed_rows::<3>(0).norm() < 0.01,
            "position {}",
            x.fixed_rows::<3>(0)
        );
        assert!(x.fixed_rows::<3>(ATT).norm() < 0.01);
    }

    /// Flies the RK4 model with first-order motor lag τ (on the controls) from an offset for
    /// 6 s; returns the final position and attitude error.
    fn recover_with_lag(tau: f64, motor_lag: bool) -> (f64, f64) {
        let mut v = VehicleParams::paper();
        v.motor_time_constant = tau;
        let s = TrackerSettings {
            motor_lag,
            ..TrackerSettings::default()
        };
        let mut tracker = Tracker::new(&v, s).unwrap();
        let model = QuadModel::from_vehicle(&v);
        let hover = model.hover_control();
        let mut x = State::zeros();
        x[0] = 0.5;
        x[ATT] = 0.3;
        let h = tracker.settings().period();
        let phi = (-h / tau).exp();
        let mut produced = hover;
        for _ in 0..(6.0 / h) as usize {
            let u = tracker.control(&x, &State::zeros(), &hover).unwrap();
            produced = produced * phi + u * (1.0 - phi);
            x = model.rk4_step(&x, &produced, &produced, h, &nalgebra::Vector3::zeros());
        }
        (x.fixed_rows::<3>(0).norm(), x.fixed_rows::<3>(ATT).norm())
    }

    #[test]
    fn the_lag_aware_tracker_recovers_with_slow_motors() {
        for tau in [0.02, 0.05, 0.08] {
            let (p, a) = recover_with_lag(tau, true);
            assert!(p < 0.01 && a < 0.01, "τ = {tau}: {p} m, {a} rad");
        }
        // Its gains differ from the lag-blind design only when there is a lag to design for.
        let mut v = VehicleParams::paper();
        v.motor_time_constant = 0.0;
        let t = Tracker::new(&v, TrackerSettings::default()).unwrap();
        let blind = Tracker::new(
            &v,
            TrackerSettings {
                motor_lag: false,
                ..TrackerSettings::default()
            },
        )
        .unwrap();
        assert_eq!(t.gain(), blind.gain());
    }

    #[test]
    fn yaw_error_is_wrapped() {
        let v = VehicleParams::paper();
        let mut tracker = Tracker::new(&v, TrackerSettings::default()).unwrap();
        let hover = QuadModel::from_vehicle(&v).hover_control();
        let mut x = State::zeros();
        let mut r = State::zeros();
        x[ATT + 2] = 3.1;
        r[ATT + 2] = -3.1;
        // The short way round is +0.083 rad, not −6.2 rad.
        let u = tracker.control(&x, &r, &hover).unwrap();
        tracker.reset();
        let mut x2 = State::zeros();
        x2[ATT + 2] = -0.0832;
        let u2 = tracker.control(&x2, &State::zeros(), &hover).unwrap();
        assert!((u - u2).norm() < 1e-3 * u2.norm().max(1.0));
    }

    fn hold_under_a_steady_push(integral: f64) -> f64 {
        let v = VehicleParams::paper();
        let s = TrackerSettings {
            integral,
            ..TrackerSettings::default()
        };
        let mut tracker = Tracker::new(&v, s).unwrap();
        let model = QuadModel::from_vehicle(&v);
        let hover = model.hover_control();
        let push = nalgebra::Vector3::new(0.0, 0.3, -0.2);
        let mut x = State::zeros();
        let h = tracker.settings().period();
        for _ in 0..(20.0 / h) as usize {
            let u = tracker.control(&x, &State::zeros(), &hover).unwrap();
            x = model.rk4_step(&x, &u, &u, h, &push);
        }
        x.fixed_rows::<3>(0).norm()
    }

    #[test]
    fn integral_action_removes_the_steady_offset_of_a_constant_push() {
        let without = hold_under_a_steady_push(0.0);
        let with = hold_under_a_steady_push(0.1);
        assert!(without > 0.02, "without integral action: {without} m");
        assert!(with < 1e-3, "with integral action: {with} m");
    }

    #[test]
    fn bad_settings_are_rejected() {
        let v = VehicleParams::paper();
        let s = TrackerSettings {
            rate_hz: 0.0,
            ..TrackerSettings::default()
        };
        assert!(Tracker::new(&v, s).is_err());
        let s = TrackerSettings {
            position: f64::NAN,
            ..TrackerSettings::default()
        };
        assert!(Tracker::new(&v, s).is_err());
    }

    #[test]
    fn r9_non_finite_inputs_are_errors_not_the_plan() {
        let v = VehicleParams::paper();
        let mut tracker = Tracker::new(&v, TrackerSettings::default()).unwrap();
        let hover = QuadModel::from_vehicle(&v).hover_control();
        let mut bad = State::zeros();
        bad[3] = f64::NAN;
        for (x, r, u) in [
            (bad, State::zeros(), hover),
            (State::zeros(), bad, hover),
            (State::zeros(), State::zeros(), hover * f64::INFINITY),
        ] {
            let e = tracker.control(&x, &r, &u).unwrap_err();
            assert!(matches!(e, ControlError::NonFinite { .. }), "{e}");
        }
        // The integral was not touched by the rejected calls.
        assert_eq!(tracker.integral().norm(), 0.0);
    }
}
