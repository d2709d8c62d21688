//! Each error model matches, to first order, the difference between a perturbed and an
//! unperturbed run of the full nonlinear simulation.
//!
//! The unperturbed run has perfect sensors and starts on the truth, so it *is* the truth
//! (checked in `noiseless`); the perturbed run adds initial errors and baro errors. The error
//! model, discretised exactly (Van Loan), predicts the difference. What remains are the
//! terms the linear model leaves out, each bounded in the test that meets it.

use kestrel::core::{Discretiser, VanLoan};
use kestrel::ins::channel::{BaroHold, DampingLoop, VerticalChannel};
use kestrel::ins::conventional::{BaroMeasurement, ConventionalModel};
use kestrel::ins::gains::{LoopGains, LoopOrder};
use kestrel::ins::proposed::{LoopErrorModel, ProposedModel};
use kestrel::ins::sensors::{Accelerometer, Barometer};
use kestrel::ins::trajectory::Trajectory;
use kestrel::prelude::MeasurementModel;
use nalgebra::{SVector, Vector4};

const DT: f64 = 0.01;

/// Flies trajectory II for `steps` INS steps with a baro every `per_baro` steps carrying
/// bias `B0 e^{-t/τ}` and scale factor `s`, and initial loop errors `x0`; returns the loop's
/// `(δh, δV, δa)` at every baro epoch.
fn loop_errors(
    x0: [f64; 3],
    b0: f64,
    s: f64,
    tau: f64,
    per_baro: usize,
    steps: usize,
) -> (Vec<[f64; 3]>, Vec<f64>) {
    let truth = Trajectory::paper_ii().sample(DT, steps).unwrap();
    let g = LoopGains::from_time_constant(LoopOrder::Third, 5.0).unwrap();
    let mut lp = DampingLoop::new(
        g,
        truth.h[0] + x0[0],
        truth.v[0] + x0[1],
        x0[2],
        BaroHold::Error,
    );
    let mut out = Vec::new();
    let mut heights = Vec::new();
    for k in 0..steps {
        if k % per_baro == 0 {
            out.push([lp.channel.h - truth.h[k], lp.channel.v - truth.v[k], lp.a]);
            heights.push(truth.h[k]);
            let t = k as f64 * DT;
            lp.baro(truth.h[k] * (1.0 + s) + b0 * (-t / tau).exp());
        }
        lp.step(truth.f[k], DT);
    }
    (out, heights)
}

/// Asserts that the model's loop errors (`δh, δv, δa`) follow the simulated ones within `rel`
/// of each component's largest simulated size: `max_k |m_k - s_k| <= rel · max_k |s_k|`.
fn assert_tracks(model: &[[f64; 3]], sim: &[[f64; 3]], rel: f64, bdt: f64) {
    for i in 0..3 {
        let d = model
            .iter()
            .zip(sim)
            .map(|(m, s)| (m[i] - s[i]).abs())
            .fold(0.0, f64::max);
        let scale = sim.iter().map(|s| s[i].abs()).fold(0.0, f64::max);
        assert!(
            d <= rel * scale,
            "Δt_B = {bdt}: state {i} mismatch {d:e} > {rel} × {scale:e}"
        );
    }
}

/// The loop's error model (eq. 6): initial errors only, baro perfect.
///
/// Left out by the continuous model: the loop holds its error signal over a baro interval
/// `Δt_B` and integrates with a first-order scheme, which acts like a delay of `Δt_B/2` in a
/// loop of bandwidth `K1`: a relative mismatch of order `K1 Δt_B / 2`. We allow 4 times that
/// (plus the gravity curvature, O(δh/R) ≈ 1e-6, negligible).
#[test]
fn loop_error_model_eq6_matches_the_nonlinear_loop() {
    let x0 = [3.0, 0.2, 0.01];
    let g = LoopGains::from_time_constant(LoopOrder::Third, 5.0).unwrap();
    for per_baro in [1usize, 10] {
        let bdt = per_baro as f64 * DT;
        let (sim, _) = loop_errors(x0, 0.0, 0.0, 100.0, per_baro, 15_000);
        let m = LoopErrorModel {
            gains: g,
            q_baro: 0.0,
            q_accel: 0.0,
        };
        let phi = *VanLoan.discretise_model(&m, &(), bdt).unwrap().step.phi();
        let mut x = SVector::<f64, 3>::from(x0);
        let mut model = Vec::new();
        for _ in 0..sim.len() {
            model.push([x[0], x[1], x[2]]);
            x = phi * x;
        }
        assert_tracks(&model, &sim, 4.0 * g.k1 * bdt / 2.0, bdt);
    }
}

