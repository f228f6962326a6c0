//! TractionControl: an FMI 2.0 Co-Simulation FMU of a traction speed controller (PI with
//! anti-windup, torque and jerk limits, a ramp speed setpoint), the partner of
//! WheelsetBogie and TractionDrive: it takes the measured speed and gives the motor
//! torque command.
//!
//! Two rooms, as in WheelsetBogie: [`model`] (the equations and their solver, no FMI)
//! and [`fmu`] (the generated variable table and the join to the shared `fmi-layer`).

#![warn(missing_docs)]

pub mod fmu;
pub mod model;

pub use fmu::TractionControl;

fmi_layer::export_fmi2!(crate::fmu::TractionControl);
