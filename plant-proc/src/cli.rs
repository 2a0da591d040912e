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
