//! Open-loop motor current u(t) for `plant-proc simulate --u`.

use super::table::{Interp, Table};
use rig_vocab::RigError;
use std::path::Path;

#[derive(Debug, Clone, PartialEq)]
pub enum CommandInput {
    Zero,
    Const(f64),
    /// Sample-and-hold of a CSV time series (t, I_m in A).
    Table(Table),
}

impl CommandInput {
    /// Parses `ZERO`, a number of amperes, or `csv:FILE`.
    pub fn parse(spec: &str) -> Result<Self, RigError> {
        if spec.eq_ignore_ascii_case("zero") {
            return Ok(Self::Zero);
        }
        if let Some(path) = spec.strip_prefix("csv:") {
            return Table::from_csv(Path::new(path), Interp::Hold).map(Self::Table);
        }
        match spec.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Self::Const(v)),
            _ => Err(RigError::usage(format!(
                "--u '{spec}': expected ZERO, a finite current in A, or csv:FILE"
            ))),
        }
    }

    #[inline]
    pub fn at(&self, t: f64) -> f64 {
        match self {
            Self::Zero => 0.0,
            Self::Const(v) => *v,
            Self::Table(tab) => tab.at(t),
        }
    }
}
