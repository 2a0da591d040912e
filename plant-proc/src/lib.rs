//! The EPS plant of Li, Zhao & Chen (2009): parameters, the continuous model, its
//! discretisation, the input signals, and the offline simulator. The binary `plant-proc`
//! wraps these for the command line and, in the rig, as the plant process.
//!
//! Layout: [`model`] is the right-hand side and nothing else; [`discrete`] integrates it;
//! [`signals`] makes its inputs; [`offline`] runs it without any process around it.

pub mod cli;
pub mod discrete;
pub mod inject;
pub mod model;
pub mod offline;
pub mod params;
pub mod process;
pub mod signals;

pub use params::{Params, Preset};
