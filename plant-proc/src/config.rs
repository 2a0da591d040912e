//! One run of the plant process as one typed value, defined once for both of its front ends:
//! `plant-proc run`'s flags parse into it (clap), and the monitor builds it from a scenario
//! and hands it over whole as JSON (serde: `plant-proc run-config`, and a campaign's cell
//! reset). Every spec string becomes its type where it enters (a flag, a scenario key); what
//! is still text here (the driver torque, the parameter assignments) is what only the model
//! can check, and [`RunConfig::build`] checks it before any port opens.
//!
//! The monitor checks a scenario by building its configuration here, in its own process, so
//! that a bad value is refused, naming the scenario's field, before anything starts.

use crate::cli::{OsArgs, ParamArgs};
use crate::discrete::{Plant, PlantConfig, DEFAULT_MAX_SUBSTEP};
use crate::inject::{DelaySchedule, Injector};
use crate::process::{Fallback, OverrunPolicy, ProcessConfig};
use crate::signals::{DisturbanceSwitch, DriverTorque};
use crate::{offline, Params};
use clap::Args;
use plant_model::system::{Eps, PlantSystem};
use rig_vocab::{defaults, DelayEvent, DelayProfile, FaultSpec, Limits, Mode, Placement, RigError};
use serde::{Deserialize, Serialize};
use shm_schema::os::Timer;

/// The model and its excitation: what `plant-proc simulate` runs offline and `run` in a rig.
#[derive(Args, Serialize, Deserialize, Debug, Clone, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    #[command(flatten)]
    pub params: ParamArgs,
    /// Driver torque: sine:AMP:FREQ | step:AMP[:T0] | chirp:AMP:F0:F1[:T_END] | csv:FILE.
    #[arg(long)]
    pub td: String,
    /// End the driver torque at this simulated time (s): hands off, T_d = 0 after.
    #[arg(long)]
    pub td_until: Option<f64>,
    /// Simulated time (s).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: f64,
    /// Control period (s), 0.1 ms to 1 ms is the documented range.
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    pub dt: f64,
    /// Upper bound on the integrator sub-step (s).
    #[arg(long, default_value_t = DEFAULT_MAX_SUBSTEP, allow_negative_numbers = true)]
    pub substep: f64,
    /// Delay of the motor-rack coupling (the paper's placement): const:S | ramp:MAX:EPS |
    /// saw:MAX:EPS | sine:MAX:FREQ | random:MAX:EPS[:SEED] | jump:MAX:PERIOD (default const:tau).
    #[arg(long)]
    pub delay: Option<DelayProfile>,
    /// Add white noise of std sigma_sen to the measured T_sen.
    #[arg(long)]
    pub noise: bool,
    /// Add the road disturbance force (std sigma_road, corner f_road) to the rack.
    #[arg(long)]
    pub road: bool,
    /// Seed of the noise generator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl ModelConfig {
    /// The parameters, the discrete plant (its delay line sized for delays up to `max_delay`,
    /// s) and the number of periods of the run.
    pub fn build(&self, max_delay: f64) -> Result<(Params, Plant, u64), RigError> {
        let p = self.params.resolve()?;
        let mut driver = DriverTorque::parse(&self.td, self.duration)?;
        if let Some(t) = self.td_until {
            driver = driver.until(t)?;
        }
        let mut cfg = PlantConfig::new(&p);
        cfg.dt = self.dt;
        cfg.max_substep = self.substep;
        if let Some(d) = self.delay {
            cfg.delay = d;
        }
        cfg.disturbances = DisturbanceSwitch { noise: self.noise, road: self.road };
        cfg.seed = self.seed;
        cfg.max_delay = max_delay;
        let plant = Plant::new(&p, &cfg, driver)?;
        let n = offline::periods(self.duration, self.dt)?;
        Ok((p, plant, n))
    }
}

