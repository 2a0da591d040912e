//! The messages and service names every rig process shares (docs/protocol.md).
//!
//! All payloads are `#[repr(C)]`, self-contained (no pointers) and carry an explicit, stable
//! `type_name`, so that a controller written in another language can declare the same layout.
//! Every process opens its services through [`Rig`], which puts them under one instance name,
//! so that two rigs on one machine never see each other.

pub mod columns;
pub mod error;
pub mod origin;
pub mod os;
pub mod services;
pub mod signals;
pub mod wire;

use iceoryx2::prelude::*;
pub use rig_vocab::{Inputs, MAX_INPUTS, MAX_OUTPUTS};
pub use signals::{SignalTable, Signals};

/// Version of the message layouts below. It is published on `rig/info` and every
/// process compares it on connect.
pub const SCHEMA_VERSION: u32 = 4;

/// `PlantSample::flags` bits.
pub mod flags {
    /// The watchdog's fallback command is being applied.
    pub const FALLBACK: u32 = 1 << 0;
    /// The period that ended at this sample overran its deadline.
    pub const OVERRUN: u32 = 1 << 1;
    /// The plant runs in lockstep (it waits for the answer to every sample).
    pub const LOCKSTEP: u32 = 1 << 2;
    /// This is the last sample of the run.
    pub const FINAL: u32 = 1 << 3;
    /// A dropout fault: the measured outputs are NaN and the controller must not answer.
    pub const DROPOUT: u32 = 1 << 4;
}

/// One plant sample, published once per control period (plant -> controller, monitor): a
/// fixed header, then the plant's outputs as named f64 signals whose names, units and order
/// the plant announces once on `rig/signals` ([`SignalTable`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("eps_hil::PlantSample")]
#[repr(C)]
pub struct PlantSample {
    /// Period index, from 0, without gaps.
    pub seq: u64,
    /// `flags::*` bits.
    pub flags: u32,
    /// Active fault bits, 1 << `FaultKind` code.
    pub faults: u32,
    /// Simulated time (s).
    pub t: f64,
    /// CLOCK_MONOTONIC when the sample was published (ns).
    pub t_pub_ns: u64,
    /// The plant's outputs as the controller sees them: after the measurement path's delay
    /// and the sensor faults (the rest 0). Right after the leading fields, so that a law
    /// reading a few outputs touches the sample's first cache lines only.
    pub y: [f64; MAX_OUTPUTS],
    /// Outputs used in `y` and `y_true`, inputs used in `u_applied`.
    pub n_y: u32,
    pub n_u: u32,
    /// The inputs applied over the period that ended at this sample.
    pub u_applied: Inputs,
    /// `answers_seq` of the command that was applied (u64::MAX: none, fallback).
    pub u_seq: u64,
    /// Wake-up latency of this period: actual minus ideal wake time (ns).
    pub wake_latency_ns: i64,
    /// Sensor-to-actuator round trip of the applied command: its arrival at the plant minus
    /// the publish stamp of the sample it answers (ns; 0 when none).
    pub round_trip_ns: u64,
    /// Counters since the start of the run.
    pub overruns: u64,
    pub watchdog_events: u64,
    pub rejected_commands: u64,
    /// Valid commands that arrived too late to use (they answer a sample `--watchdog` or more
    /// periods old), since start.
    pub late_commands: u64,
    /// Commands refused because another process than the controller in charge sent them,
    /// since start.
    pub foreign_commands: u64,
    /// Delays of the measurement and command paths at t (s).
    pub tau_meas: f64,
    pub tau_cmd: f64,
    /// The same outputs as they are (before the measurement path and the faults): the
    /// monitor's.
    pub y_true: [f64; MAX_OUTPUTS],
}

impl PlantSample {
    /// The applied inputs in use.
    #[inline]
    pub fn inputs(&self) -> &[f64] {
        &self.u_applied[..(self.n_u as usize).min(MAX_INPUTS)]
    }
}

