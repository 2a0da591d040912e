//! `rig-bridge serve`: the agent on the controller's host. For each launch it makes a rig
//! instance of its own there and plays its plant: the rig's info, then the samples that come
//! over the network (restamped with this host's clock, which the controller compares its
//! own with), and the commands back with the time they took here. The controller is an
//! ordinary rig controller; it cannot tell.
//!
//! A session: `start` (check the launch, make the rig, start the controller, wait until it
//! is on its samples and commands, answer) then `serve` (carry commands until the controller
//! exits or the plant's host goes away, then end the controller).

use crate::link::{self, key};
use crate::stamps::Stamps;
use crate::wire::{self, Answer, CommandEnvelope, Exit, Launch};
use crate::{terminated, zerr};
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::*;
use rig_vocab::RigError;
use shm_schema::origin::{publisher_pids, subscriber_pids};
use shm_schema::{now_ns, PlantSample, Rig, RigInfo, SCHEMA_VERSION};
use std::io::BufRead;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::handlers::FifoChannelHandler;
use zenoh::query::Query;
use zenoh::sample::{Sample, SampleKind};
use zenoh::Wait;

type Ipc = ipc::Service;

#[derive(Debug, Clone)]
pub struct ServeConfig {
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    /// Programs besides the rig's own binaries (those in `bin`) that a launch may start, by
    /// file name (`python3`) or path.
    pub allow: Vec<String>,
    /// The folder `{bin}` names: the rig's binaries on this host.
    pub bin: PathBuf,
    /// For a started controller to be on its services.
    pub ready_timeout: Duration,
}

/// Serves launches until SIGTERM or SIGINT, then ends every controller it started.
pub fn serve(cfg: &ServeConfig) -> Result<(), RigError> {
    crate::catch_termination();
    let z = link::open(&cfg.connect, &cfg.listen, cfg.ready_timeout)?;
    let launches = z.declare_queryable(link::LAUNCH_KEY).wait().map_err(zerr("queryable"))?;
    let _token = z.liveliness().declare_token(link::AGENT_KEY).wait().map_err(zerr("token"))?;
    eprintln!("rig-bridge: serving controllers at {}", cfg.listen.join(", "));
    let mut sessions = Vec::new();
    while !terminated() {
        match launches.recv_timeout(Duration::from_millis(100)) {
            Ok(Some(q)) => {
                let (z, cfg) = (z.clone(), cfg.clone());
                sessions.push(std::thread::spawn(move || session(&z, q, &cfg)));
            }
            Ok(None) => {}
            Err(e) => return Err(RigError::run(format!("zenoh: launches: {e}"))),
        }
        sessions.retain(|s| !s.is_finished());
    }
    for s in sessions {
        let _ = s.join();
    }
    Ok(())
}

/// One launch: answered, then (the query dropped, which finalises it) served.
fn session(z: &zenoh::Session, q: Query, cfg: &ServeConfig) {
    let reply = |a: &Answer| {
        let bytes = serde_json::to_vec(a).unwrap_or_default();
        if let Err(e) = q.reply(q.key_expr().clone(), bytes).wait() {
            eprintln!("rig-bridge: cannot answer a launch: {e}");
        }
    };
    let launch = match q.payload().map(|p| serde_json::from_slice::<Launch>(&p.to_bytes())) {
        Some(Ok(l)) => l,
        _ => return reply(&Answer::Refused { why: "unreadable launch".into(), exit: None }),
    };
    match Session::start(z, &launch, cfg) {
        Ok(mut s) => {
            reply(&Answer::Ready { pid: s.child.id(), instance: s.instance.clone() });
            drop(q);
            eprintln!(
                "rig-bridge: {}: {} started as pid {}",
                launch.session,
                launch.argv[0],
                s.child.id()
            );
            let ended = s.serve(z);
            eprintln!("rig-bridge: {}: {ended}", launch.session);
        }
        Err((why, exit)) => {
            eprintln!("rig-bridge: {}: refused: {why}", launch.session);
            reply(&Answer::Refused { why, exit });
        }
    }
}

/// The rig instance a session gets on this host: its own, so that sessions (and, on one
/// machine, the two ends of a test) never meet.
pub fn remote_instance(session: &str) -> String {
    let tail = &session[session.len().saturating_sub(shm_schema::services::MAX_INSTANCE_LEN - 2)..];
    format!("r-{tail}")
}

