//! Section 4's figures of merit from a trace: how T_sen follows T_d, and its ripple.

use super::closed_loop::Trace;
use plant_proc::model::eps::{THETA_M, X_R};
use plant_proc::Params;
use rig_analysis::sine_fit;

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
