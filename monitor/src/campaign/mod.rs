//! `monitor campaign --spec FILE`: a grid of lockstep rig runs in parallel, a CSV of every
//! run, stability maps, a real-time recheck of a sample of cells, and a report
//! (docs/delay-independence.md is one).
//!
//! A campaign is a [`Plan`] (the spec, its certificates' coverage, the cells) that runs whole
//! or as a [`Shard`] (`--shard K/N`: every N-th cell from the K-th, and the real-time rechecks
//! among them), writing its rows and a `shard.json`; [`merge`] joins the N shard folders
//! into what the whole run writes: runs.csv, realtime.csv, junit.xml, the maps and the report.

pub mod grid;
pub mod heatmap;
pub mod report;
pub mod spec;

use crate::run::worker::Worker;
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
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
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
    /// The fraction of periods whose loop delay was within the controller's certificate's h
    /// (summary.json `certificate.coverage`; empty for a controller without a delay bound).
    pub certificate_coverage: Option<f64>,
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
            certificate_coverage: None,
            wall_s: wall,
            error: String::new(),
        };
        match r {
            Ok(s) if !s.failures.is_empty() => row.error = s.failures.join("; "),
            Ok(s) => match &s.verdict {
                None => row.error = "no verdict: the plant is not the EPS".into(),
                Some(v) => {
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
                    row.certificate_coverage = s.certificate.as_ref().map(|c| c.coverage);
                }
            },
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
    /// Run only this slice of the cells (its rows and shard.json; no report).
    pub shard: Option<Shard>,
    /// Start a rig of its own for every lockstep cell instead of resetting a worker's
    /// (slower; the same rows: `a_campaign_on_workers_equals_one_rig_per_cell`).
    pub rig_per_cell: bool,
}

/// The K-th of N deterministic slices of a campaign (`--shard K/N`, 1 <= K <= N): the cells
/// at positions K-1, K-1+N, K-1+2N, ... of the grid, so that every slice gets cells from
/// the whole grid (the heavy ones are not all in one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("'{s}': expected K/N with 1 <= K <= N, e.g. 2/8");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (usize, usize) =
            (k.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if k == 0 || k > n {
            return Err(bad());
        }
        Ok(Self { k, n })
    }
}

impl Shard {
    /// Whether the cell at `position` in the grid is this slice's.
    pub fn holds(self, position: usize) -> bool {
        position % self.n == self.k - 1
    }
}

/// What a shard folder records beside its rows, for `merge`: which slice, of which spec
/// (its text, so that shards of an edited spec are never joined), of how many cells.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct ShardInfo {
    pub shard: Shard,
    pub spec_path: PathBuf,
    pub spec_text: String,
    pub cells: usize,
    pub wall_s: f64,
    /// The SHA-256 of each file the shard wrote (runs.csv, realtime.csv), hex: a merge
    /// refuses a file that is not what the shard wrote.
    #[serde(default)]
    pub digests: std::collections::BTreeMap<String, String>,
    /// Set when the shard was interrupted: its rows are not its slice, and merge refuses it.
    #[serde(default)]
    pub interrupted: Option<Interrupted>,
}

/// The files of a shard that merge reads, each with its digest in shard.json.
const SHARD_FILES: [&str; 2] = ["runs.csv", "realtime.csv"];

/// SHA-256 of a file, hex.
fn digest(path: &Path) -> Result<String, RigError> {
    use sha2::Digest as _;
    let bytes =
        std::fs::read(path).map_err(|e| RigError::usage(format!("{}: {e}", path.display())))?;
    Ok(sha2::Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect())
}

