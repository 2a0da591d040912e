//! `ctrl-proc`: controller design (synth, check), offline closed-loop runs (simulate,
//! paper-sim).

use clap::{Args, Parser, Subcommand};
use ctrl_proc::law::load::load_law;
use ctrl_proc::law::ControlLaw;
use ctrl_proc::lmi::analysis::analyze;
use ctrl_proc::lmi::synth::{
    synthesize, synthesize_corners_search, synthesize_dd_search, synthesize_output_feedback,
    synthesize_static_boost, LAMBDAS,
};
use ctrl_proc::sim::metrics::metrics;
use ctrl_proc::sim::paper::{run_all, PaperSim};
use ctrl_proc::sim::{run, LoopConfig};
use eps_design::cert::Certificate;
use eps_design::fuzzy::Friction;
use eps_design::lmi::corners::Corners;
use eps_design::lmi::delay_dependent::{DelayDependent, Disturbance, Rcc, Saturation};
use eps_design::lmi::design::{Design, DesignPlacement};
use eps_design::lmi::output::{OutputFeedback, MEASURED};
use eps_design::lmi::robust::{ParamBox, Robust, VertexReport};
use eps_design::lmi::statics::StaticBoost;
use nalgebra::DMatrix;
use plant_proc::cli::{flag_error, flag_value, OsArgs, ParamArgs};
use plant_proc::signals::{DisturbanceSwitch, DriverTorque};
use plant_proc::Params;
use rig_vocab::DelayProfile;
use rig_vocab::RigError;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "ctrl-proc",
    version,
    about = "EPS controllers: T-S fuzzy PDC from LMIs, and a PID baseline"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Solve the design LMIs with clarabel and write a certificate (exit 3 if infeasible):
    /// Theorem 2 (delay-independent), or the delay-dependent route for delays up to --h.
    Synth(SynthArgs),
    /// Re-check a certificate and run Theorem 1's analysis test on its gains.
    Check(CheckArgs),
    /// Run one closed-loop simulation and write a CSV (t,T_sen,T_d,I_m and the states).
    Simulate(SimulateArgs),
    /// Run as the controller process of a rig (iceoryx2): serve samples until the final one.
    Run(RunArgs),
    /// Section 4 of the paper: all runs, plots, CSVs and a results table into DIR.
    PaperSim(PaperSimArgs),
    /// The delay-dependent route's frontier: largest certified h per placement, rate bound
    /// and boost, the assist obtained and the delay the loop really tolerates.
    Frontier(FrontierArgs),
    #[command(flatten)]
    Doc(rig_cli::DocCmd),
}

#[derive(Args)]
struct FrontierArgs {
    /// Folder for frontier.md and frontier.json.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value = "realistic")]
    preset: String,
    /// Only the rows matching PLACEMENT:RATE:BOOST (RATE a number or fast), e.g. io:fast:2.5.
    #[arg(long)]
    only: Option<String>,
    /// How the current limit enters the certificates, as synth's --saturation: excluded or
    /// sector (a table of its own on the page).
    #[arg(long, default_value = "excluded")]
    saturation: String,
    /// Rewrite the page's frontier section (docs/results.md) and its figure from the run.
    #[arg(long)]
    doc: Option<PathBuf>,
    /// Compute nothing: assemble the rows of earlier runs' folders (each with a
    /// frontier.json, e.g. one --only row per batch job) in the grid's order.
    #[arg(long, num_args = 1.., conflicts_with = "only")]
    merge: Vec<PathBuf>,
}

