//! A rig scenario file (TOML): what `monitor run` starts and how.

use crate::checks::Check;
use crate::swap::SwapPlan;
use plant_proc::cli::ParamArgs;
use plant_proc::config::{FmuSource, Injections, LoopPolicy, ModelConfig, RunConfig};
use plant_proc::inject::DelaySchedule;
use plant_proc::Params;
use rig_vocab::{defaults, DelayEvent, DelayProfile, FaultSpec, Mode, Placement, RigError};
use serde::Deserialize;
use shm_schema::os::Timer;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Used for the run folder name.
    pub name: String,
    /// Rig instance; default: a name unique to this monitor process.
    pub instance: Option<String>,
    #[serde(default = "default_preset")]
    pub preset: String,
    /// Parameter overrides, "NAME=VALUE".
    #[serde(default)]
    pub set: Vec<String>,
    pub mode: Mode,
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    pub duration: f64,
    /// Driver torque, as plant-proc --td (the EPS's; none for an `[fmu]` plant).
    #[serde(default)]
    pub td: String,
    /// The plant as an FMU instead of the EPS (docs/plants.md).
    pub fmu: Option<FmuTable>,
    /// Delay of the plant's motor-rack coupling (the paper's placement), as plant-proc --delay.
    pub delay: Option<DelayProfile>,
    /// Delay of the measurement path (plant to controller), same syntax.
    pub delay_meas: Option<DelayProfile>,
    /// Delay of the command path (controller to plant), same syntax.
    pub delay_cmd: Option<DelayProfile>,
    /// Scheduled faults, KIND[:CHANNEL][:VALUE]@START[+DURATION] (docs/protocol.md), CH one
    /// of the plant's outputs by name (an `[fmu]` plant's as `fmu.outputs` names them).
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    /// The driver lets go at this simulated time (T_d = 0 after): the hands-off part that the
    /// stability verdict judges (docs/stability.md).
    pub excitation_end: Option<f64>,
    /// Start of the window of the ripple metric (s); default: half the excitation.
    pub ripple_from: Option<f64>,
    #[serde(default)]
    pub noise: bool,
    #[serde(default)]
    pub road: bool,
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Delay changes in simulated time, "T=[PLACEMENT:]SPEC" (deterministic, also in lockstep).
    #[serde(default)]
    pub delay_events: Vec<DelayEvent>,
    /// The largest delay the run may switch to (s).
    pub max_delay: Option<f64>,
    /// Real-time deadline sleeping, as plant-proc --timer: "nanosleep", "hybrid", "hybrid:US"
    /// or "spin".
    pub timer: Option<Timer>,
    /// The plant's integrator sub-step bound (s), as plant-proc --substep.
    pub substep: Option<f64>,
    /// Pin the monitor to this CPU (the plant's is `plant.cpu`, the controller's its own
    /// --cpu flag). On two cores: the controller alone on one, plant and monitor on the
    /// other (docs/performance.md, "Timing").
    pub monitor_cpu: Option<usize>,
    /// The timing layout when the scenario sets none of monitor_cpu, timer and
    /// plant.cpu/fifo/mlock: "auto" (the default: the best the machine allows,
    /// crate::layout) or "none" (everything unpinned).
    #[serde(default)]
    pub layout: crate::layout::Given,
    /// How the plant treats its controller's answers and paces itself (watchdog, fallback,
    /// limit, overrun, answer window, CPU, SCHED_FIFO, mlockall): typed, with plant-proc
    /// run's defaults.
    #[serde(default)]
    pub plant: LoopPolicy,
    /// The untyped plant flags of earlier versions, refused with what replaced them.
    #[serde(default)]
    pub plant_args: Option<toml::Value>,
    pub controller: Controller,
    /// Hot swaps of the controller during a real-time run.
    pub swap: Option<SwapPlan>,
    /// Command lines (as `controller.command`) a live `monitor swap --to` may start, besides
    /// the controller's and the swap plan's successor's.
    #[serde(default)]
    pub swap_to: Vec<Vec<String>>,
    /// Keep every Nth sample and command for the files and the verdict (long runs); counts,
    /// gaps and latency figures still cover every message.
    #[serde(default = "one")]
    pub record_every: u32,
    /// How the samples and commands are recorded (`[record] format`).
    #[serde(default)]
    pub record: RecordTable,
    /// Pass criteria, "PATH OP VALUE" on summary.json's figures (crate::checks).
    #[serde(default, rename = "checks")]
    pub check_texts: Vec<String>,
    /// The same, parsed by `load`.
    #[serde(skip)]
    pub checks: Vec<Check>,
    /// Where it was read from, for messages (the file; a campaign cell: its spec and cell).
    #[serde(skip)]
    pub origin: String,
}

