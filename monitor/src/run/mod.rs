//! `monitor run`: start a rig, watch every sample and command, write the run folder.
//!
//! A run goes through five steps, after [`open_rig`] (this process's node on a rig with no live
//! loop, and its own ports):
//!
//! 1. **start** the controller, then the plant, told both processes ([`children`]);
//! 2. **join** the loop's two services after its ends ([`join`]): iceoryx2 delivers to
//!    subscribers in the order they connected, so the loop's own ends get each message before
//!    the monitor does; the plant publishes sample 0 only once the monitor is on both
//!    (docs/protocol.md, "Handshake");
//! 3. **watch** until the plant's final sample: drain both services ([`watch`]), carry out
//!    due swaps and answer swap requests ([`swaps`], `Watching::carry_out`), note the plant's answers
//!    to live controls, note exits, turn Ctrl-C into a STOP for the plant;
//! 4. **finish**: reap the children, measure the swaps, the verdict and every figure
//!    ([`summary`]), judge the pass criteria;
//! 5. **write** the run folder's data files ([`folder`]), then summary.json, then junit.xml,
//!    each whole or not at all ([`write_atomic`]).
//!
//! Before step 1 the run is refused when its folder holds an earlier run (unless forced) or
//! its instance has a live loop; the children die with the monitor (`children::die_with`).

mod children;
mod folder;
pub mod report;
mod summary;
mod swaps;
mod watch;
pub mod worker;

pub use summary::{DelayCheck, Summary};
use swaps::Next;
pub use swaps::SwapOrder;

use crate::checks;
use crate::record::events::{Event, Level};
use crate::record::{Clock, Recorder};
use crate::scenario::{bin_dir, Scenario};
use crate::swap;
use crate::tally::Tally;
use children::{Children, Launch, PlantStart};
use folder::io;
use plant_proc::config::RunConfig;
use rig_vocab::{Mode, RigError};
use shm_schema::origin::{is_or_descends_from, publisher_pids, subscriber_pids, Origins};
use shm_schema::os::CpuSet;
use shm_schema::{Rig, Signals, SwapReply};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use swaps::Swaps;
use watch::Watch;

static STOP: AtomicBool = AtomicBool::new(false);

/// Whether Ctrl-C (or SIGTERM) ended the work.
pub fn interrupted() -> bool {
    STOP.load(Ordering::SeqCst)
}

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// Ctrl-C and SIGTERM only set a flag ([`interrupted`]): the work in hand ends cleanly.
pub(crate) fn catch_signals() {
    // SAFETY: installs an async-signal-safe handler that only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// What `monitor run` writes besides summary.json.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions<'a> {
    /// samples.csv, commands.csv, run.mcap and the plots; without them, the processes'
    /// stderr goes to plant.log and controller.log in the run folder (campaign cells).
    pub files: bool,
    /// Serve the run live over the Foxglove WebSocket protocol here (with `files`).
    pub live: Option<std::net::SocketAddr>,
    /// The scenario as it runs (the file with its overrides), for the recording's metadata.
    pub scenario_text: &'a str,
    /// Progress on the terminal.
    pub progress: bool,
    /// Let a live `monitor swap --to` start any command line, not only the scenario's.
    pub allow_any_swap: bool,
}

/// How long the monitor waits for the plant and the controller to connect.
const JOIN_TIMEOUT: Duration = Duration::from_secs(30);

/// How long after the final sample a process may run on before the watch ends anyway (the
/// process is then reaped, and killed: a failed run).
const LINGER: Duration = Duration::from_secs(2);

/// A subscriber to `service`, made once `ready` holds (or a started process ended, or
/// JOIN_TIMEOUT passed: the watch then reports what went wrong).
fn join_when<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    service: &watch::Service<T>,
    ready: impl Fn(&watch::Service<T>) -> bool,
    kids: &mut Children,
) -> Result<watch::Subscriber<T>, RigError> {
    let t0 = Instant::now();
    while !ready(service) && t0.elapsed() < JOIN_TIMEOUT && kids.all_running() {
        std::thread::sleep(Duration::from_micros(500));
    }
    service.subscriber_builder().create().map_err(|e| {
        let name = iceoryx2::prelude::PortFactory::name(service).to_string();
        full(&format!("subscribe {name}"), e, subscriber_pids(service))
    })
}

/// Whether the watch ends: the run is over (its final sample in and both processes gone, or
/// the final sample `LINGER` ago whatever runs on), the user interrupted it (`interrupted`:
/// how long ago) and the final sample the stop asked for is in, or did not come within
/// `LINGER`, or a process failed and nothing more arrives (`idle`: nothing for [`SILENT`]).
/// What the processes published before they ended is drained once more after the watch
/// ([`Watching::until_done`]), so the end need not wait.
pub fn watch_ends(
    since_final: Option<Duration>,
    plant_exit: Option<i32>,
    ctrl_exit: Option<i32>,
    interrupted: Option<Duration>,
    idle: bool,
    running_for: Duration,
) -> bool {
    let both_gone = plant_exit.is_some() && ctrl_exit.is_some();
    let failed = plant_exit.is_some_and(|c| c != 0) || ctrl_exit.is_some_and(|c| c != 0);
    since_final.is_some() && both_gone
        || since_final.is_some_and(|t| t > LINGER)
        || interrupted.is_some_and(|t| since_final.is_some() || t > LINGER || (failed && idle))
        || (failed && idle && running_for > Duration::from_millis(300))
}

/// How long nothing must arrive before a watch with a failed process ends ([`watch_ends`]):
/// many periods at any rate, and short beside a run.
const SILENT: Duration = Duration::from_millis(100);

/// The monitor's ports: made before the run starts, except the two subscribers to the loop,
/// which join after its ends ([`join`]).
struct Subs {
    samples: watch::Subscriber<shm_schema::PlantSample>,
    commands: watch::Subscriber<shm_schema::CtrlCommand>,
    own: Own,
}

