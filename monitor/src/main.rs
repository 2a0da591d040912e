//! `monitor`: run a rig scenario and write its run folder.

use clap::{Parser, Subcommand};
use monitor::live;
use plant_proc::cli::flag_value;
use rig_vocab::RigError;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "monitor", version, about = "EPS HIL rig monitor")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
    /// More detail on stderr: -v debug, -vv trace (default: info, or RUST_LOG's level).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
    /// Only warnings and errors on stderr (results still go to stdout).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
}

#[derive(Subcommand)]
enum CampaignCmd {
    /// Join the folders of `--shard 1/N` ... `N/N` into the whole campaign's runs.csv,
    /// realtime.csv, junit.xml, maps and report.
    Merge {
        /// The shard folders, each of 1..N once.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The spec (default: the one the first shard ran; its text must be the shards').
        #[arg(long)]
        spec: Option<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Also write the report to this markdown file, its maps in figures/<name>/ beside it.
        #[arg(long)]
        doc: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum Cmd {
    /// Start plant-proc and the scenario's controller, watch the run, write the run folder.
    Run {
        /// Scenario file (TOML).
        #[arg(long)]
        scenario: PathBuf,
        /// Run folder (default: out/rig/<scenario file name>, or out/rig/<name>-2, -3, ...
        /// when that holds an earlier run).
        #[arg(long)]
        out: Option<PathBuf>,
        /// A pass criterion besides the scenario's `checks`: "PATH OP VALUE" on a figure of
        /// summary.json, e.g. "round_trip_ns.p99_9 <= 50000" (repeatable; docs/guide.md, "Pass
        /// criteria").
        #[arg(long = "check", value_name = "CHECK")]
        checks: Vec<String>,
        /// Replace an earlier run in the run folder: only the files a run writes are removed,
        /// and a folder that holds any other file is refused (default: refuse, exit 2).
        #[arg(long)]
        force: bool,
        /// Let `monitor swap --to` start any command line (default: only the controllers the
        /// scenario names; docs/protocol.md, "Who may observe, control and swap").
        #[arg(long)]
        allow_any_swap: bool,
        /// Override a scenario key, KEY=VALUE (a TOML value, else a string; dotted keys such as
        /// controller.command); checked like the file's own (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Override the scenario's duration (s): the same as --set duration=S.
        #[arg(long)]
        duration: Option<f64>,
        /// Serve the run live over the Foxglove WebSocket protocol while it goes on (default
        /// address 127.0.0.1:8765; port 0 picks a free one, printed at start).
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
        live: Option<std::net::SocketAddr>,
    },
    /// Sweep a grid of lockstep runs (delay bound, rate, placement, controller, ...) in
    /// parallel; write runs.csv, stability maps and a report.
    #[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
    Campaign {
        #[command(subcommand)]
        merge: Option<CampaignCmd>,
        /// Campaign spec (TOML).
        #[arg(long, required = true)]
        spec: Option<PathBuf>,
        /// Output folder (default: out/campaign/<spec name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the report to this markdown file, its maps in figures/<name>/ beside it.
        #[arg(long)]
        doc: Option<PathBuf>,
        /// Campaign workers side by side (default: the spec's jobs, else one per core; half the
        /// cores when the spec's workers are not pinned, `pin_workers`).
        #[arg(long)]
        jobs: Option<usize>,
        /// Run only the K-th of N slices of the grid (every N-th cell from the K-th) and write
        /// its rows and shard.json, for `monitor campaign merge` (docs/guide.md, "Campaigns").
        #[arg(long, value_name = "K/N")]
        shard: Option<monitor::campaign::Shard>,
        /// Start a rig of its own for every lockstep cell, as before campaign workers (about
        /// 3x slower; the same rows).
        #[arg(long)]
        rig_per_cell: bool,
    },
    /// Bare iceoryx2 ping-pong with the rig's payloads (the latency baseline); prints JSON.
    Pingpong {
        #[arg(long, default_value_t = 100_000)]
        n: u64,
        #[arg(long, default_value_t = 10_000)]
        warmup: u64,
        #[arg(long)]
        cpu_ping: Option<usize>,
        #[arg(long)]
        cpu_pong: Option<usize>,
        /// Pace the pings at this rate (Hz) as the plant is paced; default back to back.
        #[arg(long)]
        rate: Option<f64>,
        /// Deadline timer of the paced pings, as plant-proc --timer.
        #[arg(long, default_value = "hybrid")]
        timer: String,
        /// SCHED_FIFO priority of the ping side (as plant-proc --fifo).
        #[arg(long)]
        fifo: Option<i32>,
        /// mlockall on the ping side (as plant-proc --mlock).
        #[arg(long)]
        mlock: bool,
    },
    /// Change a delay of a running rig, live (applied when the plant sees it).
    SetDelay {
        #[arg(long, env = "EPS_HIL_INSTANCE")]
        instance: String,
        /// const:S | ramp:MAX:EPS | saw:MAX:EPS | sine:MAX:FREQ | random:MAX:EPS[:SEED] |
        /// jump:MAX:PERIOD
        #[arg(long)]
        delay: String,
        /// Where: plant (the motor-rack coupling), measurement or command.
        #[arg(long, default_value = "plant")]
        at: String,
    },
    /// Start a fault on a running rig now: KIND[:CHANNEL][:VALUE][+DURATION]
    /// (docs/protocol.md), or `clear` to end every fault.
    Fault {
        #[arg(long, env = "EPS_HIL_INSTANCE")]
        instance: String,
        #[arg(long, allow_hyphen_values = true)]
        spec: String,
    },
    /// Swap the controller of a running rig (`monitor run` does it): stop the running one and
    /// start CMD (default: the scenario's successor, else its controller) in its place.
    Swap {
        #[arg(long, env = "EPS_HIL_INSTANCE")]
        instance: String,
        /// SIGKILL the running controller (default: SIGTERM, a graceful stop).
        #[arg(long)]
        kill: bool,
        /// The new controller's command line: every argument after --to (default: the
        /// scenario's successor, else its controller).
        #[arg(long, num_args = 1.., allow_hyphen_values = true, trailing_var_arg = true)]
        to: Vec<String>,
    },
    /// Compare two runs' trajectories sample for sample (run folders or simulate CSVs), joined
    /// on simulated time: the largest and RMS difference per signal; exit 1 when a --tol fails.
    Compare {
        /// Run folder (its samples.csv) or CSV file.
        a: PathBuf,
        /// The reference: run folder or CSV file.
        b: PathBuf,
        /// COLUMN=BOUND: the largest |a - b| allowed for that signal (repeatable).
        #[arg(long = "tol", value_name = "COLUMN=BOUND")]
        tols: Vec<String>,
        /// With two run folders: also draw their latency histograms on one plot here (PNG).
        #[arg(long, value_name = "FILE")]
        plot: Option<PathBuf>,
    },
    /// Judge a finished run's summary.json against pass criteria ("PATH OP VALUE", as a
    /// scenario's checks), without running it again; exit 1 when one fails.
    Check {
        /// Run folder (or its summary.json).
        run: PathBuf,
        /// A pass criterion (repeatable, at least one).
        #[arg(long = "check", value_name = "CHECK", required = true)]
        checks: Vec<String>,
        /// Also write the verdicts as a JUnit report here.
        #[arg(long)]
        junit: Option<PathBuf>,
    },
    /// The rigs running on this machine (this user's): instance, mode, rate, processes, age.
    List,
    /// End a running rig: the plant's next sample is its last.
    Stop {
        #[arg(long, env = "EPS_HIL_INSTANCE")]
        instance: String,
    },
    /// The pong side of `pingpong` (started by it).
    #[command(hide = true)]
    Pong {
        #[arg(long)]
        instance: String,
        #[arg(long)]
        n: u64,
        #[arg(long)]
        cpu: Option<usize>,
    },
    #[command(flatten)]
    Doc(rig_cli::DocCmd),
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

/// Each subcommand: Ok(exit code) when it ran (1 for a failed run or check), Err for an
/// error before or while running (its own exit code).
fn main() -> ExitCode {
    let cli: Cli = rig_cli::parse_flags("monitor");
    if matches!(
        cli.cmd,
        Cmd::Compare { .. } | Cmd::Check { .. } | Cmd::List | Cmd::Pingpong { .. } | Cmd::Doc(_)
    ) {
        shm_schema::os::end_quietly_on_closed_stdout();
    }
    let rust_log = std::env::var("RUST_LOG").ok();
    monitor::log::init(monitor::log::level(cli.verbose, cli.quiet, rust_log.as_deref()));
    let done = match cli.cmd {
        Cmd::Doc(d) => d.print::<Cli>().map(|_| ExitCode::SUCCESS),
        Cmd::Run { scenario, out, checks, force, allow_any_swap, mut set, duration, live } => {
            set.extend(duration.map(|d| format!("duration={d:?}")));
            let flags = monitor::run::RunFlags { checks, force, allow_any_swap, set, live };
            run(&scenario, out, &flags)
        }
        Cmd::Campaign { merge: Some(CampaignCmd::Merge { dirs, spec, out, doc }), .. } => {
            campaign_merge(&dirs, spec, out, doc)
        }
        Cmd::Campaign { merge: None, spec, out, doc, jobs, shard, rig_per_cell } => {
            campaign(spec.unwrap_or_default(), out, doc, jobs, shard, rig_per_cell)
        }
        Cmd::List => list(),
        Cmd::Pingpong { n, warmup, cpu_ping, cpu_pong, rate, timer, fifo, mlock } => {
            flag_value("timer", &timer).and_then(|timer| {
                let cfg = monitor::pingpong::PingConfig {
                    n,
                    warmup,
                    cpu_ping,
                    cpu_pong,
                    rate_hz: rate,
                    timer,
                    fifo,
                    mlock,
                };
                let p = monitor::pingpong::ping(&cfg)?;
                println!("{}", serde_json::to_string(&p).unwrap_or_default());
                Ok(ExitCode::SUCCESS)
            })
        }
        Cmd::SetDelay { instance, delay, at } => {
            live::delay(&delay, &at).and_then(|m| control(&instance, m))
        }
        Cmd::Fault { instance, spec } => {
            let outputs = || running_outputs(&instance);
            live::fault(&spec, outputs).and_then(|m| control(&instance, m))
        }
        Cmd::Swap { instance, kill, to } => swap(&instance, kill, &to),
        Cmd::Compare { a, b, tols, plot } => compare(&a, &b, &tols, plot.as_deref()),
        Cmd::Check { run, checks, junit } => {
            monitor::checks::judge_folder(&run, &checks, junit.as_deref()).map(|v| {
                let checks = report_checks(&v.results);
                if v.failures.is_empty() {
                    return checks;
                }
                eprintln!("monitor: error: the run failed: {}", v.failures.join("; "));
                ExitCode::from(1)
            })
        }
        Cmd::Stop { instance } => {
            control(&instance, shm_schema::RigControl::bare(shm_schema::control::STOP))
        }
        Cmd::Pong { instance, n, cpu } => {
            shm_schema::os::pin(cpu, "pong");
            monitor::pingpong::pong(&instance, n).map(|()| ExitCode::SUCCESS)
        }
    };
    done.unwrap_or_else(|e| e.report("monitor"))
}

/// `monitor run`: one scenario, its figures printed, exit 1 when the run or a check failed.
fn run(
    scenario: &Path,
    out: Option<PathBuf>,
    flags: &monitor::run::RunFlags,
) -> Result<ExitCode, RigError> {
    let name = scenario.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let out = out.unwrap_or_else(|| {
        let base = PathBuf::from("out/rig").join(name);
        let free = monitor::run::default_folder(&base, monitor::run::holds_a_run);
        if free != base {
            eprintln!(
                "monitor: {} holds an earlier run; this one goes to {} (--out to choose)",
                base.display(),
                free.display()
            );
        }
        free
    });
    let s = monitor::run::run(scenario, &out, flags)?;
    print_summary(&s, &out);
    let checks = report_checks(&s.checks);
    if s.failures.is_empty() {
        return Ok(checks);
    }
    eprintln!("monitor: error: the run failed: {}", s.failures.join("; "));
    Ok(ExitCode::from(1))
}

fn print_summary(s: &monitor::run::Summary, out: &Path) {
    println!(
        "monitor: {} ({}, {} Hz): {} samples, {} commands, {} sample gaps, {} overruns, {} watchdog events, {} rejected",
        s.scenario, s.mode, s.rate_hz, s.samples, s.commands, s.sample_gaps, s.overruns, s.watchdog_events, s.rejected_commands
    );
    println!(
        "monitor: round trip p50 {:.2} µs (parts, p50: measurement hop {:.2}, controller {:.2}, command hop {:.2}), p99.9 {:.1} µs; period jitter p99 {:.1} µs",
        us(s.round_trip_ns.p50),
        us(s.measurement_hop_ns.p50),
        us(s.controller_exec_ns.p50),
        us(s.command_hop_ns.p50),
        us(s.round_trip_ns.p99_9),
        us(s.period_jitter_ns.p99)
    );
    println!("monitor: run folder {}", out.display());
    for w in &s.swaps {
        println!(
            "monitor: swap {} ({}{}): {} periods without a command, {} on fallback, step {:.3} A, {:.1} ms",
            w.n,
            if w.kill { "SIGKILL" } else { "SIGTERM" },
            if w.live { ", live" } else { "" },
            w.gap_periods,
            w.fallback_periods,
            w.handover_step_a,
            w.handover_ms
        );
    }
    if let Some(e) = &s.swap_error {
        eprintln!("monitor: error: swap: {e}");
    }
}

fn campaign_out(spec: &Path, out: Option<PathBuf>) -> PathBuf {
    let name = spec.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    out.unwrap_or_else(|| PathBuf::from("out/campaign").join(name))
}

fn campaign(
    spec: PathBuf,
    out: Option<PathBuf>,
    doc: Option<PathBuf>,
    jobs: Option<usize>,
    shard: Option<monitor::campaign::Shard>,
    rig_per_cell: bool,
) -> Result<ExitCode, RigError> {
    use monitor::campaign::{run, Options};
    let out = campaign_out(&spec, out);
    if jobs == Some(0) {
        return Err(RigError::usage("--jobs must be at least 1"));
    }
    if shard.is_some() && doc.is_some() {
        return Err(RigError::usage(
            "--doc with --shard: a shard writes no report; give --doc to `monitor campaign merge`",
        ));
    }
    let mut command = format!("monitor campaign --spec {} --out {}", spec.display(), out.display());
    if let Some(d) = &doc {
        command += &format!(" --doc {}", d.display());
    }
    if rig_per_cell {
        command += " --rig-per-cell";
    }
    let o = run(&spec, &Options { command, out: out.clone(), doc, jobs, shard, rig_per_cell })?;
    let what = match shard {
        Some(s) => format!("shard {}/{}: rows and shard.json", s.k, s.n),
        None => "report and maps".into(),
    };
    campaign_done(&o, &what, &out)
}

fn campaign_merge(
    dirs: &[PathBuf],
    spec: Option<PathBuf>,
    out: PathBuf,
    doc: Option<PathBuf>,
) -> Result<ExitCode, RigError> {
    use monitor::campaign::{merge, Options};
    let shards: Vec<String> = dirs.iter().map(|d| d.display().to_string()).collect();
    let mut command =
        format!("monitor campaign merge --out {} {}", out.display(), shards.join(" "));
    if let Some(d) = &doc {
        command += &format!(" --doc {}", d.display());
    }
    let o = merge(
        dirs,
        spec.as_deref(),
        &Options { command, out: out.clone(), doc, jobs: None, shard: None, rig_per_cell: false },
    )?;
    campaign_done(&o, "merged: report and maps", &out)
}

/// The campaign's one-line result; exit 1 when a run failed.
fn campaign_done(
    o: &monitor::campaign::Outcome,
    what: &str,
    out: &Path,
) -> Result<ExitCode, RigError> {
    let failed = o.rows.iter().filter(|r| r.class == "error").count();
    if let Some(i) = o.interrupted {
        println!("monitor: campaign: {} kept in {}", what, out.display());
        eprintln!("monitor: error: the campaign was {}", monitor::campaign::interrupted_line(i));
        return Ok(ExitCode::from(1));
    }
    println!(
        "monitor: campaign of {} runs in {:.0} s ({} failed); {what} in {}",
        o.rows.len(),
        o.wall_s,
        failed,
        out.display()
    );
    if failed > 0 {
        eprintln!("monitor: error: {failed} runs failed (see the error column of runs.csv)");
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// `monitor list`: a line per rig with a live node; mode and rate from its plant's rig info.
fn list() -> Result<ExitCode, RigError> {
    let rigs = shm_schema::services::running_rigs()?;
    if rigs.is_empty() {
        println!("monitor: no rig is running (under this user's iceoryx2 root)");
        return Ok(ExitCode::SUCCESS);
    }
    println!("{:<24} {:<9} {:>9} {:>8}  processes", "instance", "mode", "rate", "age");
    for r in rigs {
        // Read as an observer: a node of our own, which no loop counts.
        let info = shm_schema::Rig::new(&r.instance, &format!("list{}", std::process::id()))
            .ok()
            .and_then(|rig| rig.wait_info(std::time::Duration::from_millis(200)).ok());
        let (mode, rate) = match info {
            Some(i) if i.lockstep == 1 => ("lockstep".to_string(), format!("{} Hz", i.rate_hz)),
            Some(i) => ("realtime".to_string(), format!("{} Hz", i.rate_hz)),
            None => ("-".to_string(), "-".to_string()),
        };
        println!(
            "{:<24} {:<9} {:>9} {:>7.1}s  {}",
            r.instance,
            mode,
            rate,
            r.age_s,
            r.roles.join(", ")
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Asks the monitor of a running rig to swap its controller; exit 1 when it refuses or the
/// successor cannot start.
fn swap(instance: &str, kill: bool, to: &[String]) -> Result<ExitCode, RigError> {
    let rig = shm_schema::Rig::new(instance, &format!("swap{}", std::process::id()))?;
    let pid = rig.send_swap(kill, to)?;
    println!("monitor: swapped: the successor runs as pid {pid}");
    Ok(ExitCode::SUCCESS)
}

/// Sends one live control message; exit 1 when the plant refuses it.
/// The output names of the plant running as `instance`, as it announced them.
fn running_outputs(instance: &str) -> Result<Vec<String>, RigError> {
    let rig = shm_schema::Rig::new(instance, &format!("sig{}", std::process::id()))?;
    let signals = rig.wait_signals(std::time::Duration::from_secs(2))?;
    Ok(signals.outputs.into_iter().map(|s| s.name).collect())
}

fn control(instance: &str, m: shm_schema::RigControl) -> Result<ExitCode, RigError> {
    let rig = shm_schema::Rig::new(instance, &format!("ctl{}", std::process::id()))?;
    let r = rig.send_control(m)?;
    println!("monitor: accepted: applied from t = {} s", r.t);
    Ok(ExitCode::SUCCESS)
}

/// Two run folders' latency percentiles side by side, from their exported histograms, and
/// their overlay plot when asked for.
fn compare_latencies(a: &Path, b: &Path, plot: Option<&Path>) -> Result<(), RigError> {
    use monitor::latency::{read, side_by_side, QUANTILES};
    let (Some(ha), Some(hb)) = (read(a)?, read(b)?) else {
        return match plot {
            Some(_) => Err(RigError::usage(
                "--plot: both A and B must be run folders with latency_histograms.csv",
            )),
            None => Ok(()),
        };
    };
    println!("{:<20} {:>6} {:>12} {:>12} {:>7}", "latency (µs)", "", "A", "B", "B / A");
    for s in side_by_side(&ha, &hb) {
        for (k, (q, _)) in QUANTILES.iter().enumerate() {
            let (x, y) = (s.a[k] as f64 / 1e3, s.b[k] as f64 / 1e3);
            let name = if k == 0 { s.figure.trim_end_matches("_ns") } else { "" };
            println!("{name:<20} {q:>6} {x:>12.2} {y:>12.2} {:>7.2}", y / x);
        }
    }
    if let Some(p) = plot {
        let (na, nb) = monitor::latency::run_names(a, b);
        monitor::latency::plot(p, &ha, &hb, (&na, &nb))?;
        println!("monitor compare: latency histograms of {na} (A) and {nb} (B) in {}", p.display());
    }
    Ok(())
}

fn compare(a: &Path, b: &Path, tols: &[String], plot: Option<&Path>) -> Result<ExitCode, RigError> {
    use monitor::compare::{compare, parse_tol};
    let tols = tols.iter().map(|t| parse_tol(t)).collect::<Result<Vec<_>, _>>()?;
    let c = compare(a, b, &tols)?;
    println!(
        "monitor compare: {} common samples ({} only in {}, {} only in {})",
        c.common_samples,
        c.only_a,
        a.display(),
        c.only_b,
        b.display()
    );
    for p in &c.cut {
        println!(
            "monitor compare: {}: its last row is cut short (a killed run?): left out",
            p.display()
        );
    }
    if c.u_shifted {
        println!(
            "monitor compare: u of the run is the current applied up to t, of the CSV the command \
             issued at t: the run's u one period later is compared"
        );
    }
    println!("{:<14} {:>12} {:>10} {:>12} {:>10}", "signal", "max |a-b|", "at t (s)", "rms", "tol");
    for d in &c.diffs {
        let tol = d.tol.map_or(String::new(), |t| format!("{t:.1e}"));
        let mark = if d.pass() { "" } else { "  FAIL" };
        println!(
            "{:<14} {:>12.3e} {:>10.4} {:>12.3e} {tol:>10}{mark}",
            d.column, d.max_abs, d.at_t, d.rms
        );
    }
    compare_latencies(a, b, plot)?;
    let failed: Vec<String> = c
        .diffs
        .iter()
        .filter(|d| !d.pass())
        .map(|d| format!("{} by {:e} at t = {} s", d.column, d.max_abs, d.at_t))
        .collect();
    if failed.is_empty() {
        return Ok(ExitCode::SUCCESS);
    }
    eprintln!("monitor: error: beyond --tol: {}", failed.join("; "));
    Ok(ExitCode::from(1))
}

/// Prints each check's verdict; exit 1 when one failed.
fn report_checks(results: &[monitor::checks::CheckResult]) -> ExitCode {
    for c in results {
        let n = c.elements.map_or(String::new(), |n| format!(", {n} elements"));
        let verdict = if c.pass { "pass" } else { "FAIL" };
        println!("monitor: check {verdict}: {} (found {}{n})", c.check, c.value);
    }
    let failed = results.iter().filter(|c| !c.pass).count();
    if failed == 0 {
        ExitCode::SUCCESS
    } else {
        eprintln!("monitor: error: {failed} of {} checks failed", results.len());
        ExitCode::from(1)
    }
}
