//! The delay line: past values of the lagged states at sub-step resolution.
//!
//! Times are kept in units of integrator steps (t = k·h), so that a query at a step boundary
//! with zero delay hits a stored sample exactly. Storage is a ring allocated once; `push` and
//! `at` never allocate. Before t = 0 the history is the initial value (the usual constant
//! initial function of a delay equation).

use crate::model::Lagged;

#[derive(Debug, Clone)]
pub struct History {
    ring: Vec<Lagged>,
    /// Step index of the newest stored sample.
    newest: u64,
    mask: u64,
    initial: Lagged,
}

impl History {
    /// A history able to look back `max_delay_steps` steps, holding `initial` at step 0.
    pub fn new(max_delay_steps: f64, initial: Lagged) -> Self {
        // A power of two, so that the ring index is a mask rather than a division.
        let capacity = (max_delay_steps.max(0.0).ceil() as usize + 3).next_power_of_two();
        Self { ring: vec![initial; capacity], newest: 0, mask: capacity as u64 - 1, initial }
    }

    /// How far back, in steps, a query may reach.
    pub fn reach_steps(&self) -> f64 {
        (self.ring.len() - 2) as f64
    }

    /// Stores the value at step `k`, which must be the step after the newest one.
    #[inline]
    pub fn push(&mut self, k: u64, value: Lagged) {
        debug_assert_eq!(k, self.newest + 1, "history steps must be consecutive");
        self.newest = k;
        self.ring[(k & self.mask) as usize] = value;
    }

    #[inline(always)]
    fn stored(&self, k: u64) -> Lagged {
        self.ring[(k & self.mask) as usize]
    }

    /// Value at position `pos` (in steps), linearly interpolated. A position after the newest
    /// stored sample lies inside the current step: it is interpolated between the newest
    /// sample and the integrator's current stage value `stage` at position `pos_stage`.
    #[inline]
    pub fn at(&self, pos: f64, pos_stage: f64, stage: &Lagged) -> Lagged {
        let newest = self.newest as f64;
        if pos >= newest {
            let span = pos_stage - newest;
            if span <= 1e-12 || pos >= pos_stage {
                return *stage;
            }
            let w = (pos - newest) / span;
            return self.stored(self.newest) * (1.0 - w) + stage * w;
        }
        if pos <= 0.0 {
            return self.initial;
        }
        let oldest = self.newest.saturating_sub(self.ring.len() as u64 - 2) as f64;
        let pos = pos.max(oldest);
        let j = pos.floor();
        let w = pos - j;
        let j = j as u64;
        self.stored(j) * (1.0 - w) + self.stored(j + 1) * w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_history_and_current_step() {
        let h = History::new(10.0, Lagged::repeat(0.0));
        let mut h = h;
        for k in 1..=20u64 {
            h.push(k, Lagged::repeat(k as f64));
        }
        let stage = Lagged::repeat(21.0);
        assert_eq!(h.at(12.25, 20.5, &stage)[0], 12.25);
        assert_eq!(h.at(20.0, 20.5, &stage)[0], 20.0);
        assert_eq!(h.at(20.25, 20.5, &stage)[0], 20.5 * 0.0 + 20.0 * 0.5 + 21.0 * 0.5);
        assert_eq!(h.at(20.5, 20.5, &stage)[0], 21.0);
    }
}