/// The monitor's ports that do not wait for the loop.
struct Own {
    sample_service: watch::Service<shm_schema::PlantSample>,
    command_service: watch::Service<shm_schema::CtrlCommand>,
    swaps: watch::Subscriber<shm_schema::SwapRequest>,
    /// Handovers and the Ctrl-C stop to the plant.
    controls: Publisher<shm_schema::RigControl>,
    /// The plant's answers to live controls (whoever sent them), and ours to swap requests.
    control_replies: watch::Subscriber<shm_schema::ControlReply>,
    swap_replies: Publisher<SwapReply>,
    /// A bridged controller's split of its turn (hops::Beyond); silent for a local one.
    bridge_stamps: watch::Subscriber<shm_schema::BridgeStamp>,
    /// How far this monitor has read the loop, for the lockstep plant's back-pressure
    /// (`shm_schema::MonitorAck`), and the counts it sends.
    acks: Publisher<shm_schema::MonitorAck>,
    read: std::cell::Cell<shm_schema::MonitorAck>,
}

impl Own {
    /// Tells the plant what this monitor has read so far, after a drain that read anything.
    fn acknowledge(&self, d: watch::Drained) {
        if d.idle() {
            return;
        }
        let mut a = self.read.get();
        a.samples += d.samples as u64;
        a.commands += d.commands as u64;
        self.read.set(a);
        let _ = self.acks.send_copy(a);
    }
}

fn ipc(what: &str, e: impl std::fmt::Debug) -> RigError {
    let text = format!("{e:?}");
    // A service whose ports are all taken is not a failure of the run but of its start: say
    // which service and that its slots are full (exit 2, nothing started yet).
    if text.contains("ExceedsMaxSupportedSubscribers")
        || text.contains("ExceedsMaxSupportedPublishers")
    {
        return RigError::usage(format!(
            "{what}: every slot of the service is taken (docs/protocol.md lists each service's \
             publishers and subscribers); close the observers or tools on this rig, or give the \
             scenario another instance ({text})"
        ));
    }
    RigError::run(format!("iceoryx2: {what}: {text}"))
}

/// Whether `service` has room for `subscribers` more subscribers and `publishers` more
/// publishers; else a usage error naming it, its limits and who holds its ports.
fn room<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    service: &watch::Service<T>,
    name: &str,
    subscribers: usize,
    publishers: usize,
) -> Result<(), RigError> {
    use iceoryx2::prelude::PortFactory as _;
    let (st, dy) = (service.static_config(), service.dynamic_config());
    let (max_s, max_p) = (st.max_subscribers(), st.max_publishers());
    let (s, p) = (dy.number_of_subscribers(), dy.number_of_publishers());
    if s + subscribers <= max_s && p + publishers <= max_p {
        return Ok(());
    }
    Err(RigError::usage(format!(
        "{name}: {s} of its {max_s} subscriber slots (pids {:?}) and {p} of its {max_p} publisher \
         slots (pids {:?}) are taken; the run needs {subscribers} and {publishers} of them: close \
         the observers or tools on this rig, or give the scenario another instance",
        subscriber_pids(service),
        publisher_pids(service)
    )))
}

/// `what` failed because the service's ports are full: name the processes on it.
fn full(what: &str, e: impl std::fmt::Debug, pids: Vec<i32>) -> RigError {
    let mut err = ipc(what, e);
    if err.kind == rig_vocab::ErrorKind::Usage {
        err.msg = format!("{} (held by pids {pids:?})", err.msg);
    }
    err
}

/// Step 0: this process's node on a rig with no live loop, and its own ports.
fn open_rig(instance: &str) -> Result<(Rig, Own), RigError> {
    let rig = Rig::new(instance, "monitor")?;
    rig.clean_stale();
    let live = rig.live_nodes();
    if !live.is_empty() {
        return Err(RigError::usage(format!(
            "rig '{instance}' is running already ({} alive): stop it, or give the scenario another instance",
            live.join(", ")
        )));
    }
    let (sample_service, command_service) = (rig.samples()?, rig.commands()?);
    // The loop's own ports, checked free before anything starts: the plant's publisher and
    // the controller's and the monitor's subscribers on plant/sample, the plant's and the
    // monitor's subscribers and the controller's publisher on ctrl/command. Observers that
    // took them are named, exit 2.
    room(&sample_service, "plant/sample", 2, 1)?;
    room(&command_service, "ctrl/command", 2, 1)?;
    let own = Own {
        sample_service,
        command_service,
        swaps: swap_requests(&rig)?,
        controls: rig
            .control()?
            .publisher_builder()
            .create()
            .map_err(|e| ipc("publish rig/control", e))?,
        control_replies: rig
            .control_replies()?
            .subscriber_builder()
            .create()
            .map_err(|e| ipc("subscribe rig/control-reply", e))?,
        swap_replies: rig
            .swap_replies()?
            .publisher_builder()
            .create()
            .map_err(|e| ipc("publish monitor/swap-reply", e))?,
        bridge_stamps: rig
            .bridge_stamps()?
            .subscriber_builder()
            .create()
            .map_err(|e| ipc("subscribe rig/bridge", e))?,
        acks: rig
            .acks()?
            .publisher_builder()
            .create()
            .map_err(|e| ipc("publish monitor/ack", e))?,
        read: std::cell::Cell::new(shm_schema::MonitorAck::default()),
    };
    Ok((rig, own))
}

/// Step 2: the monitor's subscribers to the loop, each made after the loop's own end is on
/// that service (docs/protocol.md, "Handshake"), and whose commands are the run's, looked up
/// while the controller lives: the plant starts once the monitor is on both services, and a
/// lockstep run can then end within milliseconds, its controller with it.
fn join(own: Own, kids: &mut Children) -> Result<(Subs, Origins), RigError> {
    let (plant, started) = (kids.plant.id() as i32, kids.ctrl.id() as i32);
    // The controller is the process started, or one it started (a wrapper that does not exec).
    let of_ours = |pids: Vec<i32>| pids.into_iter().find(|p| is_or_descends_from(*p, started));
    let commands = join_when(
        &own.command_service,
        |s| subscriber_pids(s).contains(&plant) && of_ours(publisher_pids(s)).is_some(),
        kids,
    )?;
    let ctrl = of_ours(publisher_pids(&own.command_service)).unwrap_or(started);
    let mut origins = Origins::new(Some(ctrl));
    origins.learn(&own.command_service);
    let samples = join_when(&own.sample_service, |s| subscriber_pids(s).contains(&ctrl), kids)?;
    Ok((Subs { samples, commands, own }, origins))
}

