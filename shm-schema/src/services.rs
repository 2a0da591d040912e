//! Service names and QoS, stated where each service is created.

use crate::error::SchemaError;
use crate::{
    refusal, request_id, BridgeStamp, CellReset, ControlReply, CtrlCommand, PlantSample,
    RigControl, RigInfo, SignalTable, Signals, SwapReply, SwapRequest, SCHEMA_VERSION,
};
use iceoryx2::node::NodeView as _;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use std::time::Duration;

type Ipc = ipc::Service;

/// Counts of a rig's iceoryx2 resources (`Rig::census`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Census {
    pub alive_nodes: u32,
    pub dead_nodes: u32,
    pub services: u32,
}

/// Subscriber buffers: deep enough that the monitor, draining every few milliseconds, never
/// loses a sample at 10 kHz.
pub const MONITOR_BUFFER: usize = 4096;

/// How many samples or commands a lockstep plant lets the monitor fall behind before it holds
/// its next sample ([`crate::MonitorAck`]): half the monitor's buffer, so that the buffer
/// never overflows.
pub const ACK_SLACK: u64 = MONITOR_BUFFER as u64 / 2;

/// The environment variable that names another iceoryx2 config file for the rig.
pub const CONFIG_ENV: &str = "EPS_HIL_ICEORYX2_CONFIG";

/// The rig's iceoryx2 configuration, config/iceoryx2.toml built in, or the file that
/// EPS_HIL_ICEORYX2_CONFIG names. Handed to the node explicitly, so iceoryx2 never searches
/// for a config file of its own (nor warns that it found none).
pub fn iceoryx2_config() -> Result<iceoryx2::config::Config, SchemaError> {
    // toml's message spans lines (position, excerpt, reason): keep position and reason.
    let first_line = |e: toml::de::Error| {
        let text = e.to_string();
        let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
        let head = lines.next().unwrap_or("").to_string();
        match lines.next_back() {
            Some(reason) => format!("{head}: {reason}"),
            None => head,
        }
    };
    match std::env::var_os(CONFIG_ENV) {
        None => {
            let mut c: iceoryx2::config::Config =
                toml::from_str(BUILT_IN_CONFIG).map_err(|e| SchemaError::Config {
                    source: "built-in config/iceoryx2.toml".into(),
                    why: first_line(e),
                })?;
            per_user(&mut c)?;
            Ok(c)
        }
        Some(path) => {
            let source = format!("{CONFIG_ENV}={}", path.to_string_lossy());
            let text = std::fs::read_to_string(&path)
                .map_err(|e| SchemaError::Config { source: source.clone(), why: e.to_string() })?;
            toml::from_str(&text).map_err(|e| SchemaError::Config { source, why: first_line(e) })
        }
    }
}

/// The user's own iceoryx2 root and file prefix (docs/protocol.md, "Who may observe, control
/// and swap"): `/tmp/eps-hil-<uid>/` and `iox2_<uid>_`, so that one user's rigs never lock
/// another's out (a shared root belongs to whoever made it first, mode 0750).
pub fn user_root() -> (String, String) {
    // SAFETY: geteuid has no preconditions.
    let uid = unsafe { libc::geteuid() };
    (format!("/tmp/eps-hil-{uid}/"), format!("iox2_{uid}_"))
}

fn per_user(c: &mut iceoryx2::config::Config) -> Result<(), SchemaError> {
    use iceoryx2::prelude::{FileName, Path};
    let (root, prefix) = user_root();
    let bad = |why: String| SchemaError::Config { source: format!("iceoryx2 root {root}"), why };
    let path = Path::new(root.as_bytes()).map_err(|e| bad(format!("{e:?}")))?;
    c.global.set_root_path(&path);
    c.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| bad(format!("{e:?}")))?;
    Ok(())
}