/// The `[record]` table.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordTable {
    /// "csv" (the default: samples.csv, commands.csv), "parquet" (samples.parquet,
    /// commands.parquet instead) or "csv-and-parquet"; run.mcap is always written.
    #[serde(default)]
    pub format: crate::record::Format,
    /// "auto" (the default: after the loop for a lockstep run without a live view),
    /// "streaming" or "after-loop" (docs/run-folder.md, "Recording").
    #[serde(default)]
    pub encode: crate::record::spool::Encode,
}

impl RecordTable {
    /// How a run in `mode`, with a live view or not, records.
    pub fn recording(&self, mode: Mode, live: bool) -> crate::record::Recording {
        let after_loop = self.encode.after_loop(mode == Mode::Lockstep, live);
        crate::record::Recording { format: self.format, after_loop }
    }
}

/// A plant given as an FMU: its file and which variables the loop drives, reads and sets.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmuTable {
    /// The FMU (FMI 2.0 or 3.0 Co-Simulation); a relative path is taken from the scenario's
    /// folder.
    pub file: PathBuf,
    /// The FMU inputs the controller drives, in the order of the command's inputs.
    pub inputs: Vec<String>,
    /// The FMU outputs each sample carries, in order.
    pub outputs: Vec<String>,
    /// Start values of FMU parameters or inputs, by name.
    #[serde(default)]
    pub set: std::collections::BTreeMap<String, f64>,
}

/// The most samples (and as many commands) a run keeps in memory for its files and verdict,
/// about 3.4 GB: longer runs record every Nth (`record_every`).
pub const MAX_RECORDED: u64 = 10_000_000;