#[derive(Args)]
struct SynthArgs {
    #[command(flatten)]
    params: ParamArgs,
    /// Where the delay acts: paper (motor-rack coupling) or io (measurement and command).
    #[arg(long, default_value = "io")]
    placement: String,
    /// delay-independent (Theorem 2) or delay-dependent (every delay in [0, --h]).
    #[arg(long, default_value = "delay-independent")]
    method: String,
    /// The plant certified: chain (section 3.1: column, motor and rack tied to omega_c, two
    /// rules) or polytope (each Coulomb friction over its own speed, as plant-proc
    /// integrates it: 8 vertices, every one with each gain rule; io placement only).
    #[arg(long, default_value = "chain")]
    friction: String,
    /// Delay-rate bound epsilon, 0 <= eps < 1 (overrides the parameter).
    #[arg(long, conflicts_with = "fast")]
    eps: Option<f64>,
    /// Delay-dependent: the delay bound h (s); sampling period plus loop delay for a digital
    /// controller.
    #[arg(long)]
    h: Option<f64>,
    /// Delay-dependent: no bound on the delay's rate (fast-varying delays, sampled data).
    #[arg(long)]
    fast: bool,
    /// Delay-dependent: the law's boost ratio, assist torque at the pinion per N·m of T_sen
    /// (k_b = B / (G_g K_a)); the certificate covers the loop with the boost in it.
    #[arg(long)]
    boost: Option<f64>,
    /// Delay-dependent: the descriptor scalar lambda (time unit h); default: the best of
    /// 0.03, 0.06, 0.1, 0.2.
    #[arg(long)]
    lambda: Option<f64>,
    /// Delay-dependent: how the current limit enters: excluded (never reached over the
    /// certified region, the loop there linear) or sector (the law may saturate; the dead
    /// zone's sector condition is part of the certificate). Default: excluded.
    #[arg(long)]
    saturation: Option<String>,
    /// Delay-dependent: the reciprocally convex combination's slack S_12: zero (each piece of
    /// the integral bounded apart; five times faster, and on this plant the larger certified
    /// h) or full (Park's free slack). Default: zero.
    #[arg(long)]
    rcc: Option<String>,
    /// Delay-dependent: certify the loop under a driver's torque |T_d(t)| <= TD_MAX (N·m):
    /// the certified region is then invariant under any such torque (default: the hands-off
    /// loop, T_d = 0).
    #[arg(long, value_name = "N·m")]
    td_max: Option<f64>,
    /// Delay-dependent with --td-max: the functional's decay rate alpha (1/s) in
    /// V' + alpha V - mu (T_d / TD_MAX)² < 0 (the default gave the most assist of the rates
    /// tried: docs/controller.md, "Under the driver's torque").
    #[arg(long, default_value_t = 1.0, value_name = "1/s")]
    alpha: f64,
    /// Delay-dependent, polytope, io: certify every plant whose inertias, stiffnesses and
    /// dampings (J_c J_m M_r M I_z K_c K_m K_t C_f C_r B_c B_m B_r) are each anywhere within
    /// ±REL of their values (0.05: ±5 %), checked at every vertex of that box.
    #[arg(long, value_name = "REL")]
    param_box: Option<f64>,
    /// Delay-dependent with --param-box: another half-width for some of the box's
    /// parameters, NAME=REL (repeatable; REL 0 leaves NAME as stated).
    #[arg(long, value_name = "NAME=REL", requires = "param_box")]
    param_box_set: Vec<String>,
    /// Delay-dependent with --param-box: the box's parameters that get a functional at each
    /// of their corners, comma-separated, of K_m, M_r and J_m (`none`: one functional for the
    /// whole box). Default: those of the three the box moves when it moves K_m or M_r.
    #[arg(long, value_name = "NAMES", requires = "param_box")]
    param_box_corners: Option<String>,
    /// Delay-dependent with --param-box: pose the LMIs at H_MARGIN times --h, so that the
    /// certificate for [0, h] also holds at H_MARGIN h.
    #[arg(long, default_value_t = 1.1, value_name = "FACTOR")]
    h_margin: f64,
    /// Delay-dependent, io: a law a production EPS can run, u = k_b T_sen - K y on the
    /// measured theta_c, T_sen, theta_m and omega_m, certified by the route's analysis: K = 0
    /// (the bare boost), else the full-state design of the same flags projected.
    #[arg(long, conflicts_with = "param_box")]
    output_feedback: bool,
    /// Delay-dependent, io, with --output-feedback: certify this correction K on the
    /// measured theta_c, T_sen, theta_m, omega_m (A/rad, A/(N·m), A/rad, A·s/rad; four
    /// comma-separated numbers) instead of choosing one; 0,0,0,KW is a motor-speed damping.
    #[arg(long, value_name = "K1,K2,K3,K4", requires = "output_feedback")]
    measured_gain: Option<String>,
    /// Delay-dependent, full state: a correction that vanishes where the bare boost holds the
    /// plant under a steady driver's torque, so that a slow steer gets the boost's whole
    /// assist (the route's design, then re-solved around it; docs/controller.md, "Keeping the
    /// static boost").
    #[arg(long, conflicts_with_all = ["output_feedback", "param_box"])]
    keep_static_boost: bool,
    /// Motor-current limit over the operating envelope (A).
    #[arg(long, default_value_t = rig_vocab::defaults::CURRENT_LIMIT_A)]
    imax: f64,
    /// Drop the current limit (the gains are then unbounded).
    #[arg(long)]
    no_current_limit: bool,
    /// Reference assist gain k_b (A per N·m of T_sen) that the objective stays close to.
    #[arg(long, default_value_t = 3.0)]
    kb: f64,
    /// Certificate file to write.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
struct CheckArgs {
    #[arg(long)]
    cert: PathBuf,
    /// A delay-dependent certificate: also scan its law's simulated loop for the delays at
    /// which it stops being calm (docs/results.md, "Delay-dependent frontier"; about 20 s).
    #[arg(long)]
    losses: bool,
    /// Also re-check the recorded matrices for another model of the frictions: chain
    /// (section 3.1's, two rules on omega_c) or polytope (each friction over its own speed,
    /// the plant as integrated); lists the inequalities that fail there (exit 3 if any).
    #[arg(long)]
    friction: Option<String>,
}

/// The law under test: a certificate of a PDC design, or a gains file.
#[derive(Args)]
struct LawArgs {
    #[command(flatten)]
    params: ParamArgs,
    /// Certificate of a PDC design.
    #[arg(long)]
    cert: Option<PathBuf>,
    /// Gains file (TOML, law = "pid" or "pdc").
    #[arg(long)]
    gains: Option<PathBuf>,
}

impl LawArgs {
    fn load(&self) -> Result<(Params, Box<dyn ControlLaw>), RigError> {
        let p = self.params.resolve()?;
        let law = load_law(self.cert.as_deref(), self.gains.as_deref(), &p)?;
        Ok((p, law))
    }
}

#[derive(Args)]
struct SimulateArgs {
    #[command(flatten)]
    law: LawArgs,
    /// Driver torque: sine:AMP:FREQ | step:AMP[:T0] | chirp:AMP:F0:F1[:T_END] | csv:FILE.
    #[arg(long)]
    td: String,
    #[arg(long, allow_negative_numbers = true)]
    duration: f64,
    /// Control rate (Hz).
    #[arg(long, default_value_t = 1000.0, allow_negative_numbers = true)]
    rate: f64,
    /// Measurement-path delay in whole control periods (a shorthand of --delay-meas).
    #[arg(long, default_value_t = 0)]
    io_delay: usize,
    /// Measurement-path delay profile, as plant-proc run --delay-meas.
    #[arg(long)]
    delay_meas: Option<String>,
    /// Command-path delay profile, as plant-proc run --delay-cmd.
    #[arg(long)]
    delay_cmd: Option<String>,
    /// A sensor fault, as plant-proc run --fault (repeatable; command faults need the rig).
    #[arg(long = "fault")]
    faults: Vec<String>,
    /// Sensor noise and road disturbance on.
    #[arg(long)]
    disturbances: bool,
    #[arg(long)]
    out: PathBuf,
}

/// A controller given as an FMU instead of a law of ctrl-proc's (docs/plants.md, "An FMU as a
/// controller").
#[derive(Args)]
struct FmuCtrlArgs {
    /// Run this FMU (FMI 2.0 or 3.0 Co-Simulation) as the controller: each sample sets its
    /// inputs, steps it one period, and its outputs are the command.
    #[arg(id = "fmu_file", long = "fmu", value_name = "FILE", conflicts_with_all = ["cert", "gains"])]
    file: Option<PathBuf>,
    /// An FMU input and the plant output it reads, VAR=SIGNAL (repeatable).
    #[arg(id = "fmu_inputs", long = "fmu-input", value_name = "VAR=SIGNAL", requires = "fmu_file")]
    inputs: Vec<String>,
    /// An FMU output and the plant input it drives, VAR=INPUT (repeatable).
    #[arg(
        id = "fmu_outputs",
        long = "fmu-output",
        value_name = "VAR=INPUT",
        requires = "fmu_file"
    )]
    outputs: Vec<String>,
    /// A start value of an FMU parameter, NAME=VALUE (repeatable).
    #[arg(id = "fmu_set", long = "fmu-set", value_name = "NAME=VALUE", requires = "fmu_file")]
    set: Vec<String>,
}

