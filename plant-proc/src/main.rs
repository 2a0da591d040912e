//! `plant-proc`: the EPS plant on the command line (params, linearize, simulate).

use clap::{Args, Parser, Subcommand};
use plant_proc::cli::{flag_error, flag_value, OsArgs, ParamArgs};
use plant_proc::discrete::stability::rk4_step_limit;
use plant_proc::discrete::{Plant, PlantConfig, DEFAULT_MAX_SUBSTEP};
use plant_proc::model::linear::rows;
use plant_proc::model::linearize;
use plant_proc::signals::{CommandInput, DisturbanceSwitch, DriverTorque};
use plant_proc::{offline, Params};

use rig_vocab::{defaults, DelayProfile, RigError};
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "plant-proc", version, about = "EPS plant model of Li, Zhao & Chen (2009)")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Print every effective parameter as JSON (name, value, unit, source).
    Params {
        #[command(flatten)]
        params: ParamArgs,
    },
    /// Print the matrices A1, A2, B1, B2, C of (14) at an operating point, as JSON.
    Linearize {
        #[command(flatten)]
        params: ParamArgs,
        /// Column speed of the operating point (rad/s); motor and rack move with it.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        omega_c: f64,
    },
    /// Simulate the plant open loop and write one CSV row per control period.
    Simulate(SimArgs),
    /// Run as the plant process of a rig (iceoryx2), real time or lockstep.
    Run(Box<RunArgs>),
}

/// The plant run, shared by `simulate` (offline) and `run` (the process).
#[derive(Args)]
struct PlantArgs {
    #[command(flatten)]
    params: ParamArgs,
    /// Driver torque: sine:AMP:FREQ | step:AMP[:T0] | chirp:AMP:F0:F1[:T_END] | csv:FILE.
    #[arg(long)]
    td: String,
    /// End the driver torque at this simulated time (s): hands off, T_d = 0 after.
    #[arg(long)]
    td_until: Option<f64>,
    /// Simulated time (s).
    #[arg(long, allow_negative_numbers = true)]
    duration: f64,
    /// Control period (s), 0.1 ms to 1 ms is the documented range.
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    dt: f64,
    /// Upper bound on the integrator sub-step (s).
    #[arg(long, default_value_t = DEFAULT_MAX_SUBSTEP, allow_negative_numbers = true)]
    substep: f64,
    /// Delay of the motor-rack coupling (the paper's placement): const:S | ramp:MAX:EPS |
    /// saw:MAX:EPS | sine:MAX:FREQ | random:MAX:EPS[:SEED] | jump:MAX:PERIOD (default const:tau).
    #[arg(long)]
    delay: Option<String>,
    /// Add white noise of std sigma_sen to the measured T_sen.
    #[arg(long)]
    noise: bool,
    /// Add the road disturbance force (std sigma_road, corner f_road) to the rack.
    #[arg(long)]
    road: bool,
    /// Seed of the noise generator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

impl PlantArgs {
    fn build(&self) -> Result<(Params, Plant, u64), RigError> {
        self.build_with_max_delay(0.0)
    }

