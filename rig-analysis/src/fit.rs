//! Fitting a sinusoid to a sampled signal: the fundamental that the paper's figures of merit
//! (amplitude ratio, phase lag) and the verdict's ripple are measured against.

use std::f64::consts::PI;

/// Least-squares fit y ≈ a sin(wt) + b cos(wt) + c; returns (amplitude, phase rad, offset,
/// residual) with y ≈ amplitude · sin(wt + phase) + offset.
pub fn sine_fit(t: &[f64], y: &[f64], freq: f64) -> (f64, f64, f64, Vec<f64>) {
    let w = 2.0 * PI * freq;
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for (&ti, &yi) in t.iter().zip(y) {
        let v = nalgebra::Vector3::new((w * ti).sin(), (w * ti).cos(), 1.0);
        m += v * v.transpose();
        r += v * yi;
    }
    let c = m.lu().solve(&r).unwrap_or_else(nalgebra::Vector3::zeros);
    let resid = t
        .iter()
        .zip(y)
        .map(|(&ti, &yi)| yi - (c[0] * (w * ti).sin() + c[1] * (w * ti).cos() + c[2]))
        .collect();
    (c[0].hypot(c[1]), c[1].atan2(c[0]), c[2], resid)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_amplitude_phase_and_ripple() {
        let t: Vec<f64> = (0..4000).map(|k| k as f64 * 1e-3).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                1.5 * (2.0 * PI * 2.0 * t - 0.3).sin() + 0.2 + 0.1 * (2.0 * PI * 50.0 * t).sin()
            })
            .collect();
        let (a, ph, c, r) = sine_fit(&t, &y, 2.0);
        assert!((a - 1.5).abs() < 1e-3 && (ph + 0.3).abs() < 1e-3 && (c - 0.2).abs() < 1e-3);
        let rms = (r.iter().map(|v| v * v).sum::<f64>() / r.len() as f64).sqrt();
        assert!((rms - 0.1 / 2f64.sqrt()).abs() < 1e-3, "{rms}");
    }
}
