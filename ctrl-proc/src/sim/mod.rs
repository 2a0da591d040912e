//! Closed-loop offline simulation: the plant of `plant-proc` and a [`ControlLaw`], sampled
//! with a zero-order hold, and the metrics of section 4.

pub mod closed_loop;
pub mod doc;
pub mod frontier;
pub mod metrics;
pub mod paper;

pub use closed_loop::{run, LoopConfig, Trace};
pub use metrics::Metrics;
