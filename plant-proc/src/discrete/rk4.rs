//! Classical fourth-order Runge-Kutta for the delay equation, one fixed step.
//!
//! The lagged states of every stage come from the [`History`] at the stage's own time minus
//! the delay at that time; inside the current step they are interpolated towards the stage
//! value, so delays shorter than one step are resolved too.

use super::history::History;
use crate::model::{lagged, Lagged, State};

/// One RK4 step of dx/dt = f(t, x, x_lag(t - tau(t))) from step `k` (time k·h) to k + 1.
/// `f` is evaluated at stage times in seconds; `tau` gives the delay in seconds.
#[inline]
pub fn step<F, D>(f: &F, tau: &D, hist: &History, k: u64, h: f64, x: &State) -> State
where
    F: Fn(f64, &State, &Lagged) -> State,
    D: Fn(f64) -> f64,
{
    let kf = k as f64;
    let stage = |c: f64, xs: &State| -> State {
        let t = (kf + c) * h;
        let pos_stage = kf + c;
        let lag = hist.at(pos_stage - tau(t) / h, pos_stage, &lagged(xs));
        f(t, xs, &lag)
    };
    let k1 = stage(0.0, x);
    let x2 = x + k1 * (0.5 * h);
    let k2 = stage(0.5, &x2);
    let x3 = x + k2 * (0.5 * h);
    let k3 = stage(0.5, &x3);
    let x4 = x + k3 * h;
    let k4 = stage(1.0, &x4);
    x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
}
