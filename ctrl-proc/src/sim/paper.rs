//! Section 4 offline: sinusoidal steering at 0.5, 2 and 4 Hz, V = 13.9 m/s, both presets,
//! PID and fuzzy PDC, disturbances off and on, with and without a measurement-path delay;
//! then the sampling-rate study. Writes plots, one CSV per run and a Markdown report.

use super::closed_loop::{run, LoopConfig, Trace};
use super::metrics::{metrics, Metrics};
use crate::law::{Boost, ControlLaw, Pdc, Pid, PidGains};
use crate::lmi::synth::{synthesize, synthesize_dd};
use crate::sim::frontier::LAMBDA;
use eps_design::cert::Certificate;
use eps_design::fuzzy::{FuzzyModel, Membership};
use eps_design::lmi::delay_dependent::{DelayDependent, Rcc, Saturation};
use eps_design::lmi::design::{Design, DesignPlacement};
use plant_proc::signals::{DisturbanceSwitch, DriverTorque};
use plant_proc::Params;
use rig_analysis::plot::{panels, Panel};
use rig_vocab::DelayProfile;
use rig_vocab::RigError;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
pub struct PaperSim {
    pub out: PathBuf,
    pub presets: Vec<String>,
    pub sets: Vec<String>,
    pub freqs: Vec<f64>,
    /// Driver torque amplitude (N·m).
    pub amp: f64,
    pub duration: f64,
    /// Start of the steady-state window (s).
    pub settle: f64,
    /// Measurement-path delays to run (whole periods at the control rate).
    pub io_delays: Vec<usize>,
    pub rate_hz: f64,
    pub kb: f64,
    pub imax: f64,
    /// Rates of the sampling study (Hz) and its continuous-time reference rate.
    pub study_rates: Vec<f64>,
    pub reference_rate: f64,
    /// The delay-dependent design beside Theorem 2's: its delay bound (s, any rate), boost
    /// ratio and treatment of the current limit.
    pub dd_h: f64,
    pub dd_boost: f64,
    pub dd_saturation: Saturation,
}

impl PaperSim {
    pub fn new(out: PathBuf) -> Self {
        Self {
            out,
            presets: vec!["paper".into(), "realistic".into()],
            sets: Vec::new(),
            freqs: vec![0.5, 2.0, 4.0],
            amp: 2.0,
            duration: 8.0,
            settle: 4.0,
            io_delays: vec![0, 5],
            rate_hz: 1000.0,
            kb: 3.0,
            imax: rig_vocab::defaults::CURRENT_LIMIT_A,
            study_rates: vec![500.0, 1000.0, 2000.0, 5000.0, 10000.0],
            reference_rate: 20000.0,
            dd_h: 2e-3,
            // A production boost, allowed to saturate (docs/controller.md, (DD8)).
            dd_boost: 3.0,
            dd_saturation: Saturation::Sector,
        }
    }
}

/// The PID at the reference assist gain, under its own name in tables and files.
struct RefAssist(Pid);

impl ControlLaw for RefAssist {
    fn name(&self) -> &'static str {
        "pid_ref"
    }
    fn reset(&mut self) {
        self.0.reset()
    }
    fn update(&mut self, m: &crate::law::Measurement, dt: f64) -> f64 {
        self.0.update(m, dt)
    }
}

/// A controller's name and the (t, T_d, T_sen) window it plots.
type PlotCut = (String, Vec<f64>, Vec<f64>, Vec<f64>);

/// One row of the results table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunRow {
    pub preset: String,
    pub controller: String,
    pub freq_hz: f64,
    pub disturbances: bool,
    pub io_delay_ms: f64,
    #[serde(flatten)]
    pub m: Metrics,
}

fn io(path: &Path, e: std::io::Error) -> RigError {
    RigError::run(format!("{}: {e}", path.display()))
}

