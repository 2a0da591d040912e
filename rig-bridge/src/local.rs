//! `rig-bridge local`: the rig's controller as far as this host can tell. The monitor starts
//! it in the controller's place; it is on the rig's services under its own process id, so
//! the plant's handshake, the watchdog, swaps and every figure treat it as the controller.
//!
//! 1. `connect`: read the rig's info, open the Zenoh session, wait for the agent.
//! 2. `launch`: ask the agent to start the controller; it answers once the controller is on
//!    its samples and commands over there.
//! 3. Join the rig (only now, so that the plant's first sample waits for a controller that is
//!    really there) and carry: samples out on one thread, commands in on this one.
//! 4. End as the remote controller ends, with its exit code; a lost controller host is a run
//!    failure (exit 1).

use crate::link::{self, key};
use crate::stamps::Stamps;
use crate::wire::{self, Answer, CommandEnvelope, Exit, Launch};
use crate::{terminated, zerr};
use rig_vocab::RigError;
use shm_schema::{now_ns, BridgeStamp, CtrlCommand, Rig, RigInfo, SCHEMA_VERSION};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::{Sample, SampleKind};
use zenoh::Wait;

/// How long commands are still taken after the controller's exit has arrived: the exit and
/// the last commands travel on one link in order, but leave the agent from two threads.
const LINGER: Duration = Duration::from_millis(100);

#[derive(Debug, Clone)]
pub struct LocalConfig {
    pub instance: String,
    /// The agent's endpoints.
    pub connect: Vec<String>,
    /// The controller's command line, run on the agent's host.
    pub argv: Vec<String>,
    /// For the agent to be reached and the controller to be ready.
    pub ready_timeout: Duration,
}

/// The Zenoh ends of one bridged session.
struct Link {
    session: String,
    _token: zenoh::liveliness::LivelinessToken,
    remote_alive: Subscriber<FifoChannelHandler<Sample>>,
    commands_in: Subscriber<FifoChannelHandler<Sample>>,
    exits: Subscriber<FifoChannelHandler<Sample>>,
    logs: Subscriber<FifoChannelHandler<Sample>>,
    z: zenoh::Session,
}

/// Runs the bridge for one controller; the controller's exit is the bridge's.
pub fn run(cfg: &LocalConfig) -> Result<Exit, RigError> {
    crate::catch_termination();
    let pid = std::process::id();
    let rig = Rig::new(&cfg.instance, &format!("ctrl-{pid}"))?;
    let info = rig.wait_info(cfg.ready_timeout)?;
    let signals = rig.wait_signals(cfg.ready_timeout)?;
    let link = connect(cfg, pid)?;
    match launch(&link, cfg, &info, signals)? {
        Answer::Ready { pid: remote_pid, instance } => eprintln!(
            "rig-bridge: {} runs on the controller host as pid {remote_pid}, rig {instance}",
            cfg.argv[0]
        ),
        Answer::Refused { why, exit } => {
            eprintln!("rig-bridge: the controller host did not start {}: {why}", cfg.argv[0]);
            return exit.ok_or_else(|| RigError::run(format!("controller host: {why}")));
        }
    }
    let stamps = Arc::new(Stamps::default());
    let stop = Arc::new(AtomicBool::new(false));
    let samples_out = link::loop_publisher(&link.z, key(&link.session, "sample"))?;
    let outbound = {
        let (instance, stamps, stop) = (cfg.instance.clone(), stamps.clone(), stop.clone());
        std::thread::spawn(move || carry_samples(&instance, &stamps, &stop, &samples_out))
    };
    let ended = carry_commands(&rig, &link, &stamps, cfg);
    stop.store(true, Ordering::Relaxed);
    let out = outbound.join().unwrap_or_else(|_| Err(RigError::run("sample thread panicked")));
    let exit = ended?;
    out?;
    Ok(exit)
}