/// A root directory this process cannot use, named with its owner: iceoryx2 itself would
/// only fail to create the node.
fn check_root(c: &iceoryx2::config::Config) -> Result<(), SchemaError> {
    use std::os::unix::fs::MetadataExt as _;
    let dir = c.global.root_path().to_string();
    let Ok(meta) = std::fs::metadata(&dir) else { return Ok(()) };
    // SAFETY: geteuid has no preconditions; access only reads the path.
    let (uid, writable) = unsafe {
        let c_dir = std::ffi::CString::new(dir.clone()).unwrap_or_default();
        (libc::geteuid(), libc::access(c_dir.as_ptr(), libc::W_OK | libc::X_OK) == 0)
    };
    if !writable {
        return Err(SchemaError::RootNotOurs { dir, owner: meta.uid(), uid });
    }
    let trimmed = dir.trim_end_matches('/').to_string();
    for sub in ["", "nodes", "services"] {
        let d = if sub.is_empty() { trimmed.clone() } else { format!("{trimmed}/{sub}") };
        if let Err(why) = trustworthy(&d, uid) {
            return Err(SchemaError::RootUnsafe { dir: d, why });
        }
    }
    Ok(())
}

/// A folder of the iceoryx2 root that no other user can have prepared or can change: not a
/// symbolic link, owned by `uid`, writable by nobody else. A folder not made yet is fine.
fn trustworthy(dir: &str, uid: u32) -> Result<(), String> {
    use std::os::unix::fs::{MetadataExt as _, PermissionsExt as _};
    let Ok(meta) = std::fs::symlink_metadata(dir) else { return Ok(()) };
    if meta.file_type().is_symlink() {
        return Err("is a symbolic link".into());
    }
    if meta.uid() != uid {
        return Err(format!("belongs to uid {}, not to uid {uid}", meta.uid()));
    }
    let mode = meta.permissions().mode();
    if mode & 0o022 != 0 {
        return Err(format!("is writable by group or others (mode {:o})", mode & 0o7777));
    }
    Ok(())
}

/// config/iceoryx2.toml.
pub const BUILT_IN_CONFIG: &str = include_str!("../../config/iceoryx2.toml");

/// The longest instance name: every node and service name built from it (the longest,
/// `eps-hil-<instance>-ctrl-<pid>` and `eps-hil/<instance>/plant/sample-ready`) then stays
/// far inside what iceoryx2 accepts, in every process.
pub const MAX_INSTANCE_LEN: usize = 64;

/// An instance name every rig process accepts: 1 to MAX_INSTANCE_LEN letters, digits, '-', '_'.
pub fn check_instance(instance: &str) -> Result<(), SchemaError> {
    let ok = (1..=MAX_INSTANCE_LEN).contains(&instance.len())
        && instance.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if ok {
        Ok(())
    } else {
        Err(SchemaError::Instance { name: instance.to_string() })
    }
}

/// A rig running on this machine, as iceoryx2's node list shows it (`monitor list`).
#[derive(Debug, Clone, PartialEq)]
pub struct RigListing {
    pub instance: String,
    /// Roles of its live nodes: plant, monitor, ctrl-<pid>, and tools or observers.
    pub roles: Vec<String>,
    /// Since its oldest live node was made (s).
    pub age_s: f64,
}

/// The instance and role in a rig node's name `eps-hil-<instance>-<role>`; roles are the
/// loop's (`plant`, `monitor`, `ctrl-<pid>`) or else the name's last part.
pub fn split_node_name(name: &str) -> Option<(&str, &str)> {
    let rest = name.strip_prefix("eps-hil-")?;
    for role in ["plant", "monitor"] {
        if let Some(i) = rest.strip_suffix(role).and_then(|r| r.strip_suffix('-')) {
            return Some((i, &rest[i.len() + 1..]));
        }
    }
    if let Some(at) = rest.rfind("-ctrl-") {
        if is_loop_role(&rest[at + 1..]) {
            return Some((&rest[..at], &rest[at + 1..]));
        }
    }
    let at = rest.rfind('-')?;
    Some((&rest[..at], &rest[at + 1..]))
}

