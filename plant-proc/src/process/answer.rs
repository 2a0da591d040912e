//! Which command the plant acts on: the decision for one command that reached it, and the
//! publish stamps its round trip is measured against. Pure, so the rules are unit-tested
//! without a process (docs/protocol.md, "Commands the plant refuses").

use rig_vocab::Inputs;

/// What the plant makes of one command after the command path (faults) let it through.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// Act on it from this period on: `u` within the limit, `clamped` when an input was
    /// beyond.
    Apply { u: Inputs, clamped: bool },
    /// Valid, but it answers a sample `watchdog_periods` or more periods old: the controller
    /// cannot keep up, and acting on it would apply a stale law.
    Late,
    /// Not a number (NaN, ±inf) in an input the plant has, a repeat or an older answer than one already applied, or
    /// an answer to a sample not yet published.
    Rejected,
}

/// The rules a command must pass, for sample period `k`, after `last_answered` (the newest
/// sample already answered by an applied command), for a plant of `n` inputs (the others
/// are set to 0 whatever the command holds there).
pub fn decide(
    answers_seq: u64,
    u: &Inputs,
    n: usize,
    k: u64,
    last_answered: Option<u64>,
    (watchdog_periods, limit): (u64, &Inputs),
) -> Decision {
    if answers_seq.saturating_add(watchdog_periods) <= k {
        return Decision::Late;
    }
    let n = n.min(u.len());
    if u[..n].iter().any(|v| !v.is_finite())
        || last_answered.is_some_and(|l| answers_seq <= l)
        || answers_seq > k
    {
        return Decision::Rejected;
    }
    let mut out = Inputs::default();
    let mut clamped = false;
    for ((o, v), l) in out.iter_mut().zip(&u[..n]).zip(limit) {
        clamped |= v.abs() > *l;
        *o = v.clamp(-l, *l);
    }
    Decision::Apply { u: out, clamped }
}

/// Publish stamps kept, by sequence number, so that an answer arriving periods after its
/// sample gets its round trip from that sample's publish (the watchdog takes answers up to
/// `--watchdog` periods old; an older one's round trip is not stamped).
pub const STAMPS: usize = 64;

/// The publish stamps (CLOCK_MONOTONIC, ns) of the last [`STAMPS`] samples, in a ring.
#[derive(Debug, Clone)]
pub struct Stamps([(u64, u64); STAMPS]);

impl Default for Stamps {
    fn default() -> Self {
        Self([(u64::MAX, 0); STAMPS])
    }
}

impl Stamps {
    pub fn record(&mut self, seq: u64, t_pub_ns: u64) {
        self.0[seq as usize % STAMPS] = (seq, t_pub_ns);
    }

    /// The round trip of an answer to `seq` that arrived at `arrival_ns`; 0 when that
    /// sample's stamp has been overwritten.
    pub fn round_trip(&self, seq: u64, arrival_ns: u64) -> u64 {
        match self.0[seq as usize % STAMPS] {
            (s, sent) if s == seq => arrival_ns.saturating_sub(sent),
            _ => 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULES: (u64, &Inputs) = (3, &[80.0; rig_vocab::MAX_INPUTS]);

    /// A one-input command (the EPS's), or its decision.
    fn one(answers: u64, i_m: f64, k: u64, last: Option<u64>) -> Decision {
        decide(answers, &[i_m, 0.0, 0.0, 0.0], 1, k, last, RULES)
    }

    fn apply(u: f64, clamped: bool) -> Decision {
        Decision::Apply { u: [u, 0.0, 0.0, 0.0], clamped }
    }

    #[test]
    fn a_fresh_answer_is_applied_and_an_excess_clamped() {
        assert_eq!(one(5, 1.5, 5, Some(4)), apply(1.5, false));
        assert_eq!(one(5, 1e12, 5, None), apply(80.0, true));
        assert_eq!(one(5, -90.0, 6, None), apply(-80.0, true));
        // Each input of a plant with more than one is clamped; what is beyond them is 0.
        let d = decide(5, &[1.0, -100.0, f64::NAN, 7.0], 2, 5, None, RULES);
        assert_eq!(d, Decision::Apply { u: [1.0, -80.0, 0.0, 0.0], clamped: true });
        // Each against its own bound.
        let each = (3, &[10.0, 2.0, 0.0, 0.0]);
        let d = decide(5, &[-12.0, 1.5, 0.0, 0.0], 2, 5, None, each);
        assert_eq!(d, Decision::Apply { u: [-10.0, 1.5, 0.0, 0.0], clamped: true });
        let d = decide(5, &[9.0, 2.5, 0.0, 0.0], 2, 5, None, each);
        assert_eq!(d, Decision::Apply { u: [9.0, 2.0, 0.0, 0.0], clamped: true });
    }

    #[test]
    fn non_numbers_repeats_and_future_answers_are_rejected() {
        for i_m in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(one(5, i_m, 5, None), Decision::Rejected);
        }
        let second_nan = decide(5, &[1.0, f64::NAN, 0.0, 0.0], 2, 5, None, RULES);
        assert_eq!(second_nan, Decision::Rejected, "any input of the plant's");
        assert_eq!(one(4, 1.0, 5, Some(4)), Decision::Rejected, "repeat");
        assert_eq!(one(3, 1.0, 5, Some(4)), Decision::Rejected, "older");
        assert_eq!(one(6, 1.0, 5, None), Decision::Rejected, "future");
        assert_eq!(one(u64::MAX, 1.0, 5, None), Decision::Rejected, "far future");
    }

    #[test]
    fn an_answer_watchdog_periods_old_is_late_even_if_malformed() {
        assert_eq!(one(2, 1.0, 5, None), Decision::Late);
        assert_eq!(one(2, f64::NAN, 5, None), Decision::Late);
        assert_eq!(one(3, 1.0, 5, None), apply(1.0, false));
    }

    #[test]
    fn stamps_give_the_round_trip_until_overwritten() {
        let mut s = Stamps::default();
        s.record(7, 1_000);
        assert_eq!(s.round_trip(7, 1_250), 250);
        assert_eq!(s.round_trip(7 + STAMPS as u64, 1_250), 0, "another sample's slot");
        s.record(7 + STAMPS as u64, 2_000);
        assert_eq!(s.round_trip(7, 2_500), 0, "overwritten");
        assert_eq!(s.round_trip(0, 5), 0, "never stamped");
    }
}
