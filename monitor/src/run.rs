//! `monitor run`: start a rig, watch every sample and command, write the run folder.

use crate::checks::{self, CheckResult};
use crate::scenario::{bin_dir, Scenario};
use crate::stats::{Figure, Percentiles};
use crate::swap::{self, SwapRecord};
use crate::tally::Tally;
use ctrl_proc::sim::verdict::{verdict, Verdict};
use plant_proc::inject::Placement;
use plant_proc::RigError;
use serde::Serialize;
use shm_schema::now_ns;
use shm_schema::os::CpuSet;
use shm_schema::services::Census;
use shm_schema::{flags, name_of, CurrentCommand, PlantSample, Rig};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

static STOP: AtomicBool = AtomicBool::new(false);

/// Whether Ctrl-C (or SIGTERM) ended the work.
pub fn interrupted() -> bool {
    STOP.load(Ordering::SeqCst)
}

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub instance: String,
    /// What ran: the plant's and the first controller's command lines, the wire schema
    /// version, the monitor's version, and the wall-clock start (s since 1970, UTC).
    pub plant_command: Vec<String>,
    pub controller_command: Vec<String>,
    pub schema_version: u32,
    pub monitor_version: String,
    pub started_unix_s: f64,
    pub mode: String,
    pub rate_hz: f64,
    pub samples: u64,
    pub commands: u64,
    /// The run folder's CSV, MCAP, plots and verdict hold every Nth sample and command; the
    /// counts and latency figures here cover all of them.
    pub recorded_every: u64,
    pub sample_gaps: u64,
    pub command_gaps: u64,
    pub overruns: u64,
    pub watchdog_events: u64,
    pub rejected_commands: u64,
    pub late_commands: u64,
    pub fallback_periods: u64,
    /// Periods (after the first) not run on the answer to the sample before them: a command
    /// that came late or not at all was held, or the fallback ran. With none, a real-time run
    /// follows the lockstep trajectory exactly.
    pub held_periods: u64,
    /// |actual - ideal| period between consecutive sample publishes (ns).
    pub period_jitter_ns: Percentiles,
    /// Wake-up latency of the plant's period timer (ns).
    pub wake_latency_ns: Percentiles,
    /// Sample publish to command arrival at the plant (ns).
    pub round_trip_ns: Percentiles,
    /// The round trip's parts (docs/protocol.md, "Where the round trip goes"): sample publish
    /// to the controller's receipt, the controller's turn (receipt to publish, its own
    /// execution time), its publish to arrival at the plant (ns).
    pub measurement_hop_ns: Percentiles,
    pub controller_exec_ns: Percentiles,
    pub command_hop_ns: Percentiles,
    pub controllers: Vec<String>,
    /// Samples with a fault active, and those of them that were dropouts.
    pub fault_periods: u64,
    pub dropout_periods: u64,
    /// The delays every sample reports against the scenario's declared schedule.
    pub delay_check: DelayCheck,
    /// docs/stability.md, from the true states.
    pub verdict: Verdict,
    /// Every controller swap of the run.
    pub swaps: Vec<SwapRecord>,
    /// The rig's iceoryx2 nodes and services before the first swap and 0.5 s after the last.
    pub census_start: Option<Census>,
    pub census_end: Option<Census>,
    /// A successor that could not be started.
    pub swap_error: Option<String>,
    pub plant_exit: Option<i32>,
    pub controller_exit: Option<i32>,
    pub interrupted: bool,
    /// The scenario's pass criteria, judged on the figures above (crate::checks).
    pub checks: Vec<CheckResult>,
}

