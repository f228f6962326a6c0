//! TractionDrive: an FMI 2.0 Co-Simulation FMU of one wheelset's traction drive (motor
//! rotor, torsionally elastic coupling, ideal gear), the partner of WheelsetBogie: it takes
//! the wheel speed and gives the torque on the wheelset.
//!
//! Two rooms, as in WheelsetBogie: [`model`] (the physics and its solver, no FMI) and
//! [`fmu`] (the generated variable table and the join to the shared `fmi-layer`).

#![warn(missing_docs)]

pub mod fmu;
pub mod model;

pub use fmu::TractionDrive;

fmi_layer::export_fmi2!(crate::fmu::TractionDrive);
