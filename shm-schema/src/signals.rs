//! The names, units and order of a run's signals: what a sample's `y` and a command's `u`
//! are, announced once per run by the plant on `rig/signals` (docs/protocol.md, "Signals").
//! [`Signals`] is the table as the processes hold it (and as summary.json and the recording
//! write it); [`SignalTable`] is its fixed-size message.

use crate::{MAX_INPUTS, MAX_OUTPUTS};
use iceoryx2::prelude::*;

/// Bytes of a signal's name on the wire (UTF-8, NUL-padded).
pub const NAME_LEN: usize = 48;
/// Bytes of a signal's unit on the wire.
pub const UNIT_LEN: usize = 16;
const SLOTS: usize = MAX_OUTPUTS + MAX_INPUTS;

/// A named signal and its unit.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SignalName {
    pub name: String,
    pub unit: String,
}

/// A run's signals: the plant's outputs (a sample's `y`, in order) and its inputs (a command's
/// `u`, in order).
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Signals {
    pub outputs: Vec<SignalName>,
    pub inputs: Vec<SignalName>,
}

/// Why a plant's signals do not fit the wire.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SignalsError(pub String);

impl std::fmt::Display for SignalsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl Signals {
    /// Outputs and inputs given as (name, unit), checked against the wire's limits: at most
    /// MAX_OUTPUTS and MAX_INPUTS, names unique, non-empty, without NUL and within their
    /// bytes, at least one output and one input.
    pub fn new<'a>(
        outputs: impl IntoIterator<Item = (&'a str, &'a str)>,
        inputs: impl IntoIterator<Item = (&'a str, &'a str)>,
    ) -> Result<Self, SignalsError> {
        let list = |v: &mut dyn Iterator<Item = (&'a str, &'a str)>| -> Vec<SignalName> {
            v.map(|(n, u)| SignalName { name: n.into(), unit: u.into() }).collect()
        };
        let s =
            Self { outputs: list(&mut outputs.into_iter()), inputs: list(&mut inputs.into_iter()) };
        s.check()?;
        Ok(s)
    }

    /// The EPS's signals (`rig_vocab::state::EPS_OUTPUTS`, `EPS_INPUTS`).
    pub fn eps() -> Self {
        use rig_vocab::state::{EPS_INPUTS, EPS_OUTPUTS};
        Self::new(EPS_OUTPUTS, EPS_INPUTS).expect("the EPS's signals fit the wire")
    }

    fn check(&self) -> Result<(), SignalsError> {
        let bad = |s: String| Err(SignalsError(s));
        for (what, list, max) in
            [("outputs", &self.outputs, MAX_OUTPUTS), ("inputs", &self.inputs, MAX_INPUTS)]
        {
            if list.is_empty() {
                return bad(format!("the plant has no {what}: the loop needs at least one"));
            }
            if list.len() > max {
                return bad(format!(
                    "the plant has {} {what}; a sample carries at most {max}: map fewer",
                    list.len()
                ));
            }
        }
        let all: Vec<&SignalName> = self.outputs.iter().chain(&self.inputs).collect();
        for (i, s) in all.iter().enumerate() {
            if s.name.is_empty() || s.name.contains('\0') || s.name.len() > NAME_LEN {
                return bad(format!(
                    "signal name '{}' must be 1 to {NAME_LEN} bytes without NUL",
                    s.name
                ));
            }
            if s.unit.contains('\0') || s.unit.len() > UNIT_LEN {
                return bad(format!(
                    "unit '{}' of {} must be at most {UNIT_LEN} bytes",
                    s.unit, s.name
                ));
            }
            if all[..i].iter().any(|o| o.name == s.name) {
                return bad(format!("signal name '{}' is given twice", s.name));
            }
        }
        Ok(())
    }

    /// The index of output `name`.
    pub fn output(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|s| s.name == name)
    }

    /// The index of input `name`.
    pub fn input(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|s| s.name == name)
    }

    /// The indices of `names` among the outputs, or a one-line error naming those missing
    /// and what there is (`who` needs them).
    pub fn bind_outputs<const N: usize>(
        &self,
        names: [&str; N],
        who: &str,
    ) -> Result<[usize; N], SignalsError> {
        let missing: Vec<&str> =
            names.iter().copied().filter(|n| self.output(n).is_none()).collect();
        if !missing.is_empty() {
            let have: Vec<&str> = self.outputs.iter().map(|s| s.name.as_str()).collect();
            return Err(SignalsError(format!(
                "{who} needs the plant outputs {}, which this plant does not have (it has {})",
                missing.join(", "),
                have.join(", ")
            )));
        }
        Ok(names.map(|n| self.output(n).unwrap_or(0)))
    }

    /// The table as its message.
    pub fn table(&self) -> SignalTable {
        let mut t = SignalTable {
            n_y: self.outputs.len() as u32,
            n_u: self.inputs.len() as u32,
            names: [[0; NAME_LEN]; SLOTS],
            units: [[0; UNIT_LEN]; SLOTS],
        };
        let put = |field: &mut [u8], s: &str| field[..s.len()].copy_from_slice(s.as_bytes());
        for (i, s) in self.outputs.iter().chain(&self.inputs).enumerate() {
            put(&mut t.names[i], &s.name);
            put(&mut t.units[i], &s.unit);
        }
        t
    }
}