impl FmuCtrlArgs {
    /// The binding, each pair split once; None without --fmu.
    fn binding(&self) -> Result<Option<ctrl_proc::process::FmuBinding>, RigError> {
        let Some(file) = &self.file else { return Ok(None) };
        let pair = |flag: &str, s: &String| {
            s.split_once('=')
                .map(|(a, b)| (a.trim().to_string(), b.trim().to_string()))
                .filter(|(a, b)| !a.is_empty() && !b.is_empty())
                .ok_or_else(|| RigError::usage(format!("--{flag} '{s}': expected NAME=NAME")))
        };
        let pairs = |flag: &str, v: &[String]| {
            v.iter().map(|s| pair(flag, s)).collect::<Result<Vec<_>, _>>()
        };
        let set = self
            .set
            .iter()
            .map(|s| {
                let (n, v) = pair("fmu-set", s)?;
                let v = v.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                    RigError::usage(format!("--fmu-set '{s}': VALUE must be a finite number"))
                })?;
                Ok((n, v))
            })
            .collect::<Result<Vec<_>, RigError>>()?;
        let b = ctrl_proc::process::FmuBinding {
            file: file.clone(),
            inputs: pairs("fmu-input", &self.inputs)?,
            outputs: pairs("fmu-output", &self.outputs)?,
            set,
        };
        if b.outputs.is_empty() {
            return Err(RigError::usage("--fmu needs at least one --fmu-output VAR=INPUT"));
        }
        Ok(Some(b))
    }
}

#[derive(Args)]
struct RunArgs {
    #[command(flatten)]
    law: LawArgs,
    #[command(flatten)]
    fmu: FmuCtrlArgs,
    /// Rig instance name (or the EPS_HIL_INSTANCE environment variable).
    #[arg(long, env = "EPS_HIL_INSTANCE")]
    instance: String,
    /// auto (busy in real time, yield in lockstep), busy (spin on the subscriber), yield
    /// (poll, yielding the CPU) or event (sleep in an iceoryx2 WaitSet until the plant's
    /// sample-ready event).
    #[arg(long, default_value = "auto")]
    wait: String,
    /// Seconds of silence after which the plant is taken as gone.
    #[arg(long, default_value_t = 10.0)]
    idle_timeout: f64,
    /// Name reported in every command (16 bytes).
    #[arg(long, default_value = "ctrl-proc")]
    name: String,
    #[command(flatten)]
    os: OsArgs,
    /// Corrupt commands on purpose (tests of the plant's validation).
    #[arg(long, hide = true)]
    rogue: bool,
    /// Spin this many microseconds per command (tests of a controller too slow for the rate).
    #[arg(long, hide = true, default_value_t = 0)]
    slow_us: u64,
    /// Serve cells back to back (a campaign worker sets EPS_HIL_CELLS=1): stay after the
    /// final sample, and begin anew, the law reset, at the next cell's sample 0
    /// (docs/protocol.md, "Cells back to back"); SIGTERM ends the process.
    #[arg(long, env = "EPS_HIL_CELLS", value_parser = clap::builder::BoolishValueParser::new(), default_value_t = false)]
    cells: bool,
    /// The plant shares this process's core (a campaign worker that pins its rig sets
    /// EPS_HIL_SHARED_CORE=1): in lockstep, `--wait auto` yields from the first empty poll.
    #[arg(long, env = "EPS_HIL_SHARED_CORE", value_parser = clap::builder::BoolishValueParser::new(), default_value_t = false)]
    shared_core: bool,
}

#[derive(Args)]
struct PaperSimArgs {
    #[arg(long)]
    out: PathBuf,
    /// Rewrite the generated tables of this page (docs/results.md) from the run, and put the
    /// figures in figures/ beside it.
    #[arg(long)]
    doc: Option<PathBuf>,
    /// Override a parameter of both presets, NAME=VALUE (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
}

fn main() -> ExitCode {
    match dispatch(rig_cli::parse_flags::<Cli>("ctrl-proc").cmd) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => e.report("ctrl-proc"),
    }
}

fn write_json(path: &PathBuf, v: &impl serde::Serialize) -> Result<(), RigError> {
    let text = serde_json::to_string_pretty(v).map_err(|e| RigError::run(format!("json: {e}")))?;
    std::fs::write(path, text)
        .map_err(|e| RigError::usage(format!("--out {}: {e}", path.display())))
}

fn dispatch(cmd: Cmd) -> Result<(), RigError> {
    if !matches!(cmd, Cmd::Run(_)) {
        shm_schema::os::end_quietly_on_closed_stdout();
    }
    match cmd {
        Cmd::Doc(d) => d.print::<Cli>(),
        Cmd::Synth(a) => synth(a),
        Cmd::Check(a) => check(a),
        Cmd::Simulate(a) => simulate(a),
        Cmd::Run(a) => serve(a),
        Cmd::PaperSim(a) => paper_sim(a),
        Cmd::Frontier(a) => frontier(a),
    }
}

