//! The plant process: the EPS plant of `plant-model` behind the rig's iceoryx2 services, and
//! the `plant-proc` command line. The model, its discretisation, signals, injection and
//! offline run live in `plant-model` and are re-exported here under their old paths.

pub mod cli;
pub mod config;
pub mod export;
pub mod process;

pub use plant_model::{discrete, inject, model, offline, params, signals, system, Params, Preset};