/// A run's signals as announced on `rig/signals` (plant -> every process, with history):
/// outputs first (`n_y`), then inputs (`n_u`), each a NUL-padded UTF-8 name and unit.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("eps_hil::SignalTable")]
#[repr(C)]
pub struct SignalTable {
    pub n_y: u32,
    pub n_u: u32,
    pub names: [[u8; NAME_LEN]; SLOTS],
    pub units: [[u8; UNIT_LEN]; SLOTS],
}

impl SignalTable {
    /// The table's signals, or why the message is not a table.
    pub fn signals(&self) -> Result<Signals, SignalsError> {
        let (n_y, n_u) = (self.n_y as usize, self.n_u as usize);
        if n_y > MAX_OUTPUTS || n_u > MAX_INPUTS {
            return Err(SignalsError(format!("a signal table of {n_y} outputs and {n_u} inputs")));
        }
        let text = |b: &[u8]| {
            let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
            String::from_utf8_lossy(&b[..end]).into_owned()
        };
        let at = |i: usize| SignalName { name: text(&self.names[i]), unit: text(&self.units[i]) };
        let s = Signals {
            outputs: (0..n_y).map(at).collect(),
            inputs: (n_y..n_y + n_u).map(at).collect(),
        };
        s.check()?;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_round_trips_and_the_limits_are_named() {
        let eps = Signals::eps();
        assert_eq!((eps.outputs.len(), eps.inputs.len()), (12, 1));
        assert_eq!(eps.table().signals().unwrap(), eps);
        assert_eq!((eps.output("T_sen"), eps.input("I_m")), (Some(8), Some(0)));
        let many: Vec<String> = (0..=MAX_OUTPUTS).map(|i| format!("y{i}")).collect();
        let e = Signals::new(many.iter().map(|n| (n.as_str(), "")), [("u", "V")]).unwrap_err();
        assert!(e.0.contains("25 outputs") && e.0.contains("at most 24"), "{e}");
        let e = Signals::new([("a", ""), ("a", "")], [("u", "")]).unwrap_err();
        assert!(e.0.contains("'a' is given twice"), "{e}");
        assert!(Signals::new([("a", "")], []).unwrap_err().0.contains("no inputs"));
        let long = "x".repeat(NAME_LEN + 1);
        assert!(Signals::new([(long.as_str(), "")], [("u", "")]).is_err());
        let e = eps.bind_outputs(["T_sen", "omega"], "the PID").unwrap_err();
        assert!(e.0.starts_with("the PID needs the plant outputs omega,"), "{e}");
        assert_eq!(eps.bind_outputs(["v", "theta_c"], "x").unwrap(), [10, 0]);
    }
}