/// Whether a launch may start `program` (expanded): one of the rig's binaries, or allowed.
pub fn permitted(program: &str, bin: &Path, allow: &[String]) -> bool {
    let p = Path::new(program);
    let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
    p.parent() == Some(bin) || allow.iter().any(|a| a == program || a == name)
}

/// The launch's command line as this host runs it (`{bin}` expanded), or why it may not.
fn command_line(l: &Launch, cfg: &ServeConfig) -> Result<Vec<String>, String> {
    let endian = |little: bool| if little { "little" } else { "big" };
    let here = cfg!(target_endian = "little");
    if l.schema_version != SCHEMA_VERSION || l.little_endian != here {
        return Err(format!(
            "schema {SCHEMA_VERSION} ({} endian) here, {} ({} endian) on the plant's host",
            endian(here),
            l.schema_version,
            endian(l.little_endian)
        ));
    }
    let bin = cfg.bin.display().to_string();
    let argv: Vec<String> = l.argv.iter().map(|a| a.replace("{bin}", &bin)).collect();
    match argv.first() {
        None => Err("an empty command line".into()),
        Some(p) if !permitted(p, &cfg.bin, &cfg.allow) => {
            Err(format!("{p} is not permitted here (start the agent with --allow {p})"))
        }
        Some(_) => Ok(argv),
    }
}

struct Session {
    instance: String,
    child: Child,
    commands: iceoryx2::port::subscriber::Subscriber<Ipc, shm_schema::CtrlCommand, ()>,
    local_alive: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    _token: zenoh::liveliness::LivelinessToken,
    out: zenoh::pubsub::Publisher<'static>,
    stamps: Arc<Stamps>,
    /// When the last sample was published here (ns): commands are polled busily for a while
    /// after each, and the thread parks otherwise.
    last_sample: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    inbound: Option<std::thread::JoinHandle<Result<(), RigError>>>,
    busy_ns: u64,
    key_exit: String,
    rig: Rig,
    _signals: iceoryx2::port::publisher::Publisher<Ipc, shm_schema::SignalTable, ()>,
    _info: iceoryx2::port::publisher::Publisher<Ipc, RigInfo, ()>,
}

type Refusal = (String, Option<Exit>);

