//! The columns of a recorded sample: one table that samples.csv's header and rows, run.mcap's
//! schema and messages, and docs/run-folder.md's completeness test all read, so that a file
//! never names a field differently from another.

use crate::{name_of, CtrlCommand, PlantSample, Signals};
use std::fmt;

/// One recorded field of a `PlantSample`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleColumn {
    Seq,
    T,
    /// Output i as the controller saw it.
    Y(usize),
    /// Input i as applied over the period that ended at this sample.
    U(usize),
    /// The sample its command answered; -1: the fallback.
    USeq,
    Flags,
    TPubNs,
    WakeLatencyNs,
    RoundTripNs,
    TauMeas,
    TauCmd,
    Faults,
    /// Output i as it is.
    YTrue(usize),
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

/// A run's sample columns, in samples.csv's order, with their names: seq, t, the outputs as
/// measured, the inputs as applied over the period that ended at the sample (named as the
/// plant names them: commands.csv has the same names for the commanded values), the loop's
/// stamps and counters, the outputs as they are (`<output>_true`).
#[derive(Debug, Clone, PartialEq)]
pub struct SampleColumns {
    pub columns: Vec<SampleColumn>,
    pub names: Vec<String>,
}

impl SampleColumns {
    pub fn new(sig: &Signals) -> Self {
        use SampleColumn::*;
        let (ny, nu) = (sig.outputs.len(), sig.inputs.len());
        let columns: Vec<SampleColumn> = [Seq, T]
            .into_iter()
            .chain((0..ny).map(Y))
            .chain((0..nu).map(U))
            .chain([USeq, Flags, TPubNs, WakeLatencyNs, RoundTripNs, TauMeas, TauCmd, Faults])
            .chain((0..ny).map(YTrue))
            .collect();
        let names = columns.iter().map(|c| c.name(sig)).collect();
        Self { columns, names }
    }

    /// The index of the column `name`.
    pub fn position(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// samples.csv's header line (without the newline).
    pub fn header(&self) -> String {
        self.names.join(",")
    }
}

impl SampleColumn {
    pub fn name(self, sig: &Signals) -> String {
        use SampleColumn::*;
        match self {
            Y(i) => return sig.outputs[i].name.clone(),
            YTrue(i) => return format!("{}_true", sig.outputs[i].name),
            U(i) => return sig.inputs[i].name.clone(),
            _ => {}
        }
        match self {
            Seq => "seq",
            T => "t",
            USeq => "u_seq",
            Flags => "flags",
            TPubNs => "t_pub_ns",
            WakeLatencyNs => "wake_latency_ns",
            RoundTripNs => "round_trip_ns",
            TauMeas => "tau_meas",
            TauCmd => "tau_cmd",
            Faults => "faults",
            Y(_) | YTrue(_) | U(_) => unreachable!("named above"),
        }
        .to_string()
    }

    /// The column's unit: an output's or input's as the plant declares it, a stamp's or
    /// duration's (`s`, `ns`), empty for counts, sequence numbers and bit sets.
    pub fn unit(self, sig: &Signals) -> String {
        use SampleColumn::*;
        match self {
            Y(i) | YTrue(i) => sig.outputs[i].unit.clone(),
            U(i) => sig.inputs[i].unit.clone(),
            T | TauMeas | TauCmd => "s".into(),
            TPubNs | WakeLatencyNs | RoundTripNs => "ns".into(),
            Seq | USeq | Flags | Faults => String::new(),
        }
    }

    pub fn get(self, s: &PlantSample) -> Value {
        use SampleColumn::*;
        use Value::{Float, Int, UInt};
        match self {
            Seq => UInt(s.seq),
            T => Float(s.t),
            Y(i) => Float(s.y[i]),
            U(i) => Float(s.u_applied[i]),
            USeq => Int(if s.u_seq == u64::MAX { -1 } else { s.u_seq as i64 }),
            Flags => UInt(s.flags.into()),
            TPubNs => UInt(s.t_pub_ns),
            WakeLatencyNs => Int(s.wake_latency_ns),
            RoundTripNs => UInt(s.round_trip_ns),
            TauMeas => Float(s.tau_meas),
            TauCmd => Float(s.tau_cmd),
            Faults => UInt(s.faults.into()),
            YTrue(i) => Float(s.y_true[i]),
        }
    }
}

/// One recorded field of a `CtrlCommand`: commands.csv's columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandColumn {
    AnswersSeq,
    /// Input i, named as the plant names it.
    U(usize),
    TRecvNs,
    TPubNs,
    ExecNs,
    Controller,
}

