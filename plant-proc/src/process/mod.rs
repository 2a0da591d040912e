//! The plant process: any [`PlantSystem`] (the native EPS is the first), the same as offline,
//! paced by a clock (real time) or by the controller's answers (lockstep), talking over the
//! rig's iceoryx2 services. The sample it publishes carries the plant's outputs and the
//! command its inputs, in the order the plant announces on rig/signals before the loop.
//!
//! Sample 0 goes out once the controller (and the monitor) have joined ([`handshake`]); then,
//! sample k out, period k runs in five phases over [`PlantLoop`]:
//!
//! 1. **receive answers** from the controller in charge (others are refused and counted:
//!    `shm_schema::origin`) and **accept or reject** each ([`answer::decide`]) until the
//!    answer to sample k is in or its window closes (lockstep: until it arrives);
//! 2. **watchdog**: no fresh command for `watchdog_periods` periods engages the fallback
//!    ([`watchdog::Applied::watch`]);
//! 3. **pace** (real time): apply the overrun policy and sleep to the period's deadline
//!    ([`pacing::Pacer`]);
//! 4. **controls**: delay changes due by the schedule (simulated time), then live controls,
//!    each answered (applied from t_k, or refused with its reason);
//! 5. **step and publish**: the command path, the plant over [t_k, t_k+1), sample k+1 out.
//!
//! In real time the plant thus computes each period one period ahead of the wall clock, and
//! a command that misses its window is applied one period late. The clock starts when
//! sample 0 is answered: the first receive from a publisher maps its memory (with --mlock,
//! faults all of it in), which must not cost a deadline.
//!
//! A [`Session`] holds the ports: one run, or, for a campaign worker (`--cells`), cell after
//! cell, each waited for with [`Session::next_cell`] (docs/protocol.md, "Cells back to back").

pub mod answer;
pub mod handshake;
pub mod pacing;
mod ports;
pub mod watchdog;

pub use pacing::OverrunPolicy;
pub use watchdog::Fallback;

use crate::inject::injector::apply_due;
use crate::inject::{Command, DelaySchedule, Injector, Observed};
use answer::{Decision, Stamps};
use iceoryx2::identifiers::UniquePublisherId;
use pacing::{Pacer, Wake};
use plant_model::system::PlantSystem;
use ports::Ports;
use rig_vocab::{Mode, Placement, RigError};
use shm_schema::origin::{pid_of, Origins, Pid};
use shm_schema::os::Timer;
use shm_schema::wire::{delay_of, fault_of};
use shm_schema::{control, flags, now_ns, refusal, CtrlCommand, RigControl, RigInfo, Signals};
use std::time::Duration;
use watchdog::Applied;

#[derive(Debug, Clone)]
pub struct ProcessConfig {
    pub instance: String,
    pub mode: Mode,
    pub periods: u64,
    pub timer: Timer,
    pub overrun: OverrunPolicy,
    /// Periods without a fresh command before the fallback engages.
    pub watchdog_periods: u64,
    pub fallback: Fallback,
    /// Commands beyond ±limit are clamped and counted, input by input (the EPS's: A).
    pub limit: rig_vocab::Inputs,
    /// Fraction of the period the plant watches for the answer in real time.
    pub answer_window: f64,
    /// The controller's process (None: the first to join, docs/protocol.md "Handshake").
    pub controller_pid: Option<Pid>,
    /// The monitor's process: sample 0 waits for it; only it may hand the loop over.
    pub monitor_pid: Option<Pid>,
    pub connect_timeout: Duration,
    /// The schema version announced on rig/info (SCHEMA_VERSION but in tests).
    pub schema_version: u32,
    /// Delay changes at given simulated times (s): deterministic in lockstep.
    pub schedule: DelaySchedule,
    /// The controller shares this process's core (a campaign worker's rig): in lockstep, yield
    /// from the first empty poll.
    pub shared_core: bool,
}

/// Periods between deliveries of the rig info to late subscribers.
const INFO_EVERY: u64 = 8;

/// Polls of the command subscriber between two reads of the clock while waiting for an answer.
const CLOCK_EVERY: u32 = 8;

