//! The columns of a recorded sample: one table that samples.csv's header and rows, run.mcap's
//! schema and messages, and docs/run-folder.md's completeness test all read, so that a file
//! never names a field differently from another.

use crate::{name_of, CurrentCommand, PlantSample};
use rig_vocab::{N_STATES, STATE_NAMES};
use std::borrow::Cow;
use std::fmt;

/// One recorded field of a `PlantSample`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleColumn {
    Seq,
    T,
    /// The measured state i, as the controller saw it.
    X(usize),
    TSen,
    TD,
    /// The current applied over the period that ended at this sample.
    U,
    /// The sample its command answered; -1: the fallback.
    USeq,
    Flags,
    Tau,
    TPubNs,
    WakeLatencyNs,
    RoundTripNs,
    TauMeas,
    TauCmd,
    Faults,
    TSenTrue,
    /// The true state i.
    XTrue(usize),
}

/// A column's value: written as Rust prints it (f64 in full, integers as they are).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Float(f64),
    Int(i64),
    UInt(u64),
    /// A controller's name (NUL-padded ASCII).
    Name([u8; 16]),
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Float(v) => write!(f, "{v}"),
            Self::Int(v) => write!(f, "{v}"),
            Self::UInt(v) => write!(f, "{v}"),
            Self::Name(n) => f.write_str(&name_of(n)),
        }
    }
}

const fn states<const N: usize>(truth: bool) -> [SampleColumn; N] {
    let mut out = [SampleColumn::Seq; N];
    let mut i = 0;
    while i < N {
        out[i] = if truth { SampleColumn::XTrue(i) } else { SampleColumn::X(i) };
        i += 1;
    }
    out
}

const MEASURED: [SampleColumn; N_STATES] = states(false);
const TRUE: [SampleColumn; N_STATES] = states(true);

/// Every recorded column, in samples.csv's order.
pub fn sample_columns() -> impl Iterator<Item = SampleColumn> {
    use SampleColumn::*;
    [Seq, T]
        .into_iter()
        .chain(MEASURED)
        .chain([TSen, TD, U, USeq, Flags, Tau, TPubNs, WakeLatencyNs, RoundTripNs, TauMeas, TauCmd])
        .chain([Faults, TSenTrue])
        .chain(TRUE)
}

impl SampleColumn {
    pub fn name(self) -> Cow<'static, str> {
        use SampleColumn::*;
        Cow::Borrowed(match self {
            X(i) => STATE_NAMES[i],
            XTrue(i) => return Cow::Owned(format!("{}_true", STATE_NAMES[i])),
            Seq => "seq",
            T => "t",
            TSen => "T_sen",
            TD => "T_d",
            U => "u",
            USeq => "u_seq",
            Flags => "flags",
            Tau => "tau",
            TPubNs => "t_pub_ns",
            WakeLatencyNs => "wake_latency_ns",
            RoundTripNs => "round_trip_ns",
            TauMeas => "tau_meas",
            TauCmd => "tau_cmd",
            Faults => "faults",
            TSenTrue => "T_sen_true",
        })
    }

    pub fn get(self, s: &PlantSample) -> Value {
        use SampleColumn::*;
        use Value::{Float, Int, UInt};
        match self {
            Seq => UInt(s.seq),
            T => Float(s.t),
            X(i) => Float(s.x[i]),
            TSen => Float(s.t_sen),
            TD => Float(s.t_d),
            U => Float(s.u_applied),
            USeq => Int(if s.u_seq == u64::MAX { -1 } else { s.u_seq as i64 }),
            Flags => UInt(s.flags.into()),
            Tau => Float(s.tau),
            TPubNs => UInt(s.t_pub_ns),
            WakeLatencyNs => Int(s.wake_latency_ns),
            RoundTripNs => UInt(s.round_trip_ns),
            TauMeas => Float(s.tau_meas),
            TauCmd => Float(s.tau_cmd),
            Faults => UInt(s.faults.into()),
            TSenTrue => Float(s.t_sen_true),
            XTrue(i) => Float(s.x_true[i]),
        }
    }
}

/// One recorded field of a `CurrentCommand`: commands.csv's columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandColumn {
    AnswersSeq,
    IM,
    TRecvNs,
    TPubNs,
    ExecNs,
    Controller,
}

/// Every command column, in commands.csv's order.
pub fn command_columns() -> impl Iterator<Item = CommandColumn> {
    use CommandColumn::*;
    [AnswersSeq, IM, TRecvNs, TPubNs, ExecNs, Controller].into_iter()
}

impl CommandColumn {
    pub fn name(self) -> &'static str {
        use CommandColumn::*;
        match self {
            AnswersSeq => "answers_seq",
            IM => "i_m",
            TRecvNs => "t_recv_ns",
            TPubNs => "t_pub_ns",
            ExecNs => "exec_ns",
            Controller => "controller",
        }
    }

    pub fn get(self, c: &CurrentCommand) -> Value {
        use CommandColumn::*;
        match self {
            AnswersSeq => Value::UInt(c.answers_seq),
            IM => Value::Float(c.i_m),
            TRecvNs => Value::UInt(c.t_recv_ns),
            TPubNs => Value::UInt(c.t_pub_ns),
            ExecNs => Value::UInt(c.exec_ns),
            Controller => Value::Name(c.controller),
        }
    }
}

/// samples.csv's header line (without the newline).
pub fn sample_header() -> String {
    sample_columns().map(|c| c.name()).collect::<Vec<_>>().join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_names_every_state_twice_and_nothing_twice() {
        let names: Vec<String> = sample_columns().map(|c| c.name().into_owned()).collect();
        assert_eq!(names.len(), 2 + 2 * N_STATES + 13);
        let mut unique = names.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), names.len(), "{names:?}");
        assert!(names.starts_with(&["seq".into(), "t".into(), "theta_c".into()]));
        assert_eq!(names.last().map(String::as_str), Some("gamma_true"));
    }

    #[test]
    fn values_come_from_their_fields() {
        let s = PlantSample {
            seq: 7,
            u_seq: u64::MAX,
            u_applied: 1.5,
            wake_latency_ns: -3,
            ..Default::default()
        };
        assert_eq!(SampleColumn::Seq.get(&s), Value::UInt(7));
        assert_eq!(SampleColumn::USeq.get(&s), Value::Int(-1));
        assert_eq!(SampleColumn::U.get(&s).to_string(), "1.5");
        assert_eq!(SampleColumn::WakeLatencyNs.get(&s).to_string(), "-3");
    }
}