/// The first field in which a row read back differs from what its cell would have written
/// (the cell's identity: what ran, not what was found), or None.
fn row_mismatch(row: &Row, cell: &Cell, spec: &Spec, mode: Mode) -> Option<&'static str> {
    let e = Row::new(cell, spec, mode, &Err(RigError::run("")), 0.0);
    let same = |a: f64, b: f64| a == b || (a.is_nan() && b.is_nan());
    [
        ("controller", row.controller == e.controller),
        ("placement", row.placement == e.placement),
        ("profile", row.profile == e.profile),
        ("tau_s", same(row.tau_s, e.tau_s)),
        ("eps", same(row.eps, e.eps)),
        ("freq_hz", same(row.freq_hz, e.freq_hz)),
        ("preset", row.preset == e.preset),
        ("mode", row.mode == e.mode),
        ("certified", row.certified == e.certified),
    ]
    .into_iter()
    .find(|(_, ok)| !ok)
    .map(|(f, _)| f)
}

/// A campaign before any run: its spec, its certificates' coverage and its cells.
pub struct Plan {
    pub spec: Spec,
    pub spec_dir: PathBuf,
    pub coverage: Vec<Option<Coverage>>,
    pub cells: Vec<Cell>,
}

impl Plan {
    pub fn load(spec_path: &Path) -> Result<Self, RigError> {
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
        Ok(Self { spec, spec_dir, coverage, cells })
    }

    /// The cells rerun in real time: evenly spread over the grid, each pick shifted
    /// differently inside its stride, so that the sample covers other delays and rates than
    /// one fixed column.
    fn realtime_picks(&self) -> Vec<Cell> {
        let cells = &self.cells;
        let k = self.spec.realtime_sample.min(cells.len());
        let stride = cells.len() / k.max(1);
        (0..k).map(|i| cells[i * stride + (i * 13 + 5) % stride.max(1)].clone()).collect()
    }
}

pub struct Outcome {
    pub rows: Vec<Row>,
    pub realtime: Vec<(Row, Row)>,
    pub wall_s: f64,
    /// Ctrl-C or SIGTERM ended the campaign: `rows` are the cells done before it (the cells
    /// running then were abandoned), of `cells` in all.
    pub interrupted: Option<Interrupted>,
}

/// How far an interrupted campaign got.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct Interrupted {
    /// Cells whose rows were kept.
    pub done: usize,
    /// Cells this run (or shard) was to run.
    pub of: usize,
}

/// How the cells of one mode run: on `jobs` campaign workers, each a rig reset from cell to
/// cell ([`Worker`]), or on a rig of their own each (`run_scenario`), `jobs` side by side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rigs {
    Workers,
    PerCell,
}

/// What one mode's cells need besides the cells.
struct Batch<'a> {
    spec: &'a Spec,
    spec_dir: &'a Path,
    out: &'a Path,
    mode: Mode,
    jobs: usize,
    rigs: Rigs,
}