/// Counters of a finished run.
#[derive(Debug, Clone, Default)]
pub struct RunStats {
    pub periods: u64,
    pub overruns: u64,
    pub watchdog_events: u64,
    pub rejected: u64,
    /// Commands lost on the command path (a drop fault).
    pub lost: u64,
    /// Commands answering a sample `watchdog_periods` or more periods old.
    pub late: u64,
    /// Commands refused because another process than the controller in charge sent them.
    pub foreign: u64,
    /// Live delay changes and faults applied.
    pub live_controls: u64,
    pub rejected_controls: u64,
    /// Times a lockstep loop was held for the monitor to catch up (`Ports::hold_for_monitor`).
    pub monitor_holds: u64,
}

/// How long a lockstep plant holds its loop for a monitor that acknowledges nothing before it
/// goes on without it.
const MONITOR_SILENT: Duration = Duration::from_secs(10);

/// Everything one period reads and writes.
struct PlantLoop<'a> {
    cfg: &'a ProcessConfig,
    plant: &'a mut dyn PlantSystem,
    /// The plant's outputs (made once: the loop allocates nothing).
    y: Vec<f64>,
    /// How many inputs the plant has.
    n_u: usize,
    inj: &'a mut Injector,
    ports: &'a mut Ports,
    dt: f64,
    stats: RunStats,
    /// The command in force.
    applied: Applied,
    /// The newest sample an applied command answered.
    last_answered: Option<u64>,
    stamps: Stamps,
    /// The last published sample as the controller saw it, and its publish stamp.
    obs: Observed,
    t_pub: u64,
    pacer: Pacer,
    /// The schedule's next delay event.
    next_event: usize,
    stop_requested: bool,
    /// Whose commands count.
    origins: Origins,
}

/// The plant's side of a rig: its ports, open for one run or for cells back to back
/// (docs/protocol.md, "Cells back to back").
pub struct Session {
    ports: Ports,
    info: RigInfo,
    signals: Signals,
}

/// A plant's signals as the rig announces them, or why they do not fit its messages.
pub fn signals_of(plant: &dyn PlantSystem) -> Result<Signals, RigError> {
    signals_from(plant.outputs(), plant.inputs()).map_err(|e| RigError::usage(e.0))
}

/// The signals of a plant of `outputs` and `inputs`.
pub fn signals_from(
    outputs: &[plant_model::system::Signal],
    inputs: &[plant_model::system::Signal],
) -> Result<Signals, shm_schema::signals::SignalsError> {
    fn pairs(v: &[plant_model::system::Signal]) -> Vec<(&str, &str)> {
        v.iter().map(|s| (s.name.as_str(), s.unit.as_str())).collect()
    }
    Signals::new(pairs(outputs), pairs(inputs))
}

impl Session {
    /// Joins the rig of `cfg` as its plant, announcing its mode, the rate of `plant`'s period
    /// and its signals.
    pub fn open(cfg: &ProcessConfig, plant: &dyn PlantSystem) -> Result<Self, RigError> {
        let info = RigInfo {
            schema_version: cfg.schema_version,
            lockstep: cfg.mode.code(),
            rate_hz: 1.0 / plant.period(),
        };
        let signals = signals_of(plant)?;
        Ok(Self { ports: Ports::open(&cfg.instance, info, &signals)?, info, signals })
    }

    /// Runs the plant process to the end of the run; `inj` sits between the plant and the
    /// controller (measurement and command paths, faults). The run's mode and rate are the
    /// ones the session announced.
    pub fn run(
        &mut self,
        plant: &mut dyn PlantSystem,
        inj: &mut Injector,
        cfg: &ProcessConfig,
    ) -> Result<RunStats, RigError> {
        if signals_of(plant)? != self.signals {
            return Err(RigError::usage(format!(
                "a cell of rig '{}' has other signals than the session announced: a reset cannot change the plant",
                cfg.instance
            )));
        }
        let dt = plant.period();
        if cfg.mode.code() != self.info.lockstep || (1.0 / dt - self.info.rate_hz).abs() > 1e-9 {
            return Err(RigError::usage(format!(
                "a cell of rig '{}' runs in {} at {} Hz: a reset cannot change the mode or rate",
                cfg.instance,
                Mode::from_code(self.info.lockstep).name(),
                self.info.rate_hz
            )));
        }
        let ports = &mut self.ports;
        let controller = wait_for_controller(ports, cfg)?;
        ports.greet_late_joiners();
        let period_ns = (dt * 1e9).round() as u64;
        let mut y = vec![0.0; plant.outputs().len()];
        plant.read(&mut y);
        let t0 = plant.time();
        let obs = inj.observe(0, t0, &y);
        let mut l = PlantLoop {
            cfg,
            plant,
            y,
            n_u: self.signals.inputs.len(),
            inj,
            ports,
            dt,
            stats: RunStats::default(),
            applied: Applied::default(),
            last_answered: None,
            stamps: Stamps::default(),
            obs,
            t_pub: 0,
            pacer: Pacer::new(period_ns, cfg.timer, cfg.overrun),
            next_event: 0,
            stop_requested: false,
            origins: Origins::new(Some(controller)),
        };
        l.origins.learn(&l.ports.command_service);
        l.publish((0, t0), l.mode_flag(), &l.applied.clone(), 0)?;
        for k in 0..cfg.periods {
            let t_k = l.plant.time();
            l.receive_answers(k, t_k)?;
            l.watchdog(k);
            let wake = l.pace(k)?;
            l.controls(t_k);
            let last = l.step_and_publish(k, t_k, wake)?;
            l.stats.periods += 1;
            if last {
                break;
            }
            if k % INFO_EVERY == INFO_EVERY - 1 {
                // Late joiners (a monitor, a swapped-in controller) get the rig info too; a
                // successor cannot answer before it has, so this bounds a hot swap's gap.
                l.ports.greet_late_joiners();
            }
        }
        Ok(l.stats)
    }

