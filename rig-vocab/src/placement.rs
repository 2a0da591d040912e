//! Where a delay acts, and a delay change at a given simulated time.

use crate::delay::DelayProfile;
use crate::error::SpecError;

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
    pub fn parse(s: &str) -> Result<Self, SpecError> {
        let err = |why: String| SpecError::new("delay event", s, why);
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
        let profile = DelayProfile::parse(spec).map_err(|e| err(e.to_string()))?;
        Ok(Self { t, placement, profile })
    }
}

impl std::str::FromStr for DelayEvent {
    type Err = SpecError;

    fn from_str(s: &str) -> Result<Self, SpecError> {
        Self::parse(s)
    }
}

/// `T=PLACEMENT:SPEC`, as [`DelayEvent::parse`] reads it.
impl std::fmt::Display for DelayEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}={}:{}", self.t, self.placement.name(), self.profile)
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
        assert!(DelayEvent::parse("x=const:1")
            .unwrap_err()
            .to_string()
            .contains("'x' is not a time"));
        assert!(DelayEvent::parse("1=command:nope")
            .unwrap_err()
            .to_string()
            .contains("expected const"));
    }
}