type Publisher<T> = iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, T, ()>;

/// What ends a watch: the processes' exits ([`watch_ends`], one run), or the final sample
/// answered ([`worker::cell_ends`], a campaign worker's cell: the processes serve on).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ending {
    Exits,
    Cell,
}

/// What the watch works on: the rig, its ports, its processes and the run's records.
struct Watching<'a> {
    rig: &'a Rig,
    subs: &'a Subs,
    kids: &'a mut Children,
    launch: &'a Launch,
    w: &'a mut Watch,
    sw: &'a mut Swaps,
    ending: Ending,
}

impl Watching<'_> {
    /// Step 3: drain, swap, note exits, pass Ctrl-C on as a STOP, until [`watch_ends`].
    /// The plant's FMU's log messages as run events, at the simulated time reached.
    fn fmu_events(&mut self) {
        use crate::record::events::{Event, Level};
        for (level, text) in self.kids.fmu_messages() {
            let level = match level.as_str() {
                "error" => Level::Error,
                "warning" => Level::Warning,
                _ => Level::Info,
            };
            self.w.event(Event::new(self.w.t(), level, "fmu", text));
        }
    }

    fn until_done(&mut self, bar: &indicatif::ProgressBar) {
        let started = Instant::now();
        let mut stop_sent: Option<Instant> = None;
        let mut last_arrival = Instant::now();
        loop {
            let drained = self.subs.drain(self.w, |c| self.sw.saw(c));
            if !drained.idle() {
                last_arrival = Instant::now();
            }
            // Idle: nothing has arrived for SILENT. A real-time plant whose controller died
            // runs on its watchdog's fallback, publishing every period: the watch goes on to
            // its final sample, so that the run folder shows how the rig took the loss.
            let mut idle = last_arrival.elapsed() >= SILENT;
            bar.set_position(self.w.tally.samples);
            let request = || self.subs.own.swaps.receive().ok().flatten().map(|r| *r);
            if let Some(next) = self.sw.next(self.w.first_cmd_at, self.w.done(), request) {
                idle &= !self.carry_out(next);
            }
            while let Ok(Some(r)) = self.subs.own.control_replies.receive() {
                self.w.live_control(*r);
            }
            self.sw.census_if_due(self.rig, self.w.done());
            self.w.publish_figures(false);
            self.fmu_events();
            self.kids.poll();
            if interrupted() && stop_sent.is_none() {
                // Ask the plant to end the run; keep collecting until its final sample. Sent
                // without waiting: the plant's answer arrives with the others above.
                stop_sent = Some(Instant::now());
                let stop = shm_schema::RigControl::bare(shm_schema::control::STOP);
                let _ = self.subs.own.controls.send_copy(stop);
            }
            let since_final = self.w.done_at.map(|t| t.elapsed());
            let (p, c) = (self.kids.plant_exit, self.kids.ctrl_exit);
            let ends = match self.ending {
                Ending::Exits => {
                    let stopping = stop_sent.map(|t| t.elapsed());
                    watch_ends(since_final, p, c, stopping, idle, started.elapsed())
                }
                Ending::Cell => worker::cell_ends(
                    since_final,
                    self.w.final_answered(),
                    p,
                    c,
                    interrupted(),
                    idle,
                ),
            };
            if ends {
                // What arrived between the last drain and the exits that ended the watch.
                self.subs.drain(self.w, |c| self.sw.saw(c));
                while let Ok(Some(r)) = self.subs.own.control_replies.receive() {
                    self.w.live_control(*r);
                }
                return;
            }
            if drained.samples < shm_schema::services::MONITOR_BUFFER / 4 {
                // Nap even while samples flow: a monitor that spins takes a core from the loop
                // it watches (lockstep runs as fast as plant and controller can), and a
                // quarter of the subscriber buffer is far more than a nap lets pile up.
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }

    /// A swap (the successor then gets the loop: the watch's and the plant's handover), or a
    /// refusal; the `monitor swap` request, if any, gets its answer. Returns whether a swap
    /// ran.
    fn carry_out(&mut self, next: Next) -> bool {
        let Watching { rig, subs, kids, launch, w, sw, .. } = self;
        let own = &subs.own;
        let o = match next {
            Next::Swap(o) => o,
            Next::Refuse { request, why } => {
                w.event(Event::new(w.t(), Level::Warning, "swap", format!("swap refused: {why}")));
                let _ = own.swap_replies.send_copy(SwapReply::new(request, Err(&why)));
                return false;
            }
        };
        let request = o.request;
        let started = sw.execute(o, kids, launch, rig, || {
            subs.drain(w, |_| {});
        });
        w.event(match &started {
            Ok(pid) => Event::new(
                w.t(),
                Level::Info,
                "swap",
                format!("swap: controller pid {pid} takes the loop"),
            ),
            Err(why) => Event::new(w.t(), Level::Error, "swap", format!("swap failed: {why}")),
        });
        // The stopped controller's last commands are in: what it left goes.
        rig.clean_stale();
        if let Ok(pid) = started {
            w.origins.hand_over(pid as i32);
            let to = f64::from(pid);
            let _ = own.controls.send_copy(shm_schema::RigControl {
                a: to,
                ..shm_schema::RigControl::bare(shm_schema::control::HAND_OVER)
            });
        }
        if let Some(r) = request {
            let outcome = started.as_ref().copied().map_err(String::as_str);
            let _ = own.swap_replies.send_copy(SwapReply::new(r, outcome));
        }
        true
    }
}

impl Subs {
    fn drain(
        &self,
        w: &mut Watch,
        on_command: impl FnMut(&shm_schema::CtrlCommand),
    ) -> watch::Drained {
        let d = w.drain(&self.samples, &self.commands, &self.own, on_command);
        self.own.acknowledge(d);
        d
    }
}

/// `monitor swap` requests for this run: one subscriber per rig, so a second monitor fails.
fn swap_requests(rig: &Rig) -> Result<watch::Subscriber<shm_schema::SwapRequest>, RigError> {
    let service = rig.swaps()?;
    service.subscriber_builder().create().map_err(|e| {
        full(
            "subscribe monitor/swap (one subscriber: the rig's monitor)",
            e,
            subscriber_pids(&service),
        )
    })
}

/// The files that show a folder holds a run.
const RUN_FILES: [&str; 9] = [
    crate::record::spool::FILE,
    "summary.json",
    "junit.xml",
    "samples.csv",
    "commands.csv",
    "samples.parquet",
    "commands.parquet",
    "run.mcap",
    "scenario.toml",
];

/// Every file a run writes in its folder (docs/run-folder.md): what `--force` may remove.
const WRITTEN_FILES: [&str; 17] = [
    crate::record::spool::FILE,
    "summary.json",
    "junit.xml",
    "report.html",
    "samples.csv",
    "commands.csv",
    "samples.parquet",
    "commands.parquet",
    "columns.csv",
    "run.mcap",
    "scenario.toml",
    "tsen.png",
    "signals.png",
    "latency_histograms.csv",
    "latency_histograms.png",
    "plant.log",
    "controller.log",
];

/// Whether `name` is a file a run writes, or the temporary name of one (`write_atomic`).
fn written_by_a_run(name: &str) -> bool {
    let bare = name.strip_prefix('.').and_then(|n| n.strip_suffix(".tmp")).unwrap_or(name);
    WRITTEN_FILES.contains(&bare)
}

/// Whether `out` holds a run (one of the files that show it).
pub fn holds_a_run(out: &Path) -> bool {
    RUN_FILES.iter().any(|f| out.join(f).exists())
}

/// The folder a run without `--out` goes to: `base`, or when that holds an earlier run the
/// first of `base-2`, `base-3`, ... that does not, so that a run after the demo (or any
/// earlier run) never needs `--force` nor replaces what was there.
pub fn default_folder(base: &Path, holds: impl Fn(&Path) -> bool) -> std::path::PathBuf {
    if !holds(base) {
        return base.to_path_buf();
    }
    let name = base.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    (2..)
        .map(|k| base.with_file_name(format!("{name}-{k}")))
        .find(|p| !holds(p))
        .unwrap_or_else(|| base.to_path_buf())
}

/// A run folder is fresh: one that holds an earlier run is refused, so that no file of that
/// run is taken for this one's, unless `force`, which removes the files a run writes and
/// nothing else. A folder that also holds anything else (the user's own files, the scenario
/// being run) is refused even with `force`: no file of the user's is deleted.
pub fn fresh_folder(out: &Path, force: bool, scenario: &Path) -> Result<(), RigError> {
    let Some(earlier) = RUN_FILES.iter().find(|f| out.join(f).exists()) else {
        return Ok(());
    };
    if !force {
        return Err(RigError::usage(format!(
            "--out {}: holds an earlier run ({earlier}); give --force to replace it, or another --out",
            out.display()
        )));
    }
    let entries = std::fs::read_dir(out)
        .map_err(|e| RigError::usage(format!("--out {}: {e}", out.display())))?;
    let names: Vec<String> =
        entries.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    let foreign = names.iter().find(|n| !written_by_a_run(n) || same(&out.join(n), scenario));
    if let Some(f) = foreign {
        return Err(RigError::usage(format!(
            "--out {}: --force replaces only a run's own files, and the folder also holds '{f}'; \
             move it, or give another --out",
            out.display()
        )));
    }
    for n in &names {
        let p = out.join(n);
        std::fs::remove_file(&p)
            .map_err(|e| RigError::usage(format!("--out {}: {e}", p.display())))?;
    }
    Ok(())
}

/// Runs the scenario file, with `checks` besides its own; the run folder goes to `out`, which
/// must be fresh unless `force`.
/// `monitor run`'s choices besides the scenario and the folder.
#[derive(Debug, Clone, Default)]
pub struct RunFlags {
    /// Pass criteria besides the scenario's.
    pub checks: Vec<String>,
    /// Replace a run folder that holds an earlier run.
    pub force: bool,
    /// Let `monitor swap --to` start any command line.
    pub allow_any_swap: bool,
    /// Scenario keys overridden, "KEY=VALUE" (`--set`, `--duration`).
    pub set: Vec<String>,
    /// Serve the run live (`--live`).
    pub live: Option<std::net::SocketAddr>,
}

/// Runs the scenario file with `flags`; the run folder goes to `out`, which must be fresh
/// unless forced.
pub fn run(scenario_path: &Path, out: &Path, flags: &RunFlags) -> Result<Summary, RigError> {
    let (mut sc, effective) = Scenario::load_with_text(scenario_path, &flags.set)?;
    sc.add_checks(&flags.checks).map_err(|e| RigError::usage(format!("--check {e}")))?;
    fresh_folder(out, flags.force, scenario_path)?;
    let scenario_dir = crate::scenario::folder_of(scenario_path);
    let opts = RunOptions {
        files: true,
        // Quiet (-q): no progress bar either.
        progress: tracing::enabled!(tracing::Level::INFO),
        allow_any_swap: flags.allow_any_swap,
        live: flags.live,
        scenario_text: &effective,
    };
    run_scenario(&sc, &scenario_dir, out, opts)
}

/// The verdict of a run that never started (a service that could not be opened, a process
/// that never joined): summary.json with `completed: false` and the reason in `failures`,
/// and a junit.xml whose run case fails with it.
fn write_failed_start(out: &Path, scenario: &str, e: &RigError) -> Result<(), RigError> {
    let failures = vec![format!("the run did not start: {}", e.msg)];
    let summary = serde_json::json!({
        "scenario": scenario,
        "completed": false,
        "samples": 0,
        "commands": 0,
        "failures": failures,
    });
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
    let report = checks::junit(scenario, &failures, &[], 0.0);
    write_verdicts(out, &text, &report, write_atomic)
}

/// summary.json, then junit.xml, each whole or not at all; when junit.xml cannot be written,
/// summary.json is removed again, so that no verdict stands without the other.
fn write_verdicts(
    out: &Path,
    summary: &str,
    junit: &str,
    write: impl Fn(&Path, &[u8]) -> std::io::Result<()>,
) -> Result<(), RigError> {
    let p = out.join("summary.json");
    write(&p, summary.as_bytes()).map_err(|e| io(&p, e))?;
    let j = out.join("junit.xml");
    write(&j, junit.as_bytes()).map_err(|e| {
        let _ = std::fs::remove_file(&p);
        io(&j, e)
    })
}

/// For a missing program that is one of the rig's own binaries (`rig-bridge` for a controller
/// on another host, say): how to build it.
fn build_hint(program: &str, bin: &Path) -> String {
    let p = Path::new(program);
    let ours = p.parent() == Some(bin) && !p.exists();
    match p.file_name().and_then(|n| n.to_str()) {
        Some(name) if ours => {
            let release = if bin.ends_with("release") { " --release" } else { "" };
            format!(" (build it: cargo build{release} -p {name})")
        }
        _ => String::new(),
    }
}

/// The plant's run configuration and the controller's command line, each checked, and the
/// run's signals: the configuration is built here as the plant will build it, so that
/// whatever it refuses is a usage error before anything starts.
fn command_lines(
    sc: &Scenario,
    bin: &Path,
    scenario_dir: &Path,
    instance: &str,
) -> Result<Lines, RigError> {
    let ctrl_cmd = sc.controller_command(bin, scenario_dir);
    let runnable = |field: &str, cmd: &[String]| match cmd.first() {
        Some(p) => crate::scenario::executable(p).map_err(|why| {
            RigError::usage(format!("{}: field '{field}': {why}{}", sc.origin, build_hint(p, bin)))
        }),
        None => Ok(()),
    };
    runnable("controller.command", &ctrl_cmd)?;
    if sc.swap.as_ref().is_some_and(|w| w.to.is_some()) {
        runnable("swap.to", &sc.swap_command(bin, scenario_dir))?;
    }
    for c in sc.permitted_swaps(bin, scenario_dir).iter().skip(2) {
        runnable("swap_to", c)?;
    }
    let plant = sc.run_config(instance);
    let refused = |e: RigError| {
        RigError::usage(format!("{}: the plant refuses this scenario: {}", sc.origin, e.msg))
    };
    // An FMU is checked without loading its binary here: the plant process loads it.
    let signals = plant.signals().map_err(refused)?;
    let bound = crate::coverage::bound_of(&ctrl_cmd)
        .map_err(|e| RigError::usage(format!("{}: {}", sc.origin, e.msg)))?;
    Ok(Lines { plant, ctrl_cmd, signals, bound })
}

/// What a run starts, checked: the plant's configuration, the controller's command, the
/// run's signals, and the delay bound of the controller's certificate (if it has one).
struct Lines {
    plant: RunConfig,
    ctrl_cmd: Vec<String>,
    signals: Signals,
    bound: Option<crate::coverage::CertBound>,
}

/// The rig's name at start: the one `monitor set-delay`, `fault`, `stop` and `swap` take
/// (--instance).
fn announce(sc: &Scenario, instance: &str) {
    tracing::info!(
        "rig '{instance}': {} ({}, {} Hz, {} s)",
        sc.name,
        sc.mode,
        sc.rate_hz,
        sc.duration
    );
}

/// The scenario's pass criteria judged against the summary's own figures.
fn judge_checks(sc: &Scenario, summary: &mut Summary) {
    if !sc.checks.is_empty() {
        let figures = serde_json::to_value(&*summary).unwrap_or_default();
        summary.checks = sc.checks.iter().map(|c| c.judge(&figures)).collect();
    }
}

/// Runs a loaded scenario whose `{scenario}` folder is `scenario_dir`.
pub fn run_scenario(
    sc: &Scenario,
    scenario_dir: &Path,
    out: &Path,
    opts: RunOptions,
) -> Result<Summary, RigError> {
    let params = sc.params()?;
    let started_unix_s = unix_now();
    let instance = sc.instance.clone().unwrap_or_else(|| format!("m{}", std::process::id()));
    let (layout, _lock) = choose_layout(sc);
    let sc = &sc.with_layout(&layout);
    // Usage errors first: a wrong plant flag leaves no folder behind.
    let bin = bin_dir();
    let lines = command_lines(sc, &bin, scenario_dir, &instance)?;
    std::fs::create_dir_all(out)
        .map_err(|e| RigError::usage(format!("--out {}: {e}", out.display())))?;
    let ctrl_cpu = layout.controller_cpu;
    let started = Started { params, started_unix_s, instance, bin, lines, ctrl_cpu };
    let (mut summary, w) = started.run(sc, scenario_dir, out, opts).inspect_err(|e| {
        // A run that could not start still leaves its verdict in its folder.
        if opts.files {
            if let Err(w) = write_failed_start(out, &sc.name, e) {
                tracing::warn!("the failed start's verdict: {w}");
            }
        }
    })?;
    // 5. write
    summary.layout = Some(layout);
    write_outputs(sc, out, opts, &mut summary, &w)?;
    Ok(summary)
}

/// The run's timing layout (crate::layout) and, when it pins, the lock that makes it this
/// rig's alone for as long as the monitor runs.
fn choose_layout(sc: &Scenario) -> (crate::layout::Chosen, Option<crate::layout::Lock>) {
    use crate::layout::{choose, Facts, Lock, Plan};
    let plan = Plan {
        explicit: sc.explicit_layout(),
        swaps: sc.swap.is_some() || !sc.swap_to.is_empty(),
        remote: sc.controller.host.is_some(),
    };
    // What needs no measuring first (lockstep, the scenario's own layout, swaps, one CPU):
    // only a run that would pin waits the 100 ms the machine's load is measured over.
    let idle = Facts {
        cpus: shm_schema::os::own_cpus(),
        realtime_permitted: false,
        busy: 0.0,
        lock_held: true,
    };
    let at_best = choose(sc.layout, plan, sc.mode, sc.rate_hz, &idle);
    if at_best.plant_cpu.is_none() {
        return (at_best, None);
    }
    let lock = Lock::take();
    let facts = Facts::probe(&lock);
    let chosen = choose(sc.layout, plan, sc.mode, sc.rate_hz, &facts);
    for w in &chosen.why {
        tracing::debug!("layout: {w}");
    }
    // Held only by a rig that pins: an unpinned one leaves it to the next.
    let lock = lock.filter(|_| chosen.plant_cpu.is_some());
    (chosen, lock)
}

/// What a run has once its usage is checked and its folder made.
struct Started {
    params: plant_proc::Params,
    started_unix_s: f64,
    instance: String,
    bin: std::path::PathBuf,
    lines: Lines,
    /// The CPU the timing layout gives the controller alone.
    ctrl_cpu: Option<usize>,
}

impl Started {
    /// Steps 1-4 of the run.
    fn run(
        self,
        sc: &Scenario,
        scenario_dir: &Path,
        out: &Path,
        opts: RunOptions,
    ) -> Result<(Summary, Watch), RigError> {
        let Started { params, started_unix_s, instance, bin, lines, ctrl_cpu } = self;
        let Lines { plant, ctrl_cmd, signals, bound } = lines;
        let (rig, own) = open_rig(&instance)?;

        // 1. start
        // The monitor's own core (scenario monitor_cpu); what it starts keeps the set it had.
        let launch = Launch {
            instance: instance.clone(),
            logs: (!opts.files).then(|| out.to_path_buf()),
            cpus: sc.monitor_cpu.and_then(|_| CpuSet::current()),
            ctrl_cpus: ctrl_cpu.map(CpuSet::only),
            cells: false,
            shared_core: false,
            said: Default::default(),
        };
        shm_schema::os::pin(sc.monitor_cpu, "monitor");
        if opts.progress {
            announce(sc, &instance);
        }
        let clock =
            Clock { epoch_unix_ns: (started_unix_s * 1e9) as u64, period_s: 1.0 / sc.rate_hz };
        let recording = sc.record.recording(sc.mode, opts.live.is_some());
        let rec = open_recording(out, clock, (&signals, recording), opts)?;
        let started = Instant::now();
        tracing::debug!("controller: {}", ctrl_cmd.join(" "));
        let (mut kids, plant) = Children::start(&launch, &bin, &plant, &ctrl_cmd)?;
        tracing::debug!("plant: {}", plant.config.to_json());
        if let Some(r) = &rec {
            let mut m = run_metadata(sc, &instance, &plant, &ctrl_cmd, clock, opts);
            m.insert("signals".into(), serde_json::to_string(&signals).unwrap_or_default());
            r.metadata("eps_hil.run", m);
        }
        // 2. join
        let (subs, origins) = join(own, &mut kids)?;
        tracing::debug!("joined the loop {:.3} s after the start", started.elapsed().as_secs_f64());
        catch_signals();

        // 3. watch
        let n = (sc.duration * sc.rate_hz).round() as usize + 1;
        let mut w = new_watch(sc, &params, n, origins, rec, (&signals, bound.as_ref()));
        let mut sw = new_swaps(sc, &bin, scenario_dir, opts);
        let bar = progress_bar(opts.progress && sc.mode == Mode::Realtime && sc.duration > 3.0, n);
        let mut watching = Watching {
            rig: &rig,
            subs: &subs,
            kids: &mut kids,
            launch: &launch,
            w: &mut w,
            sw: &mut sw,
            ending: Ending::Exits,
        };
        watching.until_done(&bar);
        bar.finish_and_clear();
        tracing::debug!(
            "watch ended after {:.3} s: {}",
            started.elapsed().as_secs_f64(),
            ended(&w, &kids)
        );

        // 4. finish
        let what = summary::Provenance {
            instance,
            plant,
            controller_command: ctrl_cmd,
            signals,
            started_unix_s,
            started,
        };
        let summary = finish(sc, &params, what, &mut w, sw, &mut kids);
        Ok((summary, w))
    }
}

/// Step 4: the children reaped, the swaps measured, the summary built and its checks judged,
/// the recording closed (a recording that could not be written fails the run).
fn finish(
    sc: &Scenario,
    params: &plant_proc::Params,
    what: summary::Provenance,
    w: &mut Watch,
    mut sw: Swaps,
    kids: &mut Children,
) -> Summary {
    let interrupted = interrupted();
    kids.reap();
    swap::measure(&mut sw.records, &w.samples, &w.commands);
    let exits = summary::Exits {
        plant: kids.plant_exit,
        controller: kids.ctrl_exit,
        plant_error: kids.plant_error(),
    };
    let mut summary = summary::build(sc, params, what, w, sw, exits, interrupted);
    // Before the checks, which may name it.
    summary.recording_stalls = w.rec.as_ref().map_or(0, Recorder::stalls);
    judge_checks(sc, &mut summary);
    if let Some(rec) = w.rec.take() {
        close_recording(rec, w, &mut summary);
    }
    summary
}

/// The wall clock (s since the Unix epoch).
fn unix_now() -> f64 {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH);
    now.map_or(0.0, |d| d.as_secs_f64())
}