impl Summary {
    /// The form of summary.json with every optional part present and one swap: what a
    /// check's path is checked against before a run.
    pub fn shape() -> serde_json::Value {
        let s = Summary {
            census_start: Some(Census::default()),
            census_end: Some(Census::default()),
            swaps: vec![SwapRecord::default()],
            ..Default::default()
        };
        serde_json::to_value(s).unwrap_or_default()
    }
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct DelayCheck {
    /// Sample and placement pairs compared.
    pub checked: u64,
    /// Of those, the ones off the schedule by more than 1e-9 s (a live change shows here).
    pub mismatches: u64,
    pub worst_error_s: f64,
    pub first_mismatch_t: Option<f64>,
}

fn check_delays(sc: &Scenario, p: &plant_proc::Params, ss: &[PlantSample]) -> DelayCheck {
    let sched = sc.schedule(p);
    let dt = 1.0 / sc.rate_hz;
    let mut c = DelayCheck::default();
    for s in ss {
        for (pl, got) in [
            (Placement::Plant, s.tau),
            (Placement::Measurement, s.tau_meas),
            (Placement::Command, s.tau_cmd),
        ] {
            let err = (got - sched.expected(pl, s.t, dt)).abs();
            c.checked += 1;
            if err.is_nan() || err > 1e-9 {
                c.mismatches += 1;
                c.worst_error_s =
                    c.worst_error_s.max(if err.is_nan() { f64::INFINITY } else { err });
                c.first_mismatch_t.get_or_insert(s.t);
            }
        }
    }
    c
}

/// What `monitor run` writes besides summary.json.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// samples.csv, commands.csv, run.mcap and the plots; without them, the processes'
    /// stderr goes to plant.log and controller.log in the run folder (campaign cells).
    pub files: bool,
    /// Progress on the terminal.
    pub progress: bool,
}

/// Starts a rig process; its stderr goes to `log` when given (campaign cells), else to ours.
fn spawn(
    cmd: &[String],
    instance: &str,
    what: &str,
    log: Option<&Path>,
    cpus: Option<CpuSet>,
) -> Result<Child, RigError> {
    let stderr = match log {
        Some(p) => Stdio::from(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(p)
                .map_err(|e| RigError::run(format!("{}: {e}", p.display())))?,
        ),
        None => Stdio::inherit(),
    };
    let mut c = Command::new(&cmd[0]);
    c.args(&cmd[1..]).env("EPS_HIL_INSTANCE", instance).stdin(Stdio::null()).stderr(stderr);
    if let Some(set) = cpus {
        use std::os::unix::process::CommandExt as _;
        // SAFETY: the closure makes one async-signal-safe system call and allocates nothing.
        unsafe {
            c.pre_exec(move || set.apply());
        }
    }
    c.spawn()
        .map_err(|e| RigError::usage(format!("{what} command '{}': cannot start: {e}", cmd[0])))
}

/// A subscriber to `service`, made once another subscriber is there (or a started process
/// ended, or JOIN_TIMEOUT passed: the main loop then reports what went wrong).
fn join_after<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    service: &iceoryx2::service::port_factory::publish_subscribe::PortFactory<
        iceoryx2::prelude::ipc::Service,
        T,
        (),
    >,
    started: &mut [&mut Child],
) -> Result<iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, T, ()>, RigError>
{
    use iceoryx2::prelude::PortFactory as _;
    let t0 = Instant::now();
    while service.dynamic_config().number_of_subscribers() == 0
        && t0.elapsed() < JOIN_TIMEOUT
        && started.iter_mut().all(|c| matches!(c.try_wait(), Ok(None)))
    {
        std::thread::sleep(Duration::from_micros(500));
    }
    service.subscriber_builder().create().map_err(|e| RigError::run(format!("iceoryx2: {e:?}")))
}

/// How long the monitor waits for the plant and the controller to connect.
const JOIN_TIMEOUT: Duration = Duration::from_secs(30);

fn kill(c: &mut Child) {
    let _ = c.kill();
    let _ = c.wait();
}

/// Runs the scenario file, with `checks` besides its own; the run folder goes to `out`.
pub fn run(scenario_path: &Path, out: &Path, checks: &[String]) -> Result<Summary, RigError> {
    let mut sc = Scenario::load(scenario_path)?;
    sc.add_checks(checks).map_err(|e| RigError::usage(format!("--check {e}")))?;
    let scenario_dir =
        scenario_path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    let summary =
        run_scenario(&sc, &scenario_dir, out, RunOptions { files: true, progress: true })?;
    // The run folder describes its run: the scenario as it was read.
    let copy = out.join("scenario.toml");
    std::fs::copy(scenario_path, &copy).map_err(|e| io(&copy, e))?;
    Ok(summary)
}