fn write_trace(path: &Path, tr: &Trace) -> Result<(), RigError> {
    let f = std::fs::File::create(path).map_err(|e| io(path, e))?;
    let mut w = std::io::BufWriter::new(f);
    let names = rig_vocab::STATE_NAMES.join(",");
    writeln!(w, "t,T_sen,T_d,I_m,{names}").map_err(|e| io(path, e))?;
    for (s, u) in tr.samples.iter().zip(&tr.u) {
        write!(w, "{:.6},{:.6e},{:.6e},{:.6e}", s.t, s.t_sen, s.t_d, u).map_err(|e| io(path, e))?;
        for v in s.x.iter() {
            write!(w, ",{v:.6e}").map_err(|e| io(path, e))?;
        }
        writeln!(w).map_err(|e| io(path, e))?;
    }
    w.flush().map_err(|e| io(path, e))
}

/// The PDC of a successful io design for `p`, and the certificate.
pub fn design_pdc(
    preset: &str,
    p: &Params,
    placement: DesignPlacement,
    kb: f64,
    imax: f64,
) -> (Certificate, Option<Pdc>) {
    let design = Design::new(p, placement, Some(imax), kb);
    let s = synthesize(&design);
    let cert = s.certificate(preset, p, &design);
    let pdc =
        cert.success.then(|| Pdc::new(cert.gains(), FuzzyModel::new(p), Membership::Sector, imax));
    (cert, pdc)
}

fn sine(amp: f64, freq: f64) -> DriverTorque {
    DriverTorque::Sine { amp, freq }
}

/// Assist ratio at `freq` with no delay and no disturbance.
fn assist_at(
    p: &Params,
    cfg: &PaperSim,
    law: &mut dyn ControlLaw,
    freq: f64,
) -> Result<f64, RigError> {
    let mut lc = LoopConfig::new(sine(cfg.amp, freq), cfg.duration);
    lc.rate_hz = cfg.rate_hz;
    let tr = run(p, &lc, law)?;
    Ok(metrics(p, &tr, freq, cfg.settle).assist_ratio)
}

/// The PID whose boost gives the same assist ratio at 0.5 Hz as `target` (bisection on k_b).
pub fn tune_pid(p: &Params, cfg: &PaperSim, target: f64) -> Result<(Pid, f64), RigError> {
    let make = |kb: f64| Pid::new(p, Boost::with_gain_at(kb, p.V), PidGains::default(), cfg.imax);
    let (mut lo, mut hi) = (0.0, 20.0);
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        let a = assist_at(p, cfg, &mut make(mid), 0.5)?;
        if a.is_finite() && a < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let kb = 0.5 * (lo + hi);
    let achieved = assist_at(p, cfg, &mut make(kb), 0.5)?;
    Ok((make(kb), achieved))
}

/// Steady-state mismatch of T_sen against a reference trace, on the reference's sample times
/// that both traces share, relative to the amplitude of T_d.
fn mismatch(a: &Trace, reference: &Trace, settle: f64, amp: f64) -> f64 {
    let dt_a = a.samples.get(1).map(|s| s.t).unwrap_or(1.0);
    let mut worst = 0.0f64;
    for s in reference.samples.iter().filter(|s| s.t >= settle) {
        let k = (s.t / dt_a).round() as usize;
        if let Some(sa) = a.samples.get(k) {
            if (sa.t - s.t).abs() < 1e-9 {
                worst = worst.max((sa.t_sen - s.t_sen).abs());
            }
        } else {
            return f64::NAN;
        }
    }
    worst / amp
}

pub struct PaperSimReport {
    pub rows: Vec<RunRow>,
    pub markdown: String,
}

/// The three laws of one preset's comparison.
struct Laws {
    /// The PID with its boost tuned to the PDC's assist.
    pid: Pid,
    pdc: Pdc,
    /// The PID at the reference assist.
    pid_ref: RefAssist,
    /// The delay-dependent design's law (boost plus correction), when it is certified.
    pdc_dd: Option<Pdc>,
}

impl Laws {
    fn each(&mut self) -> Vec<&mut dyn ControlLaw> {
        let mut v: Vec<&mut dyn ControlLaw> = vec![&mut self.pid, &mut self.pdc, &mut self.pid_ref];
        if let Some(dd) = &mut self.pdc_dd {
            v.push(dd);
        }
        v
    }
}

