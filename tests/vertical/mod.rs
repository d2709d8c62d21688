//! The vertical-channel application: models against the nonlinear simulation, the Monte
//! Carlo experiment, scenario files.

mod baro_hold;
mod consistency;
mod determinism;
mod forms_agree;
mod fuzz;
mod gains;
mod noiseless;
mod observability;
mod perturbation;
mod scenario;
mod sensors;

use kestrel::vertical::Scenario;
use kestrel::vertical::reproduce::{Overrides, resolve};
use kestrel::vertical::scenario::Resolved;

/// `sc` resolved for `runs` Monte Carlo runs per trajectory, default seed.
fn with_runs(sc: &Scenario, runs: usize) -> Resolved {
    resolve(
        sc,
        &Overrides {
            runs: Some(runs),
            ..Default::default()
        },
    )
    .unwrap()
}