impl Session {
    fn start(z: &zenoh::Session, l: &Launch, cfg: &ServeConfig) -> Result<Self, Refusal> {
        let refuse = |why: String| (why, None);
        let argv = command_line(l, cfg).map_err(refuse)?;
        let instance = remote_instance(&l.session);
        let bad = |e: RigError| refuse(e.to_string());
        let rig = Rig::new(&instance, "plant").map_err(|e| bad(e.into()))?;
        rig.clean_stale();
        let info = RigInfo {
            schema_version: SCHEMA_VERSION,
            lockstep: l.lockstep as u32,
            rate_hz: l.rate_hz,
        };
        let signals = rig.publish_signals(&l.signals).map_err(|e| bad(e.into()))?;
        let info = rig.publish_info(info).map_err(|e| bad(e.into()))?;
        let commands = rig
            .commands()
            .map_err(|e| bad(e.into()))?
            .subscriber_builder()
            .create()
            .map_err(|e| refuse(format!("iceoryx2: subscriber: {e:?}")))?;
        let zr = |e: zenoh::Error| refuse(format!("zenoh: {e}"));
        let local_alive = z
            .liveliness()
            .declare_subscriber(key(&l.session, "local"))
            .history(true)
            .wait()
            .map_err(zr)?;
        let out = link::loop_publisher(z, key(&l.session, "command")).map_err(bad)?;
        let stamps = Arc::new(Stamps::default());
        let last_sample = Arc::new(AtomicU64::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let inbound = {
            let samples_in = z.declare_subscriber(key(&l.session, "sample")).wait().map_err(zr)?;
            let (instance, stamps, last, stop) =
                (instance.clone(), stamps.clone(), last_sample.clone(), stop.clone());
            let me = std::thread::current();
            std::thread::spawn(move || {
                carry_samples(&instance, &samples_in, &stamps, &last, &stop, &me)
            })
        };
        let mut child = spawn(&argv, &instance, &l.env).map_err(refuse)?;
        forward_log(z, &l.session, &mut child);
        let mut s = Session {
            instance,
            child,
            commands,
            local_alive,
            _token: z.liveliness().declare_token(key(&l.session, "remote")).wait().map_err(zr)?,
            out,
            stamps,
            last_sample,
            stop,
            inbound: Some(inbound),
            busy_ns: ((2.0 / l.rate_hz) * 1e9).max(1e6) as u64,
            key_exit: key(&l.session, "exit"),
            rig,
            _signals: signals,
            _info: info,
        };
        s.wait_ready(cfg.ready_timeout)?;
        Ok(s)
    }

    /// Until the controller is on both of its services, as the plant's handshake would wait.
    fn wait_ready(&mut self, timeout: Duration) -> Result<(), Refusal> {
        let rig = &self.rig;
        let (samples, commands) = match (rig.samples(), rig.commands()) {
            (Ok(s), Ok(c)) => (s, c),
            (Err(e), _) | (_, Err(e)) => return Err((e.to_string(), None)),
        };
        let pid = self.child.id() as i32;
        let deadline = Instant::now() + timeout;
        loop {
            // The info reaches a new subscriber (its history) when the publisher next looks.
            let _ = self._signals.update_connections();
            let _ = self._info.update_connections();
            if subscriber_pids(&samples).contains(&pid) && publisher_pids(&commands).contains(&pid)
            {
                return Ok(());
            }
            if let Ok(Some(status)) = self.child.try_wait() {
                let exit = exit_of(status);
                self.end();
                return Err((format!("the controller {exit} before it was ready"), Some(exit)));
            }
            if Instant::now() > deadline {
                self.terminate();
                return Err((
                    format!("the controller was not ready within {:.0} s", timeout.as_secs_f64()),
                    None,
                ));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Carries commands until the controller exits (its exit goes to the plant's host) or the
    /// plant's host goes away (the controller is ended).
    fn serve(&mut self, z: &zenoh::Session) -> String {
        let outcome = loop {
            match self.carry_commands() {
                Ok(true) => continue,
                Ok(false) => {}
                Err(e) => {
                    self.terminate();
                    break format!("failed: {e}");
                }
            }
            if let Ok(Some(status)) = self.child.try_wait() {
                let _ = self.carry_commands();
                let exit = exit_of(status);
                let _ = z
                    .put(self.key_exit.clone(), serde_json::to_vec(&exit).unwrap_or_default())
                    .wait();
                break format!("the controller {exit}");
            }
            let gone = matches!(self.local_alive.try_recv(), Ok(Some(s)) if s.kind() == SampleKind::Delete);
            if gone || terminated() {
                self.terminate();
                break if gone {
                    "the plant's host went away: controller ended".into()
                } else {
                    "ended".into()
                };
            }
            if now_ns().saturating_sub(self.last_sample.load(Ordering::Relaxed)) < self.busy_ns {
                std::thread::yield_now();
            } else {
                std::thread::park_timeout(Duration::from_millis(2));
            }
        };
        self.end();
        outcome
    }

    /// Sends every waiting command on; true when there was one.
    fn carry_commands(&mut self) -> Result<bool, RigError> {
        let mut any = false;
        while let Some(c) = self
            .commands
            .receive()
            .map_err(|e| RigError::run(format!("iceoryx2: receive: {e:?}")))?
        {
            let t = now_ns();
            let sent = self.stamps.get(c.answers_seq).unwrap_or(t);
            let env = CommandEnvelope { command: *c, remote_ns: t.saturating_sub(sent) };
            self.out.put(wire::bytes_of(&env)).wait().map_err(zerr("put command"))?;
            any = true;
        }
        Ok(any)
    }

    fn terminate(&mut self) {
        // SAFETY: kill(2) on our own child's pid.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return self.end();
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.end();
    }

    fn end(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.inbound.take() {
            if let Ok(Err(e)) = t.join() {
                eprintln!("rig-bridge: samples: {e}");
            }
        }
    }
}

fn exit_of(s: std::process::ExitStatus) -> Exit {
    Exit { code: s.code(), signal: s.signal() }
}

fn spawn(argv: &[String], instance: &str, env: &[(String, String)]) -> Result<Child, String> {
    let mut cmd = std::process::Command::new(&argv[0]);
    cmd.args(&argv[1..])
        .envs(env.iter().filter(|(k, _)| k.starts_with("EPS_HIL_")).cloned())
        .env("EPS_HIL_INSTANCE", instance)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    // SAFETY: prctl is async-signal-safe; the child dies with the agent, never orphaned.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            Ok(())
        });
    }
    cmd.spawn().map_err(|e| format!("cannot start {}: {e}", argv[0]))
}

/// The controller's stderr, line by line, to the plant's host (where the monitor keeps it in
/// the run's controller.log), and to the agent's own, marked with the session.
fn forward_log(z: &zenoh::Session, session: &str, child: &mut Child) {
    let Some(err) = child.stderr.take() else { return };
    let (z, k, session) = (z.clone(), key(session, "log"), session.to_string());
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
            eprintln!("rig-bridge: {session}: {line}");
            let _ = z.put(k.clone(), line).wait();
        }
    });
}

