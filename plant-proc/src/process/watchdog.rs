//! The command the plant applies and the watchdog over it: after `watchdog_periods` periods
//! without a fresh command, the fallback takes over until the controller answers again.
//! Pure, so the policy is unit-tested without a process.

use rig_vocab::{Inputs, SpecError};

/// What the plant applies while no fresh command arrives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fallback {
    /// Keep the last applied current.
    Hold,
    /// Zero assist.
    Zero,
    /// Ramp the last current to zero at this rate (A/s).
    Ramp(f64),
}

impl Fallback {
    /// The fallback inputs for the next period of `dt` seconds, from `u`: each input as
    /// [`Fallback::next`] makes it.
    pub fn next_inputs(self, u: &Inputs, dt: f64) -> Inputs {
        u.map(|v| self.next(v, dt))
    }

    /// The fallback current for the next period of `dt` seconds, from `u` (A).
    pub fn next(self, u: f64, dt: f64) -> f64 {
        match self {
            Self::Hold => u,
            Self::Zero => 0.0,
            Self::Ramp(rate) => {
                let step = rate * dt;
                if u.abs() <= step {
                    0.0
                } else {
                    u - step * u.signum()
                }
            }
        }
    }
}

impl std::str::FromStr for Fallback {
    type Err = SpecError;

    /// `hold`, `zero` or `ramp:AMPS_PER_S`.
    fn from_str(s: &str) -> Result<Self, SpecError> {
        match s {
            "hold" => Ok(Self::Hold),
            "zero" => Ok(Self::Zero),
            _ => match s.strip_prefix("ramp:").and_then(|r| r.parse::<f64>().ok()) {
                Some(r) if r.is_finite() && r > 0.0 => Ok(Self::Ramp(r)),
                _ => Err(SpecError::new("fallback", s, "expected hold, zero or ramp:AMPS_PER_S")),
            },
        }
    }
}

/// The syntax `from_str` reads.
impl std::fmt::Display for Fallback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Hold => f.write_str("hold"),
            Self::Zero => f.write_str("zero"),
            Self::Ramp(rate) => write!(f, "ramp:{rate}"),
        }
    }
}

rig_vocab::serde_as_text!(Fallback);

/// The command in force: the inputs, which sample it answers, its round trip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    /// The plant's inputs (the EPS's: the current, A).
    pub u: Inputs,
    /// `answers_seq` of the command (u64::MAX: none, the fallback).
    pub seq: u64,
    /// Its round trip (ns; 0 for none).
    pub rtt: u64,
    /// The period in which it arrived.
    pub fresh_at: u64,
    /// The fallback is running.
    pub fallback: bool,
}

impl Default for Applied {
    /// Before the first command: zero current, answering nothing.
    fn default() -> Self {
        Self { u: Inputs::default(), seq: u64::MAX, rtt: 0, fresh_at: 0, fallback: false }
    }
}

impl Applied {
    /// A fresh command, arrived in period `k`.
    pub fn fresh(u: Inputs, seq: u64, rtt: u64, k: u64) -> Self {
        Self { u, seq, rtt, fresh_at: k, fallback: false }
    }

    /// The watchdog at period `k`: when no command answering sample `k` is in force and the
    /// last fresh one is `periods` or more periods old, the fallback's next current replaces
    /// it. Returns whether the fallback engaged in this period (a watchdog event).
    pub fn watch(&mut self, k: u64, periods: u64, fallback: Fallback, dt: f64) -> bool {
        if k.saturating_sub(self.fresh_at) < periods || self.seq == k {
            return false;
        }
        let engaged = !self.fallback;
        *self = Self {
            u: fallback.next_inputs(&self.u, dt),
            seq: u64::MAX,
            rtt: 0,
            fresh_at: self.fresh_at,
            fallback: true,
        };
        engaged
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn policies_parse_and_bad_ones_name_the_flag() {
        assert_eq!("hold".parse(), Ok(Fallback::Hold));
        assert_eq!("zero".parse(), Ok(Fallback::Zero));
        assert_eq!("ramp:200".parse(), Ok(Fallback::Ramp(200.0)));
        for bad in ["ramp:0", "ramp:-1", "ramp:inf", "ramp", "drop"] {
            let e = bad.parse::<Fallback>().unwrap_err().to_string();
            assert!(e.starts_with(&format!("fallback '{bad}': expected hold")), "{e}");
        }
        assert!(rig_vocab::defaults::FALLBACK.parse::<Fallback>().is_ok());
    }

    #[test]
    fn the_ramp_reaches_zero_without_overshoot() {
        let r = Fallback::Ramp(200.0);
        assert_eq!(r.next(10.0, 1e-3), 9.8);
        assert_eq!(r.next(-10.0, 1e-3), -9.8);
        assert_eq!(r.next(0.1, 1e-3), 0.0);
        assert_eq!(Fallback::Hold.next(5.0, 1e-3), 5.0);
        assert_eq!(Fallback::Zero.next(5.0, 1e-3), 0.0);
    }

    #[test]
    fn the_watchdog_engages_after_its_periods_once_and_lets_a_fresh_command_go() {
        let u = |a: f64| [a, 0.0, 0.0, 0.0];
        let mut a = Applied::fresh(u(10.0), 4, 1_000, 4);
        let (w, f) = (3, Fallback::Ramp(1000.0));
        // Periods 5 and 6 hold the command of period 4.
        assert!(!a.watch(5, w, f, 1e-3) && !a.watch(6, w, f, 1e-3));
        assert_eq!(a, Applied::fresh(u(10.0), 4, 1_000, 4));
        // Period 7: three periods without a fresh one.
        assert!(a.watch(7, w, f, 1e-3), "engages");
        assert_eq!((a.u, a.seq, a.rtt, a.fallback), (u(9.0), u64::MAX, 0, true));
        assert!(!a.watch(8, w, f, 1e-3), "one event per outage");
        assert_eq!(a.u, u(8.0));
        // An answer to the current sample is never overridden, however old fresh_at is.
        let mut b = Applied { seq: 9, ..Applied::fresh(u(1.0), 9, 0, 0) };
        assert!(!b.watch(9, w, f, 1e-3));
    }
}