fn synth(a: SynthArgs) -> Result<(), RigError> {
    let mut p = a.params.resolve()?;
    if let Some(e) = a.eps {
        p.set("eps", e, "--eps")?;
        p.validate().map_err(|e| RigError::usage(format!("--eps: {}", e.msg)))?;
    }
    if !(a.imax.is_finite() && a.imax > 0.0) {
        return Err(RigError::usage(format!("--imax must be a positive number, got {}", a.imax)));
    }
    if !a.kb.is_finite() {
        return Err(RigError::usage("--kb must be a finite number"));
    }
    let placement: DesignPlacement = flag_value("placement", &a.placement)?;
    let friction: Friction = flag_value("friction", &a.friction)?;
    if friction == Friction::Polytope && placement != DesignPlacement::Io {
        return Err(RigError::usage("--friction polytope needs --placement io"));
    }
    let imax = (!a.no_current_limit).then_some(a.imax);
    let cert = match a.method.as_str() {
        "delay-independent" => {
            if a.h.is_some()
                || a.fast
                || a.boost.is_some()
                || a.lambda.is_some()
                || a.saturation.is_some()
                || a.rcc.is_some()
                || a.param_box.is_some()
            {
                return Err(RigError::usage(
                    "--h, --fast, --boost, --lambda, --saturation, --rcc and --param-box need --method delay-dependent",
                ));
            }
            let design = Design::with_friction(&p, placement, imax, a.kb, friction);
            synthesize(&design).certificate(&a.params.preset, &p, &design)
        }
        "delay-dependent" => synth_delay_dependent(&a, &p, placement, imax, friction)?,
        m => {
            return Err(RigError::usage(format!(
                "--method: expected delay-independent or delay-dependent, got '{m}'"
            )))
        }
    };
    eprintln!(
        "ctrl-proc: clarabel: {} after {} iterations in {:.3} s",
        solver_status_words(&cert.solver.status),
        cert.solver.iterations,
        cert.solver.solve_time_s
    );
    if !cert.success {
        let why = cert
            .lmis
            .iter()
            .find(|l| !l.satisfied)
            .map(|l| {
                format!("; '{}' fails (eigenvalues {:.3e}..{:.3e})", l.name, l.min_eig, l.max_eig)
            })
            .unwrap_or_default();
        return Err(RigError::infeasible(format!(
            "no certificate: the {placement:?} design is infeasible or was not solved (solver status {}){why}",
            cert.solver.status
        )));
    }
    write_json(&a.out, &cert)?;
    report_certificate(&cert, &a.out, imax);
    Ok(())
}

/// What a written certificate holds, in words a reader can judge: the re-check, and what the
/// objective's figure is and is not.
fn report_certificate(cert: &Certificate, out: &std::path::Path, imax: Option<f64>) {
    let worst = cert
        .lmis
        .iter()
        .map(|l| l.min_eig.abs().min(l.max_eig.abs()))
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "ctrl-proc: every inequality holds when recomputed from the recorded matrices ({} of \
         them; the nearest to failing is {worst:.1e} from zero)",
        cert.lmis.len()
    );
    let what = if cert.law_boost() != 0.0 {
        "the feedback's correction of the boost"
    } else {
        "the law's departure from the reference assist"
    };
    let limit = imax.map_or(String::new(), |i| format!("; the law clamps its command to ±{i} A"));
    if let Some(k) = cert.output_feedback() {
        eprintln!(
            "ctrl-proc: certificate written to {}; its law was given (K = {k:?}), the LMIs \
             analysed it: its correction K y is at most {:.1} A over the design ellipsoid{limit}",
            out.display(),
            cert.objective_a
        );
        return;
    }
    eprintln!(
        "ctrl-proc: certificate written to {}; the design minimised {what} over the design \
         ellipsoid, bounded by {:.1} A (its worst case there, not a current a run draws{limit})",
        out.display(),
        cert.objective_a
    );
}

/// A clarabel status in words: AlmostSolved is a solution within the solver's relaxed
/// tolerances, which the certificate's own re-check then decides on.
fn solver_status_words(status: &str) -> String {
    match status {
        "Solved" => "Solved (within its tolerances)".into(),
        "AlmostSolved" => {
            "AlmostSolved (within its relaxed tolerances; the re-check decides)".into()
        }
        s => s.to_string(),
    }
}

/// The delay-dependent route's certificate for the flags: --h and --boost required, the rate
/// bound from --eps (or the parameter) unless --fast.
fn synth_delay_dependent(
    a: &SynthArgs,
    p: &Params,
    placement: DesignPlacement,
    imax: Option<f64>,
    friction: Friction,
) -> Result<Certificate, RigError> {
    let h = a.h.ok_or_else(|| RigError::usage("--method delay-dependent needs --h SECONDS"))?;
    if !(h.is_finite() && h > 0.0 && h <= 1.0) {
        return Err(RigError::usage(format!("--h must be a delay bound in (0, 1] s, got {h}")));
    }
    let boost =
        a.boost.ok_or_else(|| RigError::usage("--method delay-dependent needs --boost RATIO"))?;
    if !(boost.is_finite() && boost >= 0.0) {
        return Err(RigError::usage(format!("--boost must be a ratio >= 0, got {boost}")));
    }
    let lambdas = match a.lambda {
        Some(l) if l.is_finite() && l > 0.0 => vec![l],
        Some(l) => return Err(RigError::usage(format!("--lambda must be positive, got {l}"))),
        None => LAMBDAS.to_vec(),
    };
    let kb = ctrl_proc::law::Boost::gain_for_ratio(p, boost);
    let base = Design::with_friction(p, placement, imax, kb, friction);
    let eps = (!a.fast).then_some(p.eps);
    let saturation: Saturation =
        flag_value("saturation", a.saturation.as_deref().unwrap_or("excluded"))?;
    if saturation == Saturation::Sector && imax.is_none() {
        return Err(RigError::usage(
            "--saturation sector needs a current limit (not --no-current-limit)",
        ));
    }
    let rcc: Rcc = flag_value("rcc", a.rcc.as_deref().unwrap_or("zero"))?;
    let disturbance = match a.td_max {
        None => None,
        Some(t) if !(t.is_finite() && t > 0.0) => {
            return Err(RigError::usage(format!("--td-max must be a torque > 0 N·m, got {t}")))
        }
        Some(_) if !(a.alpha.is_finite() && a.alpha > 0.0) => {
            return Err(RigError::usage(format!("--alpha must be a rate > 0 1/s, got {}", a.alpha)))
        }
        Some(td_max) => Some(Disturbance { td_max, alpha: a.alpha }),
    };
    let robust = robust_flags(a, p, &base, friction, placement)?;
    let h = h * robust.as_ref().map_or(1.0, |r| r.param_box.h_margin);
    let lambda = lambdas[0];
    let output = None;
    let route = DelayDependent {
        base,
        h,
        eps,
        lambda,
        saturation,
        rcc,
        disturbance,
        robust,
        output,
        statics: None,
    };
    solve_delay_dependent(a, p, route, &lambdas)
}

