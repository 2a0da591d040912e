//! `monitor campaign --spec FILE`: a grid of lockstep rig runs in parallel, a CSV of every
//! run, stability maps, a real-time recheck of a sample of cells, and a report
//! (docs/delay-independence.md is one).

pub mod grid;
pub mod heatmap;
pub mod report;
pub mod spec;

use crate::run::{run_scenario, RunOptions, Summary};
use grid::{Cell, Coverage};
use indicatif::{ProgressBar, ProgressStyle};
use rig_analysis::verdict::Class;
use rig_vocab::{Mode, RigError};
use serde::Serialize;
use spec::Spec;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// One row of runs.csv.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub id: usize,
    pub controller: String,
    pub placement: String,
    pub profile: String,
    pub tau_s: f64,
    /// The rise-rate column ("inf" for jumps).
    pub eps: f64,
    pub freq_hz: f64,
    pub preset: String,
    pub mode: Mode,
    /// stable, limit-cycle, unstable, bounded, or error.
    pub class: String,
    pub certified: String,
    pub peak_theta_c: f64,
    pub speed_excited: f64,
    pub speed_final: f64,
    pub settle_time_s: Option<f64>,
    pub decay_rate: Option<f64>,
    pub ripple_rms: f64,
    pub delay_mismatches: u64,
    pub sample_gaps: u64,
    pub overruns: u64,
    /// Periods on the watchdog's fallback (real time: answers that missed their window).
    pub fallback_periods: u64,
    /// The round trip's p99.99 (µs): plant publish to command received, from summary.json.
    pub round_trip_p9999_us: f64,
    pub wall_s: f64,
    pub error: String,
}

impl Row {
    fn new(cell: &Cell, spec: &Spec, mode: Mode, r: &Result<Summary, RigError>, wall: f64) -> Self {
        let mut row = Self {
            id: cell.id,
            controller: spec.controller[cell.controller].name.clone(),
            placement: cell.placement.clone(),
            profile: cell.profile.kind().into(),
            tau_s: cell.tau,
            eps: cell.eps,
            freq_hz: cell.freq,
            preset: cell.preset.clone(),
            mode,
            class: "error".into(),
            certified: cell.certified.map_or("n/a".into(), |c| c.to_string()),
            peak_theta_c: f64::NAN,
            speed_excited: f64::NAN,
            speed_final: f64::NAN,
            settle_time_s: None,
            decay_rate: None,
            ripple_rms: f64::NAN,
            delay_mismatches: 0,
            sample_gaps: 0,
            overruns: 0,
            fallback_periods: 0,
            round_trip_p9999_us: f64::NAN,
            wall_s: wall,
            error: String::new(),
        };
        match r {
            Ok(s) if s.failures.is_empty() => {
                let v = &s.verdict;
                row.class = class_name(v.class).into();
                row.peak_theta_c = v.peak_theta_c;
                row.speed_excited = v.speed_excited;
                row.speed_final = v.speed_final;
                row.settle_time_s = v.settle_time;
                row.decay_rate = v.decay_rate;
                row.ripple_rms = v.ripple_rms;
                row.delay_mismatches = s.delay_check.mismatches;
                row.sample_gaps = s.sample_gaps;
                row.overruns = s.overruns;
                row.fallback_periods = s.fallback_periods;
                row.round_trip_p9999_us = s.round_trip_ns.p99_99 as f64 * 1e-3;
            }
            Ok(s) => row.error = s.failures.join("; "),
            Err(e) => row.error = e.msg.clone(),
        }
        row
    }

    pub fn class(&self) -> Option<Class> {
        match self.class.as_str() {
            "stable" => Some(Class::Stable),
            "limit-cycle" => Some(Class::LimitCycle),
            "unstable" => Some(Class::Unstable),
            "bounded" => Some(Class::Bounded),
            _ => None,
        }
    }
}

pub fn class_name(c: Class) -> &'static str {
    match c {
        Class::Stable => "stable",
        Class::LimitCycle => "limit-cycle",
        Class::Unstable => "unstable",
        Class::Bounded => "bounded",
    }
}

pub struct Options {
    /// The command line as the user gave it, quoted in the report.
    pub command: String,
    pub out: PathBuf,
    /// Also write the report here, with its figures beside it in figures/<spec name>/.
    pub doc: Option<PathBuf>,
    pub jobs: Option<usize>,
}

pub struct Outcome {
    pub rows: Vec<Row>,
    pub realtime: Vec<(Row, Row)>,
    pub wall_s: f64,
}

fn run_cells(
    cells: &[Cell],
    spec: &Spec,
    spec_dir: &Path,
    out: &Path,
    mode: Mode,
    jobs: usize,
    bar: &ProgressBar,
) -> Vec<Row> {
    let next = AtomicUsize::new(0);
    let rows: Mutex<Vec<Row>> = Mutex::new(Vec::with_capacity(cells.len()));
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(cell) = cells.get(i) else { break };
                if crate::run::interrupted() {
                    break;
                }
                let sc = cell.scenario(spec, mode);
                let dir = out.join(format!("{mode}_{:04}", cell.id));
                let t0 = Instant::now();
                let r = run_scenario(
                    &sc,
                    spec_dir,
                    &dir,
                    RunOptions {
                        files: false,
                        progress: false,
                        allow_any_swap: false,
                        live: None,
                        scenario_text: "",
                    },
                );
                let row = Row::new(cell, spec, mode, &r, t0.elapsed().as_secs_f64());
                if let Ok(mut v) = rows.lock() {
                    v.push(row);
                }
                bar.inc(1);
            });
        }
    });
    let mut v = rows.into_inner().unwrap_or_default();
    v.sort_by_key(|r| r.id);
    v
}

