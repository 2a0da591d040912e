//! The rig monitor: starts plant and controller, watches every message, measures, reports.
pub mod campaign;
pub mod checks;
pub mod compare;
pub mod coverage;
pub mod hops;
pub mod latency;
pub mod layout;
pub mod live;
pub mod log;
pub mod pingpong;
pub mod record;
pub mod run;
pub mod scenario;
pub mod stats;
pub mod swap;
pub mod tally;
