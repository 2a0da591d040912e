//! Delay profiles tau(t), in simulated time, so that a run is deterministic.
//!
//! The paper's Theorem 2 holds for 0 <= tau(t) <= tau and dtau/dt <= eps < 1. Every profile
//! but `Jump` keeps its rise rate at most a stated bound; `Jump` breaks eps < 1 on purpose.
//! Falls may be steep (the sawtooth drops at once): the assumption bounds only the rise.

use crate::error::SpecError;
use std::f64::consts::PI;

/// The time-varying delay of (3), (5) and (7), or of a measurement or command path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DelayProfile {
    /// tau(t) = tau.
    Constant(f64),
    /// Rises from 0 at slope `eps` until `max`, then holds.
    Ramp { max: f64, eps: f64 },
    /// Rises from 0 at slope `eps` to `max`, drops to 0 at once, and again.
    Saw { max: f64, eps: f64 },
    /// tau(t) = max/2 · (1 - cos 2πft): between 0 and `max`, rate at most π·f·max.
    Sine { max: f64, freq: f64 },
    /// A bounded random walk: knots drawn uniformly in [0, max] every max/eps seconds (from
    /// `seed`), joined linearly, so that |dtau/dt| <= eps.
    Random { max: f64, eps: f64, seed: u64 },
    /// A square wave between 0 and `max`, switching every `period` seconds: an infinite rise
    /// rate, which breaks the assumption dtau/dt <= eps < 1.
    Jump { max: f64, period: f64 },
}

/// splitmix64: one well-mixed 64-bit value per (seed, index), so that a knot of the random
/// walk needs no state and no allocation.
fn mix(seed: u64, n: u64) -> u64 {
    let mut z = seed.wrapping_add(n.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl DelayProfile {
    /// The spec syntax, for messages and `--help`.
    pub const SYNTAX: &'static str = "const:S | ramp:MAX:EPS | saw:MAX:EPS | sine:MAX:FREQ | \
                                      random:MAX:EPS[:SEED] | jump:MAX:PERIOD";

    /// Parses the syntax above (seconds, hertz, seconds per second).
    pub fn parse(spec: &str) -> Result<Self, SpecError> {
        let err = |why: &str| SpecError::new("delay", spec, why);
        let mut parts = spec.split(':');
        let kind = parts.next().unwrap_or("");
        let rest: Vec<&str> = parts.collect();
        let num = |s: &str| -> Result<f64, SpecError> {
            let v: f64 = s.parse().map_err(|_| err(&format!("'{s}' is not a number")))?;
            if !v.is_finite() || v < 0.0 {
                return Err(err(&format!("'{s}' must be a finite non-negative number")));
            }
            Ok(v)
        };
        let positive = |s: &str, what: &str| -> Result<f64, SpecError> {
            let v = num(s)?;
            if v == 0.0 {
                return Err(err(&format!("{what} must be positive")));
            }
            Ok(v)
        };
        let p = match (kind, rest.as_slice()) {
            ("const", [s]) => Self::Constant(num(s)?),
            ("ramp", [m, e]) => Self::Ramp { max: num(m)?, eps: positive(e, "EPS")? },
            ("saw", [m, e]) => Self::Saw { max: num(m)?, eps: positive(e, "EPS")? },
            ("sine", [m, f]) => Self::Sine { max: num(m)?, freq: num(f)? },
            ("random", [m, e]) => Self::Random { max: num(m)?, eps: positive(e, "EPS")?, seed: 1 },
            ("random", [m, e, s]) => Self::Random {
                max: num(m)?,
                eps: positive(e, "EPS")?,
                seed: s.parse().map_err(|_| err(&format!("seed '{s}' is not an integer")))?,
            },
            ("jump", [m, p]) => Self::Jump { max: num(m)?, period: positive(p, "PERIOD")? },
            _ => return Err(err(&format!("expected {}", Self::SYNTAX))),
        };
        Ok(p)
    }

    /// The kind's name in the spec syntax.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Constant(_) => "const",
            Self::Ramp { .. } => "ramp",
            Self::Saw { .. } => "saw",
            Self::Sine { .. } => "sine",
            Self::Random { .. } => "random",
            Self::Jump { .. } => "jump",
        }
    }

    #[inline]
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            Self::Constant(tau) => tau,
            Self::Ramp { max, eps } => (eps * t).min(max),
            Self::Saw { max, eps } => {
                if max <= 0.0 {
                    return 0.0;
                }
                let rise = max / eps;
                eps * (t - (t / rise).floor() * rise)
            }
            Self::Sine { max, freq } => 0.5 * max * (1.0 - (2.0 * PI * freq * t).cos()),
            Self::Random { max, eps, seed } => {
                if max <= 0.0 {
                    return 0.0;
                }
                let span = max / eps;
                let s = (t / span).max(0.0);
                let n = s.floor();
                let knot = |i: u64| max * (mix(seed, i) >> 11) as f64 / (1u64 << 53) as f64;
                let (a, b) = (knot(n as u64), knot(n as u64 + 1));
                a + (b - a) * (s - n)
            }
            Self::Jump { max, period } => {
                if ((t / period).floor() as i64) % 2 == 1 {
                    max
                } else {
                    0.0
                }
            }
        }
    }

    /// The largest delay the profile reaches (the history must reach that far back).
    pub fn max(&self) -> f64 {
        match *self {
            Self::Constant(tau) => tau,
            Self::Ramp { max, .. }
            | Self::Saw { max, .. }
            | Self::Sine { max, .. }
            | Self::Random { max, .. }
            | Self::Jump { max, .. } => max,
        }
    }

    /// The largest rise rate dtau/dt, to compare with the eps of the design (infinite for a
    /// jump of a positive height).
    pub fn max_rate(&self) -> f64 {
        match *self {
            Self::Constant(_) => 0.0,
            Self::Ramp { max, eps } | Self::Saw { max, eps } | Self::Random { max, eps, .. } => {
                if max > 0.0 {
                    eps
                } else {
                    0.0
                }
            }
            Self::Sine { max, freq } => PI * freq * max,
            Self::Jump { max, .. } => {
                if max > 0.0 {
                    f64::INFINITY
                } else {
                    0.0
                }
            }
        }
    }
}