/// The folder `{scenario}` stands for: the file's own, "." for a bare file name.
pub fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn one() -> u32 {
    1
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Controller {
    /// The controller's command line: any executable and its arguments. `{bin}` is the
    /// folder of the rig's binaries, `{scenario}` the folder of this file. The rig instance is
    /// passed in the EPS_HIL_INSTANCE environment variable.
    pub command: Vec<String>,
    /// Where the controller runs when not on this host: the endpoint (`HOST:PORT`) of a
    /// `rig-bridge serve` agent there. The command then runs on that host, `{bin}` naming
    /// its rig binaries; so do the swaps' successors (docs/protocol.md, "A controller on
    /// another host").
    #[serde(default)]
    pub host: Option<String>,
}

fn default_preset() -> String {
    "realistic".into()
}
fn default_rate() -> f64 {
    1000.0
}
fn default_seed() -> u64 {
    1
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Self, RigError> {
        Self::load_with(path, &[])
    }

    /// The scenario file with `overrides` ("KEY=VALUE", a TOML value or else a string; KEY
    /// may be dotted, as `controller.command`) applied before it is checked, so an override
    /// is validated like the file's own value. Also returns the effective file.
    pub fn load_with_text(path: &Path, overrides: &[String]) -> Result<(Self, String), RigError> {
        if overrides.is_empty() {
            // Straight from the text: a type error keeps its line and column.
            let (s, origin): (Self, String) = load_toml(path)?;
            let text = std::fs::read_to_string(path).unwrap_or_default();
            return Ok((Self::check(Ok(s), origin)?.in_folder(path), text));
        }
        let (mut table, origin): (toml::Table, String) = load_toml(path)?;
        for o in overrides {
            set_key(&mut table, o)?;
        }
        let text = toml::to_string(&table).unwrap_or_default();
        let s = Self::check(table.try_into(), origin)?;
        Ok((s.in_folder(path), text))
    }

    /// The FMU's path taken from the folder of the scenario file at `path`.
    fn in_folder(mut self, path: &Path) -> Self {
        if let Some(f) = &mut self.fmu {
            if f.file.is_relative() {
                f.file = folder_of(path).join(&f.file);
            }
        }
        self
    }

    pub fn load_with(path: &Path, overrides: &[String]) -> Result<Self, RigError> {
        Self::load_with_text(path, overrides).map(|(s, _)| s)
    }

    /// Every field checked, `origin` naming the file in each error.
    fn check(parsed: Result<Self, toml::de::Error>, origin: String) -> Result<Self, RigError> {
        let mut s = parsed
            .map_err(|e| RigError::usage(format!("{origin} (with --set): {}", e.message())))?;
        let bad = |field: &str, why: &str| {
            Err(RigError::usage(format!("{origin}: field '{field}': {why}")))
        };
        if !(s.rate_hz.is_finite() && s.rate_hz > 0.0 && s.rate_hz <= 50_000.0) {
            return bad("rate_hz", "must lie in (0, 50000]");
        }
        if !(s.duration.is_finite() && s.duration > 0.0) {
            return bad("duration", "must be a positive number of seconds");
        }
        if s.controller.command.is_empty() {
            return bad("controller.command", "must name an executable");
        }
        if let Some(h) = &s.controller.host {
            match rig_vocab::endpoint::endpoint(h) {
                Ok(e) => s.controller.host = Some(e),
                Err(why) => return bad("controller.host", &why),
            }
        }
        if s.record_every == 0 {
            return bad("record_every", "must be at least 1");
        }
        if s.record_every > 1 && s.swap.is_some() {
            return bad(
                "record_every",
                "swaps are measured from every sample: keep record_every = 1",
            );
        }
        if let Some(w) = &s.swap {
            if s.mode != Mode::Realtime {
                return bad("swap", "swaps need mode = \"realtime\" (a lockstep plant waits for the answer to a sample the successor never saw)");
            }
            let last = w.first + w.every * (w.count.max(1) - 1) as f64;
            if !(w.first >= 0.0 && w.every > 0.0 && w.count >= 1 && last < s.duration) {
                return bad(
                    "swap",
                    "needs first >= 0, every > 0, count >= 1 and the last swap inside the run",
                );
            }
            if w.to.as_ref().is_some_and(|t| t.is_empty()) {
                return bad("swap.to", "must name an executable");
            }
        }
        if let Some(e) = s.excitation_end {
            if !(e.is_finite() && e > 0.0 && e < s.duration) {
                return bad("excitation_end", "must lie inside (0, duration)");
            }
        }
        if let Err((field, why)) = s.check_plant().and_then(|()| s.check_values()) {
            return bad(field, &why);
        }
        if s.plant_args.is_some() {
            return bad(
                "plant_args",
                "the plant's options are typed keys of the [plant] table now: watchdog, \
                 fallback, limit, overrun, answer_window, connect_timeout, cpu, fifo, mlock \
                 (docs/scenario.md); substep and timer are top-level keys",
            );
        }
        if let Err((key, why)) = s.plant.check() {
            return bad(&format!("plant.{key}"), &why);
        }
        s.check_reach(&origin)?;
        let texts = s.check_texts.clone();
        s.add_checks(&texts)
            .map_err(|e| RigError::usage(format!("{origin}: field 'checks': {e}")))?;
        s.origin = origin;
        Ok(s)
    }

    /// A driver torque for the EPS, none for an FMU plant (whose inputs the controller drives).
    fn check_plant(&self) -> Result<(), (&'static str, String)> {
        match (&self.fmu, self.td.is_empty()) {
            (None, true) => {
                Err(("td", "missing: the EPS needs a driver torque (as plant-proc --td)".into()))
            }
            (Some(_), false) => Err((
                "td",
                "drives the EPS; an [fmu] plant's inputs come from the controller".into(),
            )),
            _ => Ok(()),
        }
    }

    /// The values the plant would refuse, or memory could not hold: the field and why.
    fn check_values(&self) -> Result<(), (&'static str, String)> {
        let periods = self.duration * self.rate_hz;
        if periods < MIN_PERIODS as f64 {
            return Err((
                "duration",
                format!(
                    "{} s at {} Hz is {periods:.1} control periods; a run needs at least \
                     {MIN_PERIODS}",
                    self.duration, self.rate_hz
                ),
            ));
        }
        if let Ok(p) = self.params() {
            // The plant's own check, made before any process starts: the sub-step it would
            // take at this rate (its default bound) against RK4's stability limit.
            let dt = 1.0 / self.rate_hz;
            let max = self.substep.unwrap_or(plant_proc::discrete::DEFAULT_MAX_SUBSTEP);
            if !(max.is_finite() && max > 0.0) {
                return Err(("substep", "must be a positive number of seconds".into()));
            }
            let h = dt / (dt / max - 1e-9).ceil().max(1.0);
            let limit = plant_proc::discrete::stability::rk4_step_limit(&p);
            if h > limit {
                return Err((
                    "set",
                    format!(
                        "these parameters need an integrator sub-step below {limit:.3e} s \
                         (RK4's stability limit), and the plant's is {h:.3e} s at {} Hz",
                        self.rate_hz
                    ),
                ));
            }
        }
        if let Some(r) = self.ripple_from {
            if !(r.is_finite() && r >= 0.0 && r < self.duration) {
                return Err(("ripple_from", "must lie inside [0, duration)".into()));
            }
        }
        if let Some(m) = self.max_delay {
            if !(m.is_finite() && (0.0..=defaults::MAX_DELAY_LIMIT_S).contains(&m)) {
                let limit = defaults::MAX_DELAY_LIMIT_S;
                return Err(("max_delay", format!("must lie in [0, {limit}] s")));
            }
        }
        let recorded = self.duration * self.rate_hz / self.record_every as f64;
        if recorded > MAX_RECORDED as f64 {
            return Err((
                "duration",
                format!(
                    "duration × rate_hz / record_every = {recorded:.0} recorded samples, more \
                     than the {MAX_RECORDED} the monitor keeps; raise record_every"
                ),
            ));
        }
        if let Some(i) = &self.instance {
            if let Err(e) = shm_schema::services::check_instance(i) {
                return Err(("instance", e.to_string()));
            }
        }
        if self.fmu.is_none() {
            if let Err(e) = plant_proc::signals::DriverTorque::parse(&self.td, self.duration) {
                return Err(("td", e.msg));
            }
        }
        let eps = rig_vocab::state::EPS_OUTPUTS.map(|(n, _)| n);
        let outputs: Vec<&str> = match &self.fmu {
            Some(f) => f.outputs.iter().map(String::as_str).collect(),
            None => eps.to_vec(),
        };
        if let Some(e) = self.faults.iter().find_map(|f| f.resolve(&outputs).err()) {
            return Err(("faults", e.to_string()));
        }
        Ok(())
    }

    /// Every declared delay within the delay lines' reach (`max_delay`, or the plant's default),
    /// as the plant checks it, so that the error names this file's field.
    fn check_reach(&self, origin: &str) -> Result<(), RigError> {
        let p = self.params()?;
        let sched = self.schedule(&p);
        let plant_delay = sched.initial[Placement::Plant as usize].max();
        let max_delay = self.max_delay.unwrap_or(defaults::MAX_DELAY_S);
        for pl in Placement::ALL {
            if sched.max(pl) > max_delay.max(plant_delay) + 1e-12 {
                return Err(RigError::usage(format!(
                    "{origin}: field 'max_delay': the {} delay reaches {} s, beyond max_delay = {max_delay} s",
                    pl.name(),
                    sched.max(pl)
                )));
            }
        }
        Ok(())
    }

    /// Parses pass criteria (the scenario's, or `monitor run --check`) against the form of
    /// summary.json, so that a misspelt figure is refused before the run.
    pub fn add_checks(&mut self, texts: &[String]) -> Result<(), String> {
        let shape = crate::run::Summary::shape();
        for t in texts {
            self.checks.push(Check::parse(t, &shape)?);
        }
        Ok(())
    }

    /// The scenario sets a timing layout of its own.
    pub fn explicit_layout(&self) -> bool {
        let p = &self.plant;
        self.monitor_cpu.is_some()
            || self.timer.is_some()
            || p.cpu.is_some()
            || p.fifo.is_some()
            || p.mlock
    }

    /// The scenario with the layout `c` in its keys (what auto chose, or as it was).
    pub fn with_layout(&self, c: &crate::layout::Chosen) -> Self {
        let mut sc = self.clone();
        if c.layout == "auto" && c.plant_cpu.is_some() {
            sc.monitor_cpu = c.monitor_cpu;
            sc.timer = c.timer.as_deref().and_then(|t| t.parse().ok());
            sc.plant.cpu = c.plant_cpu;
            sc.plant.fifo = c.plant_fifo;
            sc.plant.mlock = c.plant_mlock;
        }
        sc
    }

    /// The controller command with `{bin}` and `{scenario}` expanded.
    pub fn controller_command(&self, bin: &Path, scenario_dir: &Path) -> Vec<String> {
        self.placed(&self.controller.command, bin, scenario_dir)
    }

    /// The command lines a live swap may start: every controller the scenario names.
    pub fn permitted_swaps(&self, bin: &Path, scenario_dir: &Path) -> Vec<Vec<String>> {
        let mut all =
            vec![self.controller_command(bin, scenario_dir), self.swap_command(bin, scenario_dir)];
        all.extend(self.swap_to.iter().map(|c| self.placed(c, bin, scenario_dir)));
        all
    }

    /// The successor's command of a swap, expanded likewise.
    pub fn swap_command(&self, bin: &Path, scenario_dir: &Path) -> Vec<String> {
        match self.swap.as_ref().and_then(|w| w.to.as_ref()) {
            Some(to) => self.placed(to, bin, scenario_dir),
            None => self.controller_command(bin, scenario_dir),
        }
    }

    /// A controller's command line where the scenario runs its controllers: here, expanded;
    /// or on `controller.host`, as this host's `rig-bridge local` with the command for the
    /// agent, whose `{bin}` is the agent's to expand.
    fn placed(&self, cmd: &[String], bin: &Path, scenario_dir: &Path) -> Vec<String> {
        let Some(host) = &self.controller.host else { return expand(cmd, bin, scenario_dir) };
        let dir = scenario_dir.display().to_string();
        let bridge = bin.join("rig-bridge").display().to_string();
        [bridge, "local".into(), "--connect".into(), host.clone(), "--".into()]
            .into_iter()
            .chain(cmd.iter().map(|a| a.replace("{scenario}", &dir)))
            .collect()
    }
}

/// `{bin}` and `{scenario}` in a command line.
fn expand(cmd: &[String], bin: &Path, scenario_dir: &Path) -> Vec<String> {
    cmd.iter()
        .map(|a| {
            a.replace("{bin}", &bin.display().to_string())
                .replace("{scenario}", &scenario_dir.display().to_string())
        })
        .collect()
}

impl Scenario {
    /// The plant's run configuration for this scenario on rig `instance` (the pids of its
    /// controller and monitor are the starter's to add).
    pub fn run_config(&self, instance: &str) -> RunConfig {
        let model = ModelConfig {
            params: ParamArgs { preset: self.preset.clone(), config: None, set: self.set.clone() },
            td: self.td.clone(),
            td_until: self.excitation_end,
            duration: self.duration,
            dt: 1.0 / self.rate_hz,
            substep: self.substep.unwrap_or(plant_proc::discrete::DEFAULT_MAX_SUBSTEP),
            delay: self.delay,
            noise: self.noise,
            road: self.road,
            seed: self.seed,
        };
        let none = DelayProfile::Constant(0.0);
        let fmu = self.fmu.as_ref().map_or_else(Default::default, |f| FmuSource {
            file: Some(f.file.clone()),
            inputs: f.inputs.clone(),
            outputs: f.outputs.clone(),
            set: f.set.iter().map(|(k, v)| (k.clone(), *v)).collect(),
        });
        RunConfig {
            model,
            fmu,
            instance: instance.into(),
            mode: self.mode,
            timer: self.timer.unwrap_or_default(),
            policy: self.plant.clone(),
            inject: Injections {
                delay_meas: self.delay_meas.unwrap_or(none),
                delay_cmd: self.delay_cmd.unwrap_or(none),
                delay_events: self.delay_events.clone(),
                faults: self.faults.clone(),
                max_delay: self.max_delay.unwrap_or(defaults::MAX_DELAY_S),
            },
            controller_pid: None,
            monitor_pid: None,
            announce_schema: None,
            cells: false,
            shared_core: false,
        }
    }
}

impl Scenario {
    /// The parameter set the plant runs with.
    pub fn params(&self) -> Result<Params, RigError> {
        Params::resolve(&self.preset, None, &self.set)
    }

    /// The delays the scenario declares, as the plant applies them.
    pub fn schedule(&self, p: &Params) -> DelaySchedule {
        let none = DelayProfile::Constant(0.0);
        DelaySchedule::new(
            [
                self.delay.unwrap_or(DelayProfile::Constant(p.tau)),
                self.delay_meas.unwrap_or(none),
                self.delay_cmd.unwrap_or(none),
            ],
            self.delay_events.clone(),
        )
    }

    /// The frequency of a sine excitation (for the ripple metric).
    pub fn excitation_freq(&self) -> Option<f64> {
        let mut parts = self.td.split(':');
        match (parts.next(), parts.next(), parts.next()) {
            (Some("sine"), Some(_), Some(f)) => f.parse().ok(),
            _ => None,
        }
    }
}

/// Reads and parses a TOML file (unknown fields refused by the type); errors name the file.
pub fn load_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<(T, String), RigError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| RigError::usage(format!("{origin}: cannot read: {e}")))?;
    let v = toml::from_str(&text).map_err(|e| {
        let why = e.message().replace('\n', " ");
        let why = match did_you_mean(&why) {
            Some(k) => format!("{why} (did you mean `{k}`?)"),
            None => why,
        };
        RigError::usage(match e.span() {
            Some(span) => format!("{origin}: {}: {why}", where_in(&text, span.start)),
            None => format!("{origin}: {why}"),
        })
    })?;
    Ok((v, origin))
}

