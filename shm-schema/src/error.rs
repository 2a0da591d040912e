//! What can go wrong joining or talking to a rig, one variant per cause, and how each maps
//! to the tools' exit codes (the one conversion into `RigError`).

use rig_vocab::RigError;
use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub enum SchemaError {
    /// An instance name that is not a valid part of a service name.
    Instance { name: String },
    /// The iceoryx2 configuration (built in, or the file EPS_HIL_ICEORYX2_CONFIG names) is
    /// unreadable or malformed; `source` names it.
    Config { source: String, why: String },
    /// iceoryx2 refused to create this process's node.
    Node { detail: String },
    /// iceoryx2 refused an operation on a service or port (`op` names both).
    Ipc { op: String, detail: String },
    /// The plant speaks another message layout.
    VersionMismatch { instance: String, plant: u32, ours: u32 },
    /// No plant published its rig info in time.
    NoPlant { instance: String, timeout_s: f64 },
    /// Nobody listens where a message was to go (`who`: "plant", "monitor").
    NoListener { instance: String, who: &'static str },
    /// A control or swap request got no answer in time.
    NoReply { instance: String, who: &'static str },
    /// The plant or monitor refused a request, for `why`.
    Refused { instance: String, who: &'static str, why: String },
    /// The iceoryx2 root directory belongs to another user and is closed to this one.
    RootNotOurs { dir: String, owner: u32, uid: u32 },
    /// The iceoryx2 root (or a folder in it) is one another user could have prepared.
    RootUnsafe { dir: String, why: String },
    /// A field does not fit its message.
    TooLong { what: &'static str, max: usize },
}

impl SchemaError {
    pub(crate) fn ipc(op: impl Into<String>, e: impl fmt::Debug) -> Self {
        Self::Ipc { op: op.into(), detail: format!("{e:?}") }
    }
}

impl fmt::Display for SchemaError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Instance { name } => {
                write!(
                    f,
                    "--instance '{name}': use 1 to {} letters, digits, '-' and '_'",
                    crate::services::MAX_INSTANCE_LEN
                )
            }
            Self::Config { source, why } => write!(f, "{source}: {why}"),
            Self::Node { detail } => write!(f, "iceoryx2: create node: {detail}"),
            Self::Ipc { op, detail } => write!(f, "iceoryx2: {op}: {detail}"),
            Self::VersionMismatch { instance, plant, ours } => write!(
                f,
                "schema version mismatch: the plant of rig '{instance}' speaks version {plant}, \
                 this process version {ours}"
            ),
            Self::NoPlant { instance, timeout_s } => write!(
                f,
                "no plant on rig '{instance}' after {timeout_s:.1} s (is plant-proc running \
                 with --instance {instance}?)"
            ),
            Self::NoListener { instance, who } => write!(
                f,
                "no {who} listens on rig '{instance}': is it running? (`monitor list` shows the \
                 rigs that are)"
            ),
            Self::NoReply { instance, who } => {
                write!(f, "the {who} of rig '{instance}' did not answer the request")
            }
            Self::Refused { instance, who, why } => {
                write!(f, "the {who} of rig '{instance}' refused the request: {why}")
            }
            Self::TooLong { what, max } => write!(f, "{what} is over {max} bytes"),
            Self::RootNotOurs { dir, owner, uid } => write!(
                f,
                "iceoryx2 root {dir} belongs to uid {owner} and is closed to uid {uid}: remove \
                 it, or name another root in a file given by {}",
                crate::services::CONFIG_ENV
            ),
            Self::RootUnsafe { dir, why } => write!(
                f,
                "iceoryx2 root {dir} {why}: another user could have prepared it; remove it \
                 (the rig makes it anew, mode 0750), or name another root in a file given by {}",
                crate::services::CONFIG_ENV
            ),
        }
    }
}

impl std::error::Error for SchemaError {}

/// A rig that cannot be joined as configured is a usage error (exit 2, nothing ran); a
/// failure while talking to it is a failed run (exit 1).
impl From<SchemaError> for RigError {
    fn from(e: SchemaError) -> Self {
        match e {
            SchemaError::Instance { .. }
            | SchemaError::Config { .. }
            | SchemaError::Node { .. }
            | SchemaError::VersionMismatch { .. }
            | SchemaError::TooLong { .. }
            | SchemaError::RootNotOurs { .. }
            | SchemaError::RootUnsafe { .. }
            | SchemaError::NoListener { .. } => RigError::usage(e.to_string()),
            SchemaError::Ipc { .. }
            | SchemaError::NoPlant { .. }
            | SchemaError::NoReply { .. }
            | SchemaError::Refused { .. } => RigError::run(e.to_string()),
        }
    }
}