/// Every rig with a live node on this machine (under this user's iceoryx2 root), by instance.
pub fn running_rigs() -> Result<Vec<RigListing>, SchemaError> {
    let config = iceoryx2_config()?;
    check_root(&config)?;
    let mut rigs: Vec<RigListing> = Vec::new();
    let _ = Node::<Ipc>::list(&config, |n| {
        if let NodeState::Alive(v) = n {
            let name = v.details().as_ref().map(|d| d.name().as_str().to_string());
            if let Some((instance, role)) = name.as_deref().and_then(split_node_name) {
                let age = v.id().creation_time::<Ipc>().ok().and_then(|t| t.elapsed().ok());
                let age_s = age.map_or(0.0, |d| d.as_secs_f64());
                match rigs.iter_mut().find(|r| r.instance == instance) {
                    Some(r) => {
                        r.roles.push(role.to_string());
                        r.age_s = r.age_s.max(age_s);
                    }
                    None => rigs.push(RigListing {
                        instance: instance.to_string(),
                        roles: vec![role.to_string()],
                        age_s,
                    }),
                }
            }
        }
        CallbackProgression::Continue
    });
    for r in &mut rigs {
        r.roles.sort();
    }
    rigs.sort_by(|a, b| a.instance.cmp(&b.instance));
    Ok(rigs)
}

/// A node role of the loop itself (the role exactly, so that instance `a` never takes
/// instance `a-b`'s `b-plant` for its own).
fn is_loop_role(role: &str) -> bool {
    let pid = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    role == "plant" || role == "monitor" || role.strip_prefix("ctrl-").is_some_and(pid)
}

/// A rig instance: a node and the service names under `eps-hil/<instance>/`.
pub struct Rig {
    pub instance: String,
    pub node: Node<Ipc>,
}

fn err(what: &str, e: impl std::fmt::Debug) -> SchemaError {
    SchemaError::ipc(what, e)
}