    /// As `build`, with the delay line sized for delays up to `max_delay` (s).
    fn build_with_max_delay(&self, max_delay: f64) -> Result<(Params, Plant, u64), RigError> {
        let p = self.params.resolve()?;
        let mut driver = DriverTorque::parse(&self.td, self.duration)?;
        if let Some(t) = self.td_until {
            driver = driver.until(t)?;
        }
        let mut cfg = PlantConfig::new(&p);
        cfg.dt = self.dt;
        cfg.max_substep = self.substep;
        if let Some(d) = &self.delay {
            cfg.delay = DelayProfile::parse(d).map_err(|e| flag_error("delay", e))?;
        }
        cfg.disturbances = DisturbanceSwitch { noise: self.noise, road: self.road };
        cfg.seed = self.seed;
        cfg.max_delay = max_delay;
        let plant = Plant::new(&p, &cfg, driver)?;
        let n = offline::periods(self.duration, self.dt)?;
        Ok((p, plant, n))
    }
}

#[derive(Args)]
struct SimArgs {
    #[command(flatten)]
    plant: PlantArgs,
    /// Motor current: ZERO | a constant in A | csv:FILE (sample-and-hold).
    #[arg(long, default_value = "ZERO", allow_hyphen_values = true)]
    u: String,
    /// Output CSV file.
    #[arg(long)]
    out: PathBuf,
}

/// The plant as a rig process (docs/protocol.md).
#[derive(Args)]
struct RunArgs {
    #[command(flatten)]
    plant: PlantArgs,
    /// Rig instance name: every service lives under eps-hil/<instance>/.
    #[arg(long, env = "EPS_HIL_INSTANCE")]
    instance: String,
    /// lockstep (advance only when the answer arrives) or realtime (paced by the clock).
    #[arg(long, default_value = "realtime")]
    mode: String,
    /// Deadline sleeping in real time: nanosleep, hybrid (sleep, then spin the last 50 µs),
    /// hybrid:US (spin the last US µs) or spin (never sleep).
    #[arg(long, default_value = "hybrid")]
    timer: String,
    /// Overrun policy: skip, catchup or stop:N.
    #[arg(long, default_value = "skip")]
    overrun: String,
    /// Periods without a fresh command before the fallback engages (at least 1).
    #[arg(long, default_value_t = defaults::WATCHDOG_PERIODS, value_parser = clap::value_parser!(u64).range(1..))]
    watchdog: u64,
    /// Fallback: hold, zero or ramp:AMPS_PER_S.
    #[arg(long, default_value = defaults::FALLBACK)]
    fallback: String,
    /// Plant-side current limit (A): larger commands are clamped and counted.
    #[arg(long, default_value_t = defaults::CURRENT_LIMIT_A)]
    limit: f64,
    /// Fraction of the period to watch for the answer in real time.
    #[arg(long, default_value_t = defaults::ANSWER_WINDOW)]
    answer_window: f64,
    /// The controller's process: only its commands count (default: the first process that
    /// both subscribes to plant/sample and publishes on ctrl/command).
    #[arg(long)]
    controller_pid: Option<i32>,
    /// The monitor's process: sample 0 waits for its subscribers on plant/sample and
    /// ctrl/command, and only it may hand the loop to a successor controller.
    #[arg(long)]
    monitor_pid: Option<i32>,
    /// Seconds to wait for subscribers and, in lockstep, for each answer.
    #[arg(long, default_value_t = 10.0)]
    connect_timeout: f64,
    #[command(flatten)]
    os: OsArgs,
    /// Delay on the measurement path, plant to controller (same syntax as --delay).
    #[arg(long, default_value = "const:0")]
    delay_meas: String,
    /// Delay on the command path, controller to plant (same syntax as --delay).
    #[arg(long, default_value = "const:0")]
    delay_cmd: String,
    /// At simulated time T (s), switch the delay of PLACEMENT (plant, measurement or command;
    /// plant when omitted) to SPEC; repeatable.
    #[arg(long = "delay-event", value_name = "T=[PLACEMENT:]SPEC")]
    delay_events: Vec<String>,
    /// A scheduled fault, KIND[:CHANNEL][:VALUE]@START[+DURATION] (docs/protocol.md);
    /// repeatable.
    #[arg(long = "fault", value_name = "SPEC")]
    faults: Vec<String>,
    /// The largest delay the run may switch to (s), by event or live control.
    #[arg(long, default_value_t = defaults::MAX_DELAY_S, allow_negative_numbers = true)]
    max_delay: f64,
    /// Announce this schema version instead of the built-in one (to test peers' checks).
    #[arg(long, hide = true)]
    announce_schema: Option<u32>,
    /// Check every flag as a run would, then exit 0 without joining the rig (the monitor
    /// validates a scenario's plant_args so, before it starts anything).
    #[arg(long)]
    dry_run: bool,
    /// Serve cells back to back (a campaign worker): after the final sample, wait for the
    /// monitor's next cell (docs/protocol.md, "Cells back to back") instead of exiting.
    #[arg(long)]
    cells: bool,
    /// The controller shares this process's core (a campaign worker that pins its rig sets
    /// EPS_HIL_SHARED_CORE=1): in lockstep, yield from the first empty poll instead of spinning.
    #[arg(long, env = "EPS_HIL_SHARED_CORE", value_parser = clap::builder::BoolishValueParser::new(), default_value_t = false)]
    shared_core: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.cmd) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => e.report("plant-proc"),
    }
}

fn print_json(v: &serde_json::Value) -> Result<(), RigError> {
    let text = serde_json::to_string_pretty(v).map_err(|e| RigError::run(format!("json: {e}")))?;
    writeln!(std::io::stdout().lock(), "{text}").map_err(|e| RigError::run(format!("stdout: {e}")))
}