impl std::str::FromStr for DelayProfile {
    type Err = SpecError;

    fn from_str(spec: &str) -> Result<Self, SpecError> {
        Self::parse(spec)
    }
}

/// The spec syntax that [`DelayProfile::parse`] reads.
impl std::fmt::Display for DelayProfile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Self::Constant(t) => write!(f, "const:{t}"),
            Self::Ramp { max, eps } => write!(f, "ramp:{max}:{eps}"),
            Self::Saw { max, eps } => write!(f, "saw:{max}:{eps}"),
            Self::Sine { max, freq } => write!(f, "sine:{max}:{freq}"),
            Self::Random { max, eps, seed } => write!(f, "random:{max}:{eps}:{seed}"),
            Self::Jump { max, period } => write!(f, "jump:{max}:{period}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each profile stays in [0, max] and rises no faster than max_rate (sampled finely).
    #[test]
    fn profiles_respect_their_bound_and_rate() {
        for spec in [
            "const:0.01",
            "ramp:0.02:0.5",
            "saw:0.02:0.9",
            "sine:0.02:3",
            "random:0.02:0.7:5",
            "random:0.03:0.2",
        ] {
            let d = DelayProfile::parse(spec).unwrap();
            let h = 1e-5;
            let mut worst: f64 = 0.0;
            let mut hi: f64 = 0.0;
            for k in 0..200_000 {
                let t = k as f64 * h;
                let (a, b) = (d.at(t), d.at(t + h));
                assert!((-1e-15..=d.max() + 1e-15).contains(&a), "{spec} at {t}: {a}");
                worst = worst.max((b - a) / h);
                hi = hi.max(a);
            }
            assert!(worst <= d.max_rate() * (1.0 + 1e-6) + 1e-9, "{spec}: rise rate {worst}");
            assert!(hi > 0.5 * d.max(), "{spec}: the profile never approaches its bound ({hi})");
        }
    }

    #[test]
    fn saw_drops_and_jump_breaks_the_rate_bound() {
        let s = DelayProfile::parse("saw:0.01:0.5").unwrap();
        assert!((s.at(0.019) - 0.0095).abs() < 1e-12 && s.at(0.0201) < 1e-4);
        let j = DelayProfile::parse("jump:0.01:0.1").unwrap();
        assert_eq!((j.at(0.05), j.at(0.15), j.at(0.25)), (0.0, 0.01, 0.0));
        assert!(j.max_rate().is_infinite());
    }

    #[test]
    fn display_is_the_spec_parse_reads() {
        for spec in [
            "const:0.01",
            "ramp:0.02:0.5",
            "saw:0.01:0.9",
            "sine:0.02:3",
            "random:0.02:0.5:7",
            "jump:0.01:0.1",
        ] {
            let d = DelayProfile::parse(spec).unwrap();
            assert_eq!(d.to_string(), spec);
            assert_eq!(DelayProfile::parse(&d.to_string()).unwrap(), d);
            assert!(spec.starts_with(d.kind()));
        }
    }

    #[test]
    fn random_walk_is_reproducible_from_its_seed() {
        let a = DelayProfile::parse("random:0.02:0.5:7").unwrap();
        let b = DelayProfile::parse("random:0.02:0.5:8").unwrap();
        assert_eq!(a.at(0.3), DelayProfile::parse("random:0.02:0.5:7").unwrap().at(0.3));
        assert_ne!(a.at(0.3), b.at(0.3));
    }

    #[test]
    fn bad_specs_name_the_problem() {
        for (spec, needle) in [
            ("saw:0.01:0", "EPS must be positive"),
            ("ramp:-1:0.5", "non-negative"),
            ("wobble:1", "expected const:S"),
            ("random:0.01:0.5:x", "seed 'x'"),
        ] {
            let e = DelayProfile::parse(spec).unwrap_err();
            assert!(e.to_string().contains(needle), "{spec}: {e}");
        }
    }
}
