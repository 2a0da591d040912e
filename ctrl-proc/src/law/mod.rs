//! Control laws behind one trait, used by the offline simulator and the controller process.
//!
//! A law sees one [`Measurement`] per control period and returns the motor current command,
//! saturated at its limit. `update` allocates nothing and takes no locks.

pub mod boost;
pub mod load;
pub mod pdc;
pub mod pid;

use plant_proc::model::State;

pub use boost::Boost;
pub use pdc::Pdc;
pub use pid::{Pid, PidGains};

/// What a controller sees of the plant at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Simulated time of the sample (s).
    pub t: f64,
    /// The state (the PDC is a state feedback, as in the paper).
    pub x: State,
    /// Measured torque-sensor signal (N·m).
    pub t_sen: f64,
    /// Vehicle speed (m/s).
    pub v: f64,
}

pub trait ControlLaw {
    /// Short name for tables and file names.
    fn name(&self) -> &'static str;
    /// Clears internal state (integrators, filters) before a run.
    fn reset(&mut self);
    /// The motor current (A) for the coming period of length `dt` (s).
    fn update(&mut self, m: &Measurement, dt: f64) -> f64;
    /// Taking over a running loop whose plant applies `u_applied` (A): set the internal state
    /// so that the first update at `m` continues from it (bumpless transfer). Static laws
    /// have nothing to set.
    fn take_over(&mut self, _u_applied: f64, _m: &Measurement, _dt: f64) {}
}

/// Symmetric saturation that maps NaN to zero rather than passing it on.
#[inline(always)]
pub fn saturate(u: f64, limit: f64) -> f64 {
    if u.is_nan() {
        0.0
    } else {
        u.clamp(-limit, limit)
    }
}
