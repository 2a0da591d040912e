//! Exogenous signals: the driver torque T_d, the open-loop command u, and the seeded noise.

pub mod command;
pub mod driver;
pub mod noise;
pub mod table;

pub use command::CommandInput;
pub use driver::DriverTorque;
pub use noise::{DisturbanceSwitch, Disturbances};