impl Batch<'_> {
    /// Every cell, each a row; the rows sorted by cell.
    fn run(&self, cells: &[Cell], bar: &ProgressBar) -> Vec<Row> {
        let next = AtomicUsize::new(0);
        let rows: Mutex<Vec<Row>> = Mutex::new(Vec::with_capacity(cells.len()));
        let pin = self.rigs == Rigs::Workers && self.spec.pins_workers();
        let cpus = pinned_cpus(pin, self.jobs, shm_schema::os::own_cpus());
        std::thread::scope(|s| {
            for j in 0..self.jobs.max(1) {
                let (next, rows, cpus) = (&next, &rows, &cpus);
                s.spawn(move || {
                    // The worker's plant and controller inherit its set.
                    let pinned = shm_schema::os::pin(worker_cpu(j, cpus), "campaign worker");
                    let mut worker = (self.rigs == Rigs::Workers).then(|| {
                        let instance = format!("c{}-w{j}-{}", std::process::id(), self.mode);
                        Worker::new(instance, self.out.join(format!("worker_{j}")), pinned)
                    });
                    loop {
                        let i = next.fetch_add(1, Ordering::SeqCst);
                        let Some(cell) = cells.get(i) else { break };
                        if crate::run::interrupted() {
                            break;
                        }
                        let t0 = Instant::now();
                        let r = self.cell(cell, worker.as_mut());
                        if crate::run::interrupted() {
                            // Abandoned: an interrupted cell's row would be a failure it
                            // never had.
                            break;
                        }
                        let row =
                            Row::new(cell, self.spec, self.mode, &r, t0.elapsed().as_secs_f64());
                        if let Ok(mut v) = rows.lock() {
                            v.push(row);
                        }
                        bar.inc(1);
                    }
                });
            }
        });
        let mut v = rows.into_inner().unwrap_or_default();
        v.sort_by_key(|r| r.id);
        v
    }

    /// One cell, on the worker when there is one.
    fn cell(&self, cell: &Cell, worker: Option<&mut Worker>) -> Result<Summary, RigError> {
        let sc = cell.scenario(self.spec, self.mode);
        let dir = self.out.join(format!("{}_{:04}", self.mode, cell.id));
        let folders = self.spec.cell_folders;
        match worker {
            Some(w) => {
                let serves = self.spec.controller[cell.controller].serves_cells();
                w.cell(&sc, self.spec_dir, serves, folders.then_some(dir.as_path()))
            }
            None => run_scenario(
                &sc,
                self.spec_dir,
                &dir,
                RunOptions {
                    files: folders,
                    progress: false,
                    allow_any_swap: false,
                    live: None,
                    scenario_text: "",
                },
            ),
        }
    }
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
    if let Some(i) = o.interrupted {
        let mut st = TestCaseStatus::non_success(NonSuccessKind::Failure);
        st.set_message(interrupted_line(i));
        let mut case = TestCase::new("campaign", st);
        case.set_classname(name);
        suite.add_test_case(case);
    }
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

/// What an interrupted campaign says of itself (report, junit.xml, the command's error).
pub fn interrupted_line(i: Interrupted) -> String {
    format!(
        "interrupted (Ctrl-C or SIGTERM) after {} of {} cells; the cells running then were \
         abandoned, the rest never ran",
        i.done, i.of
    )
}

