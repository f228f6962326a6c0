//! WheelsetBogie: an FMI 2.0 Co-Simulation FMU of the longitudinal dynamics of a
//! railway wheelset and its bogie frame, excited by the wheelset's gravity point
//! eccentricity. See ARCHITECTURE.md for the map of the code.
//!
//! Three rooms: [`model`] (physics and solvers, no FMI), the `fmi-layer` crate (the FMI
//! layer, no physics, shared with the other FMUs), and [`wheelset`] (the generated
//! variable table and the join between them).

#![warn(missing_docs)]

pub mod model;
pub mod wheelset;

pub use wheelset::WheelsetBogie;

fmi_layer::export_fmi2!(crate::wheelset::WheelsetBogie);
