//! The plant and a control law in one loop, offline.
//!
//! Each period k: the law sees sample k through the rig's injector (the measurement-path delay
//! and the sensor faults), its command goes through the command path and is held over
//! [t_k, t_k+1), the plant advances one period. This is the same order of events, and the same
//! injector code, as the lockstep rig (command-path faults need the plant process's command
//! validation and watchdog, so they exist only there).

use crate::law::{ControlLaw, Measurement};
use plant_proc::discrete::{Plant, PlantConfig, Sample};
use plant_proc::inject::Injector;
use plant_proc::signals::{DisturbanceSwitch, DriverTorque};
use plant_proc::Params;
use rig_vocab::RigError;
use rig_vocab::{DelayProfile, Fault};

#[derive(Debug, Clone)]
pub struct LoopConfig {
    /// Control rate (Hz); the plant's period is 1/rate.
    pub rate_hz: f64,
    pub duration: f64,
    pub td: DriverTorque,
    /// Delays of the measurement and command paths.
    pub meas_delay: DelayProfile,
    pub cmd_delay: DelayProfile,
    /// Sensor faults (command-path kinds are refused here).
    pub faults: Vec<Fault>,
    /// Delay of the plant's motor-rack coupling and sensor (the paper's placement).
    pub plant_delay: DelayProfile,
    pub disturbances: DisturbanceSwitch,
    pub seed: u64,
}

impl LoopConfig {
    pub fn new(td: DriverTorque, duration: f64) -> Self {
        Self {
            rate_hz: 1000.0,
            duration,
            td,
            meas_delay: DelayProfile::Constant(0.0),
            cmd_delay: DelayProfile::Constant(0.0),
            faults: Vec::new(),
            plant_delay: DelayProfile::Constant(0.0),
            disturbances: DisturbanceSwitch::default(),
            seed: 1,
        }
    }
}

/// One row per period: the sample and the command applied after it.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    pub samples: Vec<Sample>,
    pub u: Vec<f64>,
}

/// Runs the loop; the trace ends early at the first non-finite state.
pub fn run(p: &Params, cfg: &LoopConfig, law: &mut dyn ControlLaw) -> Result<Trace, RigError> {
    if !(cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0) {
        return Err(RigError::usage(format!("rate must be positive, got {}", cfg.rate_hz)));
    }
    let mut pc = PlantConfig::new(p);
    pc.dt = 1.0 / cfg.rate_hz;
    pc.delay = cfg.plant_delay;
    pc.disturbances = cfg.disturbances;
    pc.seed = cfg.seed;
    let mut plant = Plant::new(p, &pc, cfg.td.clone())?;
    if let Some(f) = cfg.faults.iter().find(|f| !f.kind.on_sensor()) {
        return Err(RigError::usage(format!(
            "fault {}: command-path faults run only in the rig",
            f.kind.name()
        )));
    }
    let reach = cfg.meas_delay.max().max(cfg.cmd_delay.max());
    let mut inj =
        Injector::new(pc.dt, reach, cfg.meas_delay, cfg.cmd_delay, &cfg.faults, cfg.seed)?;
    let n = plant_proc::offline::periods(cfg.duration, pc.dt)? as usize;
    let mut trace = Trace { samples: Vec::with_capacity(n + 1), u: Vec::with_capacity(n + 1) };
    law.reset();
    let mut u_law = 0.0;
    for k in 0..=n {
        let s = plant.sample();
        trace.samples.push(s);
        if s.x.iter().any(|v| !v.is_finite()) {
            trace.u.push(f64::NAN);
            break;
        }
        // The EPS's outputs in the rig's order (rig_vocab::state::EPS_OUTPUTS), as the
        // plant process measures them.
        let mut y = [0.0; 12];
        y[..8].copy_from_slice(s.x.as_slice());
        (y[8], y[9], y[10], y[11]) = (s.t_sen, s.t_d, p.V, s.tau);
        let seen = inj.observe(s.k, s.t, &y);
        if !seen.dropout {
            // Without a measurement the controller does not answer: its last command stays,
            // as at the plant process (which would fall back after its watchdog period).
            let x = plant_proc::model::State::from_fn(|i, _| seen.y[i]);
            let m = Measurement { t: s.t, x, t_sen: seen.y[8], v: p.V };
            u_law = law.update(&m, pc.dt);
        }
        let sent = plant_proc::inject::Command { u: [u_law, 0.0, 0.0, 0.0], seq: s.k, rtt: 0 };
        let u = inj.command_path(s.k, s.t, sent).u[0];
        trace.u.push(u);
        if k < n {
            plant.step(u);
        }
    }
    Ok(trace)
}
