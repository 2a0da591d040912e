//! The rig's shared vocabulary: the words every process, file and message uses, defined once
//! at the bottom of the crate graph (ARCHITECTURE.md). Nothing here knows about processes,
//! shared memory or flags: delay profiles and where they act, faults and their channels, the
//! state's names, the pacing mode, the defaults the processes share, and the one error type
//! of the command-line tools with its exit codes.

pub mod defaults;
pub mod delay;
pub mod endpoint;
pub mod error;
pub mod fault;
pub mod mode;
pub mod placement;
pub mod state;
pub mod suggest;
pub mod text;

pub use delay::DelayProfile;
pub use error::{ErrorKind, RigError, SpecError};
pub use fault::{Channel, Fault, FaultKind, FaultSpec};
pub use mode::Mode;
pub use placement::{DelayEvent, Placement};
pub use state::{Inputs, Limits, MAX_INPUTS, MAX_OUTPUTS, N_STATES, STATE_NAMES, STATE_UNITS};