/// The report's three tables as they fill.
#[derive(Default)]
struct Tables {
    rows: Vec<RunRow>,
    /// Rows of the designs table and the tuning notes.
    designs: String,
    /// Rows of the sampling-rate study.
    study: String,
}

/// Runs everything and writes `out/`: certificates, CSVs, PNGs, results.md, results.json.
pub fn run_all(cfg: &PaperSim) -> Result<PaperSimReport, RigError> {
    std::fs::create_dir_all(cfg.out.join("runs")).map_err(|e| io(&cfg.out, e))?;
    let mut t = Tables::default();
    let mut md = String::new();
    let _ = writeln!(md, "# Paper simulations (section 4), offline\n");
    let _ = writeln!(
        md,
        "Driver torque {} N·m sine at {:?} Hz, V = 13.9 m/s, control rate {} Hz, {} s per run, \
         metrics over t >= {} s. Measurement-path delays: {:?} periods.\n",
        cfg.amp, cfg.freqs, cfg.rate_hz, cfg.duration, cfg.settle, cfg.io_delays
    );
    for preset in &cfg.presets {
        let p = Params::resolve(preset, None, &cfg.sets)?;
        let (Some(pdc), pdc_dd) = designs(cfg, preset, &p, &mut t.designs)? else {
            let _ =
                writeln!(md, "\n**{preset}: the io design is infeasible; only the PID runs.**\n");
            continue;
        };
        let mut laws = tune(cfg, preset, &p, pdc, pdc_dd, &mut t.designs)?;
        for &freq in &cfg.freqs {
            for &delay in &cfg.io_delays {
                comparison(cfg, preset, &p, &mut laws, freq, delay, &mut t.rows)?;
            }
        }
        for &freq in cfg.freqs.iter().filter(|&&f| f >= 2.0) {
            sampling_study(cfg, preset, &p, &mut laws, freq, &mut t.study)?;
        }
    }
    assemble(&mut md, &t);
    let path = cfg.out.join("results.md");
    std::fs::write(&path, &md).map_err(|e| io(&path, e))?;
    let path = cfg.out.join("results.json");
    let json = serde_json::to_string_pretty(&t.rows).map_err(|e| RigError::run(e.to_string()))?;
    std::fs::write(&path, json).map_err(|e| io(&path, e))?;
    Ok(PaperSimReport { rows: t.rows, markdown: md })
}

/// Both placements' Theorem 2 designs and the io delay-dependent one for one preset: their
/// certificates written, a row each in the designs table; the io designs' PDCs when certified.
fn designs(
    cfg: &PaperSim,
    preset: &str,
    p: &Params,
    design_md: &mut String,
) -> Result<(Option<Pdc>, Option<Pdc>), RigError> {
    let (paper_cert, _) = design_pdc(preset, p, DesignPlacement::Paper, cfg.kb, cfg.imax);
    let (cert, pdc) = design_pdc(preset, p, DesignPlacement::Io, cfg.kb, cfg.imax);
    let kb = Boost::gain_for_ratio(p, cfg.dd_boost);
    let base = Design::new(p, DesignPlacement::Io, Some(cfg.imax), kb);
    let dd = synthesize_dd(DelayDependent {
        base,
        h: cfg.dd_h,
        eps: None,
        lambda: LAMBDA,
        saturation: cfg.dd_saturation,
        rcc: Rcc::default(),
        disturbance: None,
        robust: None,
        output: None,
        statics: None,
    });
    let dd_cert = dd.certificate(preset, p);
    let pdc_dd =
        if dd_cert.success { Some(Pdc::from_certificate(&dd_cert, "paper-sim")?) } else { None };
    let saturating = if cfg.dd_saturation == Saturation::Sector { ", saturating" } else { "" };
    let dd_tag = format!(
        "io, delay-dependent h = {} ms, boost {}{saturating}",
        cfg.dd_h * 1e3,
        cfg.dd_boost
    );
    for (c, tag) in [(&paper_cert, "paper"), (&cert, "io"), (&dd_cert, dd_tag.as_str())] {
        let file = if c.max_delay().is_some() { "io_dd" } else { tag };
        let path = cfg.out.join(format!("cert_{preset}_{file}.json"));
        let text = serde_json::to_string_pretty(c).map_err(|e| RigError::run(e.to_string()))?;
        std::fs::write(&path, text).map_err(|e| io(&path, e))?;
        let _ = writeln!(
            design_md,
            "| {preset} | {tag} | {} | {} | {} | {:.3} | {} |",
            c.solver.status,
            if c.success { "yes" } else { "**no**" },
            c.solver.iterations,
            c.solver.solve_time_s,
            if c.success { format!("{:.1}", c.objective_a) } else { "-".into() },
        );
    }
    Ok((pdc, pdc_dd))
}

