//! Section 4's figures of merit from a trace: how T_sen follows T_d, and its ripple.

use super::closed_loop::Trace;
use plant_proc::model::eps::{THETA_M, X_R};
use plant_proc::Params;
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

#[derive(Debug, Clone, serde::Serialize)]
pub struct Metrics {
    /// amp(T_sen) / amp(T_d) of the fitted fundamentals.
    pub amplitude_ratio: f64,
    /// Phase of T_d minus phase of T_sen (degrees; positive: T_sen lags).
    pub phase_lag_deg: f64,
    /// RMS and peak of T_sen minus its fitted fundamental (N·m): the ripple.
    pub ripple_rms: f64,
    pub ripple_peak: f64,
    /// amp(G_g T_a) / amp(T_sen): the assist ratio at the pinion.
    pub assist_ratio: f64,
    /// Largest |u| over the whole run (A).
    pub peak_current: f64,
    /// Every state finite and the rack within ±0.1 m over the whole run.
    pub bounded: bool,
}

/// Metrics over the steady-state window t >= `t_settle` for a sine of `freq` Hz.
pub fn metrics(p: &Params, trace: &Trace, freq: f64, t_settle: f64) -> Metrics {
    let bounded =
        trace.samples.iter().all(|s| s.x.iter().all(|v| v.is_finite()) && s.x[X_R].abs() < 0.1)
            && trace.u.iter().all(|u| u.is_finite());
    let peak_current = trace.u.iter().fold(0.0f64, |a, u| a.max(u.abs()));
    let win: Vec<_> = trace.samples.iter().filter(|s| s.t >= t_settle).collect();
    if !bounded || win.len() < 10 {
        return Metrics {
            amplitude_ratio: f64::NAN,
            phase_lag_deg: f64::NAN,
            ripple_rms: f64::NAN,
            ripple_peak: f64::NAN,
            assist_ratio: f64::NAN,
            peak_current,
            bounded,
        };
    }
    let t: Vec<f64> = win.iter().map(|s| s.t).collect();
    let ts: Vec<f64> = win.iter().map(|s| s.t_sen).collect();
    let td: Vec<f64> = win.iter().map(|s| s.t_d).collect();
    let ta: Vec<f64> =
        win.iter().map(|s| p.G_g * p.K_m * (s.x[THETA_M] - p.G_g * s.x[X_R] / p.r_p)).collect();
    let (a_s, ph_s, _, resid) = sine_fit(&t, &ts, freq);
    let (a_d, ph_d, _, _) = sine_fit(&t, &td, freq);
    let (a_a, _, _, _) = sine_fit(&t, &ta, freq);
    let rms = (resid.iter().map(|r| r * r).sum::<f64>() / resid.len() as f64).sqrt();
    let peak = resid.iter().fold(0.0f64, |a, r| a.max(r.abs()));
    let mut lag = (ph_d - ph_s).to_degrees();
    while lag > 180.0 {
        lag -= 360.0;
    }
    while lag <= -180.0 {
        lag += 360.0;
    }
    Metrics {
        amplitude_ratio: a_s / a_d,
        phase_lag_deg: lag,
        ripple_rms: rms,
        ripple_peak: peak,
        assist_ratio: a_a / a_s,
        peak_current,
        bounded,
    }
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