/// For serde's "unknown field `X`, expected one of `a`, `b`, ...": the expected name nearest
/// to X, when X looks like a slip of it.
fn did_you_mean(message: &str) -> Option<String> {
    let rest = message.strip_prefix("unknown field `")?;
    let (word, rest) = rest.split_once('`')?;
    let known: Vec<&str> = rest.split('`').skip(1).step_by(2).collect();
    rig_vocab::suggest::nearest(word, known).map(str::to_string)
}

/// `--set KEY=VALUE` on a scenario's table: the value read as TOML (`7`, `true`, `[1, 2]`,
/// `"x"`), else taken as a string (`sine:2:2`).
fn set_key(table: &mut toml::Table, assignment: &str) -> Result<(), RigError> {
    let bad = |why: &str| RigError::usage(format!("--set '{assignment}': {why}"));
    let (key, value) = assignment.split_once('=').ok_or_else(|| bad("expected KEY=VALUE"))?;
    let value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(value.into())),
        Err(_) => toml::Value::String(value.into()),
    };
    let mut path: Vec<&str> = key.trim().split('.').collect();
    let last = path.pop().filter(|k| !k.is_empty()).ok_or_else(|| bad("empty key"))?;
    let mut t = table;
    for part in path {
        t = t
            .entry(part)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| bad(&format!("'{part}' is not a table")))?;
    }
    t.insert(last.into(), value);
    Ok(())
}

