//! Classical fourth-order Runge-Kutta for the delay equation, one fixed step.
//!
//! The lagged states of every stage come from the [`History`] at the stage's own time minus
//! the delay at that time; inside the current step they are interpolated towards the stage
//! value, so delays shorter than one step are resolved too.

use super::history::{History, Knot};
use crate::model::{lagged, lagged_rates, Lagged, State};

/// The delay-line knot of a state.
#[inline(always)]
pub fn knot(x: &State) -> Knot {
    Knot { pos: lagged(x), rate: lagged_rates(x) }
}

/// One RK4 step of dx/dt = f(t, x, x_lag(t - tau(t))) from step `k` (time k·h) to k + 1.
/// `f` is evaluated at stage times in seconds; `tau` holds the delay (s) at the step's start,
/// middle and end, which the caller evaluates once and reuses across steps.
#[inline]
pub fn step<F>(f: &F, tau: [f64; 3], hist: &History, k: u64, h: f64, x: &State) -> State
where
    F: Fn(f64, &State, &Lagged) -> State,
{
    let kf = k as f64;
    let stage = |c: f64, tau: f64, xs: &State| -> State {
        let pos_stage = kf + c;
        let lag = hist.at(pos_stage - tau / h, pos_stage, &knot(xs));
        f(pos_stage * h, xs, &lag)
    };
    let k1 = stage(0.0, tau[0], x);
    let x2 = x + k1 * (0.5 * h);
    let k2 = stage(0.5, tau[1], &x2);
    let x3 = x + k2 * (0.5 * h);
    let k3 = stage(0.5, tau[1], &x3);
    let x4 = x + k3 * h;
    let k4 = stage(1.0, tau[2], &x4);
    x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
}