/// The route's law as the flags ask for it: the static boost kept, a law on measured signals
/// (a given correction or one chosen), or the full-state design.
fn solve_delay_dependent(
    a: &SynthArgs,
    p: &Params,
    route: DelayDependent,
    lambdas: &[f64],
) -> Result<Certificate, RigError> {
    if a.keep_static_boost {
        if StaticBoost::equilibrium(&route.base).is_none() {
            return Err(RigError::usage(
                "--keep-static-boost: the bare boost's loop has no equilibrium shared by the plant's rules",
            ));
        }
        let (s, what) = synthesize_static_boost(&route, lambdas)?;
        eprintln!("ctrl-proc: static boost: {what}");
        return Ok(s.certificate(&a.params.preset, p));
    }
    let corners = corner_flags(a, &route)?;
    if let Some(split) = Corners::split(p, &route, &corners) {
        let (nominal, corners) = split.map_err(|e| RigError::usage(format!("--param-box: {e}")))?;
        let s = synthesize_corners_search(&nominal, &corners, lambdas);
        let failing = s.checks.iter().flatten().filter(|l| !l.satisfied).count();
        eprintln!(
            "ctrl-proc: a functional per corner of {}: {} corners, {failing} of their inequalities fail",
            corners.rel.iter().map(|(n, r)| format!("{n} ±{}%", r * 100.0)).collect::<Vec<_>>().join(", "),
            corners.routes.len()
        );
        return Ok(s.certificate(&a.params.preset, p));
    }
    if !a.output_feedback {
        return Ok(synthesize_dd_search(&route, lambdas).certificate(&a.params.preset, p));
    }
    if route.base.placement != DesignPlacement::Io {
        return Err(RigError::usage("--output-feedback needs --placement io"));
    }
    let (s, what) = match a.measured_gain.as_deref().map(parse_measured_gain).transpose()? {
        Some(of) => {
            let k = format!("K = {:?} on {:?}", of.k, MEASURED);
            let s = synthesize_dd_search(&DelayDependent { output: Some(of), ..route }, lambdas);
            let verdict = if s.success() { "certified" } else { "refused" };
            (s, format!("{verdict}: the correction given, {k}"))
        }
        None => synthesize_output_feedback(&route, lambdas),
    };
    eprintln!("ctrl-proc: law on measured signals: {what}");
    Ok(s.certificate(&a.params.preset, p))
}

/// How much of the boost's static current the law's correction cancels, if it has one.
fn print_static_boost(c: &Certificate) {
    let Some(r) = c.static_boost_cancelled() else { return };
    let r = match r.abs() {
        0.0 => "0".to_string(),
        a if a < 1e-3 => format!("{r:.1e}"),
        _ => format!("{r:.3}"),
    };
    println!(
        "static boost: the correction cancels {r} of the boost's current where the bare boost \
         holds the plant under a steady driver's torque (0: a slow steer gets the boost's whole \
         assist)"
    );
}

/// --measured-gain: four finite numbers, the correction on [`MEASURED`] in its order.
fn parse_measured_gain(s: &str) -> Result<OutputFeedback, RigError> {
    let bad = || {
        RigError::usage(format!(
            "--measured-gain: expected four comma-separated numbers (the correction on {}), got '{s}'",
            MEASURED.join(", ")
        ))
    };
    let k: Vec<f64> = s
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    let k: [f64; 4] = k.try_into().map_err(|_| bad())?;
    if k.iter().all(|v| v.is_finite()) {
        Ok(OutputFeedback { k })
    } else {
        Err(bad())
    }
}

/// The parameter box of --param-box and --h-margin, its cover built around `base`.
fn robust_flags(
    a: &SynthArgs,
    p: &Params,
    base: &Design,
    friction: Friction,
    placement: DesignPlacement,
) -> Result<Option<Robust>, RigError> {
    let Some(rel) = a.param_box else { return Ok(None) };
    let in_range = |r: f64| r.is_finite() && (0.0..0.5).contains(&r);
    if !(in_range(rel) && rel > 0.0) {
        return Err(RigError::usage(format!("--param-box must be in (0, 0.5), got {rel}")));
    }
    if !(a.h_margin.is_finite() && a.h_margin >= 1.0) {
        return Err(RigError::usage(format!("--h-margin must be at least 1, got {}", a.h_margin)));
    }
    if friction != Friction::Polytope || placement != DesignPlacement::Io {
        return Err(RigError::usage("--param-box needs --friction polytope --placement io"));
    }
    let mut param_box = ParamBox::uniform(rel, a.h_margin);
    for set in &a.param_box_set {
        let bad = || {
            RigError::usage(format!(
                "--param-box-set: expected NAME=REL with NAME one of {} and REL in [0, 0.5), got '{set}'",
                param_box_names()
            ))
        };
        let (name, value) = set.split_once('=').ok_or_else(bad)?;
        let value: f64 = value.trim().parse().map_err(|_| bad())?;
        let slot = param_box.rel.get_mut(name.trim()).ok_or_else(bad)?;
        if !in_range(value) {
            return Err(bad());
        }
        *slot = value;
    }
    Ok(Some(Robust::new(p, base, param_box)))
}

/// The corner parameters of --param-box-corners (or the default), each moved by the box.
fn corner_flags(a: &SynthArgs, route: &DelayDependent) -> Result<Vec<&'static str>, RigError> {
    use eps_design::lmi::corners::CORNER_PARAMS;
    let Some(given) = a.param_box_corners.as_deref() else { return Ok(Corners::by_default(route)) };
    if given.trim() == "none" {
        return Ok(vec![]);
    }
    let rel = |n: &str| route.robust.as_ref().map_or(0.0, |r| r.param_box.rel_of(n));
    given
        .split(',')
        .map(|n| {
            let n = n.trim();
            match CORNER_PARAMS.iter().find(|c| **c == n) {
                Some(c) if rel(c) > 0.0 => Ok(*c),
                Some(_) => Err(RigError::usage(format!(
                    "--param-box-corners: {n} is not moved by the box (--param-box-set {n}=0)"
                ))),
                None => Err(RigError::usage(format!(
                    "--param-box-corners: expected 'none' or names of {CORNER_PARAMS:?}, got '{n}'"
                ))),
            }
        })
        .collect()
}

