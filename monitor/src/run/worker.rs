//! A campaign worker: one rig (plant, controller, this monitor's ports) kept alive across
//! cells, so that a cell costs its loop and its verdict, not three process starts and a dozen
//! iceoryx2 services (docs/protocol.md, "Cells back to back").
//!
//! A cell goes through four steps over [`Worker`]:
//!
//! 1. **ready the rig**: the first cell (or the first after a failed one) starts plant and
//!    controller as `run_scenario` does, the plant with `--cells`; a later cell sends the plant
//!    a [`CellReset`] with its flags, after restarting the controller when it does not serve
//!    cells ([`restart_needed`]) or the cell names another one;
//! 2. **watch** until the cell's final sample and its answer are in ([`cell_ends`]);
//! 3. **judge**: the summary as a run's, a process still serving counted as having ended
//!    its cell well ([`summary::Exits`]); the run folder only when asked for;
//! 4. a failed cell **tears the rig down**, so that the next one starts clean.
//!
//! A cell's figures are those of the same cell run on a rig of its own, bit for bit in
//! lockstep (`a_campaign_on_workers_equals_one_rig_per_cell`): the plant is rebuilt from the
//! cell's flags by the code that builds it at start, the controller's law is reset as at
//! start, and the watch, tally and verdict are new.

use super::children::{Children, Launch, PlantStart};
use super::summary::{self, Exits};
use super::swaps::Swaps;
use super::watch::Watch;
use super::{
    command_lines, interrupted, join, new_swaps, new_watch, open_recording, open_rig, Ending,
    Publisher, RunOptions, Subs, Summary, Watching, JOIN_TIMEOUT,
};
use crate::record::{Clock, Recorder};
use crate::scenario::{bin_dir, Scenario};
use plant_proc::config::RunConfig;
use rig_vocab::RigError;
use shm_schema::origin::{publisher_pids, subscriber_pids, Origins};
use shm_schema::{CellReset, Rig, Signals};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How long after a cell's final sample the worker waits for its answer before it takes the
/// cell as over (a dropout at the final sample, or a controller that does not answer it).
pub const CELL_LINGER: Duration = Duration::from_millis(200);

/// Whether a worker's cell ends: its final sample is in and answered (nothing of the cell is
/// still on its way, so the next may start), or in for [`CELL_LINGER`] without an answer;
/// the user interrupted; or, before the final sample, a process ended and nothing more
/// arrives (the cell failed). A controller that does not serve cells ends at the final
/// sample: that ends nothing early.
pub fn cell_ends(
    since_final: Option<Duration>,
    final_answered: bool,
    plant_exit: Option<i32>,
    ctrl_exit: Option<i32>,
    interrupted: bool,
    idle: bool,
) -> bool {
    let gone = plant_exit.is_some() || ctrl_exit.is_some();
    since_final.is_some_and(|t| final_answered || t > CELL_LINGER)
        || interrupted
        || (since_final.is_none() && gone && idle)
}

/// Whether the controller must be started anew for the next cell rather than reset: it does
/// not serve cells, it ended, or the cell names another command line.
pub fn restart_needed(serves_cells: bool, running: bool, same_command: bool) -> bool {
    !(serves_cells && running && same_command)
}

/// A live rig of the worker: its ports and its processes.
struct Live {
    rig: Rig,
    subs: Subs,
    kids: Children,
    launch: Launch,
    resets: Publisher<CellReset>,
    /// The controller's command line, and whether it serves cells (EPS_HIL_CELLS).
    ctrl_cmd: Vec<String>,
    serves_cells: bool,
    origins: Origins,
    /// The plant's command line at the rig's start: every cell runs in that process.
    plant_command: Vec<String>,
}

/// One worker of a campaign: cells one after another on one rig.
pub struct Worker {
    instance: String,
    /// Where the processes' stderr goes (plant.log, controller.log).
    logs: PathBuf,
    live: Option<Live>,
    /// Rigs started (1 when every cell reused the first).
    pub starts: u64,
    /// The worker's thread is pinned to one core, and the rigs it starts share it.
    shared_core: bool,
}

impl Worker {
    pub fn new(instance: String, logs: PathBuf, shared_core: bool) -> Self {
        Self { instance, logs, live: None, starts: 0, shared_core }
    }