fn connect(cfg: &LocalConfig, pid: u32) -> Result<Link, RigError> {
    let z = link::open(&cfg.connect, &[], cfg.ready_timeout)?;
    if !link::wait_for_token(&z, link::AGENT_KEY, cfg.ready_timeout)? {
        return Err(RigError::run(format!(
            "no rig-bridge agent answered at {} within {:.0} s",
            cfg.connect.join(", "),
            cfg.ready_timeout.as_secs_f64()
        )));
    }
    let session = format!("{}-{pid}", cfg.instance);
    let sub = |channel: &str| z.declare_subscriber(key(&session, channel)).wait();
    let live = z.liveliness();
    Ok(Link {
        _token: live.declare_token(key(&session, "local")).wait().map_err(zerr("token"))?,
        remote_alive: live
            .declare_subscriber(key(&session, "remote"))
            .wait()
            .map_err(zerr("liveliness"))?,
        commands_in: sub("command").map_err(zerr("subscribe"))?,
        exits: sub("exit").map_err(zerr("subscribe"))?,
        logs: sub("log").map_err(zerr("subscribe"))?,
        session,
        z,
    })
}

/// The EPS_HIL_* environment the controller would have had here, but the instance and the
/// iceoryx2 config, which are the agent's host's own.
fn forwarded_env() -> Vec<(String, String)> {
    std::env::vars()
        .filter(|(k, _)| {
            k.starts_with("EPS_HIL_")
                && k != "EPS_HIL_INSTANCE"
                && k != shm_schema::services::CONFIG_ENV
        })
        .collect()
}

fn launch(
    link: &Link,
    cfg: &LocalConfig,
    info: &RigInfo,
    signals: shm_schema::Signals,
) -> Result<Answer, RigError> {
    let request = Launch {
        schema_version: SCHEMA_VERSION,
        little_endian: cfg!(target_endian = "little"),
        session: link.session.clone(),
        argv: cfg.argv.clone(),
        env: forwarded_env(),
        lockstep: info.lockstep != 0,
        rate_hz: info.rate_hz,
        signals,
    };
    let payload = serde_json::to_vec(&request).map_err(|e| RigError::run(e.to_string()))?;
    let replies = link
        .z
        .get(link::LAUNCH_KEY)
        .payload(payload)
        // One agent answers, once: deliver its answer as it comes, not at the query's end.
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(cfg.ready_timeout)
        .wait()
        .map_err(zerr("launch"))?;
    let no_answer = || {
        RigError::run(format!(
            "the agent at {} did not answer the launch within {:.0} s",
            cfg.connect.join(", "),
            cfg.ready_timeout.as_secs_f64()
        ))
    };
    let reply = replies.recv().map_err(|_| no_answer())?;
    let sample = reply.result().map_err(|e| {
        RigError::run(format!("agent: {}", String::from_utf8_lossy(&e.payload().to_bytes())))
    })?;
    serde_json::from_slice(&sample.payload().to_bytes())
        .map_err(|e| RigError::run(format!("agent: unreadable answer: {e}")))
}

/// This host's samples to the controller's host, stamped with their receipt here.
fn carry_samples(
    instance: &str,
    stamps: &Stamps,
    stop: &AtomicBool,
    out: &zenoh::pubsub::Publisher<'static>,
) -> Result<(), RigError> {
    let ice = |what: &'static str| {
        move |e: &dyn std::fmt::Debug| RigError::run(format!("iceoryx2: {what}: {e:?}"))
    };
    let rig = Rig::new(instance, &format!("ctrl-{}", std::process::id()))?;
    // Woken by the plant's notify after each sample, so that the hop to the network costs
    // no polling; the timeout only bounds how late a stop is seen.
    let ready = rig.sample_ready()?.listener_builder().create().map_err(|e| ice("listener")(&e))?;
    let sub = rig.samples()?.subscriber_builder().create().map_err(|e| ice("subscriber")(&e))?;
    while !stop.load(Ordering::Relaxed) {
        ready.timed_wait(|_| {}, Duration::from_millis(20)).map_err(|e| ice("wait")(&e))?;
        while let Some(s) = sub.receive().map_err(|e| ice("receive")(&e))? {
            stamps.put(s.seq, now_ns());
            out.put(wire::bytes_of(&*s)).wait().map_err(zerr("put sample"))?;
        }
    }
    Ok(())
}

