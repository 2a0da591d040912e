//! The plant as a discrete-time system: one call of [`Plant::step`] advances the continuous
//! model by one control period with the command held (zero-order hold), in `n_sub` fixed RK4
//! sub-steps, keeping the delay line and the disturbances up to date. The offline simulator
//! and the plant process both drive this one type.

use super::history::History;
use super::rk4;
use super::stability::rk4_step_limit;
use crate::model::{lagged, EpsModel, Inputs, State};
use crate::params::Params;
use crate::signals::{DisturbanceSwitch, Disturbances, DriverTorque};
use rig_vocab::DelayProfile;
use rig_vocab::RigError;

/// Default upper bound of the integrator's sub-step: 50 µs resolves the ~750 Hz motor-rack
/// mode with about 27 steps per period (docs/model.md, "Integration").
pub const DEFAULT_MAX_SUBSTEP: f64 = 50e-6;

#[derive(Debug, Clone)]
pub struct PlantConfig {
    /// Control period (s): the interval between samples and between command updates.
    pub dt: f64,
    /// Upper bound on the RK4 sub-step (s); the sub-step is dt / ceil(dt / max_substep).
    pub max_substep: f64,
    pub delay: DelayProfile,
    /// The largest delay the run may switch to later (s); the delay line is sized for it.
    pub max_delay: f64,
    pub disturbances: DisturbanceSwitch,
    pub seed: u64,
    pub x0: State,
}

impl PlantConfig {
    /// A 1 kHz plant with the parameter set's constant delay, no disturbances, at rest.
    pub fn new(p: &Params) -> Self {
        Self {
            dt: 1e-3,
            max_substep: DEFAULT_MAX_SUBSTEP,
            delay: DelayProfile::Constant(p.tau),
            max_delay: 0.0,
            disturbances: DisturbanceSwitch::default(),
            seed: 1,
            x0: State::zeros(),
        }
    }
}

/// What the plant exposes after each period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Simulated time (s).
    pub t: f64,
    /// Control period index.
    pub k: u64,
    pub x: State,
    /// Measured T_sen (N·m): eq. (3), delayed, plus sensor noise when enabled.
    pub t_sen: f64,
    /// Driver torque at t (N·m).
    pub t_d: f64,
    /// Delay applied at t (s).
    pub tau: f64,
}

#[derive(Debug, Clone)]
pub struct Plant {
    model: EpsModel,
    driver: DriverTorque,
    delay: DelayProfile,
    hist: History,
    dist: Disturbances,
    x: State,
    /// Sub-step index of `x`.
    j: u64,
    /// Control period index of `x`.
    k: u64,
    n_sub: u64,
    h: f64,
    dt: f64,
    t_sen: f64,
}

impl Plant {
    /// Checks the configuration against the integrator's stability limit and builds the plant.
    pub fn new(p: &Params, cfg: &PlantConfig, driver: DriverTorque) -> Result<Self, RigError> {
        if !(cfg.dt.is_finite() && cfg.dt > 0.0) {
            return Err(RigError::usage(format!("--dt must be a positive number, got {}", cfg.dt)));
        }
        if !(cfg.max_substep.is_finite() && cfg.max_substep > 0.0) {
            return Err(RigError::usage(format!(
                "--substep must be a positive number, got {}",
                cfg.max_substep
            )));
        }
        if cfg.x0.iter().any(|v| !v.is_finite()) {
            return Err(RigError::usage("initial state must be finite"));
        }
        let n_sub = (cfg.dt / cfg.max_substep - 1e-9).ceil().max(1.0) as u64;
        let h = cfg.dt / n_sub as f64;
        let limit = rk4_step_limit(p);
        if h > limit {
            return Err(RigError::usage(format!(
                "integrator sub-step {:.3e} s is above the RK4 stability limit {:.3e} s for \
                 these parameters (lower --substep or --dt)",
                h, limit
            )));
        }
        let model = EpsModel::new(p);
        if !(cfg.max_delay.is_finite() && cfg.max_delay >= 0.0) {
            return Err(RigError::usage(format!(
                "--max-delay must be a non-negative number, got {}",
                cfg.max_delay
            )));
        }
        let hist = History::new(cfg.delay.max().max(cfg.max_delay) / h, h, lagged(&cfg.x0));
        let mut dist = Disturbances::new(p, cfg.dt, cfg.disturbances, cfg.seed);
        let t_sen = model.t_sen(&lagged(&cfg.x0)) + dist.sensor_noise();
        Ok(Self {
            model,
            driver,
            delay: cfg.delay,
            hist,
            dist,
            x: cfg.x0,
            j: 0,
            k: 0,
            n_sub,
            h,
            dt: cfg.dt,
            t_sen,
        })
    }

    pub fn model(&self) -> &EpsModel {
        &self.model
    }

    /// Integrator sub-step (s).
    pub fn substep(&self) -> f64 {
        self.h
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn time(&self) -> f64 {
        self.k as f64 * self.dt
    }

    /// Switches the delay profile from the next period on; refused when the delay line was
    /// not sized for it (`PlantConfig::max_delay`).
    pub fn set_delay(&mut self, delay: DelayProfile) -> Result<(), RigError> {
        let reach = self.hist.reach_steps() * self.h;
        if delay.max() > reach + 1e-12 {
            return Err(RigError::usage(format!(
                "delay {:.6} s is beyond the delay line's reach {:.6} s (raise the scenario's max_delay, or plant-proc's --max-delay)",
                delay.max(),
                reach
            )));
        }
        self.delay = delay;
        Ok(())
    }

    /// The sample at the current time.
    #[inline]
    pub fn sample(&self) -> Sample {
        let t = self.time();
        Sample {
            t,
            k: self.k,
            x: self.x,
            t_sen: self.t_sen,
            t_d: self.driver.at(t),
            tau: self.delay.at(t),
        }
    }

    /// Advances one control period with motor current `i_m` (A) held constant.
    #[inline]
    pub fn step(&mut self, i_m: f64) {
        let f_road = self.dist.road_force();
        let model = &self.model;
        let driver = &self.driver;
        // RK4's two middle stages share a time, and a sub-step's last stage is the next one's
        // first: the driver's torque (a sine: about a fifth of the plant's CPU time in a perf
        // profile of a lockstep run) is evaluated once per distinct time, the same value as
        // before, bit for bit.
        let last_t_d = std::cell::Cell::new((f64::NAN, 0.0));
        let t_d = |t: f64| match last_t_d.get() {
            (at, v) if at == t => v,
            _ => {
                let v = driver.at(t);
                last_t_d.set((t, v));
                v
            }
        };
        let f =
            |t: f64, x: &State, lag: &_| model.rhs(x, lag, &Inputs { i_m, t_d: t_d(t), f_road });
        let mut tau_start = self.delay.at(self.j as f64 * self.h);
        for _ in 0..self.n_sub {
            let t = self.j as f64 * self.h;
            let tau_end = self.delay.at(t + self.h);
            let tau = [tau_start, self.delay.at(t + 0.5 * self.h), tau_end];
            self.x = rk4::step(&f, tau, &self.hist, self.j, self.h, &self.x);
            self.j += 1;
            self.hist.push(self.j, rk4::knot(&self.x));
            tau_start = tau_end;
        }
        self.k += 1;
        let t = self.time();
        let pos = self.j as f64;
        let lag = self.hist.at(pos - self.delay.at(t) / self.h, pos, &rk4::knot(&self.x));
        self.t_sen = self.model.t_sen(&lag) + self.dist.sensor_noise();
    }
}
