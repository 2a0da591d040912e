//! The delay line: past values of the lagged states at sub-step resolution.
//!
//! The lagged states are positions (theta_c, theta_m, x_r) whose rates (omega_c, omega_m, v_r)
//! are states too, so the line stores both and interpolates with cubic Hermite polynomials:
//! fourth-order accurate at no extra evaluation of the model. Times are kept in units of
//! integrator steps (t = k·h), so that a query at a step boundary with zero delay hits a stored
//! sample exactly. Storage is a ring allocated once; `push` and `at` never allocate. Before
//! t = 0 the history is the initial value (the usual constant initial function of a delay
//! equation).

use crate::model::Lagged;

/// A lagged value and its time derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knot {
    pub pos: Lagged,
    pub rate: Lagged,
}

/// Cubic Hermite interpolation between knots `a` and `b`, `span` apart (in the unit of the
/// rates' time), at fraction `s` in [0, 1].
#[inline(always)]
fn hermite(a: &Knot, b: &Knot, span: f64, s: f64) -> Lagged {
    let s2 = s * s;
    let s3 = s2 * s;
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = 3.0 * s2 - 2.0 * s3;
    let h11 = s3 - s2;
    a.pos * h00 + a.rate * (h10 * span) + b.pos * h01 + b.rate * (h11 * span)
}

#[derive(Debug, Clone)]
pub struct History {
    ring: Vec<Knot>,
    /// Step index of the newest stored knot.
    newest: u64,
    mask: u64,
    /// Step length (s), to turn step-unit spans into seconds for the rates.
    h: f64,
    initial: Knot,
}

impl History {
    /// A history with step `h` able to look back `max_delay_steps` steps, holding the initial
    /// positions (at rest) before and at step 0.
    pub fn new(max_delay_steps: f64, h: f64, initial: Lagged) -> Self {
        // A power of two, so that the ring index is a mask rather than a division.
        let capacity = (max_delay_steps.max(0.0).ceil() as usize + 3).next_power_of_two();
        let initial = Knot { pos: initial, rate: Lagged::zeros() };
        Self { ring: vec![initial; capacity], newest: 0, mask: capacity as u64 - 1, h, initial }
    }

    /// How far back, in steps, a query may reach.
    pub fn reach_steps(&self) -> f64 {
        (self.ring.len() - 2) as f64
    }

    /// Stores the knot at step `k`, which must be the step after the newest one.
    #[inline]
    pub fn push(&mut self, k: u64, knot: Knot) {
        debug_assert_eq!(k, self.newest + 1, "history steps must be consecutive");
        self.newest = k;
        self.ring[(k & self.mask) as usize] = knot;
    }

    #[inline(always)]
    fn stored(&self, k: u64) -> &Knot {
        &self.ring[(k & self.mask) as usize]
    }

    /// Value at position `pos` (in steps). A position after the newest stored knot lies inside
    /// the current step: it is interpolated between the newest knot and the integrator's
    /// current stage `stage` at position `pos_stage`.
    #[inline]
    pub fn at(&self, pos: f64, pos_stage: f64, stage: &Knot) -> Lagged {
        let newest = self.newest as f64;
        if pos >= newest {
            let span = pos_stage - newest;
            if span <= 1e-12 || pos >= pos_stage {
                return stage.pos;
            }
            return hermite(self.stored(self.newest), stage, span * self.h, (pos - newest) / span);
        }
        if pos <= 0.0 {
            return self.initial.pos;
        }
        let oldest = self.newest.saturating_sub(self.ring.len() as u64 - 2) as f64;
        let pos = pos.max(oldest);
        let j = pos.floor();
        let s = pos - j;
        let j = j as u64;
        hermite(self.stored(j), self.stored(j + 1), self.h, s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubic_signals_are_reproduced_exactly() {
        let h = 0.5;
        let f = |t: f64| 0.3 * t * t * t - t * t + 2.0;
        let df = |t: f64| 0.9 * t * t - 2.0 * t;
        let knot = |t: f64| Knot { pos: Lagged::repeat(f(t)), rate: Lagged::repeat(df(t)) };
        let mut hist = History::new(10.0, h, Lagged::repeat(f(0.0)));
        for k in 1..=20u64 {
            hist.push(k, knot(k as f64 * h));
        }
        let stage = knot(20.5 * h);
        for pos in [12.25, 19.9, 20.0, 20.3, 20.5] {
            let got = hist.at(pos, 20.5, &stage)[0];
            assert!((got - f(pos * h)).abs() < 1e-12, "pos {pos}: {got} vs {}", f(pos * h));
        }
    }
}