/// "line L, column C (`the line`)" of byte `at` in `text`: where a TOML error is, with the
/// line itself, so that the message names the key even for a type error.
fn where_in(text: &str, at: usize) -> String {
    let at = at.min(text.len());
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[start..].chars().count() + 1;
    let shown = text[start..].lines().next().unwrap_or("").trim();
    format!("line {line}, column {column} (`{shown}`)")
}

/// Folder of the running executable (where plant-proc and ctrl-proc are built beside it).
/// The fewest control periods a run may have.
pub const MIN_PERIODS: usize = 10;

/// Whether `program` (a command line's first word, expanded) can be started: a path must name
/// an executable file; a bare name must be one on PATH.
pub fn executable(program: &str) -> Result<(), String> {
    use std::os::unix::fs::PermissionsExt as _;
    let runnable = |p: &Path| {
        std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    };
    if program.contains('/') {
        let p = Path::new(program);
        return match std::fs::metadata(p) {
            Err(e) => Err(format!("'{program}': {e}")),
            Ok(_) if runnable(p) => Ok(()),
            Ok(_) => Err(format!("'{program}' is not an executable file")),
        };
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    if std::env::split_paths(&path).any(|d| runnable(&d.join(program))) {
        return Ok(());
    }
    Err(format!("'{program}' is not on PATH"))
}

pub fn bin_dir() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."))
}