/// How the plant treats its controller's answers and paces itself: the knobs a scenario sets
/// in its `[plant]` table (docs/scenario.md), with the same defaults as the flags.
#[derive(Args, Serialize, Deserialize, Debug, Clone, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LoopPolicy {
    /// Overrun policy: skip, catchup or stop:N.
    #[arg(long, default_value = "skip")]
    pub overrun: OverrunPolicy,
    /// Periods without a fresh command before the fallback engages (at least 1).
    #[arg(long, default_value_t = defaults::WATCHDOG_PERIODS, value_parser = clap::value_parser!(u64).range(1..))]
    pub watchdog: u64,
    /// Fallback: hold, zero or ramp:AMPS_PER_S.
    #[arg(long, default_value = defaults::FALLBACK)]
    pub fallback: Fallback,
    /// Plant-side limit of the inputs (the EPS's current, A): one bound for every input, or
    /// one per input in the plant's order (10,2); larger commands are clamped and counted.
    #[arg(long, default_value_t = Limits::one(defaults::CURRENT_LIMIT_A), allow_negative_numbers = true)]
    pub limit: Limits,
    /// Fraction of the period to watch for the answer in real time.
    #[arg(long, default_value_t = defaults::ANSWER_WINDOW)]
    pub answer_window: f64,
    /// Seconds to wait for subscribers and, in lockstep, for each answer.
    #[arg(long, default_value_t = 10.0)]
    pub connect_timeout: f64,
    /// Pin the plant to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority (warns and runs normally where not permitted).
    #[arg(long)]
    pub fifo: Option<i32>,
    /// mlockall (warns where not permitted).
    #[arg(long)]
    pub mlock: bool,
}

impl Default for LoopPolicy {
    fn default() -> Self {
        Self {
            overrun: OverrunPolicy::Skip,
            watchdog: defaults::WATCHDOG_PERIODS,
            fallback: defaults::FALLBACK.parse().unwrap_or(Fallback::Zero),
            limit: Limits::one(defaults::CURRENT_LIMIT_A),
            answer_window: defaults::ANSWER_WINDOW,
            connect_timeout: 10.0,
            cpu: None,
            fifo: None,
            mlock: false,
        }
    }
}

impl LoopPolicy {
    /// The operating-system options among them.
    pub fn os(&self) -> OsArgs {
        OsArgs { cpu: self.cpu, fifo: self.fifo, mlock: self.mlock }
    }

    /// The values no run can have: the key (as the flag and the `[plant]` table spell it)
    /// and why.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        if self.watchdog == 0 {
            return Err(("watchdog", "must be at least 1 period".into()));
        }
        self.limit.check().map_err(|why| ("limit", why))?;
        if !(self.answer_window > 0.0 && self.answer_window < 1.0) {
            return Err((
                "answer_window",
                format!("must lie in (0, 1), got {}", self.answer_window),
            ));
        }
        if !(self.connect_timeout.is_finite() && self.connect_timeout > 0.0) {
            return Err((
                "connect_timeout",
                format!("must be positive, got {}", self.connect_timeout),
            ));
        }
        Ok(())
    }
}

/// The delays and faults between the plant and its controller.
#[derive(Args, Serialize, Deserialize, Debug, Clone, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Injections {
    /// Delay on the measurement path, plant to controller (same syntax as --delay).
    #[arg(long, default_value = "const:0")]
    pub delay_meas: DelayProfile,
    /// Delay on the command path, controller to plant (same syntax as --delay).
    #[arg(long, default_value = "const:0")]
    pub delay_cmd: DelayProfile,
    /// At simulated time T (s), switch the delay of PLACEMENT (plant, measurement or command;
    /// plant when omitted) to SPEC; repeatable.
    #[arg(long = "delay-event", value_name = "T=[PLACEMENT:]SPEC")]
    pub delay_events: Vec<DelayEvent>,
    /// A scheduled fault, KIND[:CHANNEL][:VALUE]@START[+DURATION] (docs/protocol.md), CH
    /// one of the plant's outputs by name (an FMU's as --fmu-output maps it); repeatable.
    #[arg(long = "fault", value_name = "SPEC")]
    pub faults: Vec<FaultSpec>,
    /// The largest delay the run may switch to (s), by event or live control.
    #[arg(long, default_value_t = defaults::MAX_DELAY_S, allow_negative_numbers = true)]
    pub max_delay: f64,
}

