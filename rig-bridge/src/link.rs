//! The Zenoh side of the bridge: one session per process, peer to peer, with the endpoints
//! given and nothing discovered (no multicast scouting), and the loop's publishers declared
//! with one QoS.

use crate::zerr;
use rig_vocab::RigError;
use std::time::Duration;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

pub use rig_vocab::endpoint::{endpoint, DEFAULT_PORT};

/// The agent's launch queryable.
pub const LAUNCH_KEY: &str = "eps-hil/bridge/launch";

/// The key of one of a bridged session's channels: `sample` (plant host to controller host),
/// `command`, `exit` and `log` (back), and the liveliness tokens `local` and `remote`.
pub fn key(session: &str, channel: &str) -> String {
    format!("eps-hil/bridge/{session}/{channel}")
}

/// Opens a peer session that connects to `connect` and listens on `listen`. A connect
/// endpoint that cannot be reached within `timeout` fails the open (Zenoh's own default
/// would retry forever).
pub fn open(
    connect: &[String],
    listen: &[String],
    timeout: Duration,
) -> Result<zenoh::Session, RigError> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: String| {
        c.insert_json5(k, &v).map_err(|e| RigError::usage(format!("zenoh config {k} = {v}: {e}")))
    };
    set(&mut c, "mode", "\"peer\"".into())?;
    set(&mut c, "scouting/multicast/enabled", "false".into())?;
    set(&mut c, "connect/endpoints", serde_json::to_string(connect).unwrap_or_default())?;
    set(&mut c, "listen/endpoints", serde_json::to_string(listen).unwrap_or_default())?;
    set(&mut c, "connect/timeout_ms", timeout.as_millis().to_string())?;
    set(&mut c, "connect/exit_on_failure", "true".into())?;
    zenoh::open(c).wait().map_err(|e| {
        let at = if connect.is_empty() { listen } else { connect };
        RigError::run(format!("zenoh: cannot open a session on {}: {e}", at.join(", ")))
    })
}

/// The loop's publishers (samples one way, commands the other): express (sent at once, never
/// batched with later messages), real-time priority, and blocking under congestion so that
/// a lockstep loop loses nothing; a real-time loop never fills a TCP link with 1 kHz of
/// 400-byte messages.
pub fn loop_publisher(
    z: &zenoh::Session,
    key: String,
) -> Result<zenoh::pubsub::Publisher<'static>, RigError> {
    z.declare_publisher(key)
        .congestion_control(CongestionControl::Block)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
        .map_err(zerr("declare publisher"))
}

/// The agent's liveliness token: declared once its launch queryable is, so that a peer that
/// sees it knows a launch will be routed.
pub const AGENT_KEY: &str = "eps-hil/bridge/agent";

/// Waits until a liveliness token on `key` is alive (false: not within `timeout`).
pub fn wait_for_token(z: &zenoh::Session, key: &str, timeout: Duration) -> Result<bool, RigError> {
    let sub = z
        .liveliness()
        .declare_subscriber(key)
        .history(true)
        .wait()
        .map_err(zerr("liveliness subscriber"))?;
    let deadline = std::time::Instant::now() + timeout;
    while let Some(left) = deadline.checked_duration_since(std::time::Instant::now()) {
        match sub.recv_timeout(left.min(Duration::from_millis(100))) {
            Ok(Some(s)) if s.kind() == zenoh::sample::SampleKind::Put => return Ok(true),
            Ok(_) if crate::terminated() => return Ok(false),
            Ok(_) => {}
            Err(e) => return Err(RigError::run(format!("zenoh: liveliness: {e}"))),
        }
    }
    Ok(false)
}
