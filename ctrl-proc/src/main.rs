//! `ctrl-proc`: controller design (synth, check), offline closed-loop runs (simulate,
//! paper-sim).

use clap::{Parser, Subcommand};
use ctrl_proc::law::load::load_law;
use ctrl_proc::lmi::analysis::analyze;
use ctrl_proc::lmi::synth::synthesize;
use ctrl_proc::sim::metrics::metrics;
use ctrl_proc::sim::paper::{run_all, PaperSim};
use ctrl_proc::sim::{run, LoopConfig};
use eps_design::cert::Certificate;
use eps_design::lmi::design::{Design, DesignPlacement};
use nalgebra::DMatrix;
use plant_proc::cli::{OsArgs, ParamArgs};
use plant_proc::signals::{DisturbanceSwitch, DriverTorque};
use rig_vocab::DelayProfile;
use rig_vocab::{RigError, SpecError};
use std::io::Write;
use std::path::PathBuf;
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
    /// Solve Theorem 2's LMIs with clarabel and write a certificate (exit 3 if infeasible).
    Synth {
        #[command(flatten)]
        params: ParamArgs,
        /// Where the delay acts: paper (motor-rack coupling) or io (measurement and command).
        #[arg(long, default_value = "io")]
        placement: String,
        /// Delay-rate bound epsilon, 0 <= eps < 1 (overrides the parameter).
        #[arg(long)]
        eps: Option<f64>,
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
    },
    /// Re-check a certificate and run Theorem 1's analysis test on its gains.
    Check {
        #[arg(long)]
        cert: PathBuf,
    },
    /// Run one closed-loop simulation and write a CSV (t,T_sen,T_d,u and the states).
    Simulate {
        #[command(flatten)]
        params: ParamArgs,
        /// Certificate of a PDC design.
        #[arg(long)]
        cert: Option<PathBuf>,
        /// Gains file (TOML, law = "pid" or "pdc").
        #[arg(long)]
        gains: Option<PathBuf>,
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
    },
    /// Run as the controller process of a rig (iceoryx2): serve samples until the final one.
    Run {
        #[command(flatten)]
        params: ParamArgs,
        /// Rig instance name (or the EPS_HIL_INSTANCE environment variable).
        #[arg(long, env = "EPS_HIL_INSTANCE")]
        instance: String,
        /// Certificate of a PDC design.
        #[arg(long)]
        cert: Option<PathBuf>,
        /// Gains file (TOML, law = "pid" or "pdc").
        #[arg(long)]
        gains: Option<PathBuf>,
        /// busy (spin on the subscriber), yield (poll, yielding the CPU) or event (sleep in an
        /// iceoryx2 WaitSet until the plant's sample-ready event).
        #[arg(long, default_value = "busy")]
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
    },
    /// Section 4 of the paper: all runs, plots, CSVs and a results table into DIR.
    PaperSim {
        #[arg(long)]
        out: PathBuf,
        /// Override a parameter of both presets, NAME=VALUE (repeatable).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
    },
}

