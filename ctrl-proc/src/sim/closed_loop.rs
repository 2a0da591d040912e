//! The plant and a control law in one loop, offline.
//!
//! Each period k: the law sees the measurement of sample k - d (d whole periods of transport
//! delay on the measurement path, 0 by default), its command is held over [t_k, t_k+1), the
//! plant advances one period. This is the same order of events as the lockstep rig.

use crate::law::{ControlLaw, Measurement};
use plant_proc::discrete::{DelayProfile, Plant, PlantConfig, Sample};
use plant_proc::signals::{DisturbanceSwitch, DriverTorque};
use plant_proc::{Params, RigError};

#[derive(Debug, Clone)]
pub struct LoopConfig {
    /// Control rate (Hz); the plant's period is 1/rate.
    pub rate_hz: f64,
    pub duration: f64,
    pub td: DriverTorque,
    /// Delay of the measurement path in whole periods.
    pub io_delay_periods: usize,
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
            io_delay_periods: 0,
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
    let n = plant_proc::offline::periods(cfg.duration, pc.dt)? as usize;
    let mut trace = Trace { samples: Vec::with_capacity(n + 1), u: Vec::with_capacity(n + 1) };
    law.reset();
    for k in 0..=n {
        let s = plant.sample();
        trace.samples.push(s);
        if s.x.iter().any(|v| !v.is_finite()) {
            trace.u.push(f64::NAN);
            break;
        }
        let seen = &trace.samples[k.saturating_sub(cfg.io_delay_periods)];
        let m = Measurement { t: s.t, x: seen.x, t_sen: seen.t_sen, v: p.V };
        let u = law.update(&m, pc.dt);
        trace.u.push(u);
        if k < n {
            plant.step(u);
        }
    }
    Ok(trace)
}