/// The PID tuned to the PDC's assist at 0.5 Hz, and the reference-assist PID beside them.
fn tune(
    cfg: &PaperSim,
    preset: &str,
    p: &Params,
    mut pdc: Pdc,
    pdc_dd: Option<Pdc>,
    design_md: &mut String,
) -> Result<Laws, RigError> {
    let pdc_assist = assist_at(p, cfg, &mut pdc, 0.5)?;
    let (pid, pid_assist) = tune_pid(p, cfg, pdc_assist)?;
    let _ = writeln!(
        design_md,
        "\n{preset}: PDC assist ratio at 0.5 Hz {pdc_assist:.3}; PID boost tuned to k_b = {:.3} A/(N·m) \
         at 13.9 m/s, assist ratio {pid_assist:.3}.\n",
        pid.boost.gain(p.V)
    );
    // The EPS as it would be tuned without a certificate: the reference assist k_b with the
    // same PID terms, to show what the certified design gave up.
    let pid_ref =
        RefAssist(Pid::new(p, Boost::with_gain_at(cfg.kb, p.V), PidGains::default(), cfg.imax));
    Ok(Laws { pid, pdc, pid_ref, pdc_dd })
}

/// The three laws at one frequency and measurement delay, with and without disturbances:
/// a row and a CSV each, and a plot of the undisturbed runs' last window.
fn comparison(
    cfg: &PaperSim,
    preset: &str,
    p: &Params,
    laws: &mut Laws,
    freq: f64,
    delay: usize,
    rows: &mut Vec<RunRow>,
) -> Result<(), RigError> {
    let delay_ms = delay as f64 * 1e3 / cfg.rate_hz;
    let mut plot_traces: Vec<(String, Trace)> = Vec::new();
    for dist in [false, true] {
        for law in laws.each() {
            let mut lc = LoopConfig::new(sine(cfg.amp, freq), cfg.duration);
            lc.rate_hz = cfg.rate_hz;
            lc.meas_delay = DelayProfile::Constant(delay as f64 / cfg.rate_hz);
            lc.disturbances = DisturbanceSwitch { noise: dist, road: dist };
            let tr = run(p, &lc, law)?;
            let m = metrics(p, &tr, freq, cfg.settle);
            let name = format!(
                "{preset}_{}_{freq}Hz_{}_delay{delay_ms}ms.csv",
                law.name(),
                if dist { "dist" } else { "clean" }
            );
            write_trace(&cfg.out.join("runs").join(&name), &tr)?;
            rows.push(RunRow {
                preset: preset.to_string(),
                controller: law.name().into(),
                freq_hz: freq,
                disturbances: dist,
                io_delay_ms: delay_ms,
                m,
            });
            if !dist {
                plot_traces.push((law.name().to_string(), tr));
            }
        }
    }
    let window = (2.0 / freq).max(1.0);
    let cut: Vec<PlotCut> = plot_traces
        .iter()
        .map(|(n, tr)| {
            let keep: Vec<_> = tr.samples.iter().filter(|s| s.t >= cfg.duration - window).collect();
            (
                n.clone(),
                keep.iter().map(|s| s.t).collect(),
                keep.iter().map(|s| s.t_d).collect(),
                keep.iter().map(|s| s.t_sen).collect(),
            )
        })
        .collect();
    let ps: Vec<Panel> = cut
        .iter()
        .map(|(n, t, td, ts)| Panel {
            title: format!(
                "{} | {preset} | {freq} Hz | delay {} ms",
                match n.as_str() {
                    "pdc" => "fuzzy PDC",
                    "pdc_dd" => "delay-dependent PDC",
                    "pid" => "PID (matched assist)",
                    _ => "PID (reference assist)",
                },
                delay_ms
            ),
            series: vec![("T_d", t, td), ("T_sen", t, ts)],
        })
        .collect();
    let png = cfg.out.join(format!("tsen_{preset}_{freq}Hz_delay{delay}.png"));
    panels(&png, "torque (N·m)", &ps)
}