/// One command: the controller's outputs, which are the plant's inputs in the order of
/// `rig/signals` (controller -> plant, monitor).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("eps_hil::CtrlCommand")]
#[repr(C)]
pub struct CtrlCommand {
    /// `seq` of the sample this command answers.
    pub answers_seq: u64,
    /// CLOCK_MONOTONIC when the controller received that sample, and when it published (ns).
    pub t_recv_ns: u64,
    pub t_pub_ns: u64,
    /// The controller's turn for this command, from receiving the sample to publishing (ns).
    pub exec_ns: u64,
    /// Controller name, NUL-padded ASCII.
    pub controller: [u8; 16],
    /// Inputs used in `u`.
    pub n_u: u32,
    pub _pad: u32,
    /// The plant's inputs (the EPS's: the motor current I_m in A).
    pub u: Inputs,
}

/// Rig-wide facts, published once with history so that late subscribers receive it.
/// Its layout never changes, so that any version can read another's.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("eps_hil::RigInfo")]
#[repr(C)]
pub struct RigInfo {
    pub schema_version: u32,
    /// 1 lockstep, 0 real time.
    pub lockstep: u32,
    /// Control rate (Hz).
    pub rate_hz: f64,
}

/// `RigControl` codes.
pub mod control {
    /// Switch a delay profile (`target` a `Placement` code, `kind` a delay-kind code, a, b,
    /// c: crate::wire) from the next period on.
    pub const SET_DELAY: u32 = 1;
    /// End the run: the plant's next sample is its final one.
    pub const STOP: u32 = 2;
    /// Start a fault now (`kind` a `FaultKind` code, `target` a channel, a = value, b =
    /// duration in s, infinite or 0: until cleared).
    pub const SET_FAULT: u32 = 3;
    /// End every active fault.
    pub const CLEAR_FAULTS: u32 = 4;
    /// Hand the loop to another controller (`a` = its process id): from now on only its
    /// commands count (and its predecessor's last ones). Accepted from the run's monitor only.
    pub const HAND_OVER: u32 = 5;

    // The codes of `target` (a `Placement` or a fault `Channel`) and of `kind` (a delay
    // profile's or a `FaultKind`'s) are those of the vocabulary's types: crate::wire.
}

/// A live command to the rig (monitor or tool -> plant), applied when the plant sees it.
/// Scheduled changes go to the plant at start instead (`--delay-event`, `--fault`), so that
/// lockstep runs stay deterministic.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("eps_hil::RigControl")]
#[repr(C)]
pub struct RigControl {
    /// `control::*` command.
    pub command: u32,
    /// Placement (SET_DELAY) or channel (SET_FAULT).
    pub target: u32,
    /// A delay kind (SET_DELAY) or a `FaultKind` (SET_FAULT): crate::wire.
    pub kind: u32,
    /// Chosen by the sender; the plant's [`ControlReply`] carries it back.
    pub request: u32,
    /// Parameters, by kind.
    pub a: f64,
    pub b: f64,
    pub c: f64,
}

impl RigControl {
    /// A control message with no parameters (STOP, CLEAR_FAULTS).
    pub fn bare(command: u32) -> Self {
        Self { command, target: 0, kind: 0, request: 0, a: 0.0, b: 0.0, c: 0.0 }
    }
}

/// `ControlReply::reason` codes: why the plant refused a control.
pub mod refusal {
    pub const NONE: u32 = 0;
    /// An unknown command, or parameters no delay profile or fault has.
    pub const MALFORMED: u32 = 1;
    /// A delay beyond the delay lines' reach (`--max-delay`), or a fault the injector refuses.
    pub const BEYOND_REACH: u32 = 2;
    /// A handover from another process than the run's monitor.
    pub const NOT_PERMITTED: u32 = 3;

    /// The reason in words.
    pub fn text(code: u32) -> &'static str {
        match code {
            NONE => "accepted",
            MALFORMED => "malformed: no such command, delay profile or fault",
            BEYOND_REACH => "beyond the rig's reach: a delay over the run's max_delay (the scenario key max_delay, plant-proc --max-delay; 0.05 s when not set), or a fault the plant cannot inject",
            NOT_PERMITTED => "not permitted: only the run's monitor hands the loop over",
            _ => "refused",
        }
    }
}

/// The plant's answer to one [`RigControl`] (plant -> the sender, the monitor).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("eps_hil::ControlReply")]
#[repr(C)]
pub struct ControlReply {
    /// The control as the plant received it (its `request` identifies it).
    pub control: RigControl,
    /// 1 applied, 0 refused.
    pub accepted: u32,
    /// A `refusal` code.
    pub reason: u32,
    /// Simulated time of the period start from which it applies (s).
    pub t: f64,
}