fn param_box_names() -> String {
    use eps_design::lmi::robust::{COEFFICIENTS, INERTIAS};
    INERTIAS.iter().chain(&COEFFICIENTS).copied().collect::<Vec<_>>().join(", ")
}

/// What a delay-dependent io law tolerates beyond its certificate: the exact delay margin of
/// its linearised loop, and with `losses` where its simulated loop stops being calm.
fn delay_dependent_margins(c: &Certificate, p: &plant_proc::Params, h: f64, losses: bool) {
    use ctrl_proc::sim::frontier::{linear_margin, loss_scans, LOSS_AMPLITUDES, LOSS_MAX};
    use eps_design::margin::DelayMargin;
    match linear_margin(c, p) {
        DelayMargin::Finite { tau, omega } => println!(
            "linearised loop (each rule frozen, continuous time, hands-off): exact delay \
             margin {:.2} ms (crossing at {:.1} Hz), {:.1} times the certified h",
            tau * 1e3,
            omega / std::f64::consts::TAU,
            tau / h
        ),
        DelayMargin::Any => println!("linearised loop: stable for every constant delay"),
        DelayMargin::UnstableAtZero => println!("linearised loop: unstable without delay"),
    }
    if !losses {
        return;
    }
    let Ok(law) = ctrl_proc::law::Pdc::from_certificate(c, "--cert") else { return };
    for (what, scans) in loss_scans(p, &law, DesignPlacement::Io) {
        for (l, amp) in scans.iter().zip(LOSS_AMPLITUDES) {
            let first = l.first.map_or(format!("calm to {:.0} ms", LOSS_MAX * 1e3), |f| {
                format!("first not calm at {:.1} ms", f * 1e3)
            });
            let windows: Vec<String> =
                l.windows.iter().map(|(a, b)| format!("{:.1}-{:.1}", a * 1e3, b * 1e3)).collect();
            let again = if windows.is_empty() {
                String::new()
            } else {
                format!(", calm again at {} ms", windows.join(", "))
            };
            println!("simulated, {what} measurement delay, 2 Hz sine of {amp} N·m: {first}{again}");
        }
    }
}

fn check(a: CheckArgs) -> Result<(), RigError> {
    let c = Certificate::load(&a.cert)?;
    let p = c.parameters(&a.cert.display().to_string())?;
    if let Some(f) = &a.friction {
        let f: Friction = flag_value("friction", f)?;
        return check_for_plant(&a.cert, &c, f);
    }
    if let Some(h) = c.max_delay() {
        // Loading re-checked every inequality from the matrices; Theorem 1 (delay-independent)
        // is not what this certificate claims.
        let rate = c.eps.map_or("any rate".to_string(), |e| format!("rate <= {e}"));
        let model = match c.friction {
            Friction::Chain => "the two-rule T-S model (frictions on omega_c, docs/controller.md)",
            Friction::Polytope => {
                "the plant with each friction over its own speed (8 vertices, docs/controller.md)"
            }
        };
        let what = match c.td_max() {
            None => "the hands-off loop (T_d = 0)".to_string(),
            Some(t) => format!(
                "under every driver's torque |T_d(t)| <= {t} N·m the certified region stays \
                 invariant (from a constant initial history in the envelope), and the \
                 hands-off loop (T_d = 0)"
            ),
        };
        println!(
            "{}: inequalities hold: {what} of {model} is locally stable \
             for every loop delay (path delays plus the hold) in [0, {:.3} ms] ({rate}); the \
             law's boost: ratio {:.3} (assist torque at the pinion per N·m of T_sen), gain k_b = \
             {:.3} A per N·m",
            a.cert.display(),
            h * 1e3,
            c.kb * p.G_g * p.K_a,
            c.kb
        );
        if let Some(r) = c.vertex_check()? {
            report_param_box(&c, &r)?;
        }
        match c.output_feedback() {
            Some(k) => println!(
                "law on measured signals: u = k_b T_sen - K y, y = ({}) as the plant reports \
                 them, K = {k:?}: no unmeasured state is fed back",
                eps_design::lmi::output::MEASURED.join(", ")
            ),
            None => println!(
                "law: full-state correction (omega_c, v_r, beta and gamma are fed back), the \
                 boost on T_sen = C x of the reported state"
            ),
        }
        print_static_boost(&c);
        if c.placement == DesignPlacement::Io {
            delay_dependent_margins(&c, &p, h, a.losses);
        }
        return Ok(());
    }
    let design = Design::new(&p, c.placement, c.imax, c.kb);
    let f = [DMatrix::from_row_slice(1, 8, &c.F[0]), DMatrix::from_row_slice(1, 8, &c.F[1])];
    let r = analyze(&design, &f);
    let worst = r
        .checks
        .iter()
        .filter(|l| l.sense == eps_design::lmi::design::Sense::NegativeDefinite)
        .map(|l| l.max_eig)
        .fold(f64::NEG_INFINITY, f64::max);
    println!(
        "{}: inequalities hold; Theorem 1 analysis {} (status {}, largest eigenvalue of (24) {worst:.3e})",
        a.cert.display(),
        if r.feasible { "passes" } else { "FAILS" },
        r.status,
    );
    if r.feasible {
        Ok(())
    } else {
        Err(RigError::infeasible("Theorem 1 analysis fails for the certificate's gains"))
    }
}

