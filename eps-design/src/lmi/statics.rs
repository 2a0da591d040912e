//! Keeping the static boost: a correction that vanishes where the bare boost holds the plant
//! under a steady driver's torque, so that a slow steer gets the boost's whole assist while
//! the correction still acts on every motion (docs/controller.md, "Keeping the static boost").
//!
//! Under a constant T_d the loop of the bare boost u = k_b T_sen rests at x_eq T_d with
//! (A_i - B F_b) x_eq + B_2 = 0 (F_b = -k_b C; at rest every speed is zero, and the frictions,
//! the only terms the rules and vertices change, act on speeds alone, so x_eq is one state for
//! all of them: [`StaticBoost::equilibrium`] checks it). If the correction has F_j x_eq = 0,
//! then x_eq is also where the corrected law rests, with the boost's current: the static
//! assist is the boost's.
//!
//! F_j x_eq = Y_j X^-1 x_eq = 0 is not linear in the route's decisions. It is made so around a
//! design (X*, Y*) the route already certified: with w = X*^-1 x_eq and W_perp an orthonormal
//! basis of the complement of w (rows), X = X* + M W_perp keeps X w = x_eq for any M, and
//! Y_j = y_j W_perp gives Y_j w = 0, so F_j x_eq = Y_j X^-1 x_eq = Y_j w = 0. Both are linear
//! in the free (M, y_j); the inequalities are the route's, unchanged, and are re-solved over
//! that affine family, which contains X* (with y_j from Y* only if Y* w = 0 already).

use super::design::Design;
use nalgebra::{DMatrix, SymmetricEigen};

/// The affine family of (X, Y_j) around a certified design in which F_j x_eq = 0, in the
/// design's scaled coordinates.
#[derive(Debug, Clone)]
pub struct StaticBoost {
    /// X* of the design it was built around.
    pub x0: DMatrix<f64>,
    /// W_perp: n - 1 orthonormal rows, each orthogonal to w = X*^-1 x_eq.
    pub w_perp: DMatrix<f64>,
}

impl StaticBoost {
    /// x_eq: the state per N·m of steady driver's torque at which the bare boost holds the
    /// plant, scaled (n x 1); `None` when a plant matrix of the loop is singular or the rules
    /// do not share it.
    pub fn equilibrium(base: &Design) -> Option<DMatrix<f64>> {
        let closed = |a: &DMatrix<f64>| a - &base.b_s * &base.f_ref_s;
        let x_eq = -closed(base.a_s.first()?).lu().solve(&base.b_w_s)?;
        let scale = base.b_w_s.norm().max(f64::MIN_POSITIVE);
        let shared =
            base.a_s.iter().all(|a| (closed(a) * &x_eq + &base.b_w_s).norm() <= 1e-9 * scale);
        shared.then_some(x_eq)
    }

    /// The family around `x0` (the X of a design of `base`); `None` without an equilibrium or
    /// for a singular `x0`.
    pub fn around(base: &Design, x0: &DMatrix<f64>) -> Option<Self> {
        let w = x0.clone().try_inverse()? * Self::equilibrium(base)?;
        let n = w.nrows();
        let wn = &w / w.norm();
        let eig = SymmetricEigen::new(DMatrix::identity(n, n) - &wn * wn.transpose());
        // The complement's n - 1 eigenvalues are 1, w's is 0: keep the n - 1 largest.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
        let rows: Vec<_> = order[..n - 1].iter().map(|&k| eig.eigenvectors.column(k)).collect();
        Some(Self { x0: x0.clone(), w_perp: DMatrix::from_columns(&rows).transpose() })
    }

    /// How many scalars X takes: M, n x (n - 1), row by row.
    pub fn x_vars(n: usize) -> usize {
        n * (n - 1)
    }

    /// X = X* + M W_perp.
    pub fn x(&self, m: &[f64]) -> DMatrix<f64> {
        let n = self.x0.nrows();
        &self.x0 + DMatrix::from_row_slice(n, n - 1, m) * &self.w_perp
    }

    /// Y_j = y_j W_perp from its n - 1 free entries.
    pub fn y(&self, y: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(1, y.len(), y) * &self.w_perp
    }

    /// The fraction of the boost's static current that a correction `f` (scaled, 1 x n)
    /// cancels at the bare boost's equilibrium: F x_eq / (-F_b x_eq); 0 keeps the static boost.
    /// `None` without an equilibrium.
    pub fn cancelled(base: &Design, f: &DMatrix<f64>) -> Option<f64> {
        let x_eq = Self::equilibrium(base)?;
        let boost = -(&base.f_ref_s * &x_eq)[(0, 0)];
        Some((f * &x_eq)[(0, 0)] / boost)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::Friction;
    use crate::lmi::design::DesignPlacement;
    use plant_model::{Params, Preset};

    /// Every (X, Y) of the family keeps F x_eq = 0, at every vertex of the friction polytope
    /// the same x_eq; a correction outside it does not.
    #[test]
    fn every_member_of_the_family_leaves_the_static_boost_alone() {
        let p = Params::preset(Preset::Realistic);
        let d = Design::with_friction(&p, DesignPlacement::Io, Some(80.0), 3.6, Friction::Polytope);
        assert_eq!(d.a_s.len(), 8);
        let x_eq = StaticBoost::equilibrium(&d).expect("one equilibrium for the 8 vertices");
        let n = x_eq.nrows();
        let wavy =
            |k: usize, s: f64| (0..k).map(|i| (i as f64 * s).sin() + 0.2).collect::<Vec<_>>();
        let x0 = DMatrix::from_row_slice(n, n, &wavy(n * n, 0.37)) + DMatrix::identity(n, n) * 3.0;
        let family = StaticBoost::around(&d, &x0).unwrap();
        assert!(
            (&family.w_perp * family.w_perp.transpose() - DMatrix::identity(n - 1, n - 1)).norm()
                < 1e-12
        );
        let x = family.x(&wavy(StaticBoost::x_vars(n), 0.91));
        let f = family.y(&wavy(n - 1, 0.53)) * x.try_inverse().unwrap();
        let cancelled = StaticBoost::cancelled(&d, &f).unwrap();
        assert!(cancelled.abs() < 1e-10, "{cancelled}");
        let free = DMatrix::from_row_slice(1, n, &wavy(n, 0.5));
        assert!(StaticBoost::cancelled(&d, &free).unwrap().abs() > 1e-3);
        // The boost alone cancels nothing of itself; its negative cancels all of it.
        assert!((StaticBoost::cancelled(&d, &(-&d.f_ref_s)).unwrap() - 1.0).abs() < 1e-12);
    }
}
