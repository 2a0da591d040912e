//! A campaign spec (TOML): the grid of lockstep runs `monitor campaign` sweeps.

use rig_vocab::RigError;
use serde::Deserialize;
use std::path::Path;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    pub name: String,
    /// The report's title.
    #[serde(default = "default_title")]
    pub title: String,
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Length of every run (s).
    pub duration: f64,
    /// The driver lets go here (s); the verdict judges the rest of the run.
    pub excitation_end: f64,
    /// The slowest decay (1/s) a stable cell's motion may have: the hands-off time must let
    /// such a loop settle before the verdict's final window (rig_analysis::verdict::min_hands_off).
    #[serde(default = "default_slowest_decay")]
    pub slowest_decay: f64,
    /// Amplitude of the sinusoidal driver torque (N·m).
    #[serde(default = "default_amplitude")]
    pub amplitude: f64,
    /// Switching period of the jump profile (s).
    #[serde(default = "default_jump_period")]
    pub jump_period: f64,
    /// How many cells to rerun in real time, spread evenly over the grid.
    #[serde(default)]
    pub realtime_sample: usize,
    /// Parallel lockstep runs, one campaign worker each (default: campaign::default_jobs).
    pub jobs: Option<usize>,
    /// Hold each campaign worker's rig (its monitor side, plant and controller) to one core
    /// of its own, where the loop's two ends take turns (when the workers fill the monitor's
    /// CPU set). Default: true when every controller is the rig's ctrl-proc on this host,
    /// which yields from its first empty poll when told the core is shared; false otherwise,
    /// as a controller that spins while it waits would keep the plant off their shared core
    /// for a time slice per step.
    pub pin_workers: Option<bool>,
    /// Write every lockstep cell's run folder (summary.json, junit.xml, samples.csv,
    /// commands.csv, run.mcap, plots) under lockstep_NNNN/; off: runs.csv rows only.
    #[serde(default)]
    pub cell_folders: bool,
    pub grid: Grid,
    pub controller: Vec<ControllerSpec>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    /// Delay bounds (s).
    pub tau: Vec<f64>,
    /// Rise-rate bounds (s/s); values of 1 and above break the paper's eps < 1 on purpose.
    pub eps: Vec<f64>,
    /// The rising profiles of the (tau, eps) cells, each a map of its own: "saw", "ramp",
    /// "random".
    #[serde(default = "default_profile")]
    pub profile: Vec<String>,
    /// Add a column of jumps (square waves of height tau).
    #[serde(default)]
    pub jump: bool,
    /// Placements, "plant", "measurement", "command", or several joined by '+'.
    pub placement: Vec<String>,
    #[serde(default = "default_freqs")]
    pub freq_hz: Vec<f64>,
    #[serde(default = "default_presets")]
    pub preset: Vec<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    pub name: String,
    /// As in a scenario: `{bin}` the rig's binaries, `{scenario}` the folder of the spec.
    pub command: Vec<String>,
    /// The certificate whose region the maps outline (its placement and eps).
    pub certificate: Option<String>,
    /// Whether the controller serves cells back to back: it stays after a cell's final
    /// sample and resets its state at the next cell's sample 0 (docs/protocol.md, "Cells
    /// back to back"). Default: true for the rig's ctrl-proc, false for any other program,
    /// which a worker then starts anew for every cell.
    pub resets: Option<bool>,
    /// Where the controller runs: `HOST:PORT` of a `rig-bridge serve` agent (as a scenario's
    /// `[controller] host`); absent: on this host. Cells on a worker keep one bridge and one
    /// remote controller, reset between cells like a local one.
    pub host: Option<String>,
}

impl ControllerSpec {
    /// Whether a worker may reset this controller between cells rather than restart it.
    pub fn serves_cells(&self) -> bool {
        self.resets.unwrap_or_else(|| self.is_ctrl_proc())
    }

    fn is_ctrl_proc(&self) -> bool {
        self.command.first().is_some_and(|p| Path::new(p).file_name() == Some("ctrl-proc".as_ref()))
    }
}

