//! The stability verdict of one run (docs/stability.md): bounded during the excitation, and
//! after the driver lets go (T_d = 0 from `t_off`) the motion dies out, with its decay rate
//! and settling time; and the paper's ripple metric during the excitation.

use crate::fit::sine_fit;
use plant_model::model::eps::{OMEGA_C, OMEGA_M, THETA_C, V_R, X_R};
use plant_model::model::State;
use plant_model::Params;
use serde::Serialize;

/// Column angle beyond which the run counts as diverged (two turns of the wheel, rad).
pub const THETA_C_BOUND: f64 = 4.0 * std::f64::consts::PI;
/// Rack travel beyond which the run counts as diverged (m); real racks stop near ±0.08 m.
pub const X_R_BOUND: f64 = 0.1;
/// Settled: the final speed is below this fraction of the speed during the excitation ...
pub const SETTLE_FRACTION: f64 = 0.02;
/// ... or below this absolute floor (rad/s, column-equivalent).
pub const SETTLE_FLOOR: f64 = 1e-3;
/// Window of the speed envelope after t_off (s).
pub const ENVELOPE_WINDOW: f64 = 0.02;
/// The final speed is the RMS over this last part of the run (s).
pub const FINAL_WINDOW: f64 = 0.5;

/// The shortest hands-off time (s) in which a loop whose motion decays at `decay_rate` (1/s)
/// is judged stable: its envelope must fall to SETTLE_FRACTION of the excitation's,
/// ln(1/SETTLE_FRACTION)/decay_rate, before the final window starts. Shorter, and a settling
/// loop is taken for a limit cycle.
pub fn min_hands_off(decay_rate: f64) -> f64 {
    (1.0 / SETTLE_FRACTION).ln() / decay_rate + FINAL_WINDOW
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Class {
    /// Bounded, and the motion died out after the excitation.
    Stable,
    /// Bounded, but still moving at the end (a sustained oscillation).
    LimitCycle,
    /// Non-finite or beyond the bounds.
    Unstable,
    /// Bounded, but the run has no hands-off part to judge the decay.
    #[default]
    Bounded,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Verdict {
    pub class: Class,
    pub bounded: bool,
    pub peak_theta_c: f64,
    pub peak_x_r: f64,
    /// RMS column-equivalent speed over the last second of the excitation (rad/s).
    pub speed_excited: f64,
    /// RMS speed over the last FINAL_WINDOW of the run (rad/s).
    pub speed_final: f64,
    /// Time after t_off from which the speed envelope stays below the threshold (s).
    pub settle_time: Option<f64>,
    /// Exponential decay rate of the speed envelope after t_off (1/s).
    pub decay_rate: Option<f64>,
    /// RMS of T_sen minus its fitted fundamental over [ripple_from, t_off) (N·m).
    pub ripple_rms: f64,
}

/// The speeds of column, motor and rack mapped to the column (rad/s), as one RMS value.
fn speed(p: &Params, x: &State) -> f64 {
    let (wc, wm, vr) = (x[OMEGA_C], x[OMEGA_M] / p.G_g, x[V_R] / p.r_p);
    ((wc * wc + wm * wm + vr * vr) / 3.0).sqrt()
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

/// The paper's ripple metric: the RMS of T_sen minus its fitted fundamental at `freq` over
/// [from, to); NaN with fewer than 10 samples there.
fn ripple(t: &[f64], t_sen: &[f64], from: f64, to: f64, freq: f64) -> f64 {
    let (tt, ts): (Vec<f64>, Vec<f64>) =
        t.iter().zip(t_sen).filter(|(ti, _)| **ti >= from && **ti < to).unzip();
    if tt.len() < 10 {
        return f64::NAN;
    }
    let (_, _, _, r) = sine_fit(&tt, &ts, freq);
    rms(r.into_iter())
}

/// The envelope of the speed after the hands-off at `off`: its peak in consecutive windows of
/// ENVELOPE_WINDOW, as (window index, peak).
fn envelope(t: &[f64], w: &[f64], off: f64) -> Vec<(f64, f64)> {
    let mut env: Vec<(f64, f64)> = Vec::new();
    for (ti, wi) in t.iter().zip(w).filter(|(ti, _)| **ti >= off) {
        let slot = ((ti - off) / ENVELOPE_WINDOW).floor();
        match env.last_mut() {
            Some((s, m)) if *s == slot => *m = m.max(*wi),
            _ => env.push((slot, *wi)),
        }
    }
    env
}

/// The last window whose peak exceeds `threshold`.
fn last_above(env: &[(f64, f64)], threshold: f64) -> Option<usize> {
    env.iter().rposition(|(_, m)| *m > threshold)
}

/// Time after the hands-off from which the envelope stays below `threshold`; None when it
/// never does within the run.
fn settle_time(env: &[(f64, f64)], threshold: f64) -> Option<f64> {
    match last_above(env, threshold) {
        None => Some(0.0),
        Some(i) if i + 1 < env.len() => Some((i + 1) as f64 * ENVELOPE_WINDOW),
        Some(_) => None,
    }
}

/// Decay rate (1/s): least squares of ln(envelope) over the part above `threshold`; None with
/// fewer than three points there.
fn decay_rate(env: &[(f64, f64)], threshold: f64) -> Option<f64> {
    let pts: Vec<(f64, f64)> = env
        .iter()
        .take(last_above(env, threshold).map_or(0, |i| i + 1))
        .filter(|(_, m)| *m > 0.0)
        .map(|(s, m)| (s * ENVELOPE_WINDOW, m.ln()))
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let (sxy, sxx) = pts
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + (p.0 - mx) * (p.1 - my), a.1 + (p.0 - mx).powi(2)));
    (sxx > 0.0).then(|| -sxy / sxx)
}

/// `t`, true states and true T_sen per sample; `t_off` when the excitation ends (None: it
/// lasts the whole run); the ripple of a sine excitation of `freq` Hz from `ripple_from`.
pub fn verdict(
    p: &Params,
    t: &[f64],
    x: &[State],
    t_sen: &[f64],
    t_off: Option<f64>,
    freq: Option<f64>,
    ripple_from: f64,
) -> Verdict {
    let end = t.last().copied().unwrap_or(0.0);
    let peak_theta_c = x.iter().fold(0.0f64, |a, s| a.max(s[THETA_C].abs()));
    let peak_x_r = x.iter().fold(0.0f64, |a, s| a.max(s[X_R].abs()));
    let bounded = x.iter().all(|s| s.iter().all(|v| v.is_finite()))
        && peak_theta_c <= THETA_C_BOUND
        && peak_x_r <= X_R_BOUND;
    let off = t_off.unwrap_or(end).min(end);
    let w: Vec<f64> = x.iter().map(|s| speed(p, s)).collect();
    let speed_excited =
        rms(t.iter().zip(&w).filter(|(ti, _)| **ti < off && **ti >= off - 1.0).map(|(_, w)| *w));
    let speed_final =
        rms(t.iter().zip(&w).filter(|(ti, _)| **ti > end - FINAL_WINDOW).map(|(_, w)| *w));
    let ripple_rms = match freq {
        Some(f) if bounded => ripple(t, t_sen, ripple_from, off, f),
        _ => f64::NAN,
    };
    let threshold = (SETTLE_FRACTION * speed_excited).max(SETTLE_FLOOR);
    let hands_off = t_off.is_some_and(|o| end - o >= 2.0 * FINAL_WINDOW);
    let (settle_time, decay_rate) = if bounded && hands_off {
        let env = envelope(t, &w, off);
        (settle_time(&env, threshold), decay_rate(&env, threshold))
    } else {
        (None, None)
    };
    let class = if !bounded {
        Class::Unstable
    } else if !hands_off {
        Class::Bounded
    } else if speed_final <= threshold {
        Class::Stable
    } else {
        Class::LimitCycle
    };
    Verdict {
        class,
        bounded,
        peak_theta_c,
        peak_x_r,
        speed_excited,
        speed_final,
        settle_time,
        decay_rate,
        ripple_rms,
    }
}

#[cfg(test)]
mod hands_off_tests {
    use super::*;

    /// The certified PDC decays at about 4.2 1/s (docs/stability.md): 1 s of hands-off is too
    /// short to see it settle (a stable run was judged a limit cycle), 2 s is enough.
    #[test]
    fn one_second_is_too_short_for_the_pdc_and_two_are_enough() {
        let need = min_hands_off(4.2);
        assert!(need > 1.0 && need < 2.0, "{need}");
        assert!((min_hands_off(3.0) - 1.804).abs() < 1e-3);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant_model::Preset;

    fn run(speed_after: impl Fn(f64) -> f64) -> Verdict {
        let p = Params::preset(Preset::Realistic);
        let t: Vec<f64> = (0..5000).map(|k| k as f64 * 1e-3).collect();
        let x: Vec<State> = t
            .iter()
            .map(|&t| {
                let w = if t < 3.0 { (2.0 * 3.0 * t).sin() } else { speed_after(t - 3.0) };
                let mut s = State::zeros();
                s[OMEGA_C] = w;
                s[OMEGA_M] = w * p.G_g;
                s[V_R] = w * p.r_p;
                s
            })
            .collect();
        let ts: Vec<f64> = t.iter().map(|t| (2.0 * std::f64::consts::PI * 2.0 * t).sin()).collect();
        verdict(&p, &t, &x, &ts, Some(3.0), Some(2.0), 1.0)
    }

    #[test]
    fn a_decaying_motion_is_stable_with_its_rate() {
        let v = run(|s| 0.5 * (-4.0 * s).exp() * (40.0 * s).cos().signum());
        assert_eq!(v.class, Class::Stable, "{v:?}");
        let r = v.decay_rate.unwrap();
        assert!((r - 4.0).abs() < 0.5, "decay rate {r}");
        assert!(v.settle_time.unwrap() > 0.5 && v.ripple_rms < 1e-9);
    }

    #[test]
    fn a_sustained_oscillation_is_a_limit_cycle_and_a_blow_up_unstable() {
        assert_eq!(run(|s| 0.3 * (60.0 * s).sin()).class, Class::LimitCycle);
        assert_eq!(run(|s| if s > 1.0 { f64::NAN } else { 0.0 }).class, Class::Unstable);
    }
}
