//! The paper's filters as forms-lab problems (`kestrel forms --scenario FILE`, and the built-in
//! cases `paper-conventional` and `paper-proposed` on the embedded scenario).
//!
//! One run (run 0 of the scenario's seed) of each trajectory is replayed as a fixed problem:
//! the INS (conventional filter) or the damping loop (proposed filter) is integrated from the
//! simulated sensors exactly as in the Monte Carlo experiment ([`crate::experiment`]), and each
//! baro epoch becomes one lab epoch with the filter's time update and its measurements:
//!
//! - conventional (4 states `[δh, δV, B, S]`): `Φ, Q_d` of the scenario, a baro update
//!   `z = h_INS - h_baro` with `H = [1, 0, -1, -h_INS]` every epoch, a GPS update
//!   `z = h_INS - h_GPS` at the fixes;
//! - proposed (5 states `[δh, δV, δa, B, S]`): `Φ(h), Q_d` at the loop height, a GPS update
//!   `z = h_loop - h_GPS` at the fixes.
//!
//! Only the feedforward variants are fixed problems: feedback feeds each form's own estimate
//! back into the mechanization, so the forms would no longer see the same inputs.

use std::sync::Arc;

use kestrel_core::MeasurementModel;
use kestrel_ins::channel::{DampingLoop, VerticalChannel};
use kestrel_ins::conventional::{BaroMeasurement, GpsMeasurement};
use kestrel_lab::problem::{Epoch, Problem, Update};
use kestrel_lab::report::{CaseReport, Point};
use kestrel_lab::{Config, compare};
use kestrel_sim::SeedBank;
use nalgebra::{SMatrix, SVector};

use crate::experiment::{RunError, SensorData, VerticalExperiment};
use crate::scenario::Resolved;
use crate::sensors::{BARO, GPS};

/// The ids and titles of the two cases.
pub const CASES: [(&str, &str); 2] = [
    (
        "paper-conventional",
        "the paper's conventional filter (baro and GPS), feedforward, over each trajectory",
    ),
    (
        "paper-proposed",
        "the paper's proposed filter (GPS on the loop's error dynamics), feedforward, over each trajectory",
    ),
];

/// The cases of [`CASES`] whose id `wanted` accepts, one point per trajectory (a case not
/// wanted is not computed).
///
/// # Errors
///
/// [`RunError`] if a trajectory cannot be sampled or its sensors simulated (what the Monte
/// Carlo experiment would report for the same scenario).
pub fn cases(
    resolved: &Resolved,
    cfg: &Config,
    wanted: impl Fn(&str) -> bool,
) -> Result<Vec<CaseReport>, RunError> {
    let (want_conv, want_prop) = (wanted(CASES[0].0), wanted(CASES[1].0));
    let mut conventional = Vec::new();
    let mut proposed = Vec::new();
    for i in 0..resolved.trajectories.len() {
        let e = VerticalExperiment::new(resolved, i)?;
        let seeds = SeedBank {
            master: resolved
                .scenario
                .run
                .trajectory_streams
                .seed(resolved.scenario.run.seed, i),
            run: 0,
        };
        let s = e.sensors(seeds)?;
        let label = Some(e.trajectory.name.clone());
        if want_conv {
            conventional.push(Point {
                value: None,
                label: label.clone(),
                report: compare(&conventional_problem(&e, &s), cfg),
            });
        }
        if want_prop {
            proposed.push(Point {
                value: None,
                label,
                report: compare(&proposed_problem(&e, &s)?, cfg),
            });
        }
    }
    let source = "Seo, Lee & Park (IFAC 2004): the conventional filter (eq. 4-8) and the proposed \
                  filter on the loop's error dynamics (eq. 9-12), feedforward, run 0 of the scenario";
    let case = |(id, title): (&str, &str), points| CaseReport {
        id: id.into(),
        title: title.into(),
        source: source.into(),
        parameter: None,
        points,
    };
    let mut out = Vec::new();
    if want_conv {
        out.push(case(CASES[0], conventional));
    }
    if want_prop {
        out.push(case(CASES[1], proposed));
    }
    Ok(out)
}

