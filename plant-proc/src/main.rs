//! `plant-proc`: the EPS plant on the command line (params, linearize, simulate).

use clap::{Args, Parser, Subcommand};
use plant_proc::cli::ParamArgs;
use plant_proc::config::{ModelConfig, RunConfig};
use plant_proc::discrete::stability::rk4_step_limit;
use plant_proc::model::linear::rows;
use plant_proc::model::linearize;
use plant_proc::offline;
use plant_proc::signals::CommandInput;

use rig_vocab::RigError;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};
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
    /// Print an FMU's real inputs, outputs and parameters (start values) as JSON
    /// (docs/plants.md).
    FmuInfo {
        /// The FMU file (FMI 2.0 or 3.0 Co-Simulation).
        fmu: PathBuf,
    },
    /// Simulate an FMU through the plant interface, offline: one CSV row per period, `t`, the
    /// outputs at t, the inputs applied from t (docs/plants.md).
    FmuSimulate(FmuArgs),
    /// Write the native EPS plant as an FMU (FMI 3.0 Co-Simulation) that any FMI master runs
    /// as the rig does (docs/plants.md).
    ExportFmu {
        /// The FMU file to write.
        #[arg(long)]
        out: PathBuf,
        /// Replace `--out` if it exists.
        #[arg(long)]
        force: bool,
    },
    /// Run as the plant process of a rig (iceoryx2), real time or lockstep.
    Run(Box<RunArgs>),
    /// Run as the plant process of a rig from a run configuration (JSON: what `run
    /// --dry-run` prints and the monitor hands its plant; `-` reads standard input).
    RunConfig {
        /// The configuration file, or `-`.
        file: PathBuf,
    },
    #[command(flatten)]
    Doc(rig_cli::DocCmd),
}