    /// Runs one cell: the scenario `sc` (lockstep or real time, as it says), its controller
    /// serving cells back to back when `serves_cells`; its run folder goes to `folder` when
    /// given (otherwise only the summary is returned).
    pub fn cell(
        &mut self,
        sc: &Scenario,
        scenario_dir: &Path,
        serves_cells: bool,
        folder: Option<&Path>,
    ) -> Result<Summary, RigError> {
        let params = sc.params()?;
        let bin = bin_dir();
        let super::Lines { plant, ctrl_cmd, signals, bound } =
            command_lines(sc, &bin, scenario_dir, &self.instance)?;
        let started = Instant::now();
        let started_unix_s = super::unix_now();
        // The cell's folder and recording before the rig moves: an error past this point
        // would leave a cell running that nobody watches, whose samples the next would see.
        let clock =
            Clock { epoch_unix_ns: (started_unix_s * 1e9) as u64, period_s: 1.0 / sc.rate_hz };
        let (files, rec) =
            open_folder(folder, clock, (&signals, sc.record.recording(sc.mode, false)))?;
        // 1. ready the rig
        let plant = match self.live.as_mut() {
            Some(live) => live.next_cell(plant, &ctrl_cmd, serves_cells),
            None => self.start(&bin, plant, &ctrl_cmd, serves_cells),
        };
        let plant = match plant {
            Ok(c) => c,
            Err(e) => {
                self.tear_down();
                return Err(e);
            }
        };
        let Some(live) = self.live.as_mut() else {
            return Err(RigError::run("campaign worker: no rig"));
        };
        // 2. watch
        let n = (sc.duration * sc.rate_hz).round() as usize + 1;
        let mut w =
            new_watch(sc, &params, n, live.origins.clone(), rec, (&signals, bound.as_ref()));
        let mut sw = new_swaps(sc, &bin, scenario_dir, files);
        let ready_s = started.elapsed().as_secs_f64();
        live.watch(&mut w, &mut sw);
        let watched_s = started.elapsed().as_secs_f64();
        // 3. judge
        live.kids.poll();
        let exits = live.exits();
        let what = summary::Provenance {
            instance: self.instance.clone(),
            plant,
            controller_command: live.ctrl_cmd.clone(),
            signals,
            started_unix_s,
            started,
        };
        let mut s = summary::build(sc, &params, what, &mut w, sw, exits, interrupted());
        s.recording_stalls = w.rec.as_ref().map_or(0, Recorder::stalls);
        super::judge_checks(sc, &mut s);
        if let Some(rec) = w.rec.take() {
            super::close_recording(rec, &mut w, &mut s);
        }
        tracing::debug!(
            "cell {}: rig ready after {:.1} ms, watched to {:.1} ms, judged by {:.1} ms",
            sc.name,
            ready_s * 1e3,
            watched_s * 1e3,
            started.elapsed().as_secs_f64() * 1e3
        );
        // 4. a failed cell leaves no rig behind for the next
        if !s.failures.is_empty() {
            self.tear_down();
        }
        if let Some(f) = folder {
            super::write_outputs(sc, f, files, &mut s, &w)?;
        }
        Ok(s)
    }

    /// Step 1 of a first cell: the rig opened, plant (serving cells) and controller started
    /// and joined. Returns the plant as started.
    fn start(
        &mut self,
        bin: &Path,
        mut plant: RunConfig,
        ctrl_cmd: &[String],
        serves_cells: bool,
    ) -> Result<PlantStart, RigError> {
        let (rig, own) = open_rig(&self.instance)?;
        let resets = rig
            .resets()?
            .publisher_builder()
            .create()
            .map_err(|e| super::ipc("publish rig/reset", e))?;
        std::fs::create_dir_all(&self.logs)
            .map_err(|e| RigError::run(format!("{}: {e}", self.logs.display())))?;
        let launch = Launch {
            instance: self.instance.clone(),
            logs: Some(self.logs.clone()),
            cpus: None,
            ctrl_cpus: None,
            cells: serves_cells,
            shared_core: self.shared_core,
            said: Default::default(),
        };
        plant.cells = true;
        let (mut kids, started) = Children::start(&launch, bin, &plant, ctrl_cmd)?;
        self.starts += 1;
        let (subs, origins) = match join(own, &mut kids) {
            Ok(j) => j,
            Err(e) => {
                kids.reap();
                return Err(e);
            }
        };
        self.live = Some(Live {
            rig,
            subs,
            kids,
            launch,
            resets,
            ctrl_cmd: ctrl_cmd.to_vec(),
            serves_cells,
            origins,
            plant_command: started.command.clone(),
        });
        Ok(started)
    }

    /// Ends the rig: the plant is told to stop waiting for cells, the controller to make way;
    /// what does not end within 2 s is killed.
    fn tear_down(&mut self) {
        if let Some(mut live) = self.live.take() {
            let stop = shm_schema::RigControl::bare(shm_schema::control::STOP);
            let _ = live.subs.own.controls.send_copy(stop);
            live.kids.terminate_ctrl();
            live.kids.reap();
        }
    }
}