fn main() -> ExitCode {
    match dispatch(Cli::parse().cmd) {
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
    match cmd {
        Cmd::Synth { params, placement, eps, imax, no_current_limit, kb, out } => {
            let mut p = params.resolve()?;
            if let Some(e) = eps {
                p.set("eps", e, "--eps")?;
                p.validate().map_err(|e| RigError::usage(format!("--eps: {}", e.msg)))?;
            }
            if !(imax.is_finite() && imax > 0.0) {
                return Err(RigError::usage(format!(
                    "--imax must be a positive number, got {imax}"
                )));
            }
            if !kb.is_finite() {
                return Err(RigError::usage("--kb must be a finite number"));
            }
            let placement: DesignPlacement = placement.parse().map_err(|e: SpecError| {
                RigError::usage(format!("--placement '{placement}': {}", e.why))
            })?;
            let design = Design::new(&p, placement, (!no_current_limit).then_some(imax), kb);
            let s = synthesize(&design);
            let cert = s.certificate(&params.preset, &p, &design);
            eprintln!(
                "ctrl-proc: clarabel {} after {} iterations in {:.3} s",
                cert.solver.status, cert.solver.iterations, cert.solver.solve_time_s
            );
            if !cert.success {
                let why = cert
                    .lmis
                    .iter()
                    .find(|l| !l.satisfied)
                    .map(|l| {
                        format!(
                            "; '{}' fails (eigenvalues {:.3e}..{:.3e})",
                            l.name, l.min_eig, l.max_eig
                        )
                    })
                    .unwrap_or_default();
                return Err(RigError::infeasible(format!(
                    "no certificate: the {placement:?} design is infeasible or was not solved (solver status {}){why}",
                    cert.solver.status
                )));
            }
            write_json(&out, &cert)?;
            eprintln!(
                "ctrl-proc: certificate written to {} (worst-case deviation {:.1} A)",
                out.display(),
                cert.objective_a
            );
            Ok(())
        }
        Cmd::Check { cert } => {
            let c = Certificate::load(&cert)?;
            let p = c.parameters(&cert.display().to_string())?;
            let design = Design::new(&p, c.placement, c.imax, c.kb);
            let f =
                [DMatrix::from_row_slice(1, 8, &c.F[0]), DMatrix::from_row_slice(1, 8, &c.F[1])];
            let a = analyze(&design, &f);
            println!(
                "{}: inequalities hold; Theorem 1 analysis {} (status {}, largest eigenvalue of (24) {:.3e})",
                cert.display(),
                if a.feasible { "passes" } else { "FAILS" },
                a.status,
                a.checks.iter().filter(|l| l.name.starts_with('(')).map(|l| l.max_eig).fold(f64::NEG_INFINITY, f64::max)
            );
            if a.feasible {
                Ok(())
            } else {
                Err(RigError::infeasible("Theorem 1 analysis fails for the certificate's gains"))
            }
        }
        Cmd::Simulate {
            params,
            cert,
            gains,
            td,
            duration,
            rate,
            io_delay,
            delay_meas,
            delay_cmd,
            faults,
            disturbances,
            out,
        } => {
            let p = params.resolve()?;
            let mut law = load_law(cert.as_deref(), gains.as_deref(), &p)?;
            let mut lc = LoopConfig::new(DriverTorque::parse(&td, duration)?, duration);
            lc.rate_hz = rate;
            let profile = |flag: &str, d: &str| {
                DelayProfile::parse(d).map_err(|e| RigError::usage(format!("--{flag} {e}")))
            };
            lc.meas_delay = match (&delay_meas, io_delay) {
                (Some(_), n) if n > 0 => {
                    return Err(RigError::usage("give --io-delay or --delay-meas, not both"))
                }
                (Some(d), _) => profile("delay-meas", d)?,
                (None, n) => DelayProfile::Constant(n as f64 / lc.rate_hz),
            };
            if let Some(d) = &delay_cmd {
                lc.cmd_delay = profile("delay-cmd", d)?;
            }
            lc.faults = faults
                .iter()
                .map(|f| {
                    rig_vocab::Fault::parse(f).map_err(|e| RigError::usage(format!("--fault {e}")))
                })
                .collect::<Result<_, _>>()?;
            lc.disturbances = DisturbanceSwitch { noise: disturbances, road: disturbances };
            let tr = run(&p, &lc, law.as_mut())?;
            let file = std::fs::File::create(&out)
                .map_err(|e| RigError::usage(format!("--out {}: {e}", out.display())))?;
            let mut w = std::io::BufWriter::new(file);
            let io = |e: std::io::Error| RigError::run(format!("{}: {e}", out.display()));
            writeln!(w, "{}", plant_proc::offline::csv_header()).map_err(io)?;
            for (s, u) in tr.samples.iter().zip(&tr.u) {
                plant_proc::offline::write_row(&mut w, s, *u).map_err(io)?;
            }
            w.flush().map_err(io)?;
            if let DriverTorque::Sine { freq, .. } = lc.td {
                let m = metrics(&p, &tr, freq, duration / 2.0);
                eprintln!("ctrl-proc: {}", serde_json::to_string(&m).unwrap_or_default());
            }
            Ok(())
        }
        Cmd::Run {
            params,
            instance,
            cert,
            gains,
            wait,
            idle_timeout,
            name,
            os,
            rogue,
            slow_us,
        } => {
            use ctrl_proc::process::{run, CtrlConfig, WaitMode};
            let p = params.resolve()?;
            let mut law = load_law(cert.as_deref(), gains.as_deref(), &p)?;
            let wait = match wait.as_str() {
                "busy" => WaitMode::Busy,
                "yield" => WaitMode::Yield,
                "event" => WaitMode::Event,
                w => {
                    return Err(RigError::usage(format!(
                        "--wait '{w}': expected busy, yield or event"
                    )))
                }
            };
            if !(idle_timeout.is_finite() && idle_timeout > 0.0) {
                return Err(RigError::usage("--idle-timeout must be positive"));
            }
            os.apply("ctrl-proc");
            let cfg = CtrlConfig {
                instance,
                wait,
                idle_timeout: std::time::Duration::from_secs_f64(idle_timeout),
                name,
                rogue,
                slow_ns: slow_us.saturating_mul(1000),
            };
            let st = run(law.as_mut(), &cfg)?;
            eprintln!(
                "ctrl-proc: {} commands, {} samples skipped (behind), worst execution {} ns",
                st.commands, st.skipped, st.worst_exec_ns
            );
            Ok(())
        }
        Cmd::PaperSim { out, set } => {
            let mut cfg = PaperSim::new(out.clone());
            cfg.sets = set;
            let r = run_all(&cfg)?;
            eprintln!(
                "ctrl-proc: {} runs; plots, CSVs and results.md in {}",
                r.rows.len(),
                out.display()
            );
            Ok(())
        }
    }
}
