//! The problems' data: Problem 4 (the 3-DoF SOCP) and Problem 6 (the 6-DoF QP) written into
//! their fixed patterns, and the linearisation about the 3-DoF solution.

use super::*;

impl QfcpWorkspace {
    /// Problem 4 data: constant P and A; b holds the boundary states. The two boundary nodes
    /// are pinned (position, velocity, hover thrust), so they are not variables: their terms
    /// are in b. The variables are (p, v, u) of the free nodes 1..N−2.
    #[allow(clippy::type_complexity)]
    pub(super) fn problem4_data(
        &self,
        x0: &State,
        xf: &State,
    ) -> (
        Triplets,
        Vec<f64>,
        Triplets,
        Vec<f64>,
        Vec<SupportedConeT<f64>>,
    ) {
        let n = self.n;
        let nf = n - 2;
        let nv = 9 * nf;
        let mut P = Triplets::new(nv, nv);
        for k in 1..n - 1 {
            for i in 0..3 {
                let v = 9 * (k - 1) + 6 + i;
                P.push(v, v, 2.0 * self.w[k]);
            }
        }
        let n_eq = 6 * (n - 1);
        let rows = n_eq + nf + 4 * nf;
        let mut A = Triplets::new(rows, nv);
        let mut b = vec![0.0; rows];
        self.problem4_rows(Some(&mut A), &mut b, x0, xf);
        let mut cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(n_eq), NonnegativeConeT(nf)];
        cones.extend((0..nf).map(|_| SecondOrderConeT(4)));
        (P, vec![0.0; nv], A, b, cones)
    }

    /// Problem 4's rows: A's entries (when given; constant) and b (from the boundary states).
    pub(super) fn problem4_rows(
        &self,
        A: Option<&mut Triplets>,
        b: &mut [f64],
        x0: &State,
        xf: &State,
    ) {
        let n = self.n;
        let dt = self.dt;
        let m = self.model.mass;
        let g = self.model.gravity;
        let mut ends = [[0.0; 16]; 2];
        for (e, x) in ends.iter_mut().zip([x0, xf]) {
            for i in 0..3 {
                e[i] = x[i];
                e[3 + i] = x[VEL + i];
            }
            e[8] = m * g;
        }
        let mut rows = Rows {
            a: A,
            b,
            n,
            width: 9,
            ends,
        };
        let mut r = 0;
        for k in 0..n - 1 {
            for i in 0..3 {
                rows.b[r] = 0.0;
                rows.term(r, k + 1, i, 1.0);
                rows.term(r, k, i, -1.0);
                rows.term(r, k, 3 + i, -0.5 * dt);
                rows.term(r, k + 1, 3 + i, -0.5 * dt);
                r += 1;
            }
            for i in 0..3 {
                rows.b[r] = if i == 2 { -dt * g } else { 0.0 };
                rows.term(r, k + 1, 3 + i, 1.0);
                rows.term(r, k, 3 + i, -1.0);
                rows.term(r, k, 6 + i, -0.5 * dt / m);
                rows.term(r, k + 1, 6 + i, -0.5 * dt / m);
                r += 1;
            }
        }
        for k in 1..n - 1 {
            rows.b[r] = -self.uz_min;
            rows.term(r, k, 8, -1.0);
            r += 1;
        }
        for k in 1..n - 1 {
            rows.b[r] = self.u_max;
            rows.term(r, k, 6, 0.0);
            r += 1;
            for i in 0..3 {
                rows.b[r] = 0.0;
                rows.term(r, k, 6 + i, -1.0);
                r += 1;
            }
        }
    }

    /// Linearisation data at the reference (xs, us).
    pub(super) fn linearise(&mut self) {
        let a_mat = self.model.A();
        let b_l = self.model.B_L();
        let g_star = self.model.g_star();
        for k in 0..self.n {
            let (x, u) = (&self.xs[k], &self.us[k]);
            let jx = self.model.df_NL_dX(x, u);
            let ju = self.model.df_NL_dU(x);
            self.lin[k] = (
                a_mat + jx,
                b_l + ju,
                g_star + self.model.f_NL(x, u) - jx * x - ju * u,
            );
        }
    }

    /// 6-DoF data with a fixed pattern (every structurally nonzero entry is pushed, whatever its
    /// value, so re-linearising only changes numbers). The boundary nodes are pinned (states and
    /// hover controls) and enter b; the variables are (X, U) of the free nodes 1..N−2.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn problem6_data(
        &self,
        P: &mut Triplets,
        q: &mut [f64],
        A: &mut Triplets,
        b: &mut [f64],
        x0: &State,
        xf: &State,
        dx: f64,
        du: f64,
    ) {
        let n = self.n;
        let dt = self.dt;
        let s = &self.s;
        let (xs, us, w) = (&self.xs, &self.us, &self.w);
        let xi = |k: usize, i: usize| 16 * (k - 1) + i;
        let ui = |k: usize, i: usize| 16 * (k - 1) + 12 + i;
        P.clear();
        q.iter_mut().for_each(|v| *v = 0.0);
        for k in 1..n - 1 {
            match (s.approach, s.form) {
                (Approach::One, _) => {
                    P.push(ui(k, 0), ui(k, 0), 2.0 * w[k]);
                    for i in 1..4 {
                        P.push(ui(k, i), ui(k, i), 2.0 * w[k] * s.regularisation);
                    }
                }
                (Approach::Two, DeviationForm::Attitude) => {
                    for i in 0..3 {
                        P.push(xi(k, ATT + i), xi(k, ATT + i), 2.0 * w[k] * s.w1);
                        q[xi(k, ATT + i)] = -2.0 * w[k] * s.w1 * xs[k][ATT + i];
                    }
                    P.push(ui(k, 0), ui(k, 0), 2.0 * w[k] * s.w2);
                    q[ui(k, 0)] = -2.0 * w[k] * s.w2 * us[k][0];
                    for i in 1..4 {
                        P.push(ui(k, i), ui(k, i), 2.0 * w[k] * s.regularisation);
                    }
                }
                (Approach::Two, DeviationForm::FullState) => {
                    for i in 0..12 {
                        P.push(xi(k, i), xi(k, i), 2.0 * w[k] * s.w1);
                        q[xi(k, i)] = -2.0 * w[k] * s.w1 * xs[k][i];
                    }
                    for i in 0..4 {
                        let extra = if i == 0 { 0.0 } else { s.regularisation };
                        P.push(ui(k, i), ui(k, i), 2.0 * w[k] * (s.w2 + extra));
                        q[ui(k, i)] = -2.0 * w[k] * s.w2 * us[k][i];
                    }
                }
            }
        }
        A.clear();
        let hover = self.model.hover_control();
        let mut ends = [[0.0; 16]; 2];
        for (e, x) in ends.iter_mut().zip([x0, xf]) {
            e[..12].copy_from_slice(x.as_slice());
            e[12..].copy_from_slice(hover.as_slice());
        }
        let mut rows = Rows {
            a: Some(A),
            b,
            n,
            width: 16,
            ends,
        };
        let mut r = 0;
        // Structural pattern of F = A + ∂f_NL/∂X and G = B_L + ∂f_NL/∂U.
        let f_nz = |i: usize, j: usize| {
            (i < 6 && j == i + 6) || ((VEL..VEL + 3).contains(&i) && (ATT..ATT + 3).contains(&j))
        };
        let g_nz = |i: usize, j: usize| {
            ((VEL..VEL + 3).contains(&i) && j == 0) || (i >= RATE && j == i - RATE + 1)
        };
        for k in 0..n - 1 {
            let (fa, ga, ca) = &self.lin[k];
            let (fb, gb, cb) = &self.lin[k + 1];
            for i in 0..12 {
                rows.b[r] = 0.5 * dt * (ca[i] + cb[i]);
                for j in 0..12 {
                    if i == j || f_nz(i, j) {
                        let id = if i == j { 1.0 } else { 0.0 };
                        rows.term(r, k, j, -id - 0.5 * dt * fa[(i, j)]);
                        rows.term(r, k + 1, j, id - 0.5 * dt * fb[(i, j)]);
                    }
                }
                for j in 0..4 {
                    if g_nz(i, j) {
                        rows.term(r, k, 12 + j, -0.5 * dt * ga[(i, j)]);
                        rows.term(r, k + 1, 12 + j, -0.5 * dt * gb[(i, j)]);
                    }
                }
                r += 1;
            }
        }
        for k in 1..n - 1 {
            match s.bounds {
                Bounds::Paper => {
                    let (lo, hi) = ([-10.0, -20.0, -20.0, -20.0], [40.0, 20.0, 20.0, 20.0]);
                    for i in 0..4 {
                        rows.b[r] = hi[i];
                        rows.term(r, k, 12 + i, 1.0);
                        rows.b[r + 1] = -lo[i];
                        rows.term(r + 1, k, 12 + i, -1.0);
                        r += 2;
                    }
                }
                Bounds::Motor => {
                    for i in 0..4 {
                        rows.b[r] = self.f_max;
                        rows.b[r + 1] = -self.f_min[i];
                        for j in 0..4 {
                            rows.term(r, k, 12 + j, self.mixer_inv[(i, j)]);
                            rows.term(r + 1, k, 12 + j, -self.mixer_inv[(i, j)]);
                        }
                        r += 2;
                    }
                }
            }
        }
        for k in 1..n - 1 {
            for i in 0..3 {
                rows.b[r] = xs[k][ATT + i] + dx;
                rows.term(r, k, ATT + i, 1.0);
                rows.b[r + 1] = dx - xs[k][ATT + i];
                rows.term(r + 1, k, ATT + i, -1.0);
                r += 2;
            }
            rows.b[r] = us[k][0] + du;
            rows.term(r, k, 12, 1.0);
            rows.b[r + 1] = du - us[k][0];
            rows.term(r + 1, k, 12, -1.0);
            r += 2;
        }
    }
}
