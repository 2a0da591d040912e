//! Controller design and control laws for the EPS rig.
pub mod law;
pub mod lmi;
pub mod process;
pub mod sim;
