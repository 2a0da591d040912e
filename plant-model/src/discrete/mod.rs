//! Discretisation: the delay line, the fixed-step RK4 integrator, its stability limit, and
//! [`Plant`], which advances the continuous model by one control period at a time.

pub mod history;
pub mod plant;
pub mod rk4;
pub mod stability;

pub use history::History;
pub use plant::{Plant, PlantConfig, Sample, DEFAULT_MAX_SUBSTEP};
