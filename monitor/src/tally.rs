//! Figures kept as samples and commands arrive, so that they cover every message even when the
//! monitor records only every Nth one (`record_every`, long runs).

use crate::hops::{Beyond, Hops};
use crate::stats::Figure;
use rig_vocab::Mode;
use shm_schema::{flags, name_of, CtrlCommand, PlantSample};

pub struct Tally {
    period_ns: i64,
    mode: Mode,
    pub samples: u64,
    pub commands: u64,
    pub sample_gaps: u64,
    pub command_gaps: u64,
    pub fallback_periods: u64,
    /// Periods after the first not run on the answer to the sample before them.
    pub held_periods: u64,
    pub fault_periods: u64,
    pub dropout_periods: u64,
    /// |actual - ideal| period between consecutive sample publishes.
    pub jitter: Figure,
    pub wake: Figure,
    pub rtt: Figure,
    pub exec: Figure,
    pub hops: Hops,
    pub beyond: Beyond,
    pub controllers: Vec<String>,
    pub last: Option<PlantSample>,
    last_cmd_seq: Option<u64>,
    last_rtt_seq: u64,
    last_name: [u8; 16],
    /// Bit k: a command answering sample k was seen; bit k of `applied`: the plant applied
    /// one. Every applied answer must have been seen: [`Tally::unrecorded_commands`].
    seen: Bits,
    applied: Bits,
}

/// A growable bit set over sample numbers (an eighth of a byte per period).
#[derive(Default)]
struct Bits(Vec<u64>);

impl Bits {
    fn set(&mut self, k: u64) {
        let (w, b) = ((k / 64) as usize, k % 64);
        if w >= self.0.len() {
            self.0.resize(w + 1, 0);
        }
        self.0[w] |= 1 << b;
    }

    /// The bits set here and not in `other`.
    fn not_in(&self, other: &Bits) -> Vec<u64> {
        let o = |i: usize| other.0.get(i).copied().unwrap_or(0);
        let mut out = Vec::new();
        for (i, w) in self.0.iter().enumerate() {
            let mut rest = w & !o(i);
            while rest != 0 {
                out.push(i as u64 * 64 + u64::from(rest.trailing_zeros()));
                rest &= rest - 1;
            }
        }
        out
    }
}

impl Tally {
    pub fn new(period_ns: i64, mode: Mode) -> Self {
        Self {
            period_ns,
            mode,
            samples: 0,
            commands: 0,
            sample_gaps: 0,
            command_gaps: 0,
            fallback_periods: 0,
            held_periods: 0,
            fault_periods: 0,
            dropout_periods: 0,
            jitter: Figure::default(),
            wake: Figure::default(),
            rtt: Figure::default(),
            exec: Figure::default(),
            hops: Hops::default(),
            beyond: Beyond::default(),
            controllers: Vec::new(),
            last: None,
            last_cmd_seq: None,
            last_rtt_seq: u64::MAX,
            last_name: [0xff; 16],
            seen: Bits::default(),
            applied: Bits::default(),
        }
    }

    pub fn sample(&mut self, s: &PlantSample) {
        self.samples += 1;
        if let Some(p) = &self.last {
            self.sample_gaps += s.seq.saturating_sub(p.seq + 1);
            if self.mode == Mode::Realtime {
                let d = s.t_pub_ns as i64 - p.t_pub_ns as i64;
                self.jitter.record((d - self.period_ns).unsigned_abs());
            }
        }
        if s.seq > 0 && self.mode == Mode::Realtime {
            self.wake.record(s.wake_latency_ns.unsigned_abs());
        }
        // A held command is reported again by the following samples: counted once.
        if s.round_trip_ns > 0 && s.u_seq != self.last_rtt_seq {
            self.rtt.record(s.round_trip_ns);
            self.last_rtt_seq = s.u_seq;
        }
        self.hops.sample(s);
        if s.u_seq != u64::MAX {
            self.applied.set(s.u_seq);
        }
        self.fallback_periods += u64::from(s.flags & flags::FALLBACK != 0);
        self.held_periods += u64::from(s.seq > 0 && s.u_seq != s.seq - 1);
        self.fault_periods += u64::from(s.faults != 0);
        self.dropout_periods += u64::from(s.flags & flags::DROPOUT != 0);
        self.last = Some(*s);
    }

    pub fn command(&mut self, c: &CtrlCommand) {
        self.commands += 1;
        if let Some(p) = self.last_cmd_seq {
            self.command_gaps += c.answers_seq.saturating_sub(p + 1);
        }
        self.last_cmd_seq = Some(c.answers_seq);
        self.seen.set(c.answers_seq);
        self.exec.record(c.exec_ns);
        self.hops.command(c);
        if c.controller != self.last_name {
            self.last_name = c.controller;
            let name = name_of(&c.controller);
            if !self.controllers.contains(&name) {
                self.controllers.push(name);
            }
        }
    }
}

impl Tally {
    /// The samples whose answer the plant applied and the monitor never saw: its record of
    /// commands is incomplete (a lost message, a subscriber that joined too late, or a
    /// controller SIGKILLed between delivering to the plant and to the monitor).
    pub fn unrecorded(&self) -> Vec<u64> {
        self.applied.not_in(&self.seen)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_answer_reported_by_several_samples_counts_once() {
        let mut t = Tally::new(1_000_000, Mode::Realtime);
        let s = |seq, u_seq, rtt| PlantSample {
            seq,
            t_pub_ns: seq * 1_000_000,
            u_seq,
            round_trip_ns: rtt,
            ..Default::default()
        };
        // Answer 0 applied in period 1 and held through period 2; answer 2 in period 3.
        for x in [s(0, u64::MAX, 0), s(1, 0, 2000), s(2, 0, 2000), s(3, 2, 3000)] {
            t.sample(&x);
        }
        assert_eq!(t.rtt.percentiles().count, 2);
    }

    #[test]
    fn an_applied_answer_the_monitor_never_saw_is_unrecorded() {
        let mut t = Tally::new(1_000_000, Mode::Lockstep);
        let c = |answers_seq| CtrlCommand { answers_seq, ..Default::default() };
        let s = |seq, u_seq| PlantSample { seq, u_seq, ..Default::default() };
        t.sample(&s(0, u64::MAX));
        for k in 1..200 {
            t.sample(&s(k, k - 1));
        }
        (0..199).filter(|k| *k != 70 && *k != 130).for_each(|k| t.command(&c(k)));
        assert_eq!(t.unrecorded(), [70, 130]);
        t.command(&c(70));
        t.command(&c(130));
        assert!(t.unrecorded().is_empty());
    }
}
