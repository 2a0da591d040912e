//! Driver torque profiles T_d(t) (section 4 uses sines at 0.5, 2 and 4 Hz).

use super::table::{Interp, Table};
use rig_vocab::RigError;
use std::f64::consts::PI;
use std::path::Path;

#[derive(Debug, Clone, PartialEq)]
pub enum DriverTorque {
    /// T_d = amp · sin(2π f t), N·m and Hz.
    Sine { amp: f64, freq: f64 },
    /// T_d = amp for t >= t0, 0 before.
    Step { amp: f64, t0: f64 },
    /// Linear chirp from f0 to f1 over [0, t_end], amplitude amp.
    Chirp { amp: f64, f0: f64, f1: f64, t_end: f64 },
    /// Linear interpolation of a CSV time series.
    Table(Table),
    /// Another profile until `t_end`, zero from then on (the hands-off test of the stability
    /// verdict, docs/stability.md).
    Until { inner: Box<DriverTorque>, t_end: f64 },
}

impl DriverTorque {
    /// Parses `sine:AMP:FREQ`, `step:AMP[:T0]`, `chirp:AMP:F0:F1[:T_END]` or `csv:FILE`;
    /// a chirp without T_END sweeps over `duration`.
    pub fn parse(spec: &str, duration: f64) -> Result<Self, RigError> {
        let err = |why: String| RigError::usage(format!("--td '{spec}': {why}"));
        if let Some(path) = spec.strip_prefix("csv:") {
            return Table::from_csv(Path::new(path), Interp::Linear).map(Self::Table);
        }
        let mut parts = spec.split(':');
        let kind = parts.next().unwrap_or("");
        let nums: Vec<f64> = parts
            .map(|s| {
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| err(format!("'{s}' is not a finite number")))
            })
            .collect::<Result<_, _>>()?;
        let non_neg = |v: f64, what: &str| {
            if v < 0.0 {
                Err(err(format!("{what} must not be negative")))
            } else {
                Ok(v)
            }
        };
        match (kind, nums.as_slice()) {
            ("sine", [a, f]) => Ok(Self::Sine { amp: *a, freq: non_neg(*f, "frequency")? }),
            ("step", [a]) => Ok(Self::Step { amp: *a, t0: 0.0 }),
            ("step", [a, t0]) => Ok(Self::Step { amp: *a, t0: *t0 }),
            ("chirp", [a, f0, f1]) | ("chirp", [a, f0, f1, _]) => {
                let t_end = nums.get(3).copied().unwrap_or(duration);
                if t_end <= 0.0 {
                    return Err(err("chirp duration must be positive".into()));
                }
                Ok(Self::Chirp { amp: *a, f0: non_neg(*f0, "F0")?, f1: non_neg(*f1, "F1")?, t_end })
            }
            _ => Err(err(
                "expected sine:AMP:FREQ, step:AMP[:T0], chirp:AMP:F0:F1[:T_END] or csv:FILE".into(),
            )),
        }
    }

    /// This profile until `t_end` (s), then zero.
    pub fn until(self, t_end: f64) -> Result<Self, RigError> {
        if !(t_end.is_finite() && t_end >= 0.0) {
            return Err(RigError::usage(format!("--td-until must be a time in s, got {t_end}")));
        }
        Ok(Self::Until { inner: Box::new(self), t_end })
    }

    #[inline]
    pub fn at(&self, t: f64) -> f64 {
        match self {
            Self::Sine { amp, freq } => amp * (2.0 * PI * freq * t).sin(),
            Self::Step { amp, t0 } => {
                if t >= *t0 {
                    *amp
                } else {
                    0.0
                }
            }
            Self::Chirp { amp, f0, f1, t_end } => {
                let tc = t.min(*t_end);
                let k = (f1 - f0) / t_end;
                let phase = 2.0 * PI * (f0 * tc + 0.5 * k * tc * tc + f1 * (t - tc));
                amp * phase.sin()
            }
            Self::Table(tab) => tab.at(t),
            Self::Until { inner, t_end } => {
                if t < *t_end {
                    inner.at(t)
                } else {
                    0.0
                }
            }
        }
    }
}
