//! The run's child processes: the plant and the controller (and its successors), started with
//! the rig instance in their environment, watched for their exit, and reaped at the end.

use plant_proc::config::RunConfig;
use rig_vocab::RigError;
use shm_schema::os::CpuSet;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How every child of this run is started.
#[derive(Clone)]
pub struct Launch {
    pub instance: String,
    /// Where a child's stderr goes: a log file in the run folder (campaign cells), or ours.
    pub logs: Option<PathBuf>,
    /// The CPU set the monitor had before it pinned itself.
    pub cpus: Option<CpuSet>,
    /// The controller's own (the timing layout's, crate::layout). Its successors keep the
    /// monitor's set: one pinned beside its predecessor would share its core while both run,
    /// and start several times slower.
    pub ctrl_cpus: Option<CpuSet>,
    /// A campaign worker's controller that serves cells back to back: EPS_HIL_CELLS=1 in its
    /// environment (ctrl-proc's --cells).
    pub cells: bool,
    /// A campaign worker's rig held to one core: EPS_HIL_SHARED_CORE=1 in the plant's and the
    /// controller's environment, so that each yields to the other from its first empty poll.
    pub shared_core: bool,
    /// What the children said on their stderr that the run keeps (when it comes through us).
    pub said: Said,
}

impl Launch {
    fn log(&self, name: &str) -> Option<PathBuf> {
        self.logs.as_ref().map(|d| d.join(name))
    }

    /// Starts one rig process (`what` names it in errors).
    pub fn spawn(&self, cmd: &[String], what: &str, log: &str) -> Result<Child, RigError> {
        self.spawn_with(cmd, what, log, None)
    }

    /// As `spawn`, writing `input` to the child's standard input (then closed) when given.
    fn spawn_with(
        &self,
        cmd: &[String],
        what: &str,
        log: &str,
        input: Option<&str>,
    ) -> Result<Child, RigError> {
        let cells = self.cells && what == "controller";
        let env = Env { cells, shared_core: self.shared_core };
        let cpus = if what == "controller" { self.ctrl_cpus.or(self.cpus) } else { self.cpus };
        let mut child =
            spawn(cmd, &self.instance, what, self.log(log).as_deref(), cpus, env, input)?;
        if let Some(stderr) = child.stderr.take() {
            let (said, plant) = (self.said.clone(), what == "plant");
            let relay = std::thread::Builder::new()
                .name(format!("{what} stderr"))
                .spawn(move || relay(stderr, said, plant))
                .ok();
            if plant {
                if let Ok(mut r) = self.said.plant_relay.lock() {
                    *r = relay;
                }
            }
        }
        if let (Some(text), Some(mut stdin)) = (input, child.stdin.take()) {
            use std::io::Write as _;
            // A few kilobytes: the pipe holds them whole, so this never waits on the child.
            if let Err(e) = stdin.write_all(text.as_bytes()) {
                kill(&mut child);
                return Err(RigError::run(format!("{what}: its standard input: {e}")));
            }
        }
        Ok(child)
    }
}

/// The rig's flags a child gets in its environment.
#[derive(Clone, Copy)]
struct Env {
    cells: bool,
    shared_core: bool,
}

fn spawn(
    cmd: &[String],
    instance: &str,
    what: &str,
    log: Option<&Path>,
    cpus: Option<CpuSet>,
    env: Env,
    input: Option<&str>,
) -> Result<Child, RigError> {
    let stderr = match log {
        // Through us (`relay`): the plant's reason for failing and an FMU's log are kept.
        None => Stdio::piped(),
        Some(p) => Stdio::from(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(p)
                .map_err(|e| RigError::run(format!("{}: {e}", p.display())))?,
        ),
    };
    let mut c = Command::new(&cmd[0]);
    let stdin = if input.is_some() { Stdio::piped() } else { Stdio::null() };
    c.args(&cmd[1..]).env("EPS_HIL_INSTANCE", instance).stdin(stdin).stderr(stderr);
    for (name, on) in [("EPS_HIL_CELLS", env.cells), ("EPS_HIL_SHARED_CORE", env.shared_core)] {
        if on {
            c.env(name, "1");
        } else {
            c.env_remove(name);
        }
    }
    // SAFETY: getpid is async-signal-safe; it is read here, before the fork.
    let monitor = unsafe { libc::getpid() };
    use std::os::unix::process::CommandExt as _;
    // SAFETY: the closure makes async-signal-safe system calls only and allocates nothing.
    unsafe {
        c.pre_exec(move || die_with(monitor, cpus));
    }
    c.spawn()
        .map_err(|e| RigError::usage(format!("{what} command '{}': cannot start: {e}", cmd[0])))
}

