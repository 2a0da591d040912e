//! A law a production EPS can run: the boost on the measured torque-sensor signal and a
//! static correction on signals such a system measures, u = k_b T_sen - K y with
//! y = (theta_c, T_sen, theta_m, omega_m): the steering angle, the torque sensor, the motor
//! angle and its speed (docs/controller.md, "A law on measured signals").
//!
//! In the state's terms the correction is F = K C_y, one gain for both T-S rules (the premise
//! omega_c is not measured). With F fixed, Y_j = F X is linear in X and the route's
//! inequalities are an analysis: the same LMIs, with the correction no longer a decision.
//! Synthesis of a static output feedback is not convex; the gain K is chosen first (from a
//! full-state design, see [`OutputFeedback::project`], or zero: the bare boost) and then
//! certified or refused by the analysis.

use super::delay_dependent::DdDecision;
use super::design::Design;
use nalgebra::DMatrix;
use plant_model::model::eps::{OMEGA_M, THETA_C, THETA_M};

/// The measured signals y the correction reads, in the order of [`OutputFeedback::k`], by
/// the names of the plant's outputs.
pub const MEASURED: [&str; 4] = ["theta_c", "T_sen", "theta_m", "omega_m"];

/// The correction K on the measured signals (A per rad, per N·m, per rad, per rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputFeedback {
    pub k: [f64; 4],
}

impl OutputFeedback {
    /// C_y: the measured signals of the state x (4 x n), T_sen = C x the torque sensor's row.
    pub fn c_y(base: &Design) -> DMatrix<f64> {
        let n = base.c.ncols();
        let mut c_y = DMatrix::zeros(MEASURED.len(), n);
        c_y[(0, THETA_C)] = 1.0;
        c_y.row_mut(1).copy_from(&base.c.row(0));
        c_y[(2, THETA_M)] = 1.0;
        c_y[(3, OMEGA_M)] = 1.0;
        c_y
    }

    /// The correction as a state feedback, F = K C_y (physical, 1 x n).
    pub fn f(&self, base: &Design) -> DMatrix<f64> {
        DMatrix::from_row_slice(1, MEASURED.len(), &self.k) * Self::c_y(base)
    }

    /// F in the design's scaled coordinates (x = T z, u = s_u v): F T / s_u.
    pub fn f_scaled(&self, base: &Design) -> DMatrix<f64> {
        self.f(base) * DMatrix::from_diagonal(&base.scale) / base.s_u
    }

    /// The correction on measured signals nearest a full-state design's: K minimising the
    /// mean square of (F - K C_y) z over the full-state certificate's ellipsoid z'Pz <= 1
    /// (second moment W = P^-1 = X P̄^-1 X'), F the mean of its two rules' corrections:
    /// K = F W C_y' (C_y W C_y')^-1, in scaled coordinates. `None` for a singular X or P̄.
    pub fn project(base: &Design, d: &DdDecision) -> Option<Self> {
        let x_inv = d.x.clone().try_inverse()?;
        let f = (&d.y[0] + &d.y[1]) * &x_inv * 0.5;
        let w = &d.x * d.p.clone().try_inverse()? * d.x.transpose();
        let c_ys = Self::c_y(base) * DMatrix::from_diagonal(&base.scale);
        let gram = (&c_ys * &w * c_ys.transpose()).try_inverse()?;
        let k = f * w * c_ys.transpose() * gram * base.s_u;
        let k: [f64; 4] = std::array::from_fn(|i| k[(0, i)]);
        k.iter().all(|v| v.is_finite()).then_some(Self { k })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lmi::design::DesignPlacement;
    use plant_model::{Params, Preset};

    /// F = K C_y reads the state only through the measured signals: zero on the unmeasured
    /// omega_c, v_r, beta and gamma, and F x = K y for a state and its outputs.
    #[test]
    fn the_correction_reads_only_measured_signals() {
        let p = Params::preset(Preset::Realistic);
        let base = Design::new(&p, DesignPlacement::Io, Some(80.0), 3.0);
        let of = OutputFeedback { k: [40.0, 0.2, -2.5, 0.04] };
        let f = of.f(&base);
        use plant_model::model::eps::{BETA, GAMMA, OMEGA_C, V_R};
        for s in [OMEGA_C, V_R, BETA, GAMMA] {
            assert_eq!(f[(0, s)], 0.0, "state {s}");
        }
        let x = DMatrix::from_fn(8, 1, |i, _| 0.01 * (i as f64 + 1.0).sin());
        let t_sen = (&base.c * &x)[(0, 0)];
        let y = [x[THETA_C], t_sen, x[THETA_M], x[OMEGA_M]];
        let ky: f64 = of.k.iter().zip(y).map(|(k, y)| k * y).sum();
        assert!(((&f * &x)[(0, 0)] - ky).abs() < 1e-12 * ky.abs().max(1.0));
    }

    /// A full-state correction that already is K C_y projects onto that K.
    #[test]
    fn the_projection_of_a_measured_correction_is_itself() {
        let p = Params::preset(Preset::Realistic);
        let base = Design::new(&p, DesignPlacement::Io, Some(80.0), 3.0);
        let of = OutputFeedback { k: [40.0, 0.2, -2.5, 0.04] };
        let n = 8;
        let x = DMatrix::from_fn(n, n, |i, j| if i == j { 1.0 + 0.1 * i as f64 } else { 0.01 });
        let y = of.f_scaled(&base) * &x;
        let pbar = DMatrix::from_fn(n, n, |i, j| if i == j { 2.0 } else { 0.1 });
        let d = DdDecision {
            x,
            p: pbar,
            q: DMatrix::zeros(n, n),
            s: DMatrix::zeros(n, n),
            r: DMatrix::zeros(n, n),
            s12: DMatrix::zeros(2 * n, 2 * n),
            y: [y.clone(), y],
            w: 0.0,
            z: [DMatrix::zeros(1, n), DMatrix::zeros(1, n)],
            mu: 0.0,
            sproc: vec![],
            t: 0.0,
        };
        let back = OutputFeedback::project(&base, &d).unwrap();
        for (a, b) in back.k.iter().zip(of.k) {
            assert!((a - b).abs() < 1e-9 * b.abs(), "{:?} vs {:?}", back.k, of.k);
        }
    }
}