/// A request to the running monitor to swap the rig's controller (`monitor swap` -> monitor).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("eps_hil::SwapRequest")]
#[repr(C)]
pub struct SwapRequest {
    /// 1: SIGKILL the running controller; 0: SIGTERM (it finishes its answer and exits).
    pub kill: u32,
    /// Bytes used in `argv`.
    pub len: u32,
    /// Chosen by the sender; the monitor's [`SwapReply`] carries it back.
    pub request: u32,
    pub _pad: u32,
    /// The new controller's command line, arguments separated by NUL; empty: the scenario's.
    pub argv: [u8; SWAP_ARGV],
}

/// Bytes of a swap request's command line.
pub const SWAP_ARGV: usize = 2032;

impl SwapRequest {
    /// None when the command line does not fit.
    pub fn new(kill: bool, argv: &[String], request: u32) -> Option<Self> {
        let mut a = [0u8; SWAP_ARGV];
        let len = pack_args(argv, &mut a)?;
        Some(Self { kill: kill as u32, len, request, _pad: 0, argv: a })
    }

    pub fn args(&self) -> Vec<String> {
        unpack_args(&self.argv, self.len)
    }
}

/// A command line into a fixed field, arguments separated by NUL; None when it does not fit.
fn pack_args(argv: &[String], field: &mut [u8]) -> Option<u32> {
    let joined = argv.join("\0");
    field.get_mut(..joined.len())?.copy_from_slice(joined.as_bytes());
    Some(joined.len() as u32)
}

/// The command line in the first `len` bytes of a field (empty: none).
fn unpack_args(field: &[u8], len: u32) -> Vec<String> {
    let n = (len as usize).min(field.len());
    if n == 0 {
        return Vec::new();
    }
    String::from_utf8_lossy(&field[..n]).split('\0').map(String::from).collect()
}

/// The next campaign cell for a plant that serves cells back to back (`plant-proc run
/// --cells`; monitor -> plant, docs/protocol.md "Cells back to back"): once its run's final
/// sample is out, the plant waits for one of these, builds its model, delay lines and faults
/// anew from `config` (the cell's run configuration, `plant_proc::config::RunConfig` as JSON)
/// exactly as at start, and begins the cell with sample 0. Accepted from the run's monitor
/// only; one that does not parse ends the plant (exit 2, the reason in its log).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("eps_hil::CellReset")]
#[repr(C)]
pub struct CellReset {
    /// Chosen by the sender.
    pub request: u32,
    /// Bytes used in `config`.
    pub len: u32,
    /// The cell's run configuration, UTF-8 JSON.
    pub config: [u8; RESET_CONFIG],
}

/// Bytes of a reset's run configuration.
pub const RESET_CONFIG: usize = 4088;

impl CellReset {
    /// None when the configuration does not fit.
    pub fn new(config: &str, request: u32) -> Option<Self> {
        let bytes = config.as_bytes();
        if bytes.len() > RESET_CONFIG {
            return None;
        }
        let mut c = [0u8; RESET_CONFIG];
        c[..bytes.len()].copy_from_slice(bytes);
        Some(Self { request, len: bytes.len() as u32, config: c })
    }

    /// The configuration's text (what is not UTF-8 is replaced, and then refused as JSON).
    pub fn config(&self) -> String {
        let n = (self.len as usize).min(RESET_CONFIG);
        String::from_utf8_lossy(&self.config[..n]).into_owned()
    }
}

/// How long one command spent beyond this host, from the bridge that carries a controller on
/// another host (docs/protocol.md, "A controller on another host"; rig-bridge -> monitor).
/// The bridge stamps the command it republishes with its own receipt of the sample and its
/// publish, so that the measurement and command hops stay local; this splits the time in
/// between. Durations only: the two hosts' clocks are never compared.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("eps_hil::BridgeStamp")]
#[repr(C)]
pub struct BridgeStamp {
    /// `seq` of the sample the command answers.
    pub answers_seq: u64,
    /// On this host: the bridge's receipt of the sample to its publish of the command (ns).
    pub residence_ns: u64,
    /// On the controller's host: the sample's publish there to the command's receipt there
    /// (ns): both of that host's hops and the controller's turn.
    pub remote_ns: u64,
    /// The controller's own turn, its `exec_ns` (ns).
    pub turn_ns: u64,
}

