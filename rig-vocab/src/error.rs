//! The one error type of the rig's command-line tools, carrying its documented exit code.
//!
//! Exit codes (README and docs/guide.md, "Exit codes"): 0 ok, 1 run failed, 2 usage or configuration error,
//! 3 infeasible design.

use std::fmt;

/// What went wrong, as far as the exit code is concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The run started but failed (I/O while writing results, a peer process died, ...).
    Run,
    /// Bad flag, file, field or value: nothing was run.
    Usage,
    /// The controller design problem has no solution.
    Infeasible,
}

impl ErrorKind {
    pub fn exit_code(self) -> u8 {
        match self {
            Self::Run => 1,
            Self::Usage => 2,
            Self::Infeasible => 3,
        }
    }
}

/// A one-line error message and its kind.
#[derive(Debug, Clone)]
pub struct RigError {
    pub kind: ErrorKind,
    pub msg: String,
}

impl RigError {
    pub fn usage(msg: impl Into<String>) -> Self {
        Self { kind: ErrorKind::Usage, msg: msg.into() }
    }
    pub fn run(msg: impl Into<String>) -> Self {
        Self { kind: ErrorKind::Run, msg: msg.into() }
    }
    pub fn infeasible(msg: impl Into<String>) -> Self {
        Self { kind: ErrorKind::Infeasible, msg: msg.into() }
    }

    /// Prints the message on stderr as `error: ...` and returns the exit code for `main`.
    pub fn report(&self, program: &str) -> std::process::ExitCode {
        eprintln!("{program}: error: {}", self.msg);
        std::process::ExitCode::from(self.kind.exit_code())
    }
}

impl fmt::Display for RigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.msg)
    }
}

impl std::error::Error for RigError {}

/// A malformed spec string: a delay profile, a fault, a delay event, a mode or a policy.
/// Its text names what was read and why it was refused, e.g. `delay 'saw:1': expected ...`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpecError {
    /// What the string was meant to be ("delay", "fault", "delay event", ...).
    pub what: &'static str,
    pub spec: String,
    pub why: String,
}

impl SpecError {
    pub fn new(what: &'static str, spec: &str, why: impl Into<String>) -> Self {
        Self { what, spec: spec.to_string(), why: why.into() }
    }
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} '{}': {}", self.what, self.spec, self.why)
    }
}

impl std::error::Error for SpecError {}

/// A spec is input: a bad one is a usage error.
impl From<SpecError> for RigError {
    fn from(e: SpecError) -> Self {
        Self::usage(e.to_string())
    }
}