/// Samples from the plant's host into this host's rig, stamped as published here.
fn carry_samples(
    instance: &str,
    samples_in: &zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    stamps: &Stamps,
    last: &AtomicU64,
    stop: &AtomicBool,
    commands: &std::thread::Thread,
) -> Result<(), RigError> {
    let ice =
        |what: &str, e: &dyn std::fmt::Debug| RigError::run(format!("iceoryx2: {what}: {e:?}"));
    let rig = Rig::new(instance, "plant")?;
    let publ = rig.samples()?.publisher_builder().create().map_err(|e| ice("publisher", &e))?;
    let ready = rig.sample_ready()?.notifier_builder().create().map_err(|e| ice("notifier", &e))?;
    while !stop.load(Ordering::Relaxed) {
        let Some(s) =
            samples_in.recv_timeout(Duration::from_millis(20)).map_err(zerr("receive"))?
        else {
            continue;
        };
        let Some(mut p) = wire::read::<PlantSample>(&s.payload().to_bytes()) else {
            eprintln!("rig-bridge: dropped a malformed sample ({} bytes)", s.payload().len());
            continue;
        };
        p.t_pub_ns = now_ns();
        stamps.put(p.seq, p.t_pub_ns);
        publ.send_copy(p).map_err(|e| ice("send", &e))?;
        ready.notify().map_err(|e| ice("notify", &e))?;
        last.store(p.t_pub_ns, Ordering::Relaxed);
        commands.unpark();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_session_gets_a_valid_instance_of_its_own() {
        let long = format!("{}-12345", "x".repeat(64));
        for s in ["paper-4242", long.as_str()] {
            let i = remote_instance(s);
            assert!(shm_schema::services::check_instance(&i).is_ok(), "{i}");
            assert!(i.ends_with(&s[s.len() - 5..]));
        }
    }

    #[test]
    fn a_launch_from_another_schema_or_byte_order_is_refused() {
        let cfg = ServeConfig {
            listen: vec![],
            connect: vec![],
            allow: vec![],
            bin: "/opt/rig/bin".into(),
            ready_timeout: Duration::from_secs(1),
        };
        let ok = Launch {
            schema_version: SCHEMA_VERSION,
            little_endian: cfg!(target_endian = "little"),
            session: "s-1".into(),
            argv: vec!["{bin}/ctrl-proc".into(), "run".into()],
            env: vec![],
            lockstep: true,
            rate_hz: 1000.0,
            signals: shm_schema::Signals::eps(),
        };
        assert_eq!(command_line(&ok, &cfg).unwrap()[0], "/opt/rig/bin/ctrl-proc");
        let old = Launch { schema_version: SCHEMA_VERSION - 1, ..ok.clone() };
        assert!(command_line(&old, &cfg).unwrap_err().contains("schema"));
        let flipped = Launch { little_endian: !ok.little_endian, ..ok.clone() };
        assert!(command_line(&flipped, &cfg).unwrap_err().contains("endian"));
        let sh = Launch { argv: vec!["/bin/sh".into()], ..ok };
        assert!(command_line(&sh, &cfg).unwrap_err().contains("--allow /bin/sh"));
    }

    #[test]
    fn only_the_rigs_binaries_and_allowed_programs_start() {
        let bin = Path::new("/opt/rig/bin");
        assert!(permitted("/opt/rig/bin/ctrl-proc", bin, &[]));
        assert!(!permitted("/bin/sh", bin, &[]));
        assert!(permitted("python3", bin, &["python3".into()]));
        assert!(permitted("/usr/bin/python3", bin, &["python3".into()]));
    }
}
