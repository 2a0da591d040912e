//! A rig scenario file (TOML): what `monitor run` starts and how.

use crate::checks::Check;
use crate::swap::SwapPlan;
use plant_proc::discrete::DelayProfile;
use plant_proc::inject::{DelayEvent, DelaySchedule, Fault};
use plant_proc::{Params, RigError};
use serde::Deserialize;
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
    /// "lockstep" or "realtime".
    pub mode: String,
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    pub duration: f64,
    /// Driver torque, as plant-proc --td.
    pub td: String,
    /// Delay of the plant's motor-rack coupling (the paper's placement), as plant-proc --delay.
    pub delay: Option<String>,
    /// Delay of the measurement path (plant to controller), same syntax.
    pub delay_meas: Option<String>,
    /// Delay of the command path (controller to plant), same syntax.
    pub delay_cmd: Option<String>,
    /// Scheduled faults, KIND[:CHANNEL][:VALUE]@START[+DURATION] (docs/protocol.md).
    #[serde(default)]
    pub faults: Vec<String>,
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
    pub delay_events: Vec<String>,
    /// The largest delay the run may switch to (s).
    pub max_delay: Option<f64>,
    /// Real-time deadline sleeping, as plant-proc --timer: "nanosleep", "hybrid", "hybrid:US"
    /// or "spin".
    pub timer: Option<String>,
    /// Pin the monitor to this CPU (the plant's and controller's are their own --cpu flags,
    /// in plant_args and the controller command). On two cores: the controller alone on one,
    /// plant and monitor on the other (README, "Timing").
    pub monitor_cpu: Option<usize>,
    /// Extra plant-proc arguments (watchdog, fallback, limit, cpu, fifo, ...).
    #[serde(default)]
    pub plant_args: Vec<String>,
    pub controller: Controller,
    /// Hot swaps of the controller during a real-time run.
    pub swap: Option<SwapPlan>,
    /// Keep every Nth sample and command for the files and the verdict (long runs); counts,
    /// gaps and latency figures still cover every message.
    #[serde(default = "one")]
    pub record_every: u32,
    /// Pass criteria, "PATH OP VALUE" on summary.json's figures (crate::checks).
    #[serde(default, rename = "checks")]
    pub check_texts: Vec<String>,
    /// The same, parsed by `load`.
    #[serde(skip)]
    pub checks: Vec<Check>,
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
        let (mut s, origin): (Self, String) = load_toml(path)?;
        let bad = |field: &str, why: &str| {
            Err(RigError::usage(format!("{origin}: field '{field}': {why}")))
        };
        if s.mode != "lockstep" && s.mode != "realtime" {
            return bad("mode", "expected \"lockstep\" or \"realtime\"");
        }
        if !(s.rate_hz.is_finite() && s.rate_hz > 0.0 && s.rate_hz <= 50_000.0) {
            return bad("rate_hz", "must lie in (0, 50000]");
        }
        if !(s.duration.is_finite() && s.duration > 0.0) {
            return bad("duration", "must be a positive number of seconds");
        }
        if s.controller.command.is_empty() {
            return bad("controller.command", "must name an executable");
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
            if s.mode != "realtime" {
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
        // Parse what the plant will parse, so that a bad entry names this file and field.
        let check = |field: &str, r: Result<(), RigError>| {
            r.map_err(|e| RigError::usage(format!("{origin}: field '{field}': {}", e.msg)))
        };
        for (field, d) in
            [("delay", &s.delay), ("delay_meas", &s.delay_meas), ("delay_cmd", &s.delay_cmd)]
        {
            if let Some(d) = d {
                check(field, DelayProfile::parse(d).map(drop))?;
            }
        }
        for e in &s.delay_events {
            check("delay_events", DelayEvent::parse(e).map(drop))?;
        }
        for f in &s.faults {
            check("faults", Fault::parse(f).map(drop))?;
        }
        let texts = s.check_texts.clone();
        s.add_checks(&texts)
            .map_err(|e| RigError::usage(format!("{origin}: field 'checks': {e}")))?;
        Ok(s)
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

    /// The controller command with `{bin}` and `{scenario}` expanded.
    pub fn controller_command(&self, bin: &Path, scenario_dir: &Path) -> Vec<String> {
        expand(&self.controller.command, bin, scenario_dir)
    }

    /// The successor's command of a swap, expanded likewise.
    pub fn swap_command(&self, bin: &Path, scenario_dir: &Path) -> Vec<String> {
        match self.swap.as_ref().and_then(|w| w.to.as_ref()) {
            Some(to) => expand(to, bin, scenario_dir),
            None => self.controller_command(bin, scenario_dir),
        }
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
    /// plant-proc arguments for this scenario.
    pub fn plant_args(&self, instance: &str, wait_subscribers: usize) -> Vec<String> {
        let mut a: Vec<String> = vec![
            "run".into(),
            "--instance".into(),
            instance.into(),
            "--preset".into(),
            self.preset.clone(),
            "--mode".into(),
            self.mode.clone(),
            "--td".into(),
            self.td.clone(),
            "--duration".into(),
            self.duration.to_string(),
            "--dt".into(),
            (1.0 / self.rate_hz).to_string(),
            "--seed".into(),
            self.seed.to_string(),
            "--wait-subscribers".into(),
            wait_subscribers.to_string(),
        ];
        for s in &self.set {
            a.push("--set".into());
            a.push(s.clone());
        }
        for (flag, d) in [
            ("--delay", &self.delay),
            ("--delay-meas", &self.delay_meas),
            ("--delay-cmd", &self.delay_cmd),
        ] {
            if let Some(d) = d {
                a.push(flag.into());
                a.push(d.clone());
            }
        }
        for f in &self.faults {
            a.push("--fault".into());
            a.push(f.clone());
        }
        if let Some(t) = self.excitation_end {
            a.push("--td-until".into());
            a.push(t.to_string());
        }
        for e in &self.delay_events {
            a.push("--delay-event".into());
            a.push(e.clone());
        }
        if let Some(m) = self.max_delay {
            a.push("--max-delay".into());
            a.push(m.to_string());
        }
        if let Some(t) = &self.timer {
            a.push("--timer".into());
            a.push(t.clone());
        }
        if self.noise {
            a.push("--noise".into());
        }
        if self.road {
            a.push("--road".into());
        }
        a.extend(self.plant_args.iter().cloned());
        a
    }
}

impl Scenario {
    /// The parameter set the plant runs with.
    pub fn params(&self) -> Result<Params, RigError> {
        Params::resolve(&self.preset, None, &self.set)
    }

    /// The delays the scenario declares, as the plant applies them (its checks passed in load).
    pub fn schedule(&self, p: &Params) -> DelaySchedule {
        let prof = |d: &Option<String>, default: f64| {
            d.as_deref()
                .and_then(|d| DelayProfile::parse(d).ok())
                .unwrap_or(DelayProfile::Constant(default))
        };
        DelaySchedule::new(
            [prof(&self.delay, p.tau), prof(&self.delay_meas, 0.0), prof(&self.delay_cmd, 0.0)],
            self.delay_events.iter().filter_map(|e| DelayEvent::parse(e).ok()).collect(),
        )
    }

    /// The value of a plant-proc flag given in `plant_args`, if any.
    pub fn plant_flag(&self, flag: &str) -> Option<String> {
        let i = self.plant_args.iter().position(|a| a == flag)?;
        self.plant_args.get(i + 1).cloned()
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
    let v = toml::from_str(&text)
        .map_err(|e| RigError::usage(format!("{origin}: {}", e.message().replace('\n', " "))))?;
    Ok((v, origin))
}

/// Folder of the running executable (where plant-proc and ctrl-proc are built beside it).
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
}
