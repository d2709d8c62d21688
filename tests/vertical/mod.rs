//! The vertical-channel application: models against the nonlinear simulation, the Monte
//! Carlo experiment, scenario files.

mod baro_hold;
mod consistency;
mod determinism;
mod forms_agree;
mod gains;
mod noiseless;
mod observability;
mod perturbation;
mod scenario;
