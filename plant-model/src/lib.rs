//! The EPS plant of Li, Zhao & Chen (2009) as a system, apart from any process: parameters,
//! the continuous model, its discretisation, the input signals, the delays and faults put
//! between plant and controller, and the offline simulator. It knows nothing of processes,
//! flags or shared memory: the plant process (`plant-proc`), the offline simulations, the
//! controller design and the analysis all drive the same code.
//!
//! Layout: [`model`] is the right-hand side and nothing else; [`discrete`] integrates it;
//! [`signals`] makes its inputs; [`inject`] sits between plant and controller; [`offline`]
//! runs it without any process around it; [`system`] is the plant interface the process and
//! the offline run drive, with the EPS as its first implementation.

pub mod discrete;
pub mod inject;
pub mod model;
pub mod offline;
pub mod params;
pub mod signals;
pub mod system;

pub use params::{Params, Preset};