/// The recording of a run that writes files, and its live view if asked for.
fn open_recording(
    out: &Path,
    clock: Clock,
    (signals, recording): (&Signals, crate::record::Recording),
    opts: RunOptions,
) -> Result<Option<Recorder>, RigError> {
    let rec = opts
        .files
        .then(|| Recorder::start(out, clock, signals, (opts.live, recording)))
        .transpose()?;
    if let Some(addr) = rec.as_ref().and_then(Recorder::live_addr) {
        tracing::info!("live on ws://{addr} (Foxglove: Open connection, Foxglove WebSocket)");
    }
    Ok(rec)
}

/// The watch of `n` samples at most: its tally, the scenario's delay changes as events.
fn new_watch(
    sc: &Scenario,
    params: &plant_proc::Params,
    n: usize,
    origins: Origins,
    rec: Option<Recorder>,
    (signals, bound): (&Signals, Option<&crate::coverage::CertBound>),
) -> Watch {
    let tally = Tally::new((1e9 / sc.rate_hz).round() as i64, sc.mode);
    let scheduled = sc.schedule(params).events;
    let mut w = Watch::new(tally, n, sc.record_every.max(1) as u64, origins, rec, scheduled);
    w.coverage = bound.map(crate::coverage::Coverage::new);
    w.outputs = signals.outputs.iter().map(|s| s.name.clone()).collect();
    w
}

