//! Command-line pieces shared by every rig binary.

use crate::Params;
use clap::Args;
use rig_vocab::{RigError, SpecError};
use std::path::PathBuf;

/// A spec flag's value that did not parse (`--delay-meas`, `--fault`, ...): a usage error
/// naming the flag, then what the spec's parser said.
pub fn flag_error(flag: &str, e: impl std::fmt::Display) -> RigError {
    RigError::usage(format!("--{flag} {e}"))
}

/// A policy flag's value (`--mode`, `--timer`, `--overrun`, `--fallback`, `--wait`, ...),
/// parsed by its type; a bad one is a usage error naming the flag and what it allows.
pub fn flag_value<T: std::str::FromStr<Err = SpecError>>(
    flag: &str,
    value: &str,
) -> Result<T, RigError> {
    value.parse().map_err(|e: SpecError| RigError::usage(format!("--{flag} '{value}': {}", e.why)))
}

/// The parameter set: a preset, then a TOML file, then each --set, in that order.
#[derive(Args, Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamArgs {
    /// Parameter preset: paper (Table 1 as printed) or realistic (J_c = 0.04 kg·m²).
    #[arg(long, default_value = "paper")]
    pub preset: String,
    /// TOML file of NAME = VALUE overrides.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override one parameter, NAME=VALUE (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
}

impl ParamArgs {
    pub fn resolve(&self) -> Result<Params, RigError> {
        Params::resolve(&self.preset, self.config.as_deref(), &self.set)
    }
}

/// Operating-system options of a rig process.
#[derive(Args, Debug, Clone)]
pub struct OsArgs {
    /// Pin to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority (warns and runs normally where not permitted).
    #[arg(long)]
    pub fifo: Option<i32>,
    /// mlockall (warns where not permitted).
    #[arg(long)]
    pub mlock: bool,
}

impl OsArgs {
    /// Pins, and asks for SCHED_FIFO and mlockall, as given; `who` prefixes any warning.
    pub fn apply(&self, who: &str) {
        shm_schema::os::pin(self.cpu, who);
        shm_schema::os::realtime(self.fifo, self.mlock, who);
    }
}

/// The flags of `T`, or the process ends: help and version as clap prints them (exit 0); a
/// usage error on one line, `PROGRAM: error: ...` naming the flag and its value, with exit 2,
/// as every other bad input of the rig's tools is reported.
pub fn parse_flags<T: clap::Parser>(program: &str) -> T {
    T::try_parse().unwrap_or_else(|e| {
        use clap::error::ErrorKind::{DisplayHelp, DisplayVersion};
        if matches!(e.kind(), DisplayHelp | DisplayVersion) || !e.use_stderr() {
            e.exit()
        }
        eprintln!("{program}: error: {}", one_line(&e.to_string()));
        std::process::exit(2)
    })
}

/// A clap error's text on one line: its lines up to the usage, joined.
fn one_line(text: &str) -> String {
    text.lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
        .trim_start_matches("error: ")
        .to_string()
}

#[cfg(test)]
mod tests {
    /// A clap error of several lines keeps what names the flag on its one line.
    #[test]
    fn a_usage_error_is_one_line() {
        let text = "error: the following required arguments were not provided:\n  --td <TD>\n\n\
                    Usage: plant-proc run --td <TD>\n\nFor more information, try '--help'.\n";
        assert_eq!(
            super::one_line(text),
            "the following required arguments were not provided: --td <TD>"
        );
        let text = "error: unexpected argument '--bogus' found\n\n  tip: a similar argument \
                    exists: '--road'\n\nUsage: x\n";
        assert_eq!(
            super::one_line(text),
            "unexpected argument '--bogus' found tip: a similar argument exists: '--road'"
        );
    }
}