fn run(cmd: Cmd) -> Result<(), RigError> {
    if !matches!(cmd, Cmd::Run(_)) {
        shm_schema::os::end_quietly_on_closed_stdout();
    }
    match cmd {
        Cmd::Params { params } => {
            let p = params.resolve()?;
            print_json(&serde_json::json!({ "preset": params.preset, "params": p.table() }))
        }
        Cmd::Linearize { params, omega_c } => {
            if !omega_c.is_finite() {
                return Err(RigError::usage("--omega-c must be a finite number"));
            }
            let p = params.resolve()?;
            let l = linearize(&p, omega_c);
            print_json(&serde_json::json!({
                "preset": params.preset,
                "omega_c": omega_c,
                "state": rig_vocab::STATE_NAMES,
                "A1": rows(&l.a1),
                "A2": rows(&l.a2),
                "B1": rows(&l.b1),
                "B2": rows(&l.b2),
                "C": rows(&l.c),
                "modes_undelayed": modes(&(l.a1 + l.a2)),
                "rk4_step_limit": rk4_step_limit(&p),
            }))
        }
        Cmd::Simulate(a) => simulate(a),
        Cmd::Run(a) => run_process(*a),
    }
}

/// Eigenvalues of A as (re, im, frequency in Hz, damping ratio), slowest decay first.
fn modes(a: &plant_proc::model::linear::Mat8) -> Vec<serde_json::Value> {
    let mut ev: Vec<_> = a.complex_eigenvalues().iter().copied().filter(|l| l.im >= 0.0).collect();
    ev.sort_by(|x, y| y.re.total_cmp(&x.re));
    ev.iter()
        .map(|l| {
            let n = l.norm();
            serde_json::json!({
                "re": l.re,
                "im": l.im,
                "freq_hz": l.im / (2.0 * std::f64::consts::PI),
                "damping": if n > 0.0 { -l.re / n } else { 0.0 },
            })
        })
        .collect()
}

fn simulate(a: SimArgs) -> Result<(), RigError> {
    let u = CommandInput::parse(&a.u)?;
    let (_, mut plant, n) = a.plant.build()?;
    let file = std::fs::File::create(&a.out)
        .map_err(|e| RigError::usage(format!("--out {}: {e}", a.out.display())))?;
    let mut w = BufWriter::new(file);
    let io_err = |e: std::io::Error| RigError::run(format!("{}: {e}", a.out.display()));
    writeln!(w, "{}", offline::csv_header()).map_err(io_err)?;
    let mut res = Ok(());
    let mut diverged = None;
    offline::run(&mut plant, &u, n, |s, u| {
        if res.is_ok() {
            res = offline::write_row(&mut w, s, u);
        }
        if diverged.is_none() && s.x.iter().any(|v| !v.is_finite()) {
            diverged = Some(s.t);
        }
    });
    res.map_err(io_err)?;
    w.flush().map_err(io_err)?;
    if let Some(t) = diverged {
        return Err(RigError::run(format!(
            "the state became non-finite at t = {t} s (unstable configuration); rows written to {}",
            a.out.display()
        )));
    }
    Ok(())
}

/// The delay schedule (plant, measurement, command) and the faults a run declares, every
/// delay within the delay lines' reach.
fn injections(
    a: &RunArgs,
    p: &Params,
    max_delay: f64,
) -> Result<(plant_proc::inject::DelaySchedule, Vec<rig_vocab::Fault>), RigError> {
    use plant_proc::inject::DelaySchedule;
    use rig_vocab::{DelayEvent, Fault, Placement};
    let meas = DelayProfile::parse(&a.delay_meas).map_err(|e| flag_error("delay-meas", e))?;
    let cmd = DelayProfile::parse(&a.delay_cmd).map_err(|e| flag_error("delay-cmd", e))?;
    let events = a
        .delay_events
        .iter()
        .map(|e| DelayEvent::parse(e).map_err(|x| flag_error("delay-event", x)))
        .collect::<Result<Vec<_>, _>>()?;
    let faults = a
        .faults
        .iter()
        .map(|f| Fault::parse(f).map_err(|x| flag_error("fault", x)))
        .collect::<Result<Vec<_>, _>>()?;
    let plant_delay = match &a.plant.delay {
        Some(d) => DelayProfile::parse(d).map_err(|e| flag_error("delay", e))?,
        None => DelayProfile::Constant(p.tau),
    };
    let schedule = DelaySchedule::new([plant_delay, meas, cmd], events);
    for pl in Placement::ALL {
        if schedule.max(pl) > max_delay.max(plant_delay.max()) + 1e-12 {
            return Err(RigError::usage(format!(
                "the {} delay reaches {} s, beyond --max-delay {max_delay}",
                pl.name(),
                schedule.max(pl)
            )));
        }
    }
    Ok((schedule, faults))
}

/// One run of the plant process, built from its flags: the model, the injector between it
/// and the controller, and the process's configuration.
struct Configured {
    plant: Plant,
    inj: plant_proc::inject::Injector,
    v: f64,
    cfg: plant_proc::process::ProcessConfig,
}

