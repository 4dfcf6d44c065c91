//! The 6-DoF problem's reference from the 3-DoF solution: yaw, attitude, pinned ends, and the
//! fit of the reference to what the vehicle can reach.

use super::*;

impl QfcpWorkspace {
    /// The reference (X*, U*) from the Problem 4 solution in tp/tv/tu.
    pub(super) fn reference_from_3dof(&mut self, yaw0: f64, yawf: f64) {
        let n = self.n;
        for k in 0..n {
            let yaw = self.s.yaw.at(k, n, yaw0, yawf);
            let (u1, phi, theta) = recover_attitude(&self.tu[k], yaw);
            let x = &mut self.xs[k];
            x.fixed_rows_mut::<3>(0).copy_from(&self.tp[k]);
            x.fixed_rows_mut::<3>(VEL).copy_from(&self.tv[k]);
            x[ATT] = phi;
            x[ATT + 1] = theta;
            x[ATT + 2] = yaw;
            self.us[k] = Control::new(u1, 0.0, 0.0, 0.0);
        }
        for k in 0..n {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            for i in 0..3 {
                self.xs[k][RATE + i] =
                    (self.xs[b][ATT + i] - self.xs[a][ATT + i]) / ((b - a) as f64 * self.dt);
            }
        }
    }

    /// Linearises the boundary nodes about the boundary states themselves: the 6-DoF problem
    /// pins them, so a reference attitude there other than theirs (Problem 4 sees no attitude: a
    /// measured mid-flight state tilted more than the trust region from its hover reference)
    /// made the trust region empty and cost a widening re-solve.
    pub(super) fn pin_reference_ends(&mut self, x0: &State, xf: &State) {
        let n = self.n;
        for (k, x) in [(0, x0), (n - 1, xf)] {
            self.xs[k]
                .fixed_rows_mut::<3>(ATT)
                .copy_from(&x.fixed_rows::<3>(ATT));
            self.xs[k]
                .fixed_rows_mut::<3>(RATE)
                .copy_from(&x.fixed_rows::<3>(RATE));
        }
    }

    /// Moves the interior nodes' reference roll and pitch into the set the vehicle can reach
    /// from both pinned ends ([`QfcpSettings::fit_reference`]). From the start, at time t, the
    /// attitude is within R(t) of its drift φ₀ + ω₀·t, where R is the turn under full torque
    /// authority α with the torque ramping up from the pinned hover torque over the first
    /// interval: R(t) = α·(t²/2 − t·dt/2 + dt²/6) for t ≥ dt; likewise backwards from the end.
    /// A reference outside the intersection is clamped into it (to its middle when the two do
    /// not meet), and the interior reference rates are then differenced again. A reference
    /// already inside is left exactly as it was.
    pub(super) fn fit_reference_to_reach(&mut self, x0: &State, xf: &State) {
        let (n, dt) = (self.n, self.dt);
        let reach = |t: f64, a: f64| {
            if t >= dt {
                a * (0.5 * t * t - 0.5 * t * dt + dt * dt / 6.0)
            } else {
                a * t.max(0.0).powi(3) / (6.0 * dt)
            }
        };
        let end = (n - 1) as f64 * dt;
        let mut moved = false;
        for k in 1..n - 1 {
            let (t, s) = (k as f64 * dt, end - k as f64 * dt);
            for (i, &full) in self.authority.iter().enumerate() {
                let a = REACH_SHARE * full;
                let (c0, r0) = (x0[ATT + i] + x0[RATE + i] * t, reach(t, a));
                let (cf, rf) = (xf[ATT + i] - xf[RATE + i] * s, reach(s, a));
                let (lo, hi) = ((c0 - r0).max(cf - rf), (c0 + r0).min(cf + rf));
                let v = self.xs[k][ATT + i];
                let fitted = if lo <= hi {
                    v.clamp(lo, hi)
                } else {
                    0.5 * (lo + hi)
                };
                if fitted != v && fitted.is_finite() {
                    self.xs[k][ATT + i] = fitted;
                    moved = true;
                }
            }
        }
        if moved {
            for k in 1..n - 1 {
                for i in 0..2 {
                    self.xs[k][RATE + i] =
                        (self.xs[k + 1][ATT + i] - self.xs[k - 1][ATT + i]) / (2.0 * dt);
                }
            }
        }
    }
}