/// Runs the campaign of `spec_path`, whole or the slice `opts.shard`.
pub fn run(spec_path: &Path, opts: &Options) -> Result<Outcome, RigError> {
    let plan = Plan::load(spec_path)?;
    std::fs::create_dir_all(&opts.out)
        .map_err(|e| RigError::usage(format!("--out {}: {e}", opts.out.display())))?;
    // Before any worker starts: SIGTERM is how a batch scheduler ends a job at its limit, and
    // the cells done by then are kept.
    crate::run::catch_signals();
    let jobs = jobs(&plan.spec, opts);
    let mine: Vec<Cell> = plan
        .cells
        .iter()
        .enumerate()
        .filter(|(i, _)| opts.shard.is_none_or(|s| s.holds(*i)))
        .map(|(_, c)| c.clone())
        .collect();
    let bar = ProgressBar::new(mine.len() as u64).with_style(
        ProgressStyle::with_template(
            "campaign {bar:40} {pos}/{len} runs, {elapsed} elapsed, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let t0 = Instant::now();
    let rigs = if opts.rig_per_cell { Rigs::PerCell } else { Rigs::Workers };
    let lockstep = Batch {
        spec: &plan.spec,
        spec_dir: &plan.spec_dir,
        out: &opts.out,
        mode: Mode::Lockstep,
        jobs,
        rigs,
    };
    let rows = lockstep.run(&mine, &bar);
    bar.finish();
    let wall_s = t0.elapsed().as_secs_f64();
    // Real-time recheck, one run at a time so that the runs do not disturb each other.
    let picked: Vec<Cell> =
        plan.realtime_picks().into_iter().filter(|c| mine.iter().any(|m| m.id == c.id)).collect();
    let rbar = ProgressBar::new(picked.len() as u64).with_style(
        ProgressStyle::with_template("real-time recheck {bar:40} {pos}/{len}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    // On a rig of their own each: a real-time recheck runs as `monitor run` would run it.
    let realtime = Batch { mode: Mode::Realtime, jobs: 1, rigs: Rigs::PerCell, ..lockstep };
    let rt = if crate::run::interrupted() { Vec::new() } else { realtime.run(&picked, &rbar) };
    rbar.finish();
    let interrupted = crate::run::interrupted()
        .then_some(Interrupted { done: rows.len() + rt.len(), of: mine.len() + picked.len() });
    let outcome = Outcome { realtime: pair(&rows, rt), rows, wall_s, interrupted };
    match opts.shard {
        Some(shard) => {
            write_rows(&opts.out, &outcome)?;
            let digests = SHARD_FILES
                .iter()
                .map(|f| Ok((f.to_string(), digest(&opts.out.join(f))?)))
                .collect::<Result<_, RigError>>()?;
            let info = ShardInfo {
                shard,
                spec_path: std::fs::canonicalize(spec_path).unwrap_or(spec_path.into()),
                spec_text: std::fs::read_to_string(spec_path).unwrap_or_default(),
                cells: plan.cells.len(),
                wall_s,
                digests,
                interrupted: outcome.interrupted,
            };
            let p = opts.out.join("shard.json");
            let text = serde_json::to_string_pretty(&info).unwrap_or_default();
            crate::run::write_atomic(&p, text.as_bytes())
                .map_err(|e| RigError::run(format!("{}: {e}", p.display())))?;
        }
        None => finish(&plan, &outcome, opts, jobs)?,
    }
    Ok(outcome)
}

/// Lockstep runs side by side: `--jobs`, else the spec's, else [`default_jobs`].
fn jobs(spec: &Spec, opts: &Options) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let one_per_core = opts.rig_per_cell || spec.pins_workers();
    opts.jobs.or(spec.jobs).unwrap_or_else(|| default_jobs(cores, one_per_core))
}

/// One run per core for a rig per cell (which also waits on process starts, which overlap)
/// and for workers held to a core each, whose loop's two ends take turns on it. Unpinned
/// workers, one per two cores: each end then polls on a core of its own while the other
/// works, so two such loops on two cores ran no faster together than one alone
/// (docs/performance.md, "Campaign throughput").
pub fn default_jobs(cores: usize, one_per_core: bool) -> usize {
    if one_per_core {
        cores.max(1)
    } else {
        (cores / 2).max(1)
    }
}

/// The CPUs campaign workers hold their rigs to: the monitor's whole set when the spec pins
/// workers and they are enough to fill it; none otherwise. Fewer workers than CPUs stay
/// unpinned, since they would all take the set's first CPUs, and so would every other
/// campaign started alike beside them (GNU parallel's shards of `--jobs 1`, the tests).
pub fn pinned_cpus(pin: bool, jobs: usize, set: Vec<usize>) -> Vec<usize> {
    if pin && jobs >= set.len() {
        set
    } else {
        Vec::new()
    }
}

/// The CPU that campaign worker `j` holds its rig to: the j-th of `cpus`, round the set again
/// when workers outnumber them; none when `cpus` is empty (not pinned).
pub fn worker_cpu(j: usize, cpus: &[usize]) -> Option<usize> {
    (!cpus.is_empty()).then(|| cpus[j % cpus.len()])
}

/// Each real-time rerun beside its lockstep row.
fn pair(rows: &[Row], rt: Vec<Row>) -> Vec<(Row, Row)> {
    rt.into_iter()
        .filter_map(|r| rows.iter().find(|l| l.id == r.id).map(|l| (l.clone(), r)))
        .collect()
}

fn write_rows(out: &Path, o: &Outcome) -> Result<(), RigError> {
    write_csv(&out.join("runs.csv"), &o.rows)?;
    let rt_rows: Vec<Row> = o.realtime.iter().map(|(_, r)| r.clone()).collect();
    write_csv(&out.join("realtime.csv"), &rt_rows)
}

/// What a whole campaign writes: runs.csv, realtime.csv, junit.xml, the maps and the report.
fn finish(plan: &Plan, o: &Outcome, opts: &Options, jobs: usize) -> Result<(), RigError> {
    write_rows(&opts.out, o)?;
    let p = opts.out.join("junit.xml");
    crate::run::write_atomic(&p, junit(&plan.spec.name, o).as_bytes())
        .map_err(|e| RigError::run(format!("{}: {e}", p.display())))?;
    report::write(&plan.spec, &plan.coverage, o, opts, jobs)
}

/// A shard's rows and real-time rows, each checked: the files are the ones the shard wrote
/// (their digests), the shard was not interrupted, and every row is a cell of its slice as
/// that cell would have written it.
fn read_shard(d: &Path, info: &ShardInfo, plan: &Plan) -> Result<(Vec<Row>, Vec<Row>), RigError> {
    if let Some(i) = info.interrupted {
        return Err(RigError::usage(format!(
            "{}: the shard was {}: run it again",
            d.display(),
            interrupted_line(i)
        )));
    }
    for f in SHARD_FILES {
        let p = d.join(f);
        let want = info.digests.get(f).ok_or_else(|| {
            RigError::usage(format!("{}: shard.json records no digest of {f}", d.display()))
        })?;
        if digest(&p)? != *want {
            return Err(RigError::usage(format!(
                "{}: not the file the shard wrote (its SHA-256 differs from shard.json's)",
                p.display()
            )));
        }
    }
    let check = |f: &str, rows: Vec<Row>, mode: Mode| -> Result<Vec<Row>, RigError> {
        for r in &rows {
            let p = d.join(f);
            let cell =
                plan.cells.get(r.id).filter(|_| info.shard.holds(r.id)).ok_or_else(|| {
                    RigError::usage(format!(
                        "{}: row of cell {}, which is not in shard {}/{}",
                        p.display(),
                        r.id,
                        info.shard.k,
                        info.shard.n
                    ))
                })?;
            if let Some(field) = row_mismatch(r, cell, &plan.spec, mode) {
                return Err(RigError::usage(format!(
                    "{}: the row of cell {} has a '{field}' that cell never had",
                    p.display(),
                    r.id
                )));
            }
        }
        Ok(rows)
    };
    let rows = check("runs.csv", read_csv(&d.join("runs.csv"))?, Mode::Lockstep)?;
    let rt = check("realtime.csv", read_csv(&d.join("realtime.csv"))?, Mode::Realtime)?;
    Ok((rows, rt))
}

fn read_csv(path: &Path) -> Result<Vec<Row>, RigError> {
    let err = |e: &dyn std::fmt::Display| RigError::usage(format!("{}: {e}", path.display()));
    let mut r = csv::Reader::from_path(path).map_err(|e| err(&e))?;
    r.deserialize().map(|row| row.map_err(|e| err(&e))).collect()
}

/// `monitor campaign merge`: the shard folders `dirs` of one spec joined into what the whole
/// campaign writes, in `opts.out`. Every slice 1..N must be there once, all of the same spec
/// text (`spec`, else the one the first shard ran), and together hold every cell once.
/// The campaign's wall time is the longest shard's (they ran side by side).
pub fn merge(dirs: &[PathBuf], spec: Option<&Path>, opts: &Options) -> Result<Outcome, RigError> {
    let infos: Vec<ShardInfo> = dirs
        .iter()
        .map(|d| {
            let p = d.join("shard.json");
            let text = std::fs::read_to_string(&p).map_err(|e| {
                RigError::usage(format!("{}: {e} (not a shard folder?)", p.display()))
            })?;
            serde_json::from_str(&text)
                .map_err(|e| RigError::usage(format!("{}: {e}", p.display())))
        })
        .collect::<Result<_, _>>()?;
    let first = infos.first().ok_or_else(|| RigError::usage("merge: no shard folder given"))?;
    let spec_path = spec.map_or(first.spec_path.clone(), Path::to_path_buf);
    let text = std::fs::read_to_string(&spec_path)
        .map_err(|e| RigError::usage(format!("{}: {e}", spec_path.display())))?;
    let n = first.shard.n;
    for (d, i) in dirs.iter().zip(&infos) {
        if i.spec_text != text {
            return Err(RigError::usage(format!(
                "{}: ran another spec than {} (edited since?)",
                d.display(),
                spec_path.display()
            )));
        }
        if i.shard.n != n {
            return Err(RigError::usage(format!(
                "{}: shard {}/{} of another split than /{n}",
                d.display(),
                i.shard.k,
                i.shard.n
            )));
        }
    }
    for k in 1..=n {
        let have = infos.iter().filter(|i| i.shard.k == k).count();
        if have != 1 {
            return Err(RigError::usage(format!(
                "merge: shard {k}/{n} given {have} times (each of 1..{n} once)"
            )));
        }
    }
    let plan = Plan::load(&spec_path)?;
    let mut rows = Vec::new();
    let mut rt = Vec::new();
    for (d, info) in dirs.iter().zip(&infos) {
        let (mine, theirs) = read_shard(d, info, &plan)?;
        rows.extend(mine);
        rt.extend(theirs);
    }
    rows.sort_by_key(|r| r.id);
    rt.sort_by_key(|r| r.id);
    let picks: Vec<usize> = plan.realtime_picks().iter().map(|c| c.id).collect();
    let rt_ids: Vec<usize> = rt.iter().map(|r| r.id).collect();
    if rt_ids != picks {
        return Err(RigError::usage(format!(
            "merge: the shards' real-time rechecks are cells {rt_ids:?}, the spec picks {picks:?}"
        )));
    }
    let ids: Vec<usize> = rows.iter().map(|r| r.id).collect();
    let expected: Vec<usize> = plan.cells.iter().map(|c| c.id).collect();
    if ids != expected {
        return Err(RigError::usage(format!(
            "merge: the shards hold {} rows for the spec's {} cells (a shard that did not finish?)",
            ids.len(),
            expected.len()
        )));
    }
    std::fs::create_dir_all(&opts.out)
        .map_err(|e| RigError::usage(format!("--out {}: {e}", opts.out.display())))?;
    let wall_s = infos.iter().map(|i| i.wall_s).fold(0.0, f64::max);
    let outcome = Outcome { realtime: pair(&rows, rt), rows, wall_s, interrupted: None };
    finish(&plan, &outcome, opts, jobs(&plan.spec, opts))?;
    Ok(outcome)
}

#[cfg(test)]
mod tests {
    use super::{default_jobs, pinned_cpus, worker_cpu};

    #[test]
    fn one_run_per_core_when_each_has_its_own_and_an_unpinned_worker_per_two() {
        assert_eq!([1, 2, 3, 8].map(|c| default_jobs(c, false)), [1, 1, 1, 4]);
        assert_eq!([1, 2, 8].map(|c| default_jobs(c, true)), [1, 2, 8]);
    }

    #[test]
    fn workers_are_pinned_only_when_asked_and_enough_to_fill_the_set() {
        assert_eq!(pinned_cpus(true, 2, vec![0, 1]), [0, 1]);
        assert_eq!(pinned_cpus(true, 3, vec![0, 1]), [0, 1]);
        assert_eq!(pinned_cpus(true, 1, vec![4]), [4]);
        assert!(pinned_cpus(true, 1, vec![0, 1]).is_empty());
        assert!(pinned_cpus(false, 2, vec![0, 1]).is_empty());
    }

    #[test]
    fn workers_take_the_monitors_cpus_in_turn() {
        let cpus = [2, 5, 7];
        assert_eq!([0, 1, 2, 3, 4].map(|j| worker_cpu(j, &cpus)), [2, 5, 7, 2, 5].map(Some));
        assert_eq!(worker_cpu(0, &[]), None);
    }
}