    /// After a run's final sample, waits for the monitor's next cell: its run configuration
    /// (JSON, `crate::config::RunConfig`), or
    /// None when the monitor sends STOP instead (or nothing within `cfg.connect_timeout`: the
    /// worker is gone). Commands still waiting answer the finished run and are dropped, so
    /// that none reaches the next.
    pub fn next_cell(&mut self, cfg: &ProcessConfig) -> Result<Option<String>, RigError> {
        let start = std::time::Instant::now();
        let ports = &mut self.ports;
        loop {
            while let Ok(Some(m)) = ports.controls.receive() {
                if m.command == control::STOP {
                    return Ok(None);
                }
            }
            if let Ok(Some(r)) = ports.resets.receive() {
                let sender = pid_of(&ports.reset_service, r.header().publisher_id());
                if cfg.monitor_pid.is_some() && sender == cfg.monitor_pid {
                    while let Ok(Some(_)) = ports.commands.receive() {
                        ports.commands_received += 1;
                    }
                    return Ok(Some(r.config()));
                }
            }
            if start.elapsed() > cfg.connect_timeout {
                return Ok(None);
            }
            // A controller started for the next cell needs the rig info before it can join.
            ports.greet_late_joiners();
            std::thread::sleep(Duration::from_micros(100));
        }
    }
}

/// Runs the plant process to the end of one run (a [`Session`] of its own).
pub fn run(
    plant: &mut dyn PlantSystem,
    inj: &mut Injector,
    cfg: &ProcessConfig,
) -> Result<RunStats, RigError> {
    Session::open(cfg, plant)?.run(plant, inj, cfg)
}

/// Holds sample 0 until the controller (and the monitor, when the run has one) has joined
/// ([`handshake::joined`]), delivering the rig info to each process as it comes; returns the
/// controller's process.
fn wait_for_controller(ports: &mut Ports, cfg: &ProcessConfig) -> Result<Pid, RigError> {
    let start = std::time::Instant::now();
    loop {
        let on = ports.presence();
        let of = shm_schema::origin::is_or_descends_from;
        if let Some(c) = handshake::joined(cfg.controller_pid, cfg.monitor_pid, &on, of) {
            return Ok(c);
        }
        if start.elapsed() > cfg.connect_timeout {
            return Err(RigError::run(format!(
                "rig '{}' did not start within {:.1} s: {}",
                cfg.instance,
                cfg.connect_timeout.as_secs_f64(),
                handshake::missing(cfg.controller_pid, cfg.monitor_pid, &on)
            )));
        }
        ports.greet_late_joiners();
        std::thread::sleep(Duration::from_millis(1));
    }
}

