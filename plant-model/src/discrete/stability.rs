//! The integrator's linear stability limit for a given parameter set.
//!
//! RK4 applied to dx/dt = λx multiplies x by R(hλ) = 1 + z + z²/2 + z³/6 + z⁴/24 per step. The
//! limit is the largest h for which |R(hλ)| <= 1 for every eigenvalue λ of the stiffest
//! Jacobian of the model: at rest, where the smoothed Coulomb friction is steepest, with the
//! delayed coupling undelayed (A1 + A2). Eigenvalues with a positive real part (a physically
//! unstable configuration) do not limit the step.

use crate::model::linearize;
use crate::params::Params;
use nalgebra::Complex;

fn rk4_gain(z: Complex<f64>) -> f64 {
    let one = Complex::new(1.0, 0.0);
    (one + z * (one + z * (one / 2.0 + z * (one / 6.0 + z / 24.0)))).norm()
}

/// Largest h with |R(hλ)| <= 1 on [0, h] for this eigenvalue (infinite if none binds).
fn limit_for(lambda: Complex<f64>) -> f64 {
    let mag = lambda.norm();
    if lambda.re >= 0.0 || mag == 0.0 {
        return f64::INFINITY;
    }
    let dir = lambda / mag;
    // The RK4 region along any ray into the left half-plane ends before |z| = 3.
    let mut lo = 0.0;
    let mut r = 0.0;
    while r < 3.2 {
        r += 0.005;
        if rk4_gain(dir * r) > 1.0 + 1e-12 {
            break;
        }
        lo = r;
    }
    let mut hi = r;
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if rk4_gain(dir * mid) > 1.0 + 1e-12 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo / mag
}

/// Largest stable RK4 step (s) for the parameter set `p`.
pub fn rk4_step_limit(p: &Params) -> f64 {
    let lin = linearize(p, 0.0);
    let a = lin.a1 + lin.a2;
    a.complex_eigenvalues().iter().map(|&l| limit_for(l)).fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_rk4_boundaries() {
        // Real axis: 2.785; imaginary axis: 2·sqrt(2).
        assert!((limit_for(Complex::new(-1.0, 0.0)) - 2.7853).abs() < 1e-3);
        let im = limit_for(Complex::new(-1e-9, 1.0));
        assert!((im - 2.0 * 2f64.sqrt()).abs() < 2e-3, "{im}");
    }
}