/// How much of the loop the monitor has read (monitor -> plant, `monitor/ack`): the samples
/// and commands it has received since it joined the rig. A lockstep plant holds its next
/// sample while the monitor is more than [`services::ACK_SLACK`] of either behind, so that
/// the monitor's subscriber buffers never overflow however long it is descheduled: the record
/// of a lockstep run is whole under any load (docs/protocol.md, "Back-pressure").
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("eps_hil::MonitorAck")]
#[repr(C)]
pub struct MonitorAck {
    /// Samples received on `plant/sample`.
    pub samples: u64,
    /// Commands received on `ctrl/command` (from any publisher).
    pub commands: u64,
}

/// The running monitor's answer to one [`SwapRequest`] (monitor -> `monitor swap`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("eps_hil::SwapReply")]
#[repr(C)]
pub struct SwapReply {
    pub request: u32,
    /// 1 the successor runs, 0 refused or failed to start.
    pub accepted: u32,
    /// The successor's process id (0 when refused).
    pub pid: u32,
    /// Bytes used in `reason`.
    pub len: u32,
    /// Why it was refused, UTF-8.
    pub reason: [u8; 240],
}

impl SwapReply {
    pub fn new(request: u32, outcome: Result<u32, &str>) -> Self {
        let mut r = [0u8; 240];
        let (accepted, pid, why) = match outcome {
            Ok(pid) => (1, pid, ""),
            Err(why) => (0, 0, why),
        };
        let n = (0..=why.len().min(240)).rev().find(|&i| why.is_char_boundary(i)).unwrap_or(0);
        r[..n].copy_from_slice(&why.as_bytes()[..n]);
        Self { request, accepted, pid, len: n as u32, reason: r }
    }

    pub fn reason(&self) -> String {
        let n = (self.len as usize).min(self.reason.len());
        String::from_utf8_lossy(&self.reason[..n]).into_owned()
    }
}

/// A request id for a control or swap message: unlikely to repeat across senders.
pub fn request_id() -> u32 {
    let mix = now_ns() ^ (u64::from(std::process::id()) << 32);
    (mix ^ (mix >> 29)).wrapping_mul(0x9E37_79B9_7F4A_7C15) as u32 | 1
}

/// Copies a name into the fixed 16-byte field (truncated, NUL-padded).
pub fn name16(s: &str) -> [u8; 16] {
    let mut out = [0u8; 16];
    for (o, b) in out.iter_mut().zip(s.bytes()) {
        *o = b;
    }
    out
}

/// The name in a 16-byte field.
pub fn name_of(b: &[u8; 16]) -> String {
    let end = b.iter().position(|&c| c == 0).unwrap_or(16);
    String::from_utf8_lossy(&b[..end]).into_owned()
}

/// CLOCK_MONOTONIC in nanoseconds: the one clock every stamp uses.
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