/// In the child, before exec: it gets SIGKILL when the monitor ends, however the monitor
/// ends (a crash, SIGKILL), so a run never leaves a plant or controller behind; it leaves
/// the terminal's process group; and it runs on `cpus`. A monitor already gone by then (the
/// fork raced its death) fails the start.
fn die_with(monitor: libc::pid_t, cpus: Option<CpuSet>) -> std::io::Result<()> {
    // SAFETY: prctl, setpgid and getppid are async-signal-safe and touch no memory of ours.
    unsafe {
        if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        // A process group of its own: a terminal's Ctrl-C reaches the monitor alone, which
        // asks the plant for its final sample and collects it, instead of killing the loop
        // mid-period.
        if libc::setpgid(0, 0) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        if libc::getppid() != monitor {
            return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
        }
    }
    match cpus {
        Some(set) => set.apply(),
        None => Ok(()),
    }
}

/// SIGKILL to the child and its process group (its own, made before exec): a wrapper that did
/// not exec its controller takes the controller with it.
fn kill(c: &mut Child) {
    // SAFETY: kill(2) on the process group our own child leads; it is reaped below.
    unsafe {
        libc::kill(-(c.id() as libc::pid_t), libc::SIGKILL);
    }
    let _ = c.kill();
    let _ = c.wait();
}

/// The plant as it was started: its command line and the run configuration it was handed.
#[derive(Debug, Clone)]
pub struct PlantStart {
    pub command: Vec<String>,
    pub config: RunConfig,
}

/// The plant and the controller in charge, with their exit codes once they ended (-1: by a
/// signal, or a successor that could not start).
pub struct Children {
    pub plant: Child,
    pub ctrl: Child,
    pub plant_exit: Option<i32>,
    pub ctrl_exit: Option<i32>,
    /// What the children said (the launch's), and the plant's log file when it has one.
    said: Said,
    plant_log: Option<PathBuf>,
}

/// The FMU's log messages the relay keeps for the events at most: beyond, they are counted in
/// one line (an FMU that logs every step must not grow the monitor's memory).
const FMU_MESSAGES: usize = 1000;

/// What the relays keep of the children's stderr: the plant's last error's reason, and every
/// child's FMU log messages not yet made events (level, text).
#[derive(Clone, Default)]
pub struct Said {
    error: std::sync::Arc<std::sync::Mutex<Option<String>>>,
    fmu: std::sync::Arc<std::sync::Mutex<Vec<(String, String)>>>,
    /// The thread relaying the plant's stderr: it ends once the plant's stderr closes.
    plant_relay: std::sync::Arc<std::sync::Mutex<Option<std::thread::JoinHandle<()>>>>,
}

/// The reason in a rig process's error line (`plant-proc: error: REASON`), if it is one.
pub fn error_reason(line: &str) -> Option<&str> {
    line.split_once(": error: ").map(|(_, why)| why.trim()).filter(|w| !w.is_empty())
}

/// Copies a child's stderr to ours line by line, keeping its FMU's log messages and, for the
/// plant, its last error's reason.
fn relay(from: std::process::ChildStderr, said: Said, plant: bool) {
    use std::io::{BufRead as _, Write as _};
    let mut out = std::io::stderr();
    let mut dropped = 0u64;
    for line in std::io::BufReader::new(from).lines().map_while(Result::ok) {
        let _ = writeln!(out, "{line}");
        if let Some((process, level, text)) = plant_fmu::fmu_log_line(&line) {
            if let Ok(mut v) = said.fmu.lock() {
                if v.len() < FMU_MESSAGES {
                    v.push((level.to_string(), format!("{process}: {text}")));
                } else {
                    dropped += 1;
                }
            }
        } else if let Some(why) = error_reason(&line).filter(|_| plant) {
            if let Ok(mut s) = said.error.lock() {
                *s = Some(why.to_string());
            }
        }
    }
    if dropped > 0 {
        if let Ok(mut v) = said.fmu.lock() {
            v.push(("warning".into(), format!("{dropped} more FMU messages not kept as events")));
        }
    }
}

