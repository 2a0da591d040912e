//! Pacing the real-time plant: one absolute deadline per period, the overrun policy, and the
//! sleep (shm_schema::os::Timer). The policy's decision is a pure function of the clock
//! reading, so it is unit-tested without sleeping.

use rig_vocab::SpecError;
use shm_schema::now_ns;
use shm_schema::os::{sleep_until, Timer};

/// What to do when a period overruns its deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OverrunPolicy {
    /// Drop the missed wake-ups and resume on the next future deadline.
    Skip,
    /// Run the missed periods back to back until on time again.
    CatchUp,
    /// Fail the run after this many overruns.
    StopAfter(u64),
}

impl std::str::FromStr for OverrunPolicy {
    type Err = SpecError;

    /// `skip`, `catchup` or `stop:N`.
    fn from_str(s: &str) -> Result<Self, SpecError> {
        match s {
            "skip" => Ok(Self::Skip),
            "catchup" => Ok(Self::CatchUp),
            _ => match s.strip_prefix("stop:").and_then(|n| n.parse().ok()) {
                Some(n) if n > 0 => Ok(Self::StopAfter(n)),
                _ => Err(SpecError::new("overrun policy", s, "expected skip, catchup or stop:N")),
            },
        }
    }
}

/// The syntax `from_str` reads.
impl std::fmt::Display for OverrunPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Skip => f.write_str("skip"),
            Self::CatchUp => f.write_str("catchup"),
            Self::StopAfter(n) => write!(f, "stop:{n}"),
        }
    }
}

rig_vocab::serde_as_text!(OverrunPolicy);

/// The deadline after the `overruns`-th overrun, found at `now` past `deadline`; None when
/// the policy ends the run.
pub fn after_overrun(
    policy: OverrunPolicy,
    deadline: u64,
    now: u64,
    period_ns: u64,
    overruns: u64,
) -> Option<u64> {
    match policy {
        OverrunPolicy::Skip => {
            let missed = now.saturating_sub(deadline).div_ceil(period_ns);
            Some(deadline + missed * period_ns)
        }
        OverrunPolicy::CatchUp => Some(deadline),
        OverrunPolicy::StopAfter(n) if overruns >= n => None,
        OverrunPolicy::StopAfter(_) => Some(deadline),
    }
}

/// One period's wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Wake {
    /// Actual minus ideal wake time (ns).
    pub latency_ns: i64,
    /// The period had overrun its deadline before the wait.
    pub overran: bool,
}

/// The run was stopped by `OverrunPolicy::StopAfter` at this many overruns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TooManyOverruns(pub u64);

/// The real-time clock of the plant: absolute deadlines `period_ns` apart.
#[derive(Debug, Clone)]
pub struct Pacer {
    pub period_ns: u64,
    pub timer: Timer,
    pub policy: OverrunPolicy,
    deadline: u64,
    pub overruns: u64,
}

impl Pacer {
    pub fn new(period_ns: u64, timer: Timer, policy: OverrunPolicy) -> Self {
        Self { period_ns, timer, policy, deadline: 0, overruns: 0 }
    }

    /// The clock starts: the first deadline is a period from now.
    pub fn start(&mut self) {
        self.deadline = now_ns() + self.period_ns;
    }

    /// Sleeps until this period's deadline (after applying the overrun policy when it has
    /// passed already) and moves the deadline on by a period.
    pub fn wait(&mut self) -> Result<Wake, TooManyOverruns> {
        let mut overran = false;
        let now = now_ns();
        if now > self.deadline {
            overran = true;
            self.overruns += 1;
            self.deadline =
                after_overrun(self.policy, self.deadline, now, self.period_ns, self.overruns)
                    .ok_or(TooManyOverruns(self.overruns))?;
        }
        sleep_until(self.deadline, self.timer);
        let latency_ns = now_ns() as i64 - self.deadline as i64;
        self.deadline += self.period_ns;
        Ok(Wake { latency_ns, overran })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn policies_parse_and_bad_ones_name_the_flag() {
        assert_eq!("skip".parse(), Ok(OverrunPolicy::Skip));
        assert_eq!("catchup".parse(), Ok(OverrunPolicy::CatchUp));
        assert_eq!("stop:3".parse(), Ok(OverrunPolicy::StopAfter(3)));
        for bad in ["stop:0", "stop:x", "stop", "drop"] {
            let e = bad.parse::<OverrunPolicy>().unwrap_err().to_string();
            assert!(e.starts_with(&format!("overrun policy '{bad}': expected skip")), "{e}");
        }
    }

    #[test]
    fn skip_resumes_on_the_next_future_deadline() {
        // 1 ms periods; the deadline at 10 ms was missed, found at 12.5 ms.
        let next = after_overrun(OverrunPolicy::Skip, 10_000_000, 12_500_000, 1_000_000, 1);
        assert_eq!(next, Some(13_000_000));
        // Found exactly on a later deadline: that one.
        let next = after_overrun(OverrunPolicy::Skip, 10_000_000, 12_000_000, 1_000_000, 1);
        assert_eq!(next, Some(12_000_000));
    }

    #[test]
    fn catchup_keeps_the_missed_deadline_and_stop_ends_at_its_count() {
        let p = 1_000_000;
        assert_eq!(after_overrun(OverrunPolicy::CatchUp, 10 * p, 15 * p, p, 9), Some(10 * p));
        let stop = OverrunPolicy::StopAfter(3);
        assert_eq!(after_overrun(stop, 10 * p, 11 * p, p, 2), Some(10 * p));
        assert_eq!(after_overrun(stop, 10 * p, 11 * p, p, 3), None);
    }

    #[test]
    fn a_pacer_waits_a_period_and_counts_an_overrun() {
        let t0 = now_ns();
        let mut pacer =
            Pacer::new(200_000, Timer::Hybrid { spin_ns: u64::MAX }, OverrunPolicy::Skip);
        pacer.start();
        let w = pacer.wait().unwrap();
        // Never early: the wait ends at or after the first deadline, a period after the start.
        let waited = now_ns() - t0;
        assert!(waited >= 200_000 && w.latency_ns >= 0, "woke {waited} ns after the start");
        // A deadline long past is an overrun, and StopAfter(1) ends at the first.
        let mut stop = Pacer::new(1, Timer::Nanosleep, OverrunPolicy::StopAfter(1));
        stop.start();
        std::thread::sleep(std::time::Duration::from_millis(1));
        assert_eq!(stop.wait(), Err(TooManyOverruns(1)));
    }
}