pub use services::Rig;

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    /// The layouts docs/protocol.md documents, byte for byte.
    #[test]
    fn layouts_match_the_protocol_document() {
        assert_eq!((size_of::<PlantSample>(), align_of::<PlantSample>()), (536, 8));
        assert_eq!(offset_of!(PlantSample, t), 16);
        assert_eq!(offset_of!(PlantSample, y), 32);
        assert_eq!(offset_of!(PlantSample, n_y), 224);
        assert_eq!(offset_of!(PlantSample, u_applied), 232);
        assert_eq!(offset_of!(PlantSample, u_seq), 264);
        assert_eq!(offset_of!(PlantSample, overruns), 288);
        assert_eq!(offset_of!(PlantSample, foreign_commands), 320);
        assert_eq!(offset_of!(PlantSample, tau_meas), 328);
        assert_eq!(offset_of!(PlantSample, y_true), 344);
        assert_eq!((size_of::<CtrlCommand>(), align_of::<CtrlCommand>()), (88, 8));
        assert_eq!(offset_of!(CtrlCommand, exec_ns), 24);
        assert_eq!(offset_of!(CtrlCommand, controller), 32);
        assert_eq!(offset_of!(CtrlCommand, n_u), 48);
        assert_eq!(offset_of!(CtrlCommand, u), 56);
        assert_eq!((size_of::<SignalTable>(), align_of::<SignalTable>()), (1800, 4));
        assert_eq!((size_of::<RigInfo>(), align_of::<RigInfo>()), (16, 8));
        assert_eq!((size_of::<RigControl>(), align_of::<RigControl>()), (40, 8));
        assert_eq!((size_of::<ControlReply>(), align_of::<ControlReply>()), (56, 8));
        assert_eq!((size_of::<SwapReply>(), align_of::<SwapReply>()), (256, 4));
        assert_eq!((size_of::<CellReset>(), align_of::<CellReset>()), (4096, 4));
        assert_eq!((size_of::<BridgeStamp>(), align_of::<BridgeStamp>()), (32, 8));
        assert_eq!((size_of::<MonitorAck>(), align_of::<MonitorAck>()), (16, 8));
    }

    /// docs/protocol.md gives each control and swap message's fields at their offsets, and
    /// each service's subscriber buffer: read back here, so that the page cannot drift.
    #[test]
    fn the_protocol_document_gives_the_offsets_of_the_control_messages() {
        use std::mem::offset_of;
        let doc =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/protocol.md"))
                .unwrap()
                .replace('\n', " ");
        let fields = [
            ("`command` u32 at", offset_of!(RigControl, command)),
            ("`target` u32 at", offset_of!(RigControl, target)),
            ("`kind` u32 at", offset_of!(RigControl, kind)),
            ("`request` u32 at", offset_of!(RigControl, request)),
            ("`len` u32 at", offset_of!(SwapRequest, len)),
            ("`request` u32 at", offset_of!(SwapRequest, request)),
            ("`argv` u8 × 2032 at", offset_of!(SwapRequest, argv)),
            ("`accepted` u32 at", offset_of!(ControlReply, accepted)),
            ("`reason` u32 at", offset_of!(ControlReply, reason)),
            ("`t` f64 at", offset_of!(ControlReply, t)),
            ("`pid` u32 at", offset_of!(SwapReply, pid)),
            ("`reason` u8 × 240 at", offset_of!(SwapReply, reason)),
        ];
        for (field, at) in fields {
            let said = format!("{field} {at}");
            assert!(doc.contains(&said), "docs/protocol.md does not say {said}");
        }
        assert_eq!(SWAP_ARGV, 2032);
        for (name, bytes) in [("ControlReply", 56), ("SwapReply", 256), ("SwapRequest", 2048)] {
            let said = format!("**`eps_hil::{name}`** ({bytes} bytes)");
            assert!(doc.contains(&said), "docs/protocol.md does not say {said}");
        }
    }

    #[test]
    fn a_reset_carries_the_cells_configuration() {
        let json = r#"{"model":{"td":"sine:2:2"},"instance":"c1"}"#;
        let r = CellReset::new(json, 9).unwrap();
        assert_eq!((r.config(), r.request), (json.to_string(), 9));
        assert!(CellReset::new(&"x".repeat(RESET_CONFIG), 1).is_some());
        assert!(CellReset::new(&"x".repeat(RESET_CONFIG + 1), 1).is_none());
    }

    #[test]
    fn swap_requests_carry_the_command_line() {
        let argv = vec!["/bin/ctrl".to_string(), "--cert".into(), "a b.json".into()];
        let r = SwapRequest::new(true, &argv, 7).unwrap();
        assert_eq!((r.kill, r.args(), r.request), (1, argv, 7));
        assert!(SwapRequest::new(false, &[], 1).unwrap().args().is_empty());
        assert!(SwapRequest::new(false, &["x".repeat(3000)], 1).is_none());
        assert_eq!(size_of::<SwapRequest>(), 2048);
        let long = "é".repeat(200);
        let r = SwapReply::new(3, Err(&long));
        assert_eq!((r.accepted, r.reason().len()), (0, 240), "cut at a character boundary");
        assert_eq!(SwapReply::new(3, Ok(42)).pid, 42);
    }

    #[test]
    fn names_round_trip_and_truncate() {
        assert_eq!(name_of(&name16("pdc")), "pdc");
        assert_eq!(name_of(&name16("a-very-long-controller-name")), "a-very-long-cont");
    }
}