/// Sampling-rate study at one frequency, no delay, no disturbance: each law at each rate
/// against its own run at the reference rate.
fn sampling_study(
    cfg: &PaperSim,
    preset: &str,
    p: &Params,
    laws: &mut Laws,
    freq: f64,
    study_md: &mut String,
) -> Result<(), RigError> {
    for law in laws.each() {
        let at = |rate: f64, law: &mut dyn ControlLaw| {
            let mut lc = LoopConfig::new(sine(cfg.amp, freq), cfg.duration);
            lc.rate_hz = rate;
            run(p, &lc, law)
        };
        let reference = at(cfg.reference_rate, law)?;
        let mref = metrics(p, &reference, freq, cfg.settle);
        for &rate in &cfg.study_rates {
            let tr = at(rate, law)?;
            let m = metrics(p, &tr, freq, cfg.settle);
            let e = mismatch(&tr, &reference, cfg.settle, cfg.amp);
            let _ = writeln!(
                study_md,
                "| {preset} | {} | {freq} | {rate} | {:.4} | {:.2} | {:.4} | {} | {} |",
                law.name(),
                m.amplitude_ratio,
                m.phase_lag_deg,
                m.ripple_rms,
                if e.is_finite() { format!("{:.2} %", 100.0 * e) } else { "diverged".into() },
                if e < 0.01 { "yes" } else { "no" }
            );
        }
        let _ = writeln!(
            study_md,
            "| {preset} | {} | {freq} | {} (reference) | {:.4} | {:.2} | {:.4} | - | - |",
            law.name(),
            cfg.reference_rate,
            mref.amplitude_ratio,
            mref.phase_lag_deg,
            mref.ripple_rms
        );
    }
    Ok(())
}

/// results.md's tables after its heading.
fn assemble(md: &mut String, t: &Tables) {
    let _ = writeln!(md, "## Designs\n");
    let _ = writeln!(md, "| preset | placement | solver status | certified | iterations | time (s) | worst-case deviation from the reference assist (A) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    md.push_str(&t.designs);
    let _ = writeln!(md, "\n## Runs\n");
    let _ = writeln!(md, "| preset | controller | f (Hz) | disturbances | delay (ms) | amplitude ratio | phase lag (deg) | ripple RMS (N·m) | ripple peak (N·m) | assist ratio | peak current (A) | bounded |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &t.rows {
        let m = &r.m;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:.3} | {:.1} | {:.4} | {:.4} | {:.2} | {:.1} | {} |",
            r.preset,
            r.controller,
            r.freq_hz,
            if r.disturbances { "on" } else { "off" },
            r.io_delay_ms,
            m.amplitude_ratio,
            m.phase_lag_deg,
            m.ripple_rms,
            m.ripple_peak,
            m.assist_ratio,
            m.peak_current,
            if m.bounded { "yes" } else { "**no**" }
        );
    }
    let _ = writeln!(md, "\n## Sampling-rate study\n");
    let _ = writeln!(md, "Mismatch: largest |T_sen - T_sen,ref| over the steady-state window at the shared sample times, relative to the T_d amplitude; \"matches\" means below 1 %.\n");
    let _ = writeln!(md, "| preset | controller | f (Hz) | rate (Hz) | amplitude ratio | phase lag (deg) | ripple RMS (N·m) | mismatch | matches |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    md.push_str(&t.study);
}