/// A box's certificate: what the box holds, and its every vertex re-checked without the cover
/// (exit 3 if one fails).
fn report_param_box(c: &Certificate, r: &VertexReport) -> Result<(), RigError> {
    let Some(b) = c.delay_dependent.as_ref().and_then(|d| d.robust.as_ref()) else {
        return Ok(());
    };
    let corners = c.delay_dependent.as_ref().and_then(|d| d.corners.as_ref());
    let corner_rel = corners.map(|k| k.rel.clone()).unwrap_or_default();
    let mut moved: Vec<String> = b
        .rel
        .iter()
        .filter(|(_, v)| **v > 0.0)
        .map(|(k, v)| format!("{k} ±{}%", v * 100.0))
        .collect();
    if let Some(k) = corners {
        let each: Vec<String> = k.rel.iter().map(|(n, v)| format!("{n} ±{}%", v * 100.0)).collect();
        moved.push(format!(
            "{} (a functional at each of their {} corners, one law)",
            each.join(", "),
            k.corners.len()
        ));
    }
    let fixed: Vec<&str> = b
        .rel
        .iter()
        .filter(|(k, v)| **v == 0.0 && !corner_rel.contains_key(*k))
        .map(|(k, _)| k.as_str())
        .collect();
    let fixed =
        if fixed.is_empty() { String::new() } else { format!("; as stated: {}", fixed.join(", ")) };
    println!(
        "parameter box: every plant with {} at once{fixed}; the LMIs are posed at {} times the \
         certified delay bound",
        moved.join(", "),
        b.h_margin
    );
    println!(
        "every vertex of the box re-checked without the cover: {} vertices, {} blocks, {} fail; \
         the nearest (DD1) block is {:.1e} of its size from failing",
        r.vertices, r.blocks, r.failed, r.min_relative_margin
    );
    if r.failed > 0 {
        return Err(RigError::infeasible(format!(
            "{} of the box's vertex blocks fail without the cover",
            r.failed
        )));
    }
    Ok(())
}

/// `check --friction F`: the certificate's recorded matrices against the plant `f` poses.
fn check_for_plant(file: &Path, c: &Certificate, f: Friction) -> Result<(), RigError> {
    let checks = c.recheck_for(f)?;
    let failed: Vec<_> = checks.iter().filter(|l| !l.satisfied).collect();
    let mut out = std::io::stdout().lock();
    let say = |out: &mut std::io::StdoutLock, s: String| {
        writeln!(out, "{s}").map_err(|e| RigError::run(format!("stdout: {e}")))
    };
    for l in &failed {
        say(
            &mut out,
            format!("  fails: {} (eigenvalues {:.3e}..{:.3e})", l.name, l.min_eig, l.max_eig),
        )?;
    }
    say(
        &mut out,
        format!(
            "{}: for the {} friction model, {} of {} inequalities hold",
            file.display(),
            if f == Friction::Polytope { "polytope" } else { "chain" },
            checks.len() - failed.len(),
            checks.len()
        ),
    )?;
    if failed.is_empty() {
        Ok(())
    } else {
        Err(RigError::infeasible(format!(
            "{}: {} inequalities fail for that plant",
            file.display(),
            failed.len()
        )))
    }
}

/// The closed loop of a simulate run, from its flags.
fn loop_config(a: &SimulateArgs) -> Result<LoopConfig, RigError> {
    let mut lc = LoopConfig::new(DriverTorque::parse(&a.td, a.duration)?, a.duration);
    lc.rate_hz = a.rate;
    let profile = |flag: &str, d: &str| DelayProfile::parse(d).map_err(|e| flag_error(flag, e));
    lc.meas_delay = match (&a.delay_meas, a.io_delay) {
        (Some(_), n) if n > 0 => {
            return Err(RigError::usage("give --io-delay or --delay-meas, not both"))
        }
        (Some(d), _) => profile("delay-meas", d)?,
        (None, n) => DelayProfile::Constant(n as f64 / lc.rate_hz),
    };
    if let Some(d) = &a.delay_cmd {
        lc.cmd_delay = profile("delay-cmd", d)?;
    }
    lc.faults = a
        .faults
        .iter()
        .map(|f| rig_vocab::Fault::parse(f).map_err(|e| flag_error("fault", e)))
        .collect::<Result<_, _>>()?;
    lc.disturbances = DisturbanceSwitch { noise: a.disturbances, road: a.disturbances };
    Ok(lc)
}

fn simulate(a: SimulateArgs) -> Result<(), RigError> {
    let (p, mut law) = a.law.load()?;
    let lc = loop_config(&a)?;
    let tr = run(&p, &lc, law.as_mut())?;
    let file = std::fs::File::create(&a.out)
        .map_err(|e| RigError::usage(format!("--out {}: {e}", a.out.display())))?;
    let mut w = std::io::BufWriter::new(file);
    let io = |e: std::io::Error| RigError::run(format!("{}: {e}", a.out.display()));
    writeln!(w, "{}", plant_proc::offline::csv_header()).map_err(io)?;
    for (s, u) in tr.samples.iter().zip(&tr.u) {
        plant_proc::offline::write_row(&mut w, s, *u).map_err(io)?;
    }
    w.flush().map_err(io)?;
    if let Some(c) = a.law.cert.as_deref().and_then(|f| Certificate::load(f).ok()) {
        let level = tr.samples.iter().filter_map(|s| c.level(s.x.as_slice())).fold(0.0, f64::max);
        if c.max_delay().is_some() {
            let covers = c.td_max().map_or("the hands-off loop only (T_d = 0)".into(), |t| {
                format!("every driver's torque |T_d| <= {t} N·m")
            });
            eprintln!(
                "ctrl-proc: the state's largest level x'Px over the run: {level:.4} (the \
                 certified region is level <= 1; the certificate covers {covers})"
            );
        }
    }
    if let DriverTorque::Sine { freq, .. } = lc.td {
        // On stdout, one JSON object: the run's result, for a script to read.
        let m = metrics(&p, &tr, freq, a.duration / 2.0);
        println!("{}", serde_json::to_string(&m).unwrap_or_default());
    }
    Ok(())
}

/// `ctrl-proc run`: the controller process.
fn serve(a: RunArgs) -> Result<(), RigError> {
    use ctrl_proc::process::{run, run_with, CtrlConfig, FmuController};
    // Either is checked, and loaded where it can be, before the rig is joined.
    enum Controller {
        Law(Box<dyn ControlLaw>),
        Fmu(ctrl_proc::process::FmuBinding),
    }
    let ctrl = match a.fmu.binding()? {
        Some(b) => Controller::Fmu(b),
        None => Controller::Law(a.law.load()?.1),
    };
    let wait = flag_value("wait", &a.wait)?;
    if !(a.idle_timeout.is_finite() && a.idle_timeout > 0.0) {
        return Err(RigError::usage("--idle-timeout must be positive"));
    }
    a.os.apply("ctrl-proc");
    let cfg = CtrlConfig {
        instance: a.instance,
        wait,
        idle_timeout: std::time::Duration::from_secs_f64(a.idle_timeout),
        name: a.name,
        rogue: a.rogue,
        slow_ns: a.slow_us.saturating_mul(1000),
        cells: a.cells,
        shared_core: a.shared_core,
    };
    let st = match ctrl {
        Controller::Law(mut law) => run(law.as_mut(), &cfg)?,
        Controller::Fmu(b) => {
            plant_fmu::forward_log("ctrl-proc");
            run_with(&cfg, |sig, dt| Ok(Box::new(FmuController::load(&b, sig, dt)?)))?
        }
    };
    eprintln!(
        "ctrl-proc: {} commands, {} samples skipped (behind), worst execution {} ns",
        st.commands, st.skipped, st.worst_exec_ns
    );
    Ok(())
}

