//! The continuous-time EPS model: right-hand side, output and linearisation.
//!
//! Nothing here knows about time steps, delay buffers or processes: the integrator
//! (`crate::discrete`) and the processes around it call these functions, so the same
//! equations serve the offline simulator, the lockstep rig and the real-time rig.

pub mod eps;
pub mod friction;
pub mod linear;

pub use eps::{
    lagged, lagged_rates, EpsModel, Inputs, Lagged, State, N_STATES, STATE_NAMES, STATE_UNITS,
};
pub use linear::{linearize, operating_point, Linearization};