impl Spec {
    /// Whether each campaign worker's rig is held to one core (`pin_workers`).
    pub fn pins_workers(&self) -> bool {
        self.pin_workers
            .unwrap_or_else(|| self.controller.iter().all(|c| c.is_ctrl_proc() && c.host.is_none()))
    }
}

fn default_title() -> String {
    "Delay independence on the running rig".into()
}

fn default_rate() -> f64 {
    1000.0
}
fn default_amplitude() -> f64 {
    2.0
}
fn default_jump_period() -> f64 {
    0.1
}
fn default_profile() -> Vec<String> {
    vec!["saw".into()]
}
fn default_freqs() -> Vec<f64> {
    vec![2.0]
}
fn default_presets() -> Vec<String> {
    vec!["realistic".into()]
}

/// A stable cell's motion decays at least this fast (1/s): the certified PDC's is about 4.2
/// (docs/stability.md), so 3 leaves it a margin and asks for 1.8 s of hands-off.
fn default_slowest_decay() -> f64 {
    3.0
}

/// The longest campaign cell (s): a cell of hours is a run, not a cell.
pub const MAX_CELL_S: f64 = 3600.0;
/// The largest driver torque amplitude a campaign may use (N·m): far beyond any hand.
pub const MAX_AMPLITUDE: f64 = 100.0;