fn paper_sim(a: PaperSimArgs) -> Result<(), RigError> {
    let mut cfg = PaperSim::new(a.out.clone());
    cfg.sets = a.set;
    let r = run_all(&cfg)?;
    eprintln!(
        "ctrl-proc: {} runs; plots, CSVs and results.md in {}",
        r.rows.len(),
        a.out.display()
    );
    if let Some(page) = &a.doc {
        update_page(&a.out, page)?;
        eprintln!("ctrl-proc: tables of {} rewritten, figures beside it", page.display());
    }
    Ok(())
}

/// `paper-sim --doc`: the page's generated tables and figures from the run in `out`.
fn frontier(a: FrontierArgs) -> Result<(), RigError> {
    use ctrl_proc::sim::frontier::{assemble, grid, markdown, plot, row, FrontierRow};
    let p = Params::resolve(&a.preset, None, &[])?;
    let saturation: Saturation = flag_value("saturation", &a.saturation)?;
    let label = |pl: DesignPlacement, eps: Option<f64>, boost: f64| {
        let pl = if pl == DesignPlacement::Io { "io" } else { "paper" };
        format!("{pl}:{}:{boost}", eps.map_or("fast".to_string(), |e| e.to_string()))
    };
    let cells: Vec<_> = grid()
        .into_iter()
        .filter(|&(pl, e, b)| a.only.as_deref().is_none_or(|o| o == label(pl, e, b)))
        .collect();
    if cells.is_empty() {
        return Err(RigError::usage(format!(
            "--only {}: no such row (PLACEMENT:RATE:BOOST; the rows are {})",
            a.only.as_deref().unwrap_or(""),
            ctrl_proc::sim::frontier::grid()
                .into_iter()
                .map(|(pl, e, b)| label(pl, e, b))
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let mut rows = Vec::new();
    if a.merge.is_empty() {
        for (pl, eps, boost) in cells {
            let r = row(&a.preset, &p, (pl, eps, boost), saturation)?;
            match r.h {
                Some(h) => eprintln!(
                    "ctrl-proc: {}: certified up to h = {:.2} ms",
                    label(pl, eps, boost),
                    h * 1e3
                ),
                None => eprintln!(
                    "ctrl-proc: {}: not certified even at h = {} ms",
                    label(pl, eps, boost),
                    ctrl_proc::sim::frontier::H_START * 1e3
                ),
            }
            rows.push(r);
        }
    }
    for dir in &a.merge {
        let file = dir.join("frontier.json");
        let text = std::fs::read_to_string(&file)
            .map_err(|e| RigError::usage(format!("--merge {}: {e}", file.display())))?;
        let part: Vec<FrontierRow> = serde_json::from_str(&text).map_err(|e| {
            RigError::usage(format!("--merge {}: not a frontier.json: {e}", file.display()))
        })?;
        if part.iter().any(|r| r.saturation != saturation) {
            return Err(RigError::usage(format!(
                "--merge {}: rows of another --saturation than {}",
                file.display(),
                a.saturation
            )));
        }
        rows.extend(part);
    }
    let rows = assemble(rows);
    let io = |p: &Path, e: std::io::Error| RigError::usage(format!("--out {}: {e}", p.display()));
    std::fs::create_dir_all(&a.out).map_err(|e| io(&a.out, e))?;
    let md = markdown(&a.preset, saturation, &rows);
    std::fs::write(a.out.join("frontier.md"), &md).map_err(|e| io(&a.out, e))?;
    let json = serde_json::to_string_pretty(&rows).map_err(|e| RigError::run(e.to_string()))?;
    std::fs::write(a.out.join("frontier.json"), json).map_err(|e| io(&a.out, e))?;
    plot(&a.out.join("frontier.png"), &rows)?;
    print!("{md}");
    if let Some(page) = &a.doc {
        let io = |e: std::io::Error| RigError::usage(format!("--doc {}: {e}", page.display()));
        let text = std::fs::read_to_string(page).map_err(io)?;
        let place = ctrl_proc::sim::doc::frontier_page(saturation);
        let new = ctrl_proc::sim::doc::update_sections(&text, &md, &place.section)
            .map_err(|e| RigError::usage(format!("--doc {}: {e}", page.display())))?;
        std::fs::write(page, new).map_err(io)?;
        let figures = page.parent().unwrap_or(Path::new(".")).join("figures");
        std::fs::create_dir_all(&figures).map_err(io)?;
        std::fs::copy(a.out.join("frontier.png"), figures.join(place.figure)).map_err(io)?;
    }
    Ok(())
}

fn update_page(out: &Path, page: &Path) -> Result<(), RigError> {
    let io = |p: &Path, e: std::io::Error| RigError::usage(format!("--doc {}: {e}", p.display()));
    let results = std::fs::read_to_string(out.join("results.md")).map_err(|e| io(out, e))?;
    let text = std::fs::read_to_string(page).map_err(|e| io(page, e))?;
    let new = ctrl_proc::sim::doc::update(&text, &results)
        .map_err(|e| RigError::usage(format!("--doc {}: {e}", page.display())))?;
    std::fs::write(page, new).map_err(|e| io(page, e))?;
    let figures = page.parent().unwrap_or(Path::new(".")).join("figures");
    std::fs::create_dir_all(&figures).map_err(|e| io(&figures, e))?;
    for entry in std::fs::read_dir(out).map_err(|e| io(out, e))?.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with("tsen_") && name.ends_with(".png") {
            std::fs::copy(entry.path(), figures.join(&name)).map_err(|e| io(&figures, e))?;
        }
    }
    Ok(())
}
