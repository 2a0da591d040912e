//! The LMIs of the design, posed as ordinary matrix code (docs/controller.md), and their
//! check from the matrices alone. Solving them needs a solver and lives in ctrl-proc.

pub mod check;
pub mod corners;
pub mod delay_dependent;
pub mod design;
pub mod matrix;
pub mod output;
pub mod robust;
pub mod statics;