#[cfg(test)]
mod tests {
    use super::Scenario;

    /// Every shipped rig scenario loads (the campaign spec and the PID gains are other files).
    #[test]
    fn every_shipped_scenario_loads() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap().flatten() {
            let p = entry.path();
            let text = std::fs::read_to_string(&p).unwrap_or_default();
            if p.extension().is_some_and(|e| e == "toml")
                && text.lines().any(|l| l.trim() == "[controller]")
            {
                if let Err(e) = Scenario::load(&p) {
                    panic!("{}: {}", p.display(), e.msg);
                }
                n += 1;
            }
        }
        assert!(n >= 7, "{n} scenarios found in {}", dir.display());
    }

    /// The keys a file of type `T` accepts, read off its own refusal of an unknown key
    /// (every file type here denies unknown fields and lists the ones it expects).
    fn keys_of<T: serde::de::DeserializeOwned + std::fmt::Debug>() -> Vec<String> {
        let e = toml::from_str::<T>("not_a_key_of_any_file = 1\n").unwrap_err().to_string();
        let refusal = e.lines().find(|l| l.starts_with("unknown field")).unwrap_or("");
        let (_, expected) = refusal.split_once("expected").unwrap_or_else(|| panic!("{e}"));
        expected.split('`').skip(1).step_by(2).map(String::from).collect()
    }

    /// docs/scenario.md lists every key of a scenario, its [controller] and [swap] tables, a
    /// campaign spec, its [grid] and [[controller]] tables, each in a code span.
    #[test]
    fn every_scenario_and_campaign_key_is_documented() {
        use crate::campaign::spec::{ControllerSpec, Grid, Spec};
        use crate::swap::SwapPlan;
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/scenario.md");
        let doc = std::fs::read_to_string(&p).unwrap();
        let tables = [
            ("scenario", keys_of::<Scenario>()),
            ("[controller]", keys_of::<super::Controller>()),
            ("[swap]", keys_of::<SwapPlan>()),
            ("campaign spec", keys_of::<Spec>()),
            ("[grid]", keys_of::<Grid>()),
            ("[[controller]]", keys_of::<ControllerSpec>()),
        ];
        let mut missing = Vec::new();
        for (table, keys) in &tables {
            assert!(!keys.is_empty(), "{table}: {keys:?}");
            missing.extend(
                keys.iter()
                    .filter(|k| !doc.contains(&format!("`{k}`")))
                    .map(|k| format!("{table}: {k}")),
            );
        }
        // The refusal was read whole: the scenario's first and last keys are there.
        assert!(["name", "checks"].iter().all(|k| tables[0].1.iter().any(|x| x == k)));
        assert!(missing.is_empty(), "not in docs/scenario.md: {missing:?}");
    }

    #[test]
    fn a_toml_error_keeps_its_line_column_and_key() {
        let d = std::env::temp_dir().join(format!("scenario-toml-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("bad.toml");
        let head = "name = \"x\"\nmode = \"lockstep\"\n";
        for (body, needle) in [
            ("duration = \"long\"\n", "line 3, column 12 (`duration = \"long\"`)"),
            ("duration = 1.0\nduration = 2.0\n", "line 4, column 1 (`duration = 2.0`)"),
        ] {
            std::fs::write(&p, format!("{head}{body}")).unwrap();
            let e = Scenario::load(&p).unwrap_err().msg;
            assert!(e.contains(needle) && e.contains("bad.toml"), "{e}");
            assert_eq!(e.lines().count(), 1, "{e}");
        }
        let _ = std::fs::remove_dir_all(&d);
    }
}