impl Injections {
    /// The delay schedule (plant, measurement, command) over the plant's initial delay
    /// `plant_delay`, every delay within the delay lines' reach.
    pub fn schedule(&self, plant_delay: DelayProfile) -> Result<DelaySchedule, RigError> {
        let schedule = DelaySchedule::new(
            [plant_delay, self.delay_meas, self.delay_cmd],
            self.delay_events.clone(),
        );
        for pl in Placement::ALL {
            if schedule.max(pl) > self.max_delay.max(plant_delay.max()) + 1e-12 {
                return Err(RigError::usage(format!(
                    "the {} delay reaches {} s, beyond --max-delay {}",
                    pl.name(),
                    schedule.max(pl),
                    self.max_delay
                )));
            }
        }
        Ok(schedule)
    }
}

/// A plant given as an FMU instead of the native EPS (docs/plants.md): the file and which of
/// its variables the loop drives, reads and sets, by name.
#[derive(Args, Serialize, Deserialize, Debug, Clone, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct FmuSource {
    /// Run this FMU (FMI 2.0 or 3.0 Co-Simulation) as the plant instead of the EPS; the
    /// EPS's model flags (--td, --delay, --set, --noise, --road) do not apply to it.
    #[arg(id = "fmu_file", long = "fmu", value_name = "FILE")]
    pub file: Option<std::path::PathBuf>,
    /// An FMU input the controller drives, in the order of the command's inputs (repeatable).
    #[arg(id = "fmu_inputs", long = "fmu-input", value_name = "NAME")]
    pub inputs: Vec<String>,
    /// An FMU output the sample carries, in order (repeatable).
    #[arg(id = "fmu_outputs", long = "fmu-output", value_name = "NAME")]
    pub outputs: Vec<String>,
    /// A start value of an FMU parameter or input, NAME=VALUE (repeatable).
    #[arg(id = "fmu_set", long = "fmu-set", value_name = "NAME=VALUE", value_parser = assignment)]
    pub set: Vec<(String, f64)>,
}

/// `NAME=VALUE` with VALUE a finite number.
fn assignment(s: &str) -> Result<(String, f64), String> {
    let (n, v) = s.split_once('=').ok_or("expected NAME=VALUE")?;
    let v = v
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or("VALUE must be a finite number")?;
    Ok((n.trim().to_string(), v))
}

impl FmuSource {
    fn is_none(&self) -> bool {
        self.file.is_none()
    }

    fn mapping(&self) -> plant_fmu::FmuMapping {
        plant_fmu::FmuMapping {
            inputs: self.inputs.clone(),
            outputs: self.outputs.clone(),
            set: self.set.clone(),
        }
    }
}

/// Everything one run of the plant process is.
#[derive(Args, Serialize, Deserialize, Debug, Clone, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    #[command(flatten)]
    pub model: ModelConfig,
    /// The plant is this FMU instead of the EPS `model` describes (its duration and period
    /// still apply).
    #[command(flatten)]
    #[serde(default, skip_serializing_if = "FmuSource::is_none")]
    pub fmu: FmuSource,
    /// Rig instance name: every service lives under eps-hil/<instance>/.
    #[arg(long, env = "EPS_HIL_INSTANCE")]
    pub instance: String,
    /// lockstep (advance only when the answer arrives) or realtime (paced by the clock).
    #[arg(long, default_value_t = Mode::default())]
    pub mode: Mode,
    /// Deadline sleeping in real time: nanosleep, hybrid (sleep, then spin the last 50 µs),
    /// hybrid:US (spin the last US µs) or spin (never sleep).
    #[arg(long, default_value_t = Timer::default())]
    pub timer: Timer,
    #[command(flatten)]
    pub policy: LoopPolicy,
    #[command(flatten)]
    pub inject: Injections,
    /// The controller's process: only its commands count (default: the first process that
    /// both subscribes to plant/sample and publishes on ctrl/command).
    #[arg(long)]
    pub controller_pid: Option<i32>,
    /// The monitor's process: sample 0 waits for its subscribers on plant/sample and
    /// ctrl/command, and only it may hand the loop to a successor controller.
    #[arg(long)]
    pub monitor_pid: Option<i32>,
    /// Announce this schema version instead of the built-in one (to test peers' checks).
    #[arg(long, hide = true)]
    pub announce_schema: Option<u32>,
    /// Serve cells back to back (a campaign worker): after the final sample, wait for the
    /// monitor's next cell (docs/protocol.md, "Cells back to back") instead of exiting.
    #[arg(long)]
    pub cells: bool,
    /// The controller shares this process's core (a campaign worker that pins its rig sets
    /// EPS_HIL_SHARED_CORE=1): in lockstep, yield from the first empty poll instead of spinning.
    #[arg(long, env = "EPS_HIL_SHARED_CORE", value_parser = clap::builder::BoolishValueParser::new(), default_value_t = false)]
    pub shared_core: bool,
}