/// A problem from precomputed epochs.
fn replay<const N: usize>(p0: SMatrix<f64, N, N>, epochs: Vec<Epoch<N, 1>>) -> Problem<N, 1> {
    let epochs = Arc::new(epochs);
    let n = epochs.len();
    Problem::new(SVector::zeros(), p0, n, move |k, e| {
        e.step = epochs[k].step;
        e.updates.extend(epochs[k].updates.iter().cloned());
    })
}

fn conventional_problem(e: &VerticalExperiment, s: &SensorData) -> Problem<4, 1> {
    let r = &e.resolved;
    let dt = r.ins_dt();
    let baro_m = BaroMeasurement::new(&r.scenario.baro);
    let gps_m = GpsMeasurement::new(&r.scenario.gps);
    let step = (*r.conventional_step.phi(), *r.conventional_step.qd());
    let mut ins = VerticalChannel {
        h: e.truth.h[0] + s.initial[0],
        v: e.truth.v[0] + s.initial[1],
    };
    let mut epochs = Vec::with_capacity(r.baro_epochs + 1);
    for j in 0..=r.baro_epochs {
        let mut epoch = Epoch::default();
        if j > 0 {
            for i in (j - 1) * r.ins_per_baro..j * r.ins_per_baro {
                ins.step(s.f[i], 0.0, 0.0, dt);
            }
            epoch.step = Some(step);
        }
        if let Some(y) = s.tracks[BARO].readings[j] {
            epoch.updates.push(Update {
                h: MeasurementModel::<f64, 4, 1>::h(&baro_m, &ins.h),
                r: MeasurementModel::<f64, 4, 1>::r(&baro_m, &ins.h),
                z: SVector::<f64, 1>::new(ins.h - y),
            });
        }
        if let Some(y) = s.tracks[GPS].readings[j] {
            epoch.updates.push(Update {
                h: MeasurementModel::<f64, 4, 1>::h(&gps_m, &()),
                r: MeasurementModel::<f64, 4, 1>::r(&gps_m, &()),
                z: SVector::<f64, 1>::new(ins.h - y),
            });
        }
        epochs.push(epoch);
    }
    replay(e.p0_conv, epochs)
}

fn proposed_problem(e: &VerticalExperiment, s: &SensorData) -> Result<Problem<5, 1>, RunError> {
    let r = &e.resolved;
    let dt = r.ins_dt();
    let gps_m = GpsMeasurement::new(&r.scenario.gps);
    let a0 = if r.gains.k3 == 0.0 {
        0.0
    } else {
        s.accel_bias + s.initial[2]
    };
    let mut lp = DampingLoop::new(
        r.gains,
        e.truth.h[0] + s.initial[0],
        e.truth.v[0] + s.initial[1],
        a0,
        r.scenario.run.baro_hold,
    );
    let mut epochs = Vec::with_capacity(r.baro_epochs + 1);
    for j in 0..=r.baro_epochs {
        let mut epoch = Epoch::default();
        if j > 0 {
            let h_lin = lp.channel.h;
            for i in (j - 1) * r.ins_per_baro..j * r.ins_per_baro {
                lp.step(s.f[i], dt);
            }
            let step = r
                .proposed_step
                .at(h_lin)
                .map_err(|source| RunError::Filter {
                    variant: "proposed-feedforward".into(),
                    time: j as f64 * r.baro_dt(),
                    source: source.into(),
                    fields: "loop.time_constant or loop.gains, baro.*".into(),
                })?;
            epoch.step = Some((*step.phi(), *step.qd()));
        }
        if let Some(y) = s.tracks[GPS].readings[j] {
            epoch.updates.push(Update {
                h: MeasurementModel::<f64, 5, 1>::h(&gps_m, &()),
                r: MeasurementModel::<f64, 5, 1>::r(&gps_m, &()),
                z: SVector::<f64, 1>::new(lp.channel.h - y),
            });
        }
        if let Some(y) = s.tracks[BARO].readings[j] {
            lp.baro(y);
        }
        epochs.push(epoch);
    }
    Ok(replay(e.p0_prop, epochs))
}
