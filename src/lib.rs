//! WheelsetBogie: an FMI 2.0 Co-Simulation FMU of the longitudinal dynamics of a
//! railway wheelset and its bogie frame, excited by the wheelset's gravity point
//! eccentricity. See ARCHITECTURE.md for the map of the code.
//!
//! Three rooms: [`model`] (physics and solvers, no FMI), [`fmi`] (the FMI layer, no
//! physics), and [`wheelset`] (the generated variable table and the join between them).

#![warn(missing_docs)]

pub mod fmi;
pub mod model;
pub mod wheelset;

/// The GUID algorithm shared with `build.rs` and the xtask.
#[path = "guid.rs"]
pub mod guid;

pub use wheelset::WheelsetBogie;

export_fmi2!(crate::wheelset::WheelsetBogie);