/// Runs a loaded scenario whose `{scenario}` folder is `scenario_dir`.
pub fn run_scenario(
    sc: &Scenario,
    scenario_dir: &Path,
    out: &Path,
    opts: RunOptions,
) -> Result<Summary, RigError> {
    let params = sc.params()?;
    let started_unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    let instance = sc.instance.clone().unwrap_or_else(|| format!("m{}", std::process::id()));
    std::fs::create_dir_all(out)
        .map_err(|e| RigError::usage(format!("--out {}: {e}", out.display())))?;
    let rig = Rig::new(&instance, "monitor").map_err(RigError::usage)?;
    rig.clean_stale();
    let samples = rig.samples().map_err(RigError::run)?;
    let commands = rig.commands().map_err(RigError::run)?;
    // `monitor swap` requests for this run.
    let sub_swap =
        rig.swaps().map_err(RigError::run)?.subscriber_builder().create().map_err(|e| {
            RigError::run(format!("iceoryx2: monitor/swap (another monitor on this rig?): {e:?}"))
        })?;

    let bin = bin_dir();
    let ctrl_cmd = sc.controller_command(&bin, scenario_dir);
    let mut plant_cmd = vec![bin.join("plant-proc").display().to_string()];
    plant_cmd.extend(sc.plant_args(&instance, 2));
    let log = |name: &str| (!opts.files).then(|| out.join(name));
    // The monitor's own core (scenario monitor_cpu); what it starts keeps the set it had.
    let cpus = sc.monitor_cpu.and_then(|_| CpuSet::current());
    shm_schema::os::pin(sc.monitor_cpu, "monitor");
    let mut plant = spawn(&plant_cmd, &instance, "plant", log("plant.log").as_deref(), cpus)?;
    let mut ctrl =
        match spawn(&ctrl_cmd, &instance, "controller", log("controller.log").as_deref(), cpus) {
            Ok(c) => c,
            Err(e) => {
                kill(&mut plant);
                return Err(e);
            }
        };
    // Subscribe after the loop's own ends: iceoryx2 delivers to subscribers in the order they
    // connected, so the plant and the controller get each message before the monitor does.
    // Nothing is lost: the plant publishes only once this sample subscriber is there, and the
    // first command answers a sample.
    let sub_c = join_after(&commands, &mut [&mut plant, &mut ctrl])?;
    let sub_s = join_after(&samples, &mut [&mut plant, &mut ctrl])?;
    // SAFETY: installs an async-signal-safe handler that only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }

    let n = (sc.duration * sc.rate_hz).round() as usize + 1;
    let every = sc.record_every.max(1) as u64;
    let mut ss: Vec<PlantSample> = Vec::with_capacity(n / every as usize + 2);
    let mut cs: Vec<CurrentCommand> = Vec::with_capacity(n / every as usize + 2);
    let period_ns = (1e9 / sc.rate_hz).round() as i64;
    let mut tally = Tally::new(period_ns, sc.mode == "realtime");
    let started = Instant::now();
    let mut done_at: Option<Instant> = None;
    let mut stop_sent = false;
    let mut plant_exit = None;
    let mut ctrl_exit = None;
    let show_progress = opts.progress && sc.mode == "realtime" && sc.duration > 3.0;
    let bar = if show_progress {
        indicatif::ProgressBar::new(n as u64).with_style(
            indicatif::ProgressStyle::with_template(
                "monitor {bar:40} {pos}/{len} samples, {elapsed} of the run",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        )
    } else {
        indicatif::ProgressBar::hidden()
    };
    let swap_cmd = sc.swap_command(&bin, scenario_dir);
    let fallback = sc.plant_flag("--fallback").unwrap_or_else(|| "ramp:200".into());
    let mut swaps: Vec<SwapRecord> = Vec::new();
    let mut first_cmd_at: Option<Instant> = None;
    let mut census_start: Option<Census> = None;
    let mut census_end: Option<Census> = None;
    let mut census_due: Option<Instant> = None;
    let mut swap_error: Option<String> = None;
    // The spawn time of a successor that has not answered yet.
    let mut successor_spawned_ns: Option<u64> = None;
    loop {
        let mut idle = true;
        let mut drained = 0usize;
        while let Ok(Some(s)) = sub_s.receive() {
            idle = false;
            drained += 1;
            let s: PlantSample = *s;
            let last = s.flags & flags::FINAL != 0;
            if last && done_at.is_none() {
                done_at = Some(Instant::now());
            }
            tally.sample(&s);
            if s.seq.is_multiple_of(every) || last {
                ss.push(s);
            }
        }
        while let Ok(Some(c)) = sub_c.receive() {
            idle = false;
            let c: CurrentCommand = *c;
            tally.command(&c);
            if c.answers_seq.is_multiple_of(every) {
                cs.push(c);
            }
            first_cmd_at.get_or_insert_with(Instant::now);
            if successor_spawned_ns.is_some_and(|t| c.t_pub_ns > t) {
                successor_spawned_ns = None;
            }
        }
        bar.set_position(tally.samples);
        // Swaps: the scenario's plan, then live requests.
        let mut request: Option<(bool, Vec<String>, bool)> = None;
        if let (Some(plan), Some(t0)) = (&sc.swap, first_cmd_at) {
            let k = swaps.iter().filter(|w| !w.live).count() as u32;
            let due = plan.first + plan.every * k as f64;
            // A planned swap waits for the last successor's first answer, so that each one
            // is a whole handover even when a start is slow (a loaded machine: up to 130 ms
            // seen); the plan's times are absolute, so later swaps catch up.
            let ready = successor_spawned_ns.is_none();
            if k < plan.count && done_at.is_none() && ready && t0.elapsed().as_secs_f64() >= due {
                request = Some((plan.kill, swap_cmd.clone(), false));
            }
        }
        if request.is_none() {
            if let Ok(Some(r)) = sub_swap.receive() {
                let args = r.args();
                request = Some((
                    r.kill != 0,
                    if args.is_empty() { swap_cmd.clone() } else { args },
                    true,
                ));
            }
        }
        if let Some((kill_it, cmd, live)) = request {
            if census_start.is_none() {
                census_start = Some(rig.census());
            }
            let mut w = swap::begin(swaps.len() as u32 + 1, kill_it, live, ctrl.id(), &fallback);
            w.old_exit = swap::stop(&mut ctrl, kill_it);
            w.t_spawn_ns = now_ns();
            match spawn(&cmd, &instance, "swap", log("controller.log").as_deref(), cpus) {
                Ok(c) => {
                    ctrl = c;
                    w.new_pid = ctrl.id();
                    ctrl_exit = None;
                    successor_spawned_ns = Some(w.t_spawn_ns);
                }
                Err(e) => {
                    swap_error = Some(e.msg.clone());
                    ctrl_exit = Some(-1);
                }
            }
            // What the killed controller left in shared memory goes now, not at the next start.
            rig.clean_stale();
            swaps.push(w);
            census_due = Some(Instant::now() + Duration::from_millis(500));
            idle = false;
        }
        if census_due.is_some_and(|t| Instant::now() >= t) && done_at.is_none() {
            census_end = Some(rig.census());
            census_due = None;
        }
        if plant_exit.is_none() {
            if let Ok(Some(st)) = plant.try_wait() {
                plant_exit = Some(st.code().unwrap_or(-1));
            }
        }
        if ctrl_exit.is_none() {
            if let Ok(Some(st)) = ctrl.try_wait() {
                ctrl_exit = Some(st.code().unwrap_or(-1));
            }
        }
        if STOP.load(Ordering::SeqCst) && !stop_sent {
            // Ask the plant to end the run; keep collecting until its final sample.
            stop_sent = true;
            let _ = rig.send_control(shm_schema::RigControl::bare(shm_schema::control::STOP));
        }
        let grace = done_at.is_some_and(|t| t.elapsed() > Duration::from_millis(200));
        let both_gone = plant_exit.is_some() && ctrl_exit.is_some();
        let failed = plant_exit.is_some_and(|c| c != 0) || ctrl_exit.is_some_and(|c| c != 0);
        if grace && both_gone
            || STOP.load(Ordering::SeqCst)
            || (failed && idle && started.elapsed() > Duration::from_millis(300))
        {
            break;
        }
        if drained < shm_schema::services::MONITOR_BUFFER / 4 {
            // Nap even while samples flow: a monitor that spins takes a core from the loop it
            // watches (lockstep runs as fast as plant and controller can), and a quarter of
            // the subscriber buffer is far more than a nap lets pile up.
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    bar.finish_and_clear();
    let interrupted = STOP.load(Ordering::SeqCst);
    for (c, e) in [(&mut plant, &mut plant_exit), (&mut ctrl, &mut ctrl_exit)] {
        if e.is_none() {
            let deadline = Instant::now() + Duration::from_secs(2);
            while Instant::now() < deadline {
                if let Ok(Some(st)) = c.try_wait() {
                    *e = Some(st.code().unwrap_or(-1));
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            if e.is_none() {
                kill(c);
            }
        }
    }

    swap::measure(&mut swaps, &ss, &cs);
    let last = tally.last.as_ref();
    let t: Vec<f64> = ss.iter().map(|s| s.t).collect();
    let x: Vec<plant_proc::model::State> = ss.iter().map(|s| s.x_true.into()).collect();
    let ts: Vec<f64> = ss.iter().map(|s| s.t_sen_true).collect();
    let t_off = sc.excitation_end.unwrap_or(sc.duration);
    let verdict = verdict(
        &params,
        &t,
        &x,
        &ts,
        sc.excitation_end,
        sc.excitation_freq(),
        sc.ripple_from.unwrap_or(t_off / 2.0),
    );
    let mut summary = Summary {
        scenario: sc.name.clone(),
        instance: instance.clone(),
        plant_command: plant_cmd,
        controller_command: ctrl_cmd,
        schema_version: shm_schema::SCHEMA_VERSION,
        monitor_version: env!("CARGO_PKG_VERSION").to_string(),
        started_unix_s,
        mode: sc.mode.clone(),
        rate_hz: sc.rate_hz,
        samples: tally.samples,
        commands: tally.commands,
        recorded_every: every,
        sample_gaps: tally.sample_gaps,
        command_gaps: tally.command_gaps,
        overruns: last.map_or(0, |s| s.overruns),
        watchdog_events: last.map_or(0, |s| s.watchdog_events),
        rejected_commands: last.map_or(0, |s| s.rejected_commands),
        late_commands: last.map_or(0, |s| s.late_commands),
        fallback_periods: tally.fallback_periods,
        held_periods: tally.held_periods,
        period_jitter_ns: tally.jitter.percentiles(),
        wake_latency_ns: tally.wake.percentiles(),
        round_trip_ns: tally.rtt.percentiles(),
        measurement_hop_ns: tally.hops.measurement.percentiles(),
        controller_exec_ns: tally.exec.percentiles(),
        command_hop_ns: tally.hops.command.percentiles(),
        controllers: tally.controllers.clone(),
        fault_periods: tally.fault_periods,
        dropout_periods: tally.dropout_periods,
        delay_check: check_delays(sc, &params, &ss),
        verdict,
        swaps,
        census_start,
        census_end,
        swap_error,
        plant_exit,
        controller_exit: ctrl_exit,
        interrupted,
        checks: Vec::new(),
    };
    if !sc.checks.is_empty() {
        let figures = serde_json::to_value(&summary).unwrap_or_default();
        summary.checks = sc.checks.iter().map(|c| c.judge(&figures)).collect();
        let p = out.join("junit.xml");
        std::fs::write(&p, checks::junit(&sc.name, &summary.checks)).map_err(|e| io(&p, e))?;
    }
    let p = out.join("summary.json");
    std::fs::write(&p, serde_json::to_string_pretty(&summary).map_err(|e| io(&p, e))?)
        .map_err(|e| io(&p, e))?;
    if opts.files {
        write_folder(out, &summary, &ss, &cs, &tally.rtt)?;
    }
    Ok(summary)
}

fn io(path: &Path, e: impl std::fmt::Display) -> RigError {
    RigError::run(format!("{}: {e}", path.display()))
}

/// samples.csv's columns (docs/run-folder.md).
fn samples_header() -> String {
    let names = plant_proc::model::STATE_NAMES.join(",");
    let truth: Vec<String> =
        plant_proc::model::STATE_NAMES.iter().map(|n| format!("{n}_true")).collect();
    format!(
        "seq,t,{names},T_sen,T_d,u,u_seq,flags,tau,t_pub_ns,wake_latency_ns,round_trip_ns,\
         tau_meas,tau_cmd,faults,T_sen_true,{}",
        truth.join(",")
    )
}

fn write_folder(
    out: &Path,
    s: &Summary,
    ss: &[PlantSample],
    cs: &[CurrentCommand],
    rtt: &Figure,
) -> Result<(), RigError> {
    let p = out.join("samples.csv");
    let mut w = std::io::BufWriter::new(std::fs::File::create(&p).map_err(|e| io(&p, e))?);
    writeln!(w, "{}", samples_header()).map_err(|e| io(&p, e))?;
    for x in ss {
        write!(w, "{},{}", x.seq, x.t).map_err(|e| io(&p, e))?;
        for v in x.x {
            write!(w, ",{v}").map_err(|e| io(&p, e))?;
        }
        // u_seq -1: no command was applied (the fallback).
        let u_seq = if x.u_seq == u64::MAX { -1 } else { x.u_seq as i64 };
        write!(
            w,
            ",{},{},{},{u_seq},{},{},{},{},{}",
            x.t_sen,
            x.t_d,
            x.u_applied,
            x.flags,
            x.tau,
            x.t_pub_ns,
            x.wake_latency_ns,
            x.round_trip_ns
        )
        .map_err(|e| io(&p, e))?;
        write!(w, ",{},{},{},{}", x.tau_meas, x.tau_cmd, x.faults, x.t_sen_true)
            .map_err(|e| io(&p, e))?;
        for v in x.x_true {
            write!(w, ",{v}").map_err(|e| io(&p, e))?;
        }
        writeln!(w).map_err(|e| io(&p, e))?;
    }
    w.flush().map_err(|e| io(&p, e))?;
    let p = out.join("commands.csv");
    let mut w = std::io::BufWriter::new(std::fs::File::create(&p).map_err(|e| io(&p, e))?);
    writeln!(w, "answers_seq,i_m,t_recv_ns,t_pub_ns,exec_ns,controller").map_err(|e| io(&p, e))?;
    for c in cs {
        writeln!(
            w,
            "{},{},{},{},{},{}",
            c.answers_seq,
            c.i_m,
            c.t_recv_ns,
            c.t_pub_ns,
            c.exec_ns,
            name_of(&c.controller)
        )
        .map_err(|e| io(&p, e))?;
    }
    w.flush().map_err(|e| io(&p, e))?;
    crate::mcap_out::write(&out.join("run.mcap"), ss, cs)?;
    // Plots: T_sen and T_d, and the round-trip histogram.
    let t: Vec<f64> = ss.iter().map(|x| x.t).collect();
    let td: Vec<f64> = ss.iter().map(|x| x.t_d).collect();
    let ts: Vec<f64> = ss.iter().map(|x| x.t_sen).collect();
    use ctrl_proc::sim::plot::{panels, Panel};
    panels(
        &out.join("tsen.png"),
        "torque (N·m)",
        &[Panel {
            title: format!("{} | {}", s.scenario, s.mode),
            series: vec![("T_d", &t, &td), ("T_sen", &t, &ts)],
        }],
    )?;
    let b = rtt.buckets(250);
    if !b.is_empty() {
        let x: Vec<f64> = b.iter().map(|(v, _)| *v as f64 / 1000.0).collect();
        let y: Vec<f64> = b.iter().map(|(_, c)| *c as f64).collect();
        panels(
            &out.join("round_trip_histogram.png"),
            "periods",
            &[Panel {
                title: "sensor-to-actuator round trip (µs)".into(),
                series: vec![("count", &x, &y)],
            }],
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn every_samples_column_is_documented() {
        let doc = run_folder_doc();
        let header = samples_header();
        let missing: Vec<&str> =
            header.split(',').filter(|c| !doc.contains(&format!("`{c}`"))).collect();
        assert!(missing.is_empty(), "not in docs/run-folder.md: {missing:?}");
    }
}