/// Every flag of a run checked and built into one, exactly as at start for a reset's cell.
fn configure(a: &RunArgs) -> Result<Configured, RigError> {
    use plant_proc::inject::Injector;
    use plant_proc::process::ProcessConfig;
    if !(a.max_delay.is_finite() && (0.0..=defaults::MAX_DELAY_LIMIT_S).contains(&a.max_delay)) {
        return Err(RigError::usage(format!(
            "--max-delay {}: must lie in [0, {}] s (the delay lines are allocated for it)",
            a.max_delay,
            defaults::MAX_DELAY_LIMIT_S
        )));
    }
    let max_delay = a.max_delay;
    let (p, plant, periods) = a.plant.build_with_max_delay(max_delay)?;
    let (schedule, faults) = injections(a, &p, max_delay)?;
    let [_, meas, cmd] = schedule.initial;
    let inj = Injector::new(a.plant.dt, max_delay, meas, cmd, &faults, a.plant.seed)?;
    let mode = flag_value("mode", &a.mode)?;
    let timer = flag_value("timer", &a.timer)?;
    let overrun = flag_value("overrun", &a.overrun)?;
    let fallback = flag_value("fallback", &a.fallback)?;
    if !(a.limit.is_finite() && a.limit > 0.0) {
        return Err(RigError::usage(format!("--limit must be positive, got {}", a.limit)));
    }
    if !(a.answer_window > 0.0 && a.answer_window < 1.0) {
        return Err(RigError::usage(format!(
            "--answer-window must lie in (0, 1), got {}",
            a.answer_window
        )));
    }
    if !(a.connect_timeout.is_finite() && a.connect_timeout > 0.0) {
        return Err(RigError::usage("--connect-timeout must be positive"));
    }
    shm_schema::services::check_instance(&a.instance)?;
    let cfg = ProcessConfig {
        instance: a.instance.clone(),
        mode,
        periods,
        timer,
        overrun,
        watchdog_periods: a.watchdog.max(1),
        fallback,
        limit: a.limit,
        answer_window: a.answer_window,
        controller_pid: a.controller_pid,
        monitor_pid: a.monitor_pid,
        connect_timeout: std::time::Duration::from_secs_f64(a.connect_timeout),
        schema_version: a.announce_schema.unwrap_or(shm_schema::SCHEMA_VERSION),
        schedule,
        shared_core: a.shared_core,
    };
    Ok(Configured { plant, inj, v: p.V, cfg })
}

/// A reset's flags as the run flags of the next cell (they parse as `plant-proc run` does).
fn cell_args(flags: Vec<String>) -> Result<RunArgs, RigError> {
    let argv = ["plant-proc".to_string(), "run".into()].into_iter().chain(flags);
    match Cli::try_parse_from(argv) {
        Ok(Cli { cmd: Cmd::Run(a) }) => Ok(*a),
        Ok(_) => Err(RigError::usage("reset: not the flags of a run")),
        Err(e) => {
            let text = e.to_string();
            let why = text.lines().next().unwrap_or("malformed").trim_start_matches("error: ");
            Err(RigError::usage(format!("reset: {why}")))
        }
    }
}

fn run_process(a: RunArgs) -> Result<(), RigError> {
    let mut run = configure(&a)?;
    if a.dry_run {
        return Ok(());
    }
    a.os.apply("plant-proc");
    let mut session = plant_proc::process::Session::open(&run.cfg, run.plant.dt())?;
    for cell in 1.. {
        let st = session.run(&mut run.plant, &mut run.inj, run.v, &run.cfg)?;
        report(&st, a.cells.then_some(cell));
        if !a.cells {
            return Ok(());
        }
        let Some(next) = session.next_cell(&run.cfg)? else {
            return Ok(());
        };
        run = configure(&cell_args(next)?)?;
    }
    Ok(())
}

/// The run's counts, on stderr (the run's plant.log in a campaign), numbered when the
/// process serves cells.
fn report(st: &plant_proc::process::RunStats, cell: Option<u64>) {
    let cell = cell.map_or_else(String::new, |c| format!("cell {c}: "));
    eprintln!(
        "plant-proc: {cell}{} periods, {} overruns, {} watchdog events, {} rejected, {} late and {} \
         lost commands, {} commands refused from other processes, {} live controls, {} rejected \
         controls",
        st.periods,
        st.overruns,
        st.watchdog_events,
        st.rejected,
        st.late,
        st.lost,
        st.foreign,
        st.live_controls,
        st.rejected_controls
    );
}