/// The controller's commands to this host's plant, restamped (module doc), until the
/// controller's exit has come and every command before it.
fn carry_commands(
    rig: &Rig,
    link: &Link,
    stamps: &Stamps,
    cfg: &LocalConfig,
) -> Result<Exit, RigError> {
    let ice =
        |what: &str, e: &dyn std::fmt::Debug| RigError::run(format!("iceoryx2: {what}: {e:?}"));
    let commands =
        rig.commands()?.publisher_builder().create().map_err(|e| ice("publisher", &e))?;
    let split =
        rig.bridge_stamps()?.publisher_builder().create().map_err(|e| ice("publisher", &e))?;
    let mut exit: Option<(Exit, Instant)> = None;
    loop {
        if let Some(s) =
            link.commands_in.recv_timeout(Duration::from_millis(5)).map_err(zerr("receive"))?
        {
            let Some((c, stamp)) = restamp(&s.payload().to_bytes(), stamps) else {
                eprintln!("rig-bridge: dropped a malformed command ({} bytes)", s.payload().len());
                continue;
            };
            commands.send_copy(c).map_err(|e| ice("send command", &e))?;
            split.send_copy(stamp).map_err(|e| ice("send stamp", &e))?;
            continue;
        }
        while let Ok(Some(line)) = link.logs.try_recv() {
            eprintln!("{}", String::from_utf8_lossy(&line.payload().to_bytes()));
        }
        if exit.is_none() {
            if let Ok(Some(e)) = link.exits.try_recv() {
                let e: Exit = serde_json::from_slice(&e.payload().to_bytes())
                    .map_err(|e| RigError::run(format!("agent: unreadable exit: {e}")))?;
                eprintln!("rig-bridge: the remote {} {e}", cfg.argv[0]);
                exit = Some((e, Instant::now()));
            }
        }
        match exit {
            Some((e, at)) if at.elapsed() >= LINGER => return Ok(e),
            None if remote_gone(link) => {
                return Err(RigError::run(format!(
                    "the controller host at {} went away",
                    cfg.connect.join(", ")
                )))
            }
            _ if terminated() => return Ok(Exit { code: Some(0), signal: None }),
            _ => {}
        }
    }
}

fn remote_gone(link: &Link) -> bool {
    matches!(link.remote_alive.try_recv(), Ok(Some(s)) if s.kind() == SampleKind::Delete)
}

/// A command from the network as this host's rig sees it: received when its sample reached
/// the bridge, published now, the time between as its turn; and that time's split.
fn restamp(bytes: &[u8], stamps: &Stamps) -> Option<(CtrlCommand, BridgeStamp)> {
    let env = wire::read::<CommandEnvelope>(bytes)?;
    let mut c = env.command;
    let t = now_ns();
    let received = stamps.get(c.answers_seq).unwrap_or(t);
    let stamp = BridgeStamp {
        answers_seq: c.answers_seq,
        residence_ns: t.saturating_sub(received),
        remote_ns: env.remote_ns,
        turn_ns: c.exec_ns,
    };
    c.t_recv_ns = received;
    c.t_pub_ns = t;
    c.exec_ns = stamp.residence_ns;
    Some((c, stamp))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_command_is_restamped_on_this_hosts_clock_and_its_split_kept() {
        let stamps = Stamps::default();
        stamps.put(41, 1_000);
        let sent = CommandEnvelope {
            command: CtrlCommand {
                answers_seq: 41,
                t_recv_ns: 9_000_000_000,
                t_pub_ns: 9_000_020_000,
                exec_ns: 20_000,
                u: [2.5, 0.0, 0.0, 0.0],
                ..Default::default()
            },
            remote_ns: 35_000,
        };
        let (c, s) = restamp(wire::bytes_of(&sent), &stamps).unwrap();
        assert_eq!((c.answers_seq, c.u[0], c.t_recv_ns), (41, 2.5, 1_000));
        assert_eq!(c.exec_ns, c.t_pub_ns - c.t_recv_ns);
        assert_eq!((s.residence_ns, s.remote_ns, s.turn_ns), (c.exec_ns, 35_000, 20_000));
        assert!(restamp(&[0u8; 3], &stamps).is_none());
    }
}