/// The scenario's swap plan and the controllers a live swap may start.
fn new_swaps(sc: &Scenario, bin: &Path, scenario_dir: &Path, opts: RunOptions) -> Swaps {
    let fallback = sc.plant.fallback.to_string();
    Swaps::new(
        sc.swap.clone(),
        sc.swap_command(bin, scenario_dir),
        sc.permitted_swaps(bin, scenario_dir),
        opts.allow_any_swap,
        fallback,
    )
}

/// How the watch ended, for -v.
fn ended(w: &Watch, kids: &Children) -> String {
    let exit = |code: Option<i32>| code.map_or_else(|| "none yet".into(), |c| c.to_string());
    format!(
        "{} samples, {} commands, plant exit {}, controller exit {}",
        w.tally.samples,
        w.tally.commands,
        exit(kids.plant_exit),
        exit(kids.ctrl_exit)
    )
}

/// The recording's metadata record: what ran, and the time base of its log times.
fn run_metadata(
    sc: &Scenario,
    instance: &str,
    plant: &PlantStart,
    ctrl_cmd: &[String],
    clock: Clock,
    opts: RunOptions,
) -> std::collections::BTreeMap<String, String> {
    let json = |v: &[String]| serde_json::to_string(v).unwrap_or_default();
    [
        ("time_base", "log time = epoch_unix_ns + simulated time".to_string()),
        ("epoch_unix_ns", clock.epoch_unix_ns.to_string()),
        ("scenario", sc.name.clone()),
        ("scenario_toml", opts.scenario_text.to_string()),
        ("instance", instance.to_string()),
        ("mode", sc.mode.name().to_string()),
        ("rate_hz", sc.rate_hz.to_string()),
        ("duration_s", sc.duration.to_string()),
        ("recorded_every", sc.record_every.max(1).to_string()),
        ("plant_command", json(&plant.command)),
        ("plant_config", plant.config.to_json()),
        ("controller_command", json(ctrl_cmd)),
        ("monitor_version", env!("CARGO_PKG_VERSION").to_string()),
        ("schema_version", shm_schema::SCHEMA_VERSION.to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// The recording's last words: each check and failure as an event, the final figures, the
/// verdict as metadata; then its files are closed. A recording that could not be written
/// fails the run.
fn close_recording(mut rec: Recorder, w: &mut Watch, summary: &mut Summary) {
    let t = w.t();
    for e in w.bursts.flush() {
        rec.event(e);
    }
    for c in &summary.checks {
        let (level, word) = if c.pass { (Level::Info, "pass") } else { (Level::Error, "FAIL") };
        rec.event(Event::new(
            t,
            level,
            "check",
            format!("{word}: {} (found {})", c.check, c.value),
        ));
    }
    for f in &summary.failures {
        rec.event(Event::new(t, Level::Error, "monitor", format!("run failed: {f}")));
    }
    rec.figures(t, &w.tally, true);
    let verdict = serde_json::to_string(&summary.verdict).unwrap_or_default();
    let failures = serde_json::to_string(&summary.failures).unwrap_or_default();
    let end = [
        ("completed", summary.completed.to_string()),
        ("failures", failures),
        ("verdict", verdict),
        ("samples", summary.samples.to_string()),
        ("commands", summary.commands.to_string()),
    ];
    rec.metadata("eps_hil.summary", end.into_iter().map(|(k, v)| (k.to_string(), v)).collect());
    match rec.finish() {
        Ok(after) => {
            summary.recording_encoded_after_s = after;
            tracing::debug!("recording closed")
        }
        Err(e) => summary.failures.push(format!("recording: {e}")),
    }
}

/// The run folder, crash-safe: the data files first, then summary.json, then junit.xml, each
/// written under a temporary name and renamed, so that a verdict is never on disk beside
/// data it does not describe. A data file that cannot be written fails the run (it joins
/// `summary.failures`); a summary or report that cannot be written is an error.
fn write_outputs(
    sc: &Scenario,
    out: &Path,
    opts: RunOptions,
    summary: &mut Summary,
    w: &Watch,
) -> Result<(), RigError> {
    if opts.files {
        let t_off = sc.excitation_end.unwrap_or(sc.duration);
        let ripple =
            sc.excitation_freq().map(|f| (f, sc.ripple_from.unwrap_or(t_off / 2.0), t_off));
        if let Err(e) = folder::write_folder(out, summary, &w.samples, &w.tally, ripple) {
            summary.failures.push(format!("run folder: {e}"));
        }
        // The run folder describes its run: the scenario as it ran (with the --set overrides).
        if !opts.scenario_text.is_empty() {
            let copy = out.join("scenario.toml");
            if let Err(e) = write_atomic(&copy, opts.scenario_text.as_bytes()) {
                summary.failures.push(format!("{}: {e}", copy.display()));
            }
        }
    }
    let p = out.join("summary.json");
    let text = serde_json::to_string_pretty(summary).map_err(|e| io(&p, e))?;
    let junit = checks::junit(&sc.name, &summary.failures, &summary.checks, summary.wall_s);
    write_verdicts(out, &text, &junit, write_atomic)?;
    // The page a person reads, after the verdicts it shows: it fails nothing.
    if opts.files && !opts.scenario_text.is_empty() {
        if let Err(e) = report::write(out, summary, opts.scenario_text) {
            tracing::warn!("{}: {e}", out.join("report.html").display());
        }
    }
    Ok(())
}

/// Writes `path` whole or not at all: to a temporary name beside it, synced, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write as _;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(e) = written.and_then(|()| std::fs::rename(&tmp, path)) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    Ok(())
}

fn progress_bar(show: bool, n: usize) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    indicatif::ProgressBar::new(n as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "monitor {bar:40} {pos}/{len} samples, {elapsed} of the run",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A missing program of the rig's own folder comes with the command that builds it; any
    /// other missing program with nothing more.
    #[test]
    fn a_missing_rig_binary_is_named_with_its_build_command() {
        let bin = Path::new("/nonexistent/target/release");
        assert_eq!(
            build_hint("/nonexistent/target/release/rig-bridge", bin),
            " (build it: cargo build --release -p rig-bridge)"
        );
        let debug = Path::new("/nonexistent/target/debug");
        assert_eq!(
            build_hint("/nonexistent/target/debug/ctrl-proc", debug),
            " (build it: cargo build -p ctrl-proc)"
        );
        assert_eq!(build_hint("/nonexistent/elsewhere/ctrl", bin), "");
        assert_eq!(build_hint("python3", bin), "");
    }
    use crate::checks::CheckResult;

    /// samples.csv's header for the EPS, the rig's plant.
    fn samples_header() -> String {
        shm_schema::columns::SampleColumns::new(&Signals::eps()).header()
    }

    fn run_folder_doc() -> String {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/run-folder.md");
        std::fs::read_to_string(&p).unwrap()
    }

    /// docs/run-folder.md lists every key of summary.json: each top-level key in a code span,
    /// each nested field by name.
    #[test]
    fn every_summary_figure_is_documented() {
        fn leaves(v: &serde_json::Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
            match v {
                serde_json::Value::Object(m) => {
                    for (k, x) in m {
                        path.push(k.clone());
                        leaves(x, path, out);
                        path.pop();
                    }
                }
                serde_json::Value::Array(a) => {
                    path.push("*".into());
                    a.iter().for_each(|x| leaves(x, path, out));
                    path.pop();
                }
                _ => out.push(path.clone()),
            }
        }
        let mut shape = Summary::shape();
        shape["checks"] = serde_json::to_value(vec![CheckResult {
            check: String::new(),
            pass: true,
            value: serde_json::Value::Null,
            elements: Some(0),
        }])
        .unwrap();
        let mut all = Vec::new();
        leaves(&shape, &mut Vec::new(), &mut all);
        let doc = run_folder_doc();
        let missing: Vec<String> = all
            .iter()
            .filter(|p| {
                let last = p.last().unwrap();
                !doc.contains(&format!("`{}", p[0])) || !doc.contains(last.as_str())
            })
            .map(|p| p.join("."))
            .collect();
        assert!(all.len() > 60, "{} figures", all.len());
        assert!(missing.is_empty(), "not in docs/run-folder.md: {missing:?}");
    }

    /// `--force` removes exactly the files docs/run-folder.md's table lists, and a temporary
    /// name of one; nothing else is taken for a run's own.
    #[test]
    fn force_removes_the_documented_files_only() {
        let doc = run_folder_doc();
        let table = doc.split("| file | what |").nth(1).unwrap().split("\n\n").next().unwrap();
        let mut listed: Vec<String> = table
            .lines()
            .filter_map(|l| l.strip_prefix("| "))
            .flat_map(|l| l.split(" | ").next().unwrap_or("").split(", "))
            .filter_map(|c| c.strip_prefix('`')?.strip_suffix('`').map(str::to_string))
            .collect();
        listed.sort();
        let mut written: Vec<String> = WRITTEN_FILES.iter().map(|f| f.to_string()).collect();
        written.sort();
        assert_eq!(listed, written);
        assert!(written_by_a_run(".summary.json.tmp") && written_by_a_run("run.mcap"));
        assert!(!written_by_a_run("notes.txt") && !written_by_a_run("cert.json"));
        assert!(!written_by_a_run(".notes.txt.tmp") && !written_by_a_run("summary.json.bak"));
    }

    #[test]
    fn a_run_without_out_takes_the_next_free_numbered_folder() {
        let base = Path::new("out/rig/paper");
        assert_eq!(default_folder(base, |_| false), base);
        let taken = ["out/rig/paper", "out/rig/paper-2"];
        let next = default_folder(base, |p| taken.iter().any(|t| Path::new(t) == p));
        assert_eq!(next, Path::new("out/rig/paper-3"));
    }

    #[test]
    fn every_samples_column_is_documented() {
        let doc = run_folder_doc();
        let header = samples_header();
        let missing: Vec<&str> =
            header.split(',').filter(|c| !doc.contains(&format!("`{c}`"))).collect();
        assert!(missing.is_empty(), "not in docs/run-folder.md: {missing:?}");
    }

    #[test]
    fn the_watch_ends_after_the_final_sample_once_both_processes_are_gone() {
        let ms = Duration::from_millis;
        let (ok, t) = (Some(0), ms(5_000));
        assert!(watch_ends(Some(ms(0)), ok, ok, None, true, t), "final sample in, both gone");
        assert!(!watch_ends(Some(ms(300)), ok, None, None, true, t), "the controller runs on");
        assert!(watch_ends(Some(ms(2_100)), ok, None, None, true, t), "but not for ever");
        assert!(
            watch_ends(Some(ms(300)), ok, ok, None, false, t),
            "data still arriving is drained after"
        );
        assert!(!watch_ends(None, ok, ok, None, true, t), "no final sample yet, both ended well");
    }

    /// No verdict stands without the other: a junit.xml that cannot be written takes the
    /// summary.json written before it away; a summary.json that cannot be written leaves none.
    #[test]
    fn a_verdict_that_cannot_be_written_removes_the_other() {
        let d = std::env::temp_dir().join(format!("verdicts{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let fail_on = |name: &'static str| {
            move |p: &Path, b: &[u8]| {
                if p.file_name().is_some_and(|n| n == name) {
                    return Err(std::io::Error::other("no space left on device"));
                }
                write_atomic(p, b)
            }
        };
        let e = write_verdicts(&d, "{}", "<x/>", fail_on("junit.xml")).unwrap_err();
        assert!(e.msg.contains("junit.xml") && e.msg.contains("no space"), "{e}");
        assert!(!d.join("summary.json").exists() && !d.join("junit.xml").exists());
        let e = write_verdicts(&d, "{}", "<x/>", fail_on("summary.json")).unwrap_err();
        assert!(e.msg.contains("summary.json"), "{e}");
        assert!(!d.join("summary.json").exists() && !d.join("junit.xml").exists());
        write_verdicts(&d, "{}", "<x/>", write_atomic).unwrap();
        assert!(d.join("summary.json").exists() && d.join("junit.xml").exists());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn an_interrupt_waits_for_the_final_sample_and_a_failed_process_ends_the_watch() {
        let ms = Duration::from_millis;
        let stop = Some(ms(1));
        assert!(!watch_ends(None, None, None, stop, false, ms(1)), "the final sample is due");
        assert!(watch_ends(Some(ms(0)), None, None, stop, false, ms(1)), "and it came");
        assert!(watch_ends(None, None, None, Some(ms(2_100)), false, ms(1)), "or never will");
        assert!(watch_ends(None, Some(-1), None, stop, true, ms(1)), "the plant died too");
        assert!(watch_ends(None, Some(1), None, None, true, ms(400)), "the plant failed");
        assert!(!watch_ends(None, Some(1), None, None, false, ms(400)), "data still arrives");
        assert!(!watch_ends(None, None, Some(-1), None, true, ms(200)), "too early to tell");
    }
}
