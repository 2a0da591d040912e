//! Where a delay acts, and the delays a run declares: an initial profile per placement and
//! changes at given simulated times. The plant applies the schedule; the monitor evaluates
//! the same schedule to check the delay every sample reports.

use crate::discrete::DelayProfile;
use crate::error::RigError;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Placement {
    /// Inside the motor-rack coupling and the torque sensor, (3), (5), (7): the paper's.
    Plant = 0,
    /// Between the plant's sample and the controller.
    Measurement = 1,
    /// Between the controller's command and the plant.
    Command = 2,
}

impl Placement {
    pub const ALL: [Placement; 3] = [Self::Plant, Self::Measurement, Self::Command];

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "plant" => Some(Self::Plant),
            "measurement" => Some(Self::Measurement),
            "command" => Some(Self::Command),
            _ => None,
        }
    }

    pub fn from_code(c: u32) -> Option<Self> {
        Self::ALL.get(c as usize).copied()
    }

    pub fn name(self) -> &'static str {
        ["plant", "measurement", "command"][self as usize]
    }
}

/// A delay change at simulated time `t` (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayEvent {
    pub t: f64,
    pub placement: Placement,
    pub profile: DelayProfile,
}

impl DelayEvent {
    /// Parses `T=[PLACEMENT:]SPEC` (placement plant when omitted).
    pub fn parse(s: &str) -> Result<Self, RigError> {
        let err = |why: String| RigError::usage(format!("delay event '{s}': {why}"));
        let (t, spec) =
            s.split_once('=').ok_or_else(|| err("expected T=[PLACEMENT:]SPEC".into()))?;
        let t: f64 = t
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite() && *t >= 0.0)
            .ok_or_else(|| err(format!("'{t}' is not a time in s")))?;
        let (placement, spec) = match spec.split_once(':') {
            Some((p, rest)) if Placement::parse(p).is_some() => {
                (Placement::parse(p).unwrap_or(Placement::Plant), rest)
            }
            _ => (Placement::Plant, spec),
        };
        let profile = DelayProfile::parse(spec).map_err(|e| err(e.msg))?;
        Ok(Self { t, placement, profile })
    }
}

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
    fn events_parse_with_and_without_placement() {
        let e = DelayEvent::parse("1.5=measurement:saw:0.01:0.5").unwrap();
        assert_eq!((e.t, e.placement), (1.5, Placement::Measurement));
        assert_eq!(e.profile, DelayProfile::Saw { max: 0.01, eps: 0.5 });
        let e = DelayEvent::parse("2=const:0.002").unwrap();
        assert_eq!(e.placement, Placement::Plant);
        assert!(DelayEvent::parse("x=const:1").unwrap_err().msg.contains("'x' is not a time"));
        assert!(DelayEvent::parse("1=command:nope").unwrap_err().msg.contains("expected const"));
    }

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
