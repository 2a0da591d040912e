//! What crosses the network. The loop's messages go as the bytes of their `#[repr(C)]`
//! payloads (shm-schema's, one definition for both transports), checked for length; both
//! hosts must share a byte order, which the launch checks. Launch, answer and exit are JSON.

use serde::{Deserialize, Serialize};
use shm_schema::{CtrlCommand, PlantSample};

/// A payload that is plain bytes: `#[repr(C)]`, no padding, every bit pattern valid.
///
/// # Safety
/// Only for types whose fields are integers, floats and arrays of them, laid out without
/// padding.
pub unsafe trait Plain: Copy + Default {}

// SAFETY: u64, u32, f64 and arrays of them; the u32 pair keeps every f64 8-aligned.
unsafe impl Plain for PlantSample {}
// SAFETY: u64 fields, a [u8; 16] name, two u32 and f64s: 96 bytes, no padding.
unsafe impl Plain for CommandEnvelope {}

/// The bytes of a plain payload.
pub fn bytes_of<T: Plain>(v: &T) -> &[u8] {
    // SAFETY: T is Plain: every byte is initialised (no padding).
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), std::mem::size_of::<T>()) }
}

/// A plain payload from exactly its bytes (None for any other length).
pub fn read<T: Plain>(b: &[u8]) -> Option<T> {
    if b.len() != std::mem::size_of::<T>() {
        return None;
    }
    // SAFETY: the length matches and every bit pattern is a valid T.
    Some(unsafe { std::ptr::read_unaligned(b.as_ptr().cast::<T>()) })
}

/// A command on its way back, with the time it spent on the controller's host.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C)]
pub struct CommandEnvelope {
    /// As the controller published it (its stamps are that host's clock).
    pub command: CtrlCommand,
    /// The sample's publish on the controller's host to the command's receipt there (ns).
    pub remote_ns: u64,
}

/// The local bridge's request to the agent: start this controller against this rig.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Launch {
    pub schema_version: u32,
    /// 1 on a little-endian host; the payloads cross as raw bytes.
    pub little_endian: bool,
    /// Names the session's keys: `<instance>-<local bridge pid>`.
    pub session: String,
    /// The controller's command line; `{bin}` is the agent's folder of rig binaries.
    pub argv: Vec<String>,
    /// EPS_HIL_* variables of the controller's environment but the instance (the agent
    /// names one of its own).
    pub env: Vec<(String, String)>,
    pub lockstep: bool,
    pub rate_hz: f64,
    /// The run's signals, as the plant announced them: the agent announces them again.
    pub signals: shm_schema::Signals,
}

/// The agent's answer to a launch.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub enum Answer {
    /// The controller is on its samples and commands: the loop may start.
    Ready { pid: u32, instance: String },
    /// Not started, or gone before it was ready (`exit`: how, when it had started).
    Refused { why: String, exit: Option<Exit> },
}

/// How the remote controller ended.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub struct Exit {
    pub code: Option<i32>,
    pub signal: Option<i32>,
}

impl Exit {
    /// The local bridge's own exit code: the controller's, or 128 + its signal as a shell
    /// reports one.
    pub fn code(&self) -> u8 {
        match (self.code, self.signal) {
            (Some(c), _) => c.clamp(0, 255) as u8,
            (None, Some(s)) => (128 + s).clamp(0, 255) as u8,
            (None, None) => 1,
        }
    }
}

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.code, self.signal) {
            (Some(c), _) => write!(f, "exited with code {c}"),
            (None, Some(s)) => write!(f, "killed by signal {s}"),
            (None, None) => write!(f, "ended"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payloads_cross_as_their_bytes_and_nothing_else_reads_as_one() {
        let s = PlantSample { seq: 7, t: 0.007, y: [1.5; 24], u_seq: 6, ..Default::default() };
        assert_eq!(bytes_of(&s).len(), std::mem::size_of::<PlantSample>());
        assert_eq!(read::<PlantSample>(bytes_of(&s)), Some(s));
        let c = CommandEnvelope {
            command: CtrlCommand {
                answers_seq: 7,
                u: [-3.25, 0.0, 0.0, 0.0],
                ..Default::default()
            },
            remote_ns: 42,
        };
        assert_eq!(std::mem::size_of::<CommandEnvelope>(), 96);
        assert_eq!(read::<CommandEnvelope>(bytes_of(&c)), Some(c));
        assert_eq!(read::<CommandEnvelope>(&bytes_of(&c)[1..]), None);
        assert_eq!(read::<PlantSample>(bytes_of(&c)), None);
    }

    #[test]
    fn the_bridge_exits_as_its_controller_did() {
        assert_eq!(Exit { code: Some(3), signal: None }.code(), 3);
        assert_eq!(Exit { code: None, signal: Some(9) }.code(), 137);
        assert_eq!(Exit { code: None, signal: Some(9) }.to_string(), "killed by signal 9");
    }
}