/// What a cell writes: its run folder and recording when `folder` is given, else nothing.
fn open_folder(
    folder: Option<&Path>,
    clock: Clock,
    signals: (&Signals, crate::record::Recording),
) -> Result<(RunOptions<'static>, Option<Recorder>), RigError> {
    let files = RunOptions {
        files: folder.is_some(),
        progress: false,
        allow_any_swap: false,
        live: None,
        scenario_text: "",
    };
    let Some(f) = folder else { return Ok((files, None)) };
    std::fs::create_dir_all(f).map_err(|e| RigError::run(format!("{}: {e}", f.display())))?;
    Ok((files, open_recording(f, clock, signals, files)?))
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.tear_down();
        tracing::debug!("worker {}: {} rig starts", self.instance, self.starts);
    }
}

impl Live {
    /// Step 1 of a later cell: a new controller when [`restart_needed`], then the plant reset
    /// with the cell's run configuration. Returns the plant as it runs the cell.
    fn next_cell(
        &mut self,
        mut plant: RunConfig,
        ctrl_cmd: &[String],
        serves_cells: bool,
    ) -> Result<PlantStart, RigError> {
        let running = self.kids.ctrl_exit.is_none() && self.kids.all_running();
        if restart_needed(self.serves_cells, running, self.ctrl_cmd == ctrl_cmd) {
            self.restart_controller(ctrl_cmd, serves_cells)?;
        }
        plant.controller_pid = Some(self.kids.ctrl.id() as i32);
        plant.monitor_pid = Some(std::process::id() as i32);
        plant.cells = true;
        plant.shared_core = self.launch.shared_core;
        let reset =
            CellReset::new(&plant.to_json(), shm_schema::request_id()).ok_or_else(|| {
                RigError::usage(format!(
                    "the cell's run configuration exceeds the reset's {} bytes",
                    shm_schema::RESET_CONFIG
                ))
            })?;
        self.resets.send_copy(reset).map_err(|e| super::ipc("send rig/reset", e))?;
        Ok(PlantStart { command: self.plant_command.clone(), config: plant })
    }

    /// The controller in charge ended (asked to make way, killed if it does not) and a new
    /// one started and on both services before the plant is reset to it.
    fn restart_controller(
        &mut self,
        ctrl_cmd: &[String],
        serves_cells: bool,
    ) -> Result<(), RigError> {
        self.kids.terminate_ctrl();
        self.rig.clean_stale();
        self.launch.cells = serves_cells;
        self.kids.ctrl = self.launch.spawn(ctrl_cmd, "controller", "controller.log")?;
        self.kids.ctrl_exit = None;
        self.ctrl_cmd = ctrl_cmd.to_vec();
        self.serves_cells = serves_cells;
        let pid = self.kids.ctrl.id() as i32;
        let own = &self.subs.own;
        let t0 = Instant::now();
        while !(publisher_pids(&own.command_service).contains(&pid)
            && subscriber_pids(&own.sample_service).contains(&pid))
        {
            self.kids.poll();
            if self.kids.ctrl_exit.is_some() || t0.elapsed() > JOIN_TIMEOUT {
                return Err(RigError::run(format!(
                    "the controller '{}' did not join the rig",
                    ctrl_cmd.join(" ")
                )));
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        self.origins = Origins::new(Some(pid));
        self.origins.learn(&own.command_service);
        Ok(())
    }

    /// Step 2: the watch of one cell, until [`cell_ends`].
    fn watch(&mut self, w: &mut Watch, sw: &mut Swaps) {
        let Live { rig, subs, kids, launch, .. } = self;
        let mut watching = Watching { rig, subs, kids, launch, w, sw, ending: Ending::Cell };
        watching.until_done(&indicatif::ProgressBar::hidden());
    }

    /// How the processes ended their part of the cell: one still running serves the next.
    fn exits(&mut self) -> Exits {
        let serving = |e: Option<i32>| Some(e.unwrap_or(0));
        Exits {
            plant: serving(self.kids.plant_exit),
            controller: serving(self.kids.ctrl_exit),
            plant_error: self.kids.plant_error(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_ends_once_its_final_sample_is_answered() {
        let ms = Duration::from_millis;
        assert!(cell_ends(Some(ms(0)), true, None, None, false, false), "answered: next cell");
        assert!(!cell_ends(Some(ms(50)), false, None, None, false, true), "answer on its way");
        assert!(cell_ends(Some(ms(250)), false, None, None, false, true), "none comes");
        assert!(!cell_ends(None, false, None, None, false, true), "the cell runs");
        assert!(cell_ends(None, false, Some(1), None, false, true), "the plant failed");
        assert!(!cell_ends(None, false, Some(1), None, false, false), "data still arrives");
        assert!(cell_ends(None, false, None, None, true, false), "interrupted");
    }

    #[test]
    fn the_controller_is_reset_only_when_it_serves_cells_and_the_cell_names_it() {
        assert!(!restart_needed(true, true, true));
        assert!(restart_needed(false, true, true), "it does not serve cells");
        assert!(restart_needed(true, false, true), "it ended");
        assert!(restart_needed(true, true, false), "another controller");
    }
}
