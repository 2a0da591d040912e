//! A bare Zenoh round trip of the loop's payloads (a sample out, a command envelope back),
//! with the bridge's own QoS and receive path: the baseline the bridge's added round trip is
//! measured against (benches/rig.rs, docs/performance.md), and a quick check of a link
//! between two hosts before a rig runs over it.

use crate::link::{self, loop_publisher};
use crate::wire::{self, CommandEnvelope};
use crate::{terminated, zerr};
use hdrhistogram::Histogram;
use rig_vocab::RigError;
use shm_schema::{now_ns, PlantSample};
use std::time::Duration;
use zenoh::Wait;

const PING: &str = "eps-hil/ping/sample";
const PONG: &str = "eps-hil/ping/command";
const PONG_TOKEN: &str = "eps-hil/ping/ponger";

/// Answers every ping with a command envelope until SIGTERM or SIGINT.
pub fn pong(z: &zenoh::Session) -> Result<(), RigError> {
    crate::catch_termination();
    let pings = z.declare_subscriber(PING).wait().map_err(zerr("subscribe"))?;
    let out = loop_publisher(z, PONG.into())?;
    let _token = z.liveliness().declare_token(PONG_TOKEN).wait().map_err(zerr("token"))?;
    while !terminated() {
        if let Some(s) = pings.recv_timeout(Duration::from_millis(100)).map_err(zerr("receive"))? {
            let p = wire::read::<PlantSample>(&s.payload().to_bytes()).unwrap_or_default();
            let mut env = CommandEnvelope::default();
            env.command.answers_seq = p.seq;
            out.put(wire::bytes_of(&env)).wait().map_err(zerr("put"))?;
        }
    }
    Ok(())
}

/// `count` round trips after `warmup` unrecorded ones (ns). A lost answer fails after 1 s.
pub fn ping(
    z: &zenoh::Session,
    count: u64,
    warmup: u64,
    timeout: Duration,
) -> Result<Histogram<u64>, RigError> {
    let answers = z.declare_subscriber(PONG).wait().map_err(zerr("subscribe"))?;
    let out = loop_publisher(z, PING.into())?;
    if !link::wait_for_token(z, PONG_TOKEN, timeout)? {
        return Err(RigError::run("no rig-bridge pong answered"));
    }
    let mut h = Histogram::<u64>::new(3).map_err(|e| RigError::run(e.to_string()))?;
    for seq in 0..warmup + count {
        let t0 = now_ns();
        let s = PlantSample { seq, t_pub_ns: t0, ..Default::default() };
        out.put(wire::bytes_of(&s)).wait().map_err(zerr("put"))?;
        loop {
            let Some(a) = answers.recv_timeout(Duration::from_secs(1)).map_err(zerr("receive"))?
            else {
                return Err(RigError::run(format!("ping {seq}: no answer within 1 s")));
            };
            let a = wire::read::<CommandEnvelope>(&a.payload().to_bytes()).unwrap_or_default();
            if a.command.answers_seq == seq {
                break;
            }
        }
        if seq >= warmup {
            h.record(now_ns() - t0).map_err(|e| RigError::run(e.to_string()))?;
        }
    }
    Ok(h)
}