/// The proposed filter's model (eq. 7): initial errors plus a decaying baro bias and a
/// scale-factor error, on the climbing trajectory, with `F(h)` at the true height.
/// Same omitted terms as eq. 6; the baro error `B + S h_T` enters linearly and exactly.
#[test]
fn proposed_model_eq7_matches_the_nonlinear_loop() {
    let (x0, b0, s, tau) = ([3.0, 0.2, 0.01], 4.0, 2e-3, 100.0);
    let g = LoopGains::from_time_constant(LoopOrder::Third, 5.0).unwrap();
    let baro = Barometer {
        bias_tau: tau,
        ..Barometer::paper()
    };
    for per_baro in [1usize, 10] {
        let bdt = per_baro as f64 * DT;
        let (sim, heights) = loop_errors(x0, b0, s, tau, per_baro, 15_000);
        let m = ProposedModel::new(g, &baro, &Accelerometer::paper(), bdt);
        let affine = m.affine_step::<f64>(bdt).unwrap();
        let mut x = SVector::<f64, 5>::from_row_slice(&[x0[0], x0[1], x0[2], b0, s]);
        let mut model = Vec::new();
        for h in &heights {
            model.push([x[0], x[1], x[2]]);
            x = affine.at(*h).unwrap().phi() * x;
        }
        assert_tracks(&model, &sim, 4.0 * g.k1 * bdt / 2.0, bdt);
    }
}

/// The conventional model (eq. 3) against the free-inertial channel over 600 s on
/// trajectory II, and the baro measurement (eq. 4) against the actual `h_INS - h_B`.
///
/// Eq. 3 uses the gravity gradient at h = 0; at height h it is smaller by 3h/R, so the
/// growth rate λ = √(2ω_s²) is off by 1.5 h/R ≤ 7e-4 at 2980 m, and cosh(λt) by at most
/// λt·tanh(λt)·7e-4 < 6e-4 over 600 s: tolerance 1e-3 relative to the error's size.
#[test]
fn conventional_model_eq3_eq4_match_the_free_inertial_channel() {
    let steps = 60_000;
    let truth = Trajectory::paper_ii().sample(DT, steps).unwrap();
    let (dh0, dv0) = (5.0, 0.1);
    let mut ins = VerticalChannel {
        h: truth.h[0] + dh0,
        v: truth.v[0] + dv0,
    };
    let model = ConventionalModel::new(&Barometer::paper(), &Accelerometer::paper());
    let phi = *VanLoan
        .discretise_model(&model, &(), DT)
        .unwrap()
        .step
        .phi();
    let (b, s) = (3.0, 4e-3);
    let mut x = Vector4::new(dh0, dv0, b, s);
    let (mut worst_h, mut worst_v, mut max_h, mut max_v) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let meas = BaroMeasurement::new(&Barometer::paper());
    for k in 0..steps {
        let (eh, ev) = (ins.h - truth.h[k], ins.v - truth.v[k]);
        worst_h = worst_h.max((eh - x[0]).abs());
        worst_v = worst_v.max((ev - x[1]).abs());
        max_h = max_h.max(eh.abs());
        max_v = max_v.max(ev.abs());
        if k % 1000 == 0 {
            // Eq. 4: m_B = h_INS - h_B with h_B = h_T + B + S h_T, predicted H(h_INS) x. The
            // only difference is the linearisation at h_INS instead of h_T: S (h_INS - h_T),
            // exactly, up to the rounding of O(h) terms.
            let actual = ins.h - (truth.h[k] + b + s * truth.h[k]);
            let predicted = (MeasurementModel::<f64, 4, 1>::h(&meas, &ins.h)
                * Vector4::new(eh, ev, b, s))[(0, 0)];
            let expected_gap = s * (ins.h - truth.h[k]);
            assert!(
                (actual - predicted - expected_gap).abs() <= 64.0 * f64::EPSILON * ins.h.abs(),
                "eq. 4 at step {k}"
            );
        }
        ins.step(truth.f[k], 0.0, 0.0, DT);
        x = phi * x;
    }
    assert!(
        worst_h <= 1e-3 * max_h,
        "δh mismatch {worst_h:e} vs size {max_h:e}"
    );
    assert!(
        worst_v <= 1e-3 * max_v,
        "δV mismatch {worst_v:e} vs size {max_v:e}"
    );
}
