//! A controller on another host: the rig's loop carried between two hosts over Zenoh, with
//! iceoryx2 as the transport inside each (docs/protocol.md, "A controller on another host").
//!
//! ```text
//!  plant host                                        controller host
//!  plant-proc ──iceoryx2──► local bridge ══Zenoh══► agent ──iceoryx2──► ctrl-proc (unchanged)
//!  monitor    ◄─iceoryx2──  (the rig's      ◄═════   (the controller's ◄─iceoryx2──
//!                            controller)             plant)
//! ```
//!
//! - [`local`]: `rig-bridge local`, started by the monitor in the controller's place. It asks
//!   the agent to start the controller, then carries samples out and commands back, stamping
//!   each command with its own receipt of the sample and its publish so that the round trip's
//!   measurement and command hops stay on one clock; what happened beyond this host goes to
//!   the monitor as a [`shm_schema::BridgeStamp`]. It exits as the remote controller exits.
//! - [`remote`]: `rig-bridge serve`, the agent on the controller's host. Each launch gets a
//!   rig instance of its own there, in which the agent plays the plant: it publishes the
//!   rig's info and the samples (stamped with that host's clock) and takes the commands.
//! - [`link`]: the Zenoh session, keys and QoS; [`wire`]: what crosses the network;
//!   [`stamps`]: the sample stamps kept per sequence number between the two directions;
//!   [`pingpong`]: a bare Zenoh round trip of the loop's payloads, the bridge's baseline.
//!
//! Liveliness tokens tie the two ends together: when either process dies, the other sees its
//! token go within the transport's lease and ends (a killed local bridge takes the remote
//! controller with it; a lost controller host ends the local bridge with exit 1, and the
//! plant's watchdog takes over meanwhile).

pub mod link;
pub mod local;
pub mod pingpong;
pub mod remote;
pub mod stamps;
pub mod wire;

use rig_vocab::RigError;

/// A Zenoh error as a run failure naming what was being done.
pub(crate) fn zerr(what: &str) -> impl FnOnce(zenoh::Error) -> RigError + '_ {
    move |e| RigError::run(format!("zenoh: {what}: {e}"))
}

static TERM: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_term(_: libc::c_int) {
    TERM.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// SIGTERM and SIGINT end the process's loops (checked with [`terminated`]) instead of
/// killing it, so that it can end what it started.
pub(crate) fn catch_termination() {
    // SAFETY: installs an async-signal-safe handler that only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGTERM, on_term as *const () as libc::sighandler_t);
        libc::signal(libc::SIGINT, on_term as *const () as libc::sighandler_t);
    }
}

pub(crate) fn terminated() -> bool {
    TERM.load(std::sync::atomic::Ordering::Relaxed)
}
