//! What the rig injects between the plant and the controller: time-varying delays on the
//! measurement and command paths, and sensor and command faults (the delay inside the
//! motor-rack coupling, the paper's placement, is the plant's own: [`crate::discrete::Plant`]).
//!
//! Everything here runs in simulated time inside the plant process (and the offline loop),
//! so that a lockstep run with delays and faults stays deterministic. The storage is
//! allocated once at start; the per-period calls allocate nothing.

pub mod injector;
pub mod paths;
pub mod schedule;

pub use injector::{Injector, Observed};
pub use paths::Command;
pub use schedule::DelaySchedule;