/// Every command column of a run with signals `sig`, in commands.csv's order.
pub fn command_columns(sig: &Signals) -> Vec<CommandColumn> {
    use CommandColumn::*;
    [AnswersSeq]
        .into_iter()
        .chain((0..sig.inputs.len()).map(U))
        .chain([TRecvNs, TPubNs, ExecNs, Controller])
        .collect()
}

impl CommandColumn {
    pub fn name(self, sig: &Signals) -> String {
        use CommandColumn::*;
        match self {
            AnswersSeq => "answers_seq",
            U(i) => return sig.inputs[i].name.clone(),
            TRecvNs => "t_recv_ns",
            TPubNs => "t_pub_ns",
            ExecNs => "exec_ns",
            Controller => "controller",
        }
        .to_string()
    }

    /// The column's unit (as [`SampleColumn::unit`]).
    pub fn unit(self, sig: &Signals) -> String {
        use CommandColumn::*;
        match self {
            U(i) => sig.inputs[i].unit.clone(),
            TRecvNs | TPubNs | ExecNs => "ns".into(),
            AnswersSeq | Controller => String::new(),
        }
    }

    pub fn get(self, c: &CtrlCommand) -> Value {
        use CommandColumn::*;
        match self {
            AnswersSeq => Value::UInt(c.answers_seq),
            U(i) => Value::Float(c.u[i]),
            TRecvNs => Value::UInt(c.t_recv_ns),
            TPubNs => Value::UInt(c.t_pub_ns),
            ExecNs => Value::UInt(c.exec_ns),
            Controller => Value::Name(c.controller),
        }
    }
}

/// columns.csv: every column of samples.csv and commands.csv with its unit, one row each
/// (`file`, `column`, `unit`), so that a CSV reader finds the units without the JSON.
pub fn units_table(sig: &Signals) -> Vec<[String; 3]> {
    let samples = SampleColumns::new(sig);
    let rows = samples
        .columns
        .iter()
        .zip(&samples.names)
        .map(|(c, n)| ["samples.csv".to_string(), n.clone(), c.unit(sig)]);
    let commands =
        command_columns(sig).into_iter().map(|c| ["commands.csv".into(), c.name(sig), c.unit(sig)]);
    rows.chain(commands).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_column_has_its_unit() {
        let sig = Signals::eps();
        let table = units_table(&sig);
        let unit = |f: &str, c: &str| {
            table.iter().find(|r| r[0] == f && r[1] == c).map(|r| r[2].clone()).unwrap()
        };
        let n = SampleColumns::new(&sig).names.len() + command_columns(&sig).len();
        assert_eq!(table.len(), n);
        assert_eq!(unit("samples.csv", "theta_c"), "rad");
        assert_eq!(unit("samples.csv", "T_sen_true"), "N·m");
        assert_eq!(unit("samples.csv", "I_m"), unit("commands.csv", "I_m"));
        assert_eq!(unit("samples.csv", "round_trip_ns"), "ns");
        assert_eq!(unit("commands.csv", "answers_seq"), "");
    }

    #[test]
    fn the_table_names_every_output_twice_and_nothing_twice() {
        let sig = Signals::eps();
        let names = SampleColumns::new(&sig).names;
        assert_eq!(names.len(), 2 + 2 * 12 + 1 + 8);
        let mut unique = names.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), names.len(), "{names:?}");
        assert!(names.starts_with(&["seq".into(), "t".into(), "theta_c".into()]));
        assert!(names.contains(&"I_m".into()) && names.contains(&"T_sen_true".into()));
        assert_eq!(names.last().map(String::as_str), Some("tau_true"));
        let cmd: Vec<String> = command_columns(&sig).iter().map(|c| c.name(&sig)).collect();
        assert_eq!(cmd[..2], ["answers_seq".to_string(), "I_m".into()]);
    }

    #[test]
    fn values_come_from_their_fields() {
        let mut s =
            PlantSample { seq: 7, u_seq: u64::MAX, wake_latency_ns: -3, ..Default::default() };
        s.u_applied[0] = 1.5;
        s.y_true[2] = 0.25;
        assert_eq!(SampleColumn::Seq.get(&s), Value::UInt(7));
        assert_eq!(SampleColumn::USeq.get(&s), Value::Int(-1));
        assert_eq!(SampleColumn::U(0).get(&s).to_string(), "1.5");
        assert_eq!(SampleColumn::YTrue(2).get(&s).to_string(), "0.25");
        assert_eq!(SampleColumn::WakeLatencyNs.get(&s).to_string(), "-3");
    }
}