impl PlantLoop<'_> {
    fn mode_flag(&self) -> u32 {
        if self.cfg.mode.is_lockstep() {
            flags::LOCKSTEP
        } else {
            0
        }
    }

    /// Whether period k waits for its answer without a deadline.
    fn unpaced(&self, k: u64) -> bool {
        self.cfg.mode.is_lockstep() || k == 0
    }

    /// The `polls`-th poll with no answer: a spin in real time (the answer is noticed within
    /// nanoseconds); in lockstep a spin for the first `lockstep_spin_polls`, then a yield
    /// (rig_vocab::defaults says why; a yield from the first poll would hand the core to any
    /// other busy thread on it, the monitor's writer, for a time slice per step).
    fn idle(&self, polls: u32) {
        let spin = rig_vocab::defaults::lockstep_spin_polls(self.cfg.shared_core);
        if self.cfg.mode.is_lockstep() && polls > spin {
            std::thread::yield_now();
        } else {
            std::hint::spin_loop();
        }
    }

    /// Phases 1 and 2: every command that arrived, judged, until the answer to sample k is
    /// in (none comes for a dropout) or the answer window closes.
    fn receive_answers(&mut self, k: u64, t_k: f64) -> Result<(), RigError> {
        let unpaced = self.unpaced(k);
        let window_end = if self.obs.dropout {
            0
        } else if unpaced {
            u64::MAX
        } else {
            self.t_pub + (self.cfg.answer_window * self.pacer.period_ns as f64) as u64
        };
        let answer_timeout = now_ns() + self.cfg.connect_timeout.as_nanos() as u64;
        let mut polls = 0u32;
        loop {
            if self.drain_commands(k, t_k)? {
                return Ok(());
            }
            // The clock is read every few polls only: each read delays noticing the answer.
            polls = polls.wrapping_add(1);
            if !polls.is_multiple_of(CLOCK_EVERY) {
                self.idle(polls);
                continue;
            }
            let now = now_ns();
            if now >= window_end {
                return Ok(());
            }
            if unpaced && now > answer_timeout {
                return Err(RigError::run(format!(
                    "no answer to sample {k} within {:.1} s (controller gone?)",
                    self.cfg.connect_timeout.as_secs_f64()
                )));
            }
            self.idle(polls);
        }
    }

    /// Takes every command waiting; returns whether one answered sample k (whatever the
    /// command path and the rules made of it).
    fn drain_commands(&mut self, k: u64, t_k: f64) -> Result<bool, RigError> {
        let mut answered = false;
        while let Some(c) = self
            .ports
            .commands
            .receive()
            .map_err(|e| RigError::run(format!("iceoryx2: receive: {e:?}")))?
        {
            let arrival = now_ns();
            self.ports.commands_received += 1;
            let from = c.header().publisher_id();
            if self.origins.judge(&self.ports.command_service, from).is_err() {
                self.stats.foreign += 1;
                continue;
            }
            let c: CtrlCommand = *c;
            answered |= c.answers_seq == k;
            self.accept(c, k, t_k, arrival);
        }
        Ok(answered)
    }

    /// One command through the command path's faults and the acceptance rules.
    fn accept(&mut self, c: CtrlCommand, k: u64, t_k: f64, arrival_ns: u64) {
        let Some(u) = self.inj.corrupt(t_k, c.u) else {
            self.stats.lost += 1;
            return;
        };
        let rules = (self.cfg.watchdog_periods, &self.cfg.limit);
        match answer::decide(c.answers_seq, &u, self.n_u, k, self.last_answered, rules) {
            Decision::Late => self.stats.late += 1,
            Decision::Rejected => self.stats.rejected += 1,
            Decision::Apply { u, clamped } => {
                self.stats.rejected += u64::from(clamped);
                self.last_answered = Some(c.answers_seq);
                let rtt = self.stamps.round_trip(c.answers_seq, arrival_ns);
                self.applied = Applied::fresh(u, c.answers_seq, rtt, k);
            }
        }
    }

    /// Phase 2: the command for [t_k, t_k+1) is fresh, held, or the fallback.
    fn watchdog(&mut self, k: u64) {
        let cfg = self.cfg;
        if self.applied.watch(k, cfg.watchdog_periods, cfg.fallback, self.dt) {
            self.stats.watchdog_events += 1;
        }
    }

    /// Phase 3: in real time, sleep to this period's deadline (the clock starts at period 0).
    fn pace(&mut self, k: u64) -> Result<Wake, RigError> {
        if k == 0 {
            self.pacer.start();
        }
        if self.cfg.mode.is_lockstep() {
            return Ok(Wake::default());
        }
        let wake = self.pacer.wait().map_err(|e| {
            RigError::run(format!("{} overruns at period {k}: stopping as configured", e.0))
        });
        self.stats.overruns = self.pacer.overruns;
        wake
    }

    /// Phase 4: delay changes, the schedule's in simulated time, then live ones as they came.
    fn controls(&mut self, t_k: f64) {
        self.stats.rejected_controls +=
            apply_due(&self.cfg.schedule, &mut self.next_event, t_k, self.plant, self.inj);
        while let Ok(Some(m)) = self.ports.controls.receive() {
            let c: RigControl = *m;
            let outcome = if c.command == control::HAND_OVER {
                self.hand_over(&c, m.header().publisher_id())
            } else {
                self.apply_control(&c, t_k)
            };
            match outcome {
                Err(_) => self.stats.rejected_controls += 1,
                Ok(()) if ![control::STOP, control::HAND_OVER].contains(&c.command) => {
                    self.stats.live_controls += 1
                }
                Ok(()) => {}
            }
            self.ports.reply(c, outcome.err().unwrap_or(refusal::NONE), t_k);
        }
    }

    /// A handover to the controller process `c.a` names; refused unless the run's monitor
    /// sent it.
    fn hand_over(&mut self, c: &RigControl, from: UniquePublisherId) -> Result<(), u32> {
        let sender = pid_of(&self.ports.control_service, from);
        let by_monitor = self.cfg.monitor_pid.is_some() && sender == self.cfg.monitor_pid;
        let pid = c.a as Pid;
        if !by_monitor {
            return Err(refusal::NOT_PERMITTED);
        }
        if pid as f64 != c.a || pid <= 0 {
            return Err(refusal::MALFORMED);
        }
        self.origins.hand_over(pid);
        Ok(())
    }

    /// A live control, or the `refusal` code why not.
    fn apply_control(&mut self, c: &RigControl, t_k: f64) -> Result<(), u32> {
        let reach = |ok: bool| if ok { Ok(()) } else { Err(refusal::BEYOND_REACH) };
        match c.command {
            control::SET_DELAY => match delay_of(c) {
                Some((Placement::Plant, d)) => reach(self.plant.set_delay(d).is_ok()),
                Some((p, d)) => reach(self.inj.set_delay(p, d).is_ok()),
                None => Err(refusal::MALFORMED),
            },
            control::SET_FAULT => match fault_of(c, t_k) {
                Some(f) => reach(self.inj.add_fault(f).is_ok()),
                None => Err(refusal::MALFORMED),
            },
            control::CLEAR_FAULTS => {
                self.inj.clear_faults(t_k);
                Ok(())
            }
            control::STOP => {
                self.stop_requested = true;
                Ok(())
            }
            _ => Err(refusal::MALFORMED),
        }
    }

    /// Phase 5: the applied command through the command path, one plant period, sample k+1
    /// out. Returns whether it was the run's final sample.
    fn step_and_publish(&mut self, k: u64, t_k: f64, wake: Wake) -> Result<bool, RigError> {
        let a = &self.applied;
        let sent = Command { u: a.u, seq: a.seq, rtt: a.rtt };
        // What the command path lets through is what was applied, and the answer it was.
        let Command { u, seq, rtt } = self.inj.command_path(k, t_k, sent);
        self.plant
            .step(&u[..self.n_u])
            .map_err(|e| RigError::run(format!("the plant's step at t = {t_k} s: {e}")))?;
        let mut fl = self.mode_flag();
        if self.applied.fallback {
            fl |= flags::FALLBACK;
        }
        if wake.overran {
            fl |= flags::OVERRUN;
        }
        let last = k + 1 == self.cfg.periods || self.stop_requested;
        if last {
            fl |= flags::FINAL;
        }
        self.plant.read(&mut self.y);
        let t = self.plant.time();
        self.obs = self.inj.observe(k + 1, t, &self.y);
        self.publish((k + 1, t), fl, &Applied { u, seq, rtt, ..self.applied }, wake.latency_ns)?;
        Ok(last)
    }

    fn publish(&mut self, at: (u64, f64), fl: u32, a: &Applied, wake: i64) -> Result<(), RigError> {
        if self.cfg.mode.is_lockstep() && self.cfg.monitor_pid.is_some() {
            self.stats.monitor_holds += self.ports.hold_for_monitor(MONITOR_SILENT);
        }
        let (obs, st) = (&self.obs, &self.stats);
        self.t_pub = self.ports.publish(at, &self.y, obs, self.inj, fl, a, st, wake)?;
        self.stamps.record(at.0, self.t_pub);
        Ok(())
    }
}
