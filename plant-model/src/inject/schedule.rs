//! The delays a run declares: an initial profile per placement and changes at given
//! simulated times. The plant applies the schedule; the monitor evaluates
//! the same schedule to check the delay every sample reports.

use rig_vocab::{DelayEvent, DelayProfile, Placement};

/// The declared delays of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct DelaySchedule {
    /// Initial profile per placement, indexed by `Placement as usize`.
    pub initial: [DelayProfile; 3],
    /// Sorted by time.
    pub events: Vec<DelayEvent>,
}

impl DelaySchedule {
    pub fn new(initial: [DelayProfile; 3], mut events: Vec<DelayEvent>) -> Self {
        events.sort_by(|a, b| a.t.total_cmp(&b.t));
        Self { initial, events }
    }

    /// The largest delay the schedule reaches, per placement.
    pub fn max(&self, p: Placement) -> f64 {
        self.events
            .iter()
            .filter(|e| e.placement == p)
            .map(|e| e.profile.max())
            .fold(self.initial[p as usize].max(), f64::max)
    }

    /// The delay the sample at simulated time `t` must report at placement `p`. The plant
    /// applies an event at the first period start t_k >= T, so the sample at t_k still shows
    /// the old profile and the one at t_k + dt the new one.
    pub fn expected(&self, p: Placement, t: f64, dt: f64) -> f64 {
        let mut prof = self.initial[p as usize];
        for e in self.events.iter().filter(|e| e.placement == p) {
            // The event is applied at the first period start k·dt >= T (within 1e-12 s).
            let k_apply = ((e.t - 1e-12) / dt).ceil().max(0.0);
            if t > k_apply * dt + 0.5 * dt {
                prof = e.profile;
            }
        }
        prof.at(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expected_switches_one_period_after_the_event() {
        let c = DelayProfile::Constant;
        let s = DelaySchedule::new(
            [c(0.0), c(0.0), c(0.0)],
            vec![DelayEvent { t: 1.0, placement: Placement::Command, profile: c(0.003) }],
        );
        assert_eq!(s.expected(Placement::Command, 1.0, 1e-3), 0.0);
        assert_eq!(s.expected(Placement::Command, 1.001, 1e-3), 0.003);
        assert_eq!(s.expected(Placement::Plant, 1.001, 1e-3), 0.0);
        assert_eq!(s.max(Placement::Command), 0.003);
    }
}
