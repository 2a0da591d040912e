//! Delay profiles tau(t), in simulated time, so that a run is deterministic.

use crate::error::RigError;
use std::f64::consts::PI;

/// The time-varying delay of (3), (5) and (7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DelayProfile {
    /// tau(t) = tau.
    Constant(f64),
    /// tau(t) = max/2 · (1 - cos 2πft): between 0 and `max`, rate at most π·f·max.
    Sine { max: f64, freq: f64 },
}

impl DelayProfile {
    /// Parses `const:S` or `sine:MAX:FREQ` (seconds, hertz).
    pub fn parse(spec: &str) -> Result<Self, RigError> {
        let err = |why: &str| RigError::usage(format!("--delay '{spec}': {why}"));
        let parts: Vec<&str> = spec.split(':').collect();
        let num = |s: &str| -> Result<f64, RigError> {
            let v: f64 = s.parse().map_err(|_| err(&format!("'{s}' is not a number")))?;
            if !v.is_finite() || v < 0.0 {
                return Err(err(&format!("'{s}' must be a finite non-negative number")));
            }
            Ok(v)
        };
        match parts.as_slice() {
            ["const", s] => Ok(Self::Constant(num(s)?)),
            ["sine", m, f] => Ok(Self::Sine { max: num(m)?, freq: num(f)? }),
            _ => Err(err("expected const:SECONDS or sine:MAX_SECONDS:FREQ_HZ")),
        }
    }

    #[inline]
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            Self::Constant(tau) => tau,
            Self::Sine { max, freq } => 0.5 * max * (1.0 - (2.0 * PI * freq * t).cos()),
        }
    }

    /// The largest delay the profile reaches (the history must reach that far back).
    pub fn max(&self) -> f64 {
        match *self {
            Self::Constant(tau) => tau,
            Self::Sine { max, .. } => max,
        }
    }

    /// The largest |dtau/dt|, to compare with the eps of the design.
    pub fn max_rate(&self) -> f64 {
        match *self {
            Self::Constant(_) => 0.0,
            Self::Sine { max, freq } => PI * freq * max,
        }
    }
}
