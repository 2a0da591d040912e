//! Coulomb friction d·sign(w), eqs. (2), (5), (7), made smooth.
//!
//! sign(w) is replaced by s(w) = w / sqrt(w² + w_s²): odd, C∞, within 1 % of sign(w) for
//! |w| > 7·w_s, and cheap (one square root, no exp). Its slope at zero, d/w_s, is the stiffest
//! term of the model after the motor-rack spring, which is why the smoothing speeds are
//! parameters (`w_s_c`, `w_s_m`, `v_s_r`) and enter the integrator's stability limit.

/// Smooth sign: w / sqrt(w² + w_s²).
#[inline(always)]
pub fn smooth_sign(w: f64, w_s: f64) -> f64 {
    w / (w * w + w_s * w_s).sqrt()
}

/// d/dw of [`smooth_sign`]: w_s² / (w² + w_s²)^(3/2).
#[inline]
pub fn smooth_sign_slope(w: f64, w_s: f64) -> f64 {
    let r2 = w * w + w_s * w_s;
    w_s * w_s / (r2 * r2.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn approaches_sign_and_is_odd() {
        let ws = 0.01;
        assert!((smooth_sign(7.0 * ws, ws) - 1.0).abs() < 0.011);
        assert!((smooth_sign(-1.0, ws) + 1.0).abs() < 1e-4);
        assert_eq!(smooth_sign(0.0, ws), 0.0);
        assert_eq!(smooth_sign(0.3, ws), -smooth_sign(-0.3, ws));
    }

    #[test]
    fn slope_matches_finite_difference() {
        let ws = 0.2;
        for w in [-1.0, -0.1, 0.0, 0.05, 0.7] {
            let h = 1e-6;
            let fd = (smooth_sign(w + h, ws) - smooth_sign(w - h, ws)) / (2.0 * h);
            assert!((fd - smooth_sign_slope(w, ws)).abs() < 1e-6, "w={w}");
        }
    }
}