fn write_csv(path: &Path, rows: &[Row]) -> Result<(), RigError> {
    let err = |e: &dyn std::fmt::Display| RigError::run(format!("{}: {e}", path.display()));
    let mut w = csv::Writer::from_path(path).map_err(|e| err(&e))?;
    for r in rows {
        w.serialize(r).map_err(|e| err(&e))?;
    }
    w.flush().map_err(|e| err(&e))
}

/// Why a cell fails as a test: its run failed, or its certificate promised stability and
/// the verdict is not stable.
pub fn cell_failure(r: &Row) -> Option<String> {
    if r.class == "error" {
        return Some(format!("the run failed: {}", r.error));
    }
    (r.certified == "true" && r.class != "stable")
        .then(|| format!("certified, but the verdict is {}", r.class))
}

/// The campaign as a JUnit report: a case per lockstep cell (and per real-time recheck).
pub fn junit(name: &str, o: &Outcome) -> String {
    use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};
    let mut suite = TestSuite::new(name);
    suite.set_time(std::time::Duration::from_secs_f64(o.wall_s.max(0.0)));
    let rt = o.realtime.iter().map(|(_, r)| r);
    for r in o.rows.iter().chain(rt) {
        let status = match cell_failure(r) {
            None => TestCaseStatus::success(),
            Some(why) => {
                let mut st = TestCaseStatus::non_success(NonSuccessKind::Failure);
                st.set_message(why);
                st
            }
        };
        let case_name = format!(
            "{} {} {} tau={} eps={} {} Hz {} {}",
            r.controller, r.placement, r.profile, r.tau_s, r.eps, r.freq_hz, r.preset, r.mode
        );
        let mut case = TestCase::new(case_name, status);
        case.set_classname(name)
            .set_time(std::time::Duration::from_secs_f64(r.wall_s.max(0.0)))
            .set_system_out(format!("verdict {}, certified {}", r.class, r.certified));
        suite.add_test_case(case);
    }
    let mut report = Report::new(name);
    report.add_test_suite(suite);
    report.to_string().unwrap_or_default()
}

pub fn run(spec_path: &Path, opts: &Options) -> Result<Outcome, RigError> {
    let spec = Spec::load(spec_path)?;
    let spec_dir = crate::scenario::folder_of(spec_path);
    let expand = |s: &str| s.replace("{scenario}", &spec_dir.display().to_string());
    let coverage: Vec<Option<Coverage>> = spec
        .controller
        .iter()
        .map(|c| {
            let period = 1.0 / spec.rate_hz;
            c.certificate
                .as_deref()
                .map(|f| Coverage::load(Path::new(&expand(f)), period))
                .transpose()
        })
        .collect::<Result<_, _>>()?;
    let cells = grid::cells(&spec, &coverage);
    std::fs::create_dir_all(&opts.out)
        .map_err(|e| RigError::usage(format!("--out {}: {e}", opts.out.display())))?;
    let jobs = opts
        .jobs
        .or(spec.jobs)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let bar = ProgressBar::new(cells.len() as u64).with_style(
        ProgressStyle::with_template(
            "campaign {bar:40} {pos}/{len} runs, {elapsed} elapsed, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let t0 = Instant::now();
    let rows = run_cells(&cells, &spec, &spec_dir, &opts.out, Mode::Lockstep, jobs, &bar);
    bar.finish();
    let wall_s = t0.elapsed().as_secs_f64();
    write_csv(&opts.out.join("runs.csv"), &rows)?;
    // Real-time recheck, one run at a time so that the runs do not disturb each other.
    let k = spec.realtime_sample.min(cells.len());
    // Evenly spread over the grid, each pick shifted differently inside its stride, so that the
    // sample covers other delays and rates than one fixed column.
    let stride = cells.len() / k.max(1);
    let picked: Vec<Cell> =
        (0..k).map(|i| cells[i * stride + (i * 13 + 5) % stride.max(1)].clone()).collect();
    let rbar = ProgressBar::new(picked.len() as u64).with_style(
        ProgressStyle::with_template("real-time recheck {bar:40} {pos}/{len}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let rt = run_cells(&picked, &spec, &spec_dir, &opts.out, Mode::Realtime, 1, &rbar);
    rbar.finish();
    let realtime: Vec<(Row, Row)> = rt
        .into_iter()
        .filter_map(|r| rows.iter().find(|l| l.id == r.id).map(|l| (l.clone(), r)))
        .collect();
    let rt_rows: Vec<Row> = realtime.iter().map(|(_, r)| r.clone()).collect();
    write_csv(&opts.out.join("realtime.csv"), &rt_rows)?;
    if crate::run::interrupted() {
        return Err(RigError::run("campaign interrupted"));
    }
    let outcome = Outcome { rows, realtime, wall_s };
    let p = opts.out.join("junit.xml");
    crate::run::write_atomic(&p, junit(&spec.name, &outcome).as_bytes())
        .map_err(|e| RigError::run(format!("{}: {e}", p.display())))?;
    report::write(&spec, &coverage, &outcome, opts, jobs)?;
    Ok(outcome)
}
