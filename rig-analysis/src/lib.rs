//! What the rig computes from a trajectory, offline or after a run: the stability verdict
//! (docs/stability.md), the sine fit behind the figures of merit, and the plots. It links no
//! solver, so the monitor reads its runs without clarabel or OpenBLAS.

pub mod fit;
pub mod plot;
pub mod verdict;

pub use fit::sine_fit;