/// One run of the plant process, built: the model, the injector between it and the
/// controller, and the process's configuration.
pub struct Built {
    /// The plant the process drives: the native EPS, or an FMU.
    pub plant: Box<dyn PlantSystem>,
    pub inj: Injector,
    pub process: ProcessConfig,
}

impl RunConfig {
    /// The configuration as the JSON the monitor hands the plant.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Reads the JSON of [`RunConfig::to_json`]; `origin` names where it came from in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Self, RigError> {
        serde_json::from_str(text)
            .map_err(|e| RigError::usage(format!("{origin}: not a plant run configuration: {e}")))
    }

    /// Every value checked and built into a run, exactly as at start for a reset's cell.
    pub fn build(&self) -> Result<Built, RigError> {
        let (plant, plant_delay, periods): (Box<dyn PlantSystem>, _, _) = match &self.fmu.file {
            None => {
                let (p, plant, periods) = self.model.build(self.inject.max_delay)?;
                let delay = self.model.delay.unwrap_or(DelayProfile::Constant(p.tau));
                (Box::new(Eps::new(plant, &p)), delay, periods)
            }
            Some(file) => {
                let periods = self.fmu_periods()?;
                let fmu = plant_fmu::FmuPlant::load(file, &self.fmu.mapping(), self.model.dt)
                    .map_err(|e| RigError::usage(e.to_string()))?
                    .with_max_substep(self.model.substep);
                (Box::new(fmu), DelayProfile::Constant(0.0), periods)
            }
        };
        let outputs: Vec<&str> = plant.outputs().iter().map(|s| s.name.as_str()).collect();
        let (injector, process) =
            self.process(plant_delay, periods, (&outputs, plant.inputs().len()))?;
        Ok(Built { plant, inj: injector, process })
    }

    /// The run's signals, with every value checked as [`RunConfig::build`] checks it, but an
    /// FMU's binary not loaded: what the monitor knows before it starts the plant.
    pub fn signals(&self) -> Result<shm_schema::Signals, RigError> {
        let Some(file) = &self.fmu.file else {
            return crate::process::signals_of(self.build()?.plant.as_ref());
        };
        let periods = self.fmu_periods()?;
        let (inputs, outputs) = plant_fmu::check(file, &self.fmu.mapping())
            .map_err(|e| RigError::usage(e.to_string()))?;
        let names: Vec<&str> = outputs.iter().map(|s| s.name.as_str()).collect();
        self.process(DelayProfile::Constant(0.0), periods, (&names, inputs.len()))?;
        crate::process::signals_from(&outputs, &inputs)
            .map_err(|e| RigError::usage(format!("{}: {}", file.display(), e.0)))
    }

    /// An FMU run's periods, its EPS-only settings refused.
    fn fmu_periods(&self) -> Result<u64, RigError> {
        let m = &self.model;
        let eps_only = [
            ("--delay (the EPS's motor-rack coupling)", m.delay.is_some()),
            ("--noise", m.noise),
            ("--road", m.road),
            ("--set (the EPS's parameters; --fmu-set sets the FMU's)", !m.params.set.is_empty()),
        ];
        if let Some((flag, _)) = eps_only.iter().find(|(_, given)| *given) {
            return Err(RigError::usage(format!("{flag} does not apply to an FMU plant")));
        }
        if !(m.substep.is_finite() && m.substep > 0.0) {
            return Err(RigError::usage(format!(
                "--substep must be a positive number of seconds, got {}",
                m.substep
            )));
        }
        if self.fmu.inputs.is_empty() || self.fmu.outputs.is_empty() {
            return Err(RigError::usage(
                "an FMU plant needs at least one --fmu-input (what the controller drives) and one --fmu-output (what the sample carries)",
            ));
        }
        if !(self.model.dt.is_finite() && self.model.dt > 0.0) {
            return Err(RigError::usage(format!("--dt must be positive, got {}", self.model.dt)));
        }
        offline::periods(self.model.duration, self.model.dt)
    }

    /// The injector and the process's configuration of a plant whose own delay starts at
    /// `plant_delay`, with `outputs` (by name, in order) and `n_u` inputs, over `periods`
    /// periods.
    fn process(
        &self,
        plant_delay: DelayProfile,
        periods: u64,
        (outputs, n_u): (&[&str], usize),
    ) -> Result<(Injector, ProcessConfig), RigError> {
        let inj = &self.inject;
        let max_delay = inj.max_delay;
        if !(max_delay.is_finite() && (0.0..=defaults::MAX_DELAY_LIMIT_S).contains(&max_delay)) {
            return Err(RigError::usage(format!(
                "--max-delay {max_delay}: must lie in [0, {}] s (the delay lines are allocated \
                 for it)",
                defaults::MAX_DELAY_LIMIT_S
            )));
        }
        if let Err((key, why)) = self.policy.check() {
            return Err(RigError::usage(format!("--{} {why}", key.replace('_', "-"))));
        }
        shm_schema::services::check_instance(&self.instance)?;
        let faults = inj
            .faults
            .iter()
            .map(|f| f.resolve(outputs).map_err(|e| RigError::usage(format!("--{e}"))))
            .collect::<Result<Vec<_>, _>>()?;
        let schedule = inj.schedule(plant_delay)?;
        let [_, meas, cmd] = schedule.initial;
        let injector =
            Injector::new(self.model.dt, max_delay, meas, cmd, &faults, self.model.seed)?;
        let pol = &self.policy;
        let process = ProcessConfig {
            instance: self.instance.clone(),
            mode: self.mode,
            periods,
            timer: self.timer,
            overrun: pol.overrun,
            watchdog_periods: pol.watchdog,
            fallback: pol.fallback,
            limit: pol
                .limit
                .per_input(n_u)
                .map_err(|why| RigError::usage(format!("--limit {}: {why}", pol.limit)))?,
            answer_window: pol.answer_window,
            controller_pid: self.controller_pid,
            monitor_pid: self.monitor_pid,
            connect_timeout: std::time::Duration::from_secs_f64(pol.connect_timeout),
            schema_version: self.announce_schema.unwrap_or(shm_schema::SCHEMA_VERSION),
            schedule,
            shared_core: self.shared_core,
        };
        Ok((injector, process))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Flags {
        #[command(flatten)]
        cfg: RunConfig,
    }

    fn flags(extra: &[&str]) -> Result<RunConfig, clap::Error> {
        let base = ["plant-proc", "--instance", "t1", "--td", "sine:2:2", "--duration", "1"];
        Flags::try_parse_from(base.iter().chain(extra)).map(|f| f.cfg)
    }

    /// The flags' defaults are the `[plant]` table's: a scenario that sets nothing runs the
    /// plant `plant-proc run` would.
    #[test]
    fn the_flags_and_the_scenario_table_default_alike() {
        assert_eq!(flags(&[]).unwrap().policy, LoopPolicy::default());
        let table: LoopPolicy = toml::from_str("").unwrap();
        assert_eq!(table, LoopPolicy::default());
    }

    /// An FMU plant's configuration is refused, naming the flag, where it asks for what only
    /// the EPS has or for nothing to drive or read, before the FMU is opened; it keeps its
    /// mapping through its JSON, and an EPS run's JSON has no trace of it.
    #[test]
    fn an_fmu_plant_refuses_the_eps_flags_and_an_empty_mapping() {
        let fmu = ["--fmu", "/nonexistent/m.fmu", "--fmu-input", "V", "--fmu-output", "omega"];
        let refused = |extra: &[&str]| {
            let args: Vec<&str> = fmu.iter().chain(extra).copied().collect();
            flags(&args).unwrap().build().err().map(|e| e.msg).unwrap_or_default()
        };
        assert!(refused(&["--noise"]).starts_with("--noise does not apply"));
        assert!(refused(&["--delay", "const:0.001"]).starts_with("--delay (the EPS's"));
        assert!(refused(&["--set", "J_c=0.05"]).starts_with("--set (the EPS's parameters"));
        let e = refused(&[]);
        assert!(e.starts_with("/nonexistent/m.fmu: not an FMU archive"), "{e}");
        let e = flags(&["--fmu", "m.fmu", "--fmu-output", "y"]).unwrap().build().err().unwrap();
        assert!(e.msg.contains("at least one --fmu-input"), "{}", e.msg);
        let c =
            flags(&fmu.iter().copied().chain(["--fmu-set", "k=0.4"]).collect::<Vec<_>>()).unwrap();
        assert_eq!(c.fmu.set, [("k".to_string(), 0.4)]);
        assert_eq!(RunConfig::from_json(&c.to_json(), "test").unwrap(), c);
        assert!(flags(&["--fmu-set", "k"]).is_err());
        assert!(!flags(&[]).unwrap().to_json().contains("fmu"));
    }

    /// A configuration the flags make survives its JSON whole, every spec type included, and
    /// builds the same run.
    #[test]
    fn a_configuration_round_trips_through_its_json() {
        let c = flags(&[
            "--mode",
            "lockstep",
            "--timer",
            "hybrid:120",
            "--overrun",
            "stop:4",
            "--fallback",
            "ramp:150",
            "--delay",
            "saw:0.002:0.5",
            "--delay-meas",
            "sine:0.001:3",
            "--delay-event",
            "0.5=command:const:0.001",
            "--fault",
            "offset:T_sen:1.5@0.2+0.1",
            "--fault",
            "cmd-drop@0.3",
            "--set",
            "K_t=0.05",
            "--cpu",
            "1",
            "--mlock",
        ])
        .unwrap();
        let back = RunConfig::from_json(&c.to_json(), "test").unwrap();
        assert_eq!(back, c);
        let (a, b) = (c.build().unwrap(), back.build().unwrap());
        let read = |p: &dyn PlantSystem| {
            let mut y = vec![0.0; p.outputs().len()];
            p.read(&mut y);
            y
        };
        assert_eq!(read(a.plant.as_ref()), read(b.plant.as_ref()));
        assert_eq!(a.process.periods, 1000);
        assert_eq!(a.process.schedule.events.len(), 1);
        for t in ["nanosleep", "hybrid", "hybrid:7", "spin"] {
            let timer: Timer = t.parse().unwrap();
            assert_eq!(timer.to_string().parse::<Timer>().unwrap(), timer, "{t}");
        }
        for o in ["skip", "catchup", "stop:3"] {
            let p: OverrunPolicy = o.parse().unwrap();
            assert_eq!(p.to_string(), o);
        }
        for f in ["hold", "zero", "ramp:200", "ramp:0.5"] {
            let fb: Fallback = f.parse().unwrap();
            assert_eq!(fb.to_string(), f);
        }
    }

    /// A bad value is refused where it enters, naming the flag (or the JSON's field).
    #[test]
    fn bad_values_name_their_flag_or_field() {
        let e = flags(&["--delay-meas", "saw:1"]).unwrap_err().to_string();
        assert!(e.contains("--delay-meas") && e.contains("expected const"), "{e}");
        let e = flags(&["--fault", "wobble@1"]).unwrap_err().to_string();
        assert!(e.contains("--fault") && e.contains("unknown kind 'wobble'"), "{e}");
        let e = flags(&["--limit", "-3"]).unwrap().build().err().unwrap().msg;
        assert!(e.contains("--limit must be positive"), "{e}");
        // The EPS has one input: one bound, or a list of one.
        let e = flags(&["--limit", "80,10"]).unwrap().build().err().unwrap().msg;
        assert!(e.contains("--limit 80,10: gives 2 bounds; the plant has 1 input"), "{e}");
        assert!(flags(&["--limit", "60"]).unwrap().build().is_ok());
        let e = flags(&["--answer-window", "1.5"]).unwrap().build().err().unwrap().msg;
        assert!(e.contains("--answer-window must lie in (0, 1)"), "{e}");
        let mut j: serde_json::Value =
            serde_json::from_str(&flags(&[]).unwrap().to_json()).unwrap();
        j["policy"]["fallback"] = "ramp:-1".into();
        let e = RunConfig::from_json(&j.to_string(), "cfg.json").unwrap_err().msg;
        assert!(
            e.starts_with("cfg.json: not a plant run configuration") && e.contains("fallback"),
            "{e}"
        );
        j["policy"]["fallback"] = "hold".into();
        j["policy"]["bogus"] = 1.into();
        let e = RunConfig::from_json(&j.to_string(), "cfg.json").unwrap_err().msg;
        assert!(e.contains("unknown field `bogus`"), "{e}");
    }
}