impl Rig {
    /// Creates this process's node (`role` names it) with [`iceoryx2_config`].
    pub fn new(instance: &str, role: &str) -> Result<Self, SchemaError> {
        check_instance(instance)?;
        set_log_level(LogLevel::Error);
        let name = NodeName::new(&format!("eps-hil-{instance}-{role}"))
            .map_err(|e| err("node name", e))?;
        let config = iceoryx2_config()?;
        check_root(&config)?;
        crate::origin::remember_node_dir(&config);
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| SchemaError::Node { detail: format!("{e:?}") })?;
        Ok(Self { instance: instance.to_string(), node })
    }

    fn name(&self, leaf: &str) -> Result<ServiceName, SchemaError> {
        ServiceName::new(&format!("eps-hil/{}/{leaf}", self.instance))
            .map_err(|e| err("service name", e))
    }

    /// Removes what crashed processes of any rig left behind (dead nodes and their ports).
    pub fn clean_stale(&self) {
        let _ = self.node.try_cleanup_dead_nodes();
    }

    /// `plant/sample`: one publisher (the plant), up to 16 subscribers (controller, monitor,
    /// a hot swap's successor, a bridge, and room for loggers and dashboards: each slot costs
    /// the plant's data segment MONITOR_BUFFER samples, 1.4 MB), no history, a subscriber buffer of MONITOR_BUFFER, overflow
    /// overwrites the oldest sample (a stalled subscriber never blocks the plant); a
    /// subscriber holds up to 2 samples (ctrl-proc keeps one until its answer is out and may
    /// take a newer one meanwhile).
    pub fn samples(&self) -> Result<PortFactory<Ipc, PlantSample, ()>, SchemaError> {
        self.node
            .service_builder(&self.name("plant/sample")?)
            .publish_subscribe::<PlantSample>()
            .max_publishers(1)
            .max_subscribers(16)
            .history_size(0)
            .subscriber_max_buffer_size(MONITOR_BUFFER)
            .subscriber_max_borrowed_samples(2)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err("open plant/sample", e))
    }

    /// `ctrl/command`: up to 8 publishers (the controller, its successor during a swap, and
    /// room for others, whose commands the plant refuses: crate::origin), up to 16
    /// subscribers (plant, monitor, a bridge, loggers and dashboards), no history, buffer MONITOR_BUFFER, overflow overwrites the oldest.
    pub fn commands(&self) -> Result<PortFactory<Ipc, CtrlCommand, ()>, SchemaError> {
        self.node
            .service_builder(&self.name("ctrl/command")?)
            .publish_subscribe::<CtrlCommand>()
            .max_publishers(8)
            .max_subscribers(16)
            .history_size(0)
            .subscriber_max_buffer_size(MONITOR_BUFFER)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err("open ctrl/command", e))
    }

    /// `plant/sample-ready`: an event service; the plant notifies after each sample so that
    /// a controller can sleep in a WaitSet instead of polling. 1 notifier (the plant), up to 8
    /// listeners.
    pub fn sample_ready(
        &self,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>, SchemaError> {
        self.node
            .service_builder(&self.name("plant/sample-ready")?)
            .event()
            .max_notifiers(1)
            .max_listeners(8)
            .open_or_create()
            .map_err(|e| err("open plant/sample-ready", e))
    }

    /// `rig/info`: one publisher (the plant), up to 64 subscribers (every process and
    /// observer reads it first: dashboards, loggers, tools), history 1 so that a process that
    /// connects later still receives it, buffer 1.
    pub fn info(&self) -> Result<PortFactory<Ipc, RigInfo, ()>, SchemaError> {
        self.node
            .service_builder(&self.name("rig/info")?)
            .publish_subscribe::<RigInfo>()
            .max_publishers(1)
            .max_subscribers(64)
            .history_size(1)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err("open rig/info", e))
    }

    /// `rig/signals`: one publisher (the plant), up to 64 subscribers (as rig/info: every
    /// process and observer), history 1 (a late subscriber still receives it), buffer 1. The
    /// plant publishes it before rig/info, so that a process that has the info finds it.
    pub fn signals(&self) -> Result<PortFactory<Ipc, SignalTable, ()>, SchemaError> {
        self.node
            .service_builder(&self.name("rig/signals")?)
            .publish_subscribe::<SignalTable>()
            .max_publishers(1)
            .max_subscribers(64)
            .history_size(1)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err("open rig/signals", e))
    }

    /// `rig/control`: up to 16 publishers (monitor, tools), up to 4 subscribers (the plant, a
    /// spare), no history (an old command must not reach the next run), buffer 64.
    pub fn control(&self) -> Result<PortFactory<Ipc, RigControl, ()>, SchemaError> {
        self.node
            .service_builder(&self.name("rig/control")?)
            .publish_subscribe::<RigControl>()
            .max_publishers(16)
            .max_subscribers(4)
            .history_size(0)
            .subscriber_max_buffer_size(64)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err("open rig/control", e))
    }

    /// `rig/control-reply`: 1 publisher (the plant), up to 16 subscribers (the senders, the
    /// monitor), no history (a sender subscribes before it sends), buffer 64.
    pub fn control_replies(&self) -> Result<PortFactory<Ipc, ControlReply, ()>, SchemaError> {
        self.node
            .service_builder(&self.name("rig/control-reply")?)
            .publish_subscribe::<ControlReply>()
            .max_publishers(1)
            .max_subscribers(16)
            .history_size(0)
            .subscriber_max_buffer_size(64)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err("open rig/control-reply", e))
    }

    /// `monitor/swap-reply`: 1 publisher (the running monitor), up to 16 subscribers
    /// (`monitor swap` tools), no history, buffer 4.
    pub fn swap_replies(&self) -> Result<PortFactory<Ipc, SwapReply, ()>, SchemaError> {
        self.node
            .service_builder(&self.name("monitor/swap-reply")?)
            .publish_subscribe::<SwapReply>()
            .max_publishers(1)
            .max_subscribers(16)
            .history_size(0)
            .subscriber_max_buffer_size(4)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err("open monitor/swap-reply", e))
    }

    /// `monitor/swap`: up to 16 publishers (`monitor swap` tools), 1 subscriber (the running
    /// monitor), no history (a request must not reach a later run), buffer 4.
    pub fn swaps(&self) -> Result<PortFactory<Ipc, SwapRequest, ()>, SchemaError> {
        self.node
            .service_builder(&self.name("monitor/swap")?)
            .publish_subscribe::<SwapRequest>()
            .max_publishers(16)
            .max_subscribers(1)
            .history_size(0)
            .subscriber_max_buffer_size(4)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err("open monitor/swap", e))
    }

    /// `rig/reset`: the next cell for a plant that serves cells back to back. 1 publisher
    /// (the monitor of a campaign worker), 1 subscriber (the plant), no history (a reset
    /// must not reach a later plant), buffer 1.
    pub fn resets(&self) -> Result<PortFactory<Ipc, CellReset, ()>, SchemaError> {
        self.node
            .service_builder(&self.name("rig/reset")?)
            .publish_subscribe::<CellReset>()
            .max_publishers(1)
            .max_subscribers(1)
            .history_size(0)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err("open rig/reset", e))
    }

    /// `rig/bridge`: the bridge's split of each command's time beyond this host. Up to 4
    /// publishers (a bridge and its successor during a swap), up to 4 subscribers (the
    /// monitor, observers), no history, buffer MONITOR_BUFFER, overflow overwrites the oldest.
    pub fn bridge_stamps(&self) -> Result<PortFactory<Ipc, BridgeStamp, ()>, SchemaError> {
        self.node
            .service_builder(&self.name("rig/bridge")?)
            .publish_subscribe::<BridgeStamp>()
            .max_publishers(4)
            .max_subscribers(4)
            .history_size(0)
            .subscriber_max_buffer_size(MONITOR_BUFFER)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err("open rig/bridge", e))
    }

    /// `monitor/ack`: how far the monitor has read the loop ([`crate::MonitorAck`]). One
    /// publisher (the monitor), up to 2 subscribers (the plant, a spare for an observer), a
    /// history of 1 and a buffer of 1 with overflow: a reader sees the newest count only.
    pub fn acks(&self) -> Result<PortFactory<Ipc, crate::MonitorAck, ()>, SchemaError> {
        self.node
            .service_builder(&self.name("monitor/ack")?)
            .publish_subscribe::<crate::MonitorAck>()
            .max_publishers(1)
            .max_subscribers(2)
            .history_size(1)
            .subscriber_max_buffer_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err("open monitor/ack", e))
    }

    /// The iceoryx2 resources of this rig instance: its nodes (alive and dead) and services.
    pub fn census(&self) -> Census {
        let node_prefix = format!("eps-hil-{}-", self.instance);
        let service_prefix = format!("eps-hil/{}/", self.instance);
        let config = self.node.config();
        let mut c = Census::default();
        let ours = |d: &Option<iceoryx2::node::NodeDetails>| {
            d.as_ref().is_some_and(|d| d.name().as_str().starts_with(&node_prefix))
        };
        let _ = Node::<Ipc>::list(config, |n| {
            match n {
                NodeState::Alive(v) if ours(v.details()) => c.alive_nodes += 1,
                NodeState::Dead(v) if ours(v.details()) => c.dead_nodes += 1,
                _ => {}
            }
            CallbackProgression::Continue
        });
        let _ = Ipc::list(config, |s| {
            if s.static_details.name().as_str().starts_with(&service_prefix) {
                c.services += 1;
            }
            CallbackProgression::Continue
        });
        c
    }

    /// The loop's processes alive on this instance besides this one, by role (`plant`,
    /// `monitor`, `ctrl-<pid>`): a rig already running, or its orphans. Tools that only send a
    /// request (`monitor swap`, `monitor set-delay`) are not counted.
    pub fn live_nodes(&self) -> Vec<String> {
        let prefix = format!("eps-hil-{}-", self.instance);
        let own = *self.node.id();
        let mut roles = Vec::new();
        let _ = Node::<Ipc>::list(self.node.config(), |n| {
            if let NodeState::Alive(v) = n {
                let name = v.details().as_ref().map(|d| d.name().as_str().to_string());
                let other = *v.id() != own;
                let role = name.as_deref().filter(|_| other).and_then(|n| n.strip_prefix(&prefix));
                if let Some(r) = role.filter(|r| is_loop_role(r)) {
                    roles.push(r.to_string());
                }
            }
            CallbackProgression::Continue
        });
        roles.sort();
        roles
    }

    /// Sends one control message to the rig's plant and waits up to REPLY_TIMEOUT for its
    /// answer: Ok when applied, else the plant's reason (or that no plant answered).
    pub fn send_control(&self, c: RigControl) -> Result<ControlReply, SchemaError> {
        let request = request_id();
        let msg = RigControl { request, ..c };
        let r =
            self.ask(self.control()?, self.control_replies()?, msg, REPLY_TIMEOUT, "plant", |r| {
                r.control.request == request
            })?;
        match r.accepted {
            1 => Ok(r),
            _ => Err(self.refused("plant", refusal::text(r.reason).into())),
        }
    }

    /// Sends a swap request to the rig's running monitor and waits up to SWAP_TIMEOUT for its
    /// answer: the successor's process id, or why there is none.
    pub fn send_swap(&self, kill: bool, to: &[String]) -> Result<u32, SchemaError> {
        let request = request_id();
        let msg = SwapRequest::new(kill, to, request).ok_or(SchemaError::TooLong {
            what: "the command line after --to",
            max: crate::SWAP_ARGV,
        })?;
        let r =
            self.ask(self.swaps()?, self.swap_replies()?, msg, SWAP_TIMEOUT, "monitor", |r| {
                r.request == request
            })?;
        match r.accepted {
            1 => Ok(r.pid),
            _ => Err(self.refused("monitor", r.reason())),
        }
    }

    fn refused(&self, who: &'static str, why: String) -> SchemaError {
        SchemaError::Refused { instance: self.instance.clone(), who, why }
    }

    /// One request and its answer: subscribed to the answers before sending (so that the
    /// answer cannot pass us by); an error when `who` does not listen or does not answer
    /// within `timeout`.
    fn ask<Q, A>(
        &self,
        requests: PortFactory<Ipc, Q, ()>,
        answers: PortFactory<Ipc, A, ()>,
        msg: Q,
        timeout: Duration,
        who: &'static str,
        answers_it: impl Fn(&A) -> bool,
    ) -> Result<A, SchemaError>
    where
        Q: std::fmt::Debug + ZeroCopySend + Copy + 'static,
        A: std::fmt::Debug + ZeroCopySend + Copy + 'static,
    {
        use iceoryx2::prelude::PortFactory as _;
        let sub: Subscriber<Ipc, A, ()> =
            answers.subscriber_builder().create().map_err(|e| err("subscribe answers", e))?;
        let p = requests.publisher_builder().create().map_err(|e| err("publish request", e))?;
        if requests.dynamic_config().number_of_subscribers() == 0 {
            return Err(SchemaError::NoListener { instance: self.instance.clone(), who });
        }
        p.send_copy(msg).map_err(|e| err("send request", e))?;
        let answer = wait_for(timeout, || {
            while let Some(a) = sub.receive().map_err(|e| err("receive answer", e))? {
                if answers_it(&a) {
                    return Ok(Some(*a));
                }
            }
            Ok(None)
        })?;
        answer.ok_or(SchemaError::NoReply { instance: self.instance.clone(), who })
    }

    /// Waits up to `timeout` for the plant's RigInfo and checks the schema version.
    pub fn wait_info(&self, timeout: Duration) -> Result<RigInfo, SchemaError> {
        let info = self.first_of(&self.info()?, "rig/info", timeout)?;
        if info.schema_version != SCHEMA_VERSION {
            return Err(SchemaError::VersionMismatch {
                instance: self.instance.clone(),
                plant: info.schema_version,
                ours: SCHEMA_VERSION,
            });
        }
        Ok(info)
    }

    /// The run's signals, announced by the plant (call after [`Rig::wait_info`]: the plant
    /// publishes them first); waits up to `timeout`.
    pub fn wait_signals(&self, timeout: Duration) -> Result<Signals, SchemaError> {
        let table = self.first_of(&self.signals()?, "rig/signals", timeout)?;
        table.signals().map_err(|e| err("rig/signals", e))
    }

    /// The first message of a plant's service `name` with history (its history, or the first
    /// one sent), waited for up to `timeout`: no plant otherwise.
    fn first_of<T: std::fmt::Debug + Copy + ZeroCopySend + 'static>(
        &self,
        service: &PortFactory<Ipc, T, ()>,
        name: &str,
        timeout: Duration,
    ) -> Result<T, SchemaError> {
        let sub: Subscriber<Ipc, T, ()> = service
            .subscriber_builder()
            .history_request(1)
            .create()
            .map_err(|e| err(&format!("subscribe {name}"), e))?;
        let start = std::time::Instant::now();
        loop {
            if let Some(s) = sub.receive().map_err(|e| err(&format!("receive {name}"), e))? {
                return Ok(*s);
            }
            if start.elapsed() > timeout {
                return Err(SchemaError::NoPlant {
                    instance: self.instance.clone(),
                    timeout_s: timeout.as_secs_f64(),
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Announces the run's signals (the plant does, once, before its info).
    pub fn publish_signals(
        &self,
        signals: &Signals,
    ) -> Result<Publisher<Ipc, SignalTable, ()>, SchemaError> {
        let p = self
            .signals()?
            .publisher_builder()
            .create()
            .map_err(|e| err("publish rig/signals", e))?;
        p.send_copy(signals.table()).map_err(|e| err("send rig/signals", e))?;
        Ok(p)
    }

    /// Publishes this rig's info (the plant does, once, at start).
    pub fn publish_info(&self, info: RigInfo) -> Result<Publisher<Ipc, RigInfo, ()>, SchemaError> {
        let p =
            self.info()?.publisher_builder().create().map_err(|e| err("publish rig/info", e))?;
        p.send_copy(info).map_err(|e| err("send rig/info", e))?;
        Ok(p)
    }
}

/// The QoS a publish-subscribe service was created with: (publishers, subscribers, history,
/// subscriber buffer), what another language's process must open it with.
pub fn qos<T: std::fmt::Debug + ZeroCopySend>(
    s: &PortFactory<Ipc, T, ()>,
) -> (usize, usize, usize, usize) {
    use iceoryx2::service::port_factory::PortFactory as _;
    let c = s.static_config();
    (c.max_publishers(), c.max_subscribers(), c.history_size(), c.subscriber_max_buffer_size())
}

/// How long a sender waits for the plant's answer to a control (it answers within a period
/// once it sees the message; a loaded machine can stall a process for a second).
pub const REPLY_TIMEOUT: Duration = Duration::from_secs(5);

/// How long `monitor swap` waits: the old controller gets up to 2 s to leave, then the
/// successor is started.
pub const SWAP_TIMEOUT: Duration = Duration::from_secs(10);

/// Polls `f` every millisecond until it yields a value or `timeout` passes (then None).
fn wait_for<T>(
    timeout: Duration,
    mut f: impl FnMut() -> Result<Option<T>, SchemaError>,
) -> Result<Option<T>, SchemaError> {
    let start = std::time::Instant::now();
    loop {
        if let Some(v) = f()? {
            return Ok(Some(v));
        }
        if start.elapsed() > timeout {
            return Ok(None);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped config parses and keeps what the rig relies on: the dead-node cleanups.
    #[test]
    fn only_the_loops_own_roles_count_as_a_running_rig() {
        assert!(is_loop_role("plant") && is_loop_role("monitor") && is_loop_role("ctrl-4711"));
        for r in ["b-plant", "ctrl-", "ctrl-x1", "swap42", "ctl42", "pong"] {
            assert!(!is_loop_role(r), "{r}");
        }
    }

    #[test]
    fn node_names_split_into_instance_and_role() {
        assert_eq!(split_node_name("eps-hil-a-b-plant"), Some(("a-b", "plant")));
        assert_eq!(split_node_name("eps-hil-m42-monitor"), Some(("m42", "monitor")));
        assert_eq!(split_node_name("eps-hil-t-x-ctrl-4711"), Some(("t-x", "ctrl-4711")));
        assert_eq!(split_node_name("eps-hil-t1-observer"), Some(("t1", "observer")));
        assert_eq!(split_node_name("other-node"), None);
    }

    #[test]
    fn built_in_config_is_what_the_rig_relies_on() {
        let c: iceoryx2::config::Config = toml::from_str(BUILT_IN_CONFIG).unwrap();
        assert!(c.global.node.cleanup_dead_nodes_on_creation);
        assert!(c.global.node.cleanup_dead_nodes_on_destruction);
        assert!(c.global.service.cleanup_dead_nodes_on_open);
        assert_eq!(c.global.creation_timeout, std::time::Duration::from_secs(1));
    }

    /// Without EPS_HIL_ICEORYX2_CONFIG, each user gets a root and a prefix of their own.
    #[test]
    fn the_built_in_config_puts_each_user_under_their_own_root() {
        let mut c: iceoryx2::config::Config = toml::from_str(BUILT_IN_CONFIG).unwrap();
        per_user(&mut c).unwrap();
        let uid = unsafe { libc::geteuid() };
        assert_eq!(c.global.root_path().to_string(), format!("/tmp/eps-hil-{uid}/"));
        assert_eq!(c.global.prefix.to_string(), format!("iox2_{uid}_"));
    }
}