#[derive(Args)]
struct SimArgs {
    #[command(flatten)]
    model: ModelConfig,
    /// Motor current: ZERO | a constant in A | csv:FILE (sample-and-hold).
    #[arg(long, default_value = "ZERO", allow_hyphen_values = true)]
    u: String,
    /// Output CSV file.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
struct FmuArgs {
    /// The FMU file (FMI 2.0 or 3.0 Co-Simulation).
    fmu: PathBuf,
    /// An input and what drives it, NAME=SPEC: ZERO, a constant, or csv:FILE (t, value;
    /// sample-and-hold); repeatable. Only the inputs named here are set.
    #[arg(long = "u", value_name = "NAME=SPEC", allow_hyphen_values = true)]
    u: Vec<String>,
    /// An output to record (default: every real output, in the FMU's order); repeatable.
    #[arg(long = "output", value_name = "NAME")]
    outputs: Vec<String>,
    /// Start value of a parameter (or input) by name, NAME=VALUE; repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// Simulated time (s).
    #[arg(long, allow_negative_numbers = true)]
    duration: f64,
    /// Communication step, one per control period (s).
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    dt: f64,
    /// Upper bound on the rig's RK4 sub-step for a Model Exchange FMU (s).
    #[arg(long, default_value_t = plant_proc::discrete::DEFAULT_MAX_SUBSTEP, allow_negative_numbers = true)]
    substep: f64,
    /// Output CSV file.
    #[arg(long)]
    out: PathBuf,
}

/// The plant as a rig process (docs/protocol.md), from flags.
#[derive(Args)]
struct RunArgs {
    #[command(flatten)]
    cfg: RunConfig,
    /// Check every flag as a run would, print the run configuration they make (JSON, what
    /// `run-config` reads), and exit 0 without joining the rig.
    #[arg(long)]
    dry_run: bool,
}

fn main() -> ExitCode {
    let cli: Cli = rig_cli::parse_flags("plant-proc");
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
    if !matches!(cmd, Cmd::Run(_) | Cmd::RunConfig { .. }) {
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
        Cmd::FmuInfo { fmu } => fmu_info(&fmu),
        Cmd::FmuSimulate(a) => fmu_simulate(a),
        Cmd::ExportFmu { out, force } => {
            let exe = std::env::current_exe()
                .map_err(|e| RigError::run(format!("export-fmu: where am I: {e}")))?;
            let lib = plant_proc::export::library_beside(&exe)?;
            plant_proc::export::write_eps_fmu(&out, &lib, force)
        }
        Cmd::Run(a) if a.dry_run => {
            a.cfg.build()?;
            writeln!(std::io::stdout().lock(), "{}", a.cfg.to_json())
                .map_err(|e| RigError::run(format!("stdout: {e}")))
        }
        Cmd::Run(a) => run_process(a.cfg),
        Cmd::RunConfig { file } => run_process(read_config(&file)?),
        Cmd::Doc(d) => d.print::<Cli>(),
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
    let (_, mut plant, n) = a.model.build(0.0)?;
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

fn fmu_info(file: &Path) -> Result<(), RigError> {
    let d = plant_fmu::describe(file).map_err(|e| RigError::usage(e.to_string()))?;
    let signals = |s: &[plant_model::system::Signal]| {
        s.iter()
            .map(|s| serde_json::json!({"name": s.name, "unit": s.unit, "doc": s.doc}))
            .collect::<Vec<_>>()
    };
    let params: Vec<_> = d
        .parameters
        .iter()
        .map(|(s, v)| serde_json::json!({"name": s.name, "unit": s.unit, "doc": s.doc, "start": v}))
        .collect();
    let interface = match d.interface {
        plant_fmu::Interface::CoSimulation => "co-simulation",
        plant_fmu::Interface::ModelExchange => "model-exchange",
    };
    print_json(&serde_json::json!({
        "fmu": file.display().to_string(),
        "fmi_version": d.fmi_version,
        "interface": interface,
        "inputs": signals(&d.inputs),
        "outputs": signals(&d.outputs),
        "parameters": params,
    }))
}

/// `NAME=VALUE` of `--flag`, VALUE as `parse` reads it.
fn named<T>(
    flag: &str,
    text: &str,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Result<(String, T), RigError> {
    let (name, value) = text
        .split_once('=')
        .filter(|(n, _)| !n.is_empty())
        .ok_or_else(|| RigError::usage(format!("--{flag} '{text}': expected NAME=VALUE")))?;
    let v = parse(value).map_err(|why| RigError::usage(format!("--{flag} '{text}': {why}")))?;
    Ok((name.to_string(), v))
}

fn fmu_simulate(a: FmuArgs) -> Result<(), RigError> {
    for (flag, v) in [("--dt", a.dt), ("--substep", a.substep)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(RigError::usage(format!(
                "{flag} must be a positive number of seconds, got {v}"
            )));
        }
    }
    let n = offline::periods(a.duration, a.dt)?;
    let drive: Vec<(String, CommandInput)> =
        a.u.iter()
            .map(|u| named("u", u, |v| CommandInput::parse(v).map_err(|e| e.msg)))
            .collect::<Result<_, _>>()?;
    let set: Vec<(String, f64)> = a
        .set
        .iter()
        .map(|s| {
            named("set", s, |v| {
                v.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or("not a finite number".into())
            })
        })
        .collect::<Result<_, _>>()?;
    let outputs = if a.outputs.is_empty() {
        let d = plant_fmu::describe(&a.fmu).map_err(|e| RigError::usage(e.to_string()))?;
        d.outputs.into_iter().map(|s| s.name).collect()
    } else {
        a.outputs.clone()
    };
    let mapping = plant_fmu::FmuMapping {
        inputs: drive.iter().map(|(n, _)| n.clone()).collect(),
        outputs,
        set,
    };
    let mut plant = plant_fmu::FmuPlant::load(&a.fmu, &mapping, a.dt)
        .map_err(|e| RigError::usage(e.to_string()))?
        .with_max_substep(a.substep);
    let file = std::fs::File::create(&a.out)
        .map_err(|e| RigError::usage(format!("--out {}: {e}", a.out.display())))?;
    let mut w = BufWriter::new(file);
    let io_err = |e: std::io::Error| RigError::run(format!("{}: {e}", a.out.display()));
    let head: Vec<&str> = std::iter::once("t")
        .chain(mapping.outputs.iter().map(String::as_str))
        .chain(mapping.inputs.iter().map(String::as_str))
        .collect();
    writeln!(w, "{}", head.join(",")).map_err(io_err)?;
    let mut res = Ok(());
    let stepped = plant_model::system::run(
        &mut plant,
        n,
        |t, _, u| {
            for (ui, (_, spec)) in u.iter_mut().zip(&drive) {
                *ui = spec.at(t);
            }
        },
        |t, y, u| {
            if res.is_ok() {
                let row: Vec<String> = std::iter::once(t)
                    .chain(y.iter().copied())
                    .chain(u.iter().copied())
                    .map(|v| v.to_string())
                    .collect();
                res = writeln!(w, "{}", row.join(","));
            }
        },
    );
    res.map_err(io_err)?;
    w.flush().map_err(io_err)?;
    stepped.map_err(|e| {
        RigError::run(format!("{}: {e}; rows written to {}", a.fmu.display(), a.out.display()))
    })
}

/// A run configuration from `file` (`-`: standard input).
fn read_config(file: &Path) -> Result<RunConfig, RigError> {
    let text = if file == Path::new("-") {
        let mut t = String::new();
        std::io::stdin()
            .read_to_string(&mut t)
            .map_err(|e| RigError::usage(format!("standard input: {e}")))?;
        t
    } else {
        std::fs::read_to_string(file)
            .map_err(|e| RigError::usage(format!("{}: {e}", file.display())))?
    };
    let origin =
        if file == Path::new("-") { "standard input".into() } else { file.display().to_string() };
    RunConfig::from_json(&text, &origin)
}

fn run_process(cfg: RunConfig) -> Result<(), RigError> {
    if cfg.fmu.file.is_some() {
        plant_fmu::forward_log("plant-proc");
    }
    let mut run = cfg.build()?;
    cfg.policy.os().apply("plant-proc");
    let mut session = plant_proc::process::Session::open(&run.process, run.plant.as_ref())?;
    for cell in 1.. {
        let st = session.run(run.plant.as_mut(), &mut run.inj, &run.process)?;
        report(&st, cfg.cells.then_some(cell));
        if !cfg.cells {
            return Ok(());
        }
        let Some(next) = session.next_cell(&run.process)? else {
            return Ok(());
        };
        run = RunConfig::from_json(&next, "reset")?.build()?;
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