/// A field of a spec that is wrong, and why.
type Bad = (&'static str, String);

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

impl Spec {
    /// Reads the spec at `path` and checks every field, each error naming the file and field.
    pub fn load(path: &Path) -> Result<Self, RigError> {
        let (mut s, origin): (Self, String) = crate::scenario::load_toml(path)?;
        let checked = s.check_cells().and_then(|()| s.check_grid());
        let checked = checked.and_then(|()| s.check_controllers(path));
        checked
            .map_err(|(field, why)| RigError::usage(format!("{origin}: field '{field}': {why}")))?;
        Ok(s)
    }

    /// A cell's run: its times, rate, drive and how many run at once.
    fn check_cells(&self) -> Result<(), Bad> {
        let s = self;
        let bad = |field: &'static str, why: String| Err((field, why));
        if !(positive(s.duration) && positive(s.excitation_end) && s.excitation_end < s.duration) {
            return bad("excitation_end", "must lie inside (0, duration)".into());
        }
        if !positive(s.slowest_decay) {
            return bad("slowest_decay", "must be a positive rate in 1/s".into());
        }
        let need = rig_analysis::verdict::min_hands_off(s.slowest_decay)
            .max(2.0 * rig_analysis::verdict::FINAL_WINDOW);
        let hands_off = s.duration - s.excitation_end;
        if hands_off < need {
            return bad(
                "excitation_end",
                format!(
                    "leaves {hands_off} s hands-off; the verdict needs at least {need:.2} s to tell \
                     a loop decaying at {} 1/s (slowest_decay) from a limit cycle",
                    s.slowest_decay
                ),
            );
        }
        if !(positive(s.rate_hz) && s.rate_hz <= 50_000.0) {
            return bad("rate_hz", "must lie in (0, 50000]".into());
        }
        let min = crate::scenario::MIN_PERIODS;
        if s.duration * s.rate_hz < min as f64 {
            return bad("rate_hz", format!("gives a cell fewer than {min} control periods"));
        }
        if s.duration > MAX_CELL_S {
            return bad("duration", format!("must be at most {MAX_CELL_S} s a cell"));
        }
        if !(positive(s.amplitude) && s.amplitude <= MAX_AMPLITUDE) {
            return bad("amplitude", format!("must lie in (0, {MAX_AMPLITUDE}] N·m"));
        }
        if s.jobs == Some(0) {
            return bad("jobs", "must be at least 1".into());
        }
        if !positive(s.jump_period) {
            return bad("jump_period", "must be positive".into());
        }
        Ok(())
    }

    /// The grid: delay bounds, rates, profiles, placements, frequencies and presets.
    fn check_grid(&self) -> Result<(), Bad> {
        let g = &self.grid;
        let bad = |field: &'static str, why: String| Err((field, why));
        if g.tau.is_empty() || g.tau.iter().any(|t| !positive(*t)) {
            return bad("grid.tau", "must be a non-empty list of positive delays in s".into());
        }
        let reach = rig_vocab::defaults::MAX_DELAY_LIMIT_S;
        if let Some(t) = g.tau.iter().find(|t| **t > reach || **t >= self.duration) {
            return bad(
                "grid.tau",
                format!(
                    "{t} s: a delay bound must be below the cell's duration and at most {reach} s"
                ),
            );
        }
        if g.eps.iter().any(|e| !positive(*e)) || (g.eps.is_empty() && !g.jump) {
            return bad("grid.eps", "must list positive rates (or set jump = true)".into());
        }
        if g.profile.is_empty()
            || g.profile.iter().any(|p| !["saw", "ramp", "random"].contains(&p.as_str()))
        {
            return bad(
                "grid.profile",
                "expected a list of \"saw\", \"ramp\" and \"random\"".into(),
            );
        }
        if let Some(p) = g.placement.iter().find(|p| super::grid::placements(p).is_none()) {
            return bad(
                "grid.placement",
                format!("'{p}': expected plant, measurement, command or a '+' join"),
            );
        }
        if g.placement.is_empty() || g.freq_hz.iter().any(|f| !positive(*f)) {
            return bad("grid", "needs placements and positive frequencies".into());
        }
        if let Some(p) = g.preset.iter().find(|p| plant_proc::Preset::from_name(p).is_err()) {
            return bad("grid.preset", format!("unknown preset '{p}'"));
        }
        Ok(())
    }

    /// The controllers: each named once, with a command that can start here (or a host it
    /// runs on, made a HOST:PORT endpoint).
    fn check_controllers(&mut self, path: &Path) -> Result<(), Bad> {
        let bad = |field: &'static str, why: String| Err((field, why));
        let all = &self.controller;
        if all.is_empty() || all.iter().any(|c| c.command.is_empty()) {
            return bad("controller", "needs at least one [[controller]] with a command".into());
        }
        for (i, c) in all.iter().enumerate() {
            if all[..i].iter().any(|o| o.name == c.name) {
                return bad("controller.name", format!("'{}' names two controllers", c.name));
            }
            if c.host.is_none() {
                let dir = crate::scenario::folder_of(path).display().to_string();
                let bin = crate::scenario::bin_dir().display().to_string();
                let program = c.command[0].replace("{bin}", &bin).replace("{scenario}", &dir);
                if let Err(why) = crate::scenario::executable(&program) {
                    return bad("controller.command", format!("{}: {why}", c.name));
                }
            }
        }
        for c in &mut self.controller {
            if let Some(h) = &c.host {
                match rig_vocab::endpoint::endpoint(h) {
                    Ok(e) => c.host = Some(e),
                    Err(why) => return bad("controller.host", format!("{}: {why}", c.name)),
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::Spec;

    fn spec(extra: &str, controllers: &str) -> Spec {
        let text = format!(
            "name = \"t\"\nduration = 5\nexcitation_end = 2\n{extra}\n\
             [grid]\ntau = [0.01]\neps = [0.5]\nplacement = [\"measurement\"]\n{controllers}"
        );
        toml::from_str(&text).unwrap()
    }

    const CTRL_PROC: &str =
        "[[controller]]\nname = \"pdc\"\ncommand = [\"{bin}/ctrl-proc\", \"run\"]\n";
    const PYTHON: &str = "[[controller]]\nname = \"py\"\ncommand = [\"python3\", \"c.py\"]\n";
    const REMOTE: &str =
        "[[controller]]\nname = \"far\"\ncommand = [\"ctrl-proc\", \"run\"]\nhost = \"10.0.0.2:7447\"\n";

    #[test]
    fn workers_are_pinned_by_default_only_when_every_controller_is_a_local_ctrl_proc() {
        assert!(spec("", CTRL_PROC).pins_workers());
        assert!(!spec("", &format!("{CTRL_PROC}{PYTHON}")).pins_workers());
        assert!(!spec("", REMOTE).pins_workers());
        assert!(spec("pin_workers = true", PYTHON).pins_workers());
        assert!(!spec("pin_workers = false", CTRL_PROC).pins_workers());
    }
}