impl Children {
    /// Starts the controller, then the plant (`bin`'s plant-proc) with its run
    /// configuration `plant` on its standard input, told which process its controller is and
    /// that this monitor watches (docs/protocol.md, "Handshake"); a plant that cannot start
    /// takes the controller down with it. Returns the plant's command line and configuration
    /// as started.
    pub fn start(
        l: &Launch,
        bin: &Path,
        plant: &RunConfig,
        ctrl_cmd: &[String],
    ) -> Result<(Self, PlantStart), RigError> {
        let mut ctrl = l.spawn(ctrl_cmd, "controller", "controller.log")?;
        let mut config = plant.clone();
        config.controller_pid = Some(ctrl.id() as i32);
        config.monitor_pid = Some(std::process::id() as i32);
        config.shared_core = l.shared_core;
        let command =
            vec![bin.join("plant-proc").display().to_string(), "run-config".into(), "-".into()];
        let json = config.to_json();
        let plant = match l.spawn_with(&command, "plant", "plant.log", Some(&json)) {
            Ok(p) => p,
            Err(e) => {
                kill(&mut ctrl);
                return Err(e);
            }
        };
        let started = PlantStart { command, config };
        let kids = Self {
            plant,
            ctrl,
            plant_exit: None,
            ctrl_exit: None,
            said: l.said.clone(),
            plant_log: l.log("plant.log"),
        };
        Ok((kids, started))
    }

    /// The FMUs' log messages since the last call (level, text), of the plant's and the
    /// controllers'.
    pub fn fmu_messages(&self) -> Vec<(String, String)> {
        self.said.fmu.lock().map(|mut v| std::mem::take(&mut *v)).unwrap_or_default()
    }

    /// The plant's last error's reason: the line it wrote on its stderr (all of it read once
    /// the plant has ended) or in its log.
    pub fn plant_error(&mut self) -> Option<String> {
        if self.plant_exit.is_some() {
            let relay = self.said.plant_relay.lock().ok().and_then(|mut r| r.take());
            if let Some(r) = relay {
                let _ = r.join();
            }
        }
        if let Some(p) = &self.plant_log {
            let text = std::fs::read_to_string(p).unwrap_or_default();
            return text.lines().rev().find_map(error_reason).map(String::from);
        }
        self.said.error.lock().ok().and_then(|s| s.clone())
    }

    /// Notes the exit of a child that has ended since the last look.
    pub fn poll(&mut self) {
        for (c, e) in
            [(&mut self.plant, &mut self.plant_exit), (&mut self.ctrl, &mut self.ctrl_exit)]
        {
            if e.is_none() {
                if let Ok(Some(st)) = c.try_wait() {
                    *e = Some(st.code().unwrap_or(-1));
                }
            }
        }
    }

    pub fn all_running(&mut self) -> bool {
        [&mut self.plant, &mut self.ctrl].into_iter().all(|c| matches!(c.try_wait(), Ok(None)))
    }

    /// Asks the controller in charge to make way (SIGTERM: it finishes its answer and exits),
    /// killing it after 2 s, and notes its exit.
    pub fn terminate_ctrl(&mut self) {
        if self.ctrl_exit.is_none() {
            // SAFETY: kill(2) on our own child's pid; it is reaped below, so the pid is ours.
            unsafe {
                libc::kill(self.ctrl.id() as libc::pid_t, libc::SIGTERM);
            }
            self.ctrl_exit = Some(end_within(&mut self.ctrl, Duration::from_secs(2)).unwrap_or(-1));
        }
    }

    /// Gives each child still running 2 s to end on its own, then kills it.
    pub fn reap(&mut self) {
        for (c, e) in
            [(&mut self.plant, &mut self.plant_exit), (&mut self.ctrl, &mut self.ctrl_exit)]
        {
            if e.is_none() {
                *e = end_within(c, Duration::from_secs(2));
            }
        }
    }
}

/// The child's exit code once it ends within `grace` (-1: by a signal); None when it did not,
/// and was killed.
fn end_within(c: &mut Child, grace: Duration) -> Option<i32> {
    let deadline = Instant::now() + grace;
    while Instant::now() < deadline {
        if let Ok(Some(st)) = c.try_wait() {
            return Some(st.code().unwrap_or(-1));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    kill(c);
    None
}
