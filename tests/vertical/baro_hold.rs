//! A slow baro must not inject sample-and-hold lag: holding the measurement costs the
//! vehicle's motion during a climb, holding the error costs nothing.

use kestrel::ins::channel::{BaroHold, DampingLoop};
use kestrel::ins::constants::gravity;
use kestrel::ins::gains::{LoopGains, LoopOrder};
use kestrel::ins::trajectory::{Segment, Trajectory};

/// Flies `traj` with perfect sensors for `steps` INS steps; returns the altitude errors.
fn fly(traj: &Trajectory, hold: BaroHold, steps: usize) -> Vec<f64> {
    let dt = 0.01;
    let truth = traj.sample(dt, steps).unwrap();
    let g = LoopGains::from_time_constant(LoopOrder::Third, 5.0).unwrap();
    let mut lp = DampingLoop::new(g, truth.h[0], truth.v[0], 0.0, hold);
    let mut err = Vec::new();
    for k in 0..steps {
        if k % 10 == 0 {
            lp.baro(truth.h[k]); // a perfect 10 Hz baro
        }
        lp.step(truth.f[k], dt);
        err.push(lp.channel.h - truth.h[k + 1]);
    }
    err
}

#[test]
fn holding_the_error_injects_no_lag_and_holding_the_measurement_does() {
    // Trajectory II with perfect sensors: holding the error is exact to rounding.
    let held_error = fly(&Trajectory::paper_ii(), BaroHold::Error, 60_000);
    let worst = held_error.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    assert!(worst < 1e-7, "held-error loop drifted by {worst:e} m");
    // A long 90 m/s climb (2 s at 45 m/s², then 100 s of cruise). Holding the measurement,
    // the error signal of INS step i is e = δh + V (t_i - t_b), evaluated at the start of each
    // of the N = 10 steps of a baro interval: offsets V Δt (0, 1, …, N-1), mean
    // V Δt (N-1)/2 = 90 · 0.01 · 4.5 = 4.05 m. The compensator integrates e, so in steady
    // state mean(e) = 0 and the loop's height lags by 4.05 m. After 80 s of cruise the triple-root
    // transient is (1 + 16 + 128) e^{-16} ≈ 2e-5 of its start; averaging over whole baro
    // intervals (the last 20 s) the mean error is -4.05 m to well under 1%.
    let climb = Trajectory {
        name: "climb".into(),
        h0: 1000.0,
        v0: 0.0,
        segments: vec![
            Segment {
                duration: 2.0,
                accel: 45.0,
            },
            Segment {
                duration: 100.0,
                accel: 0.0,
            },
        ],
    };
    let naive = fly(&climb, BaroHold::Measurement, 10_200);
    let window = &naive[8_200..10_200];
    let mean = window.iter().sum::<f64>() / window.len() as f64;
    assert!(
        (mean + 4.05).abs() < 0.0405,
        "naive hold: mean altitude error {mean} m in the cruise"
    );
    let held = fly(&climb, BaroHold::Error, 10_200);
    assert!(held.iter().all(|e| e.abs() < 1e-7));
}

/// One filter interval of the loop as simulated (10 INS steps holding its baro signal) from
/// a known error state, against the proposed filter's two models: the sampled-data model
/// (`loop.model = "sampled"`) reproduces it to the INS integrator's error, for both holds.
/// Holding the error, eq. 7 misses it by the hold's `O((K1 Δt)²)`; holding the measurement,
/// the loop compares at every INS step, as eq. 7 does continuously, and the two models differ
/// only in the baro noise (held or white), absent here.
#[test]
fn the_sampled_loop_model_is_the_loop_over_one_interval() {
    use kestrel::vertical::mechanization::Assembled;
    use kestrel::vertical::scenario::LoopModel;
    let (h0, dt, substeps) = (1000.0, 0.1, 10);
    let step = dt / substeps as f64;
    // x = [δh, δv, δa, B, S]: loop minus truth, and the baro's bias and scale factor.
    let x0 = [8.0, -0.5, 0.02, 3.0, 1e-3];
    for hold in [BaroHold::Error, BaroHold::Measurement] {
        let mut sc = kestrel::vertical::Scenario::paper();
        sc.run.baro_hold = hold;
        let model = |m: LoopModel| -> Assembled {
            let mut sc = sc.clone();
            sc.loop_.model = m;
            let r = sc.resolve().unwrap();
            let v = r
                .variants
                .iter()
                .find(|v| v.id() == "proposed-feedback")
                .unwrap();
            v.model.clone().unwrap()
        };
        let g = LoopGains::from_time_constant(LoopOrder::Third, sc.loop_.time_constant).unwrap();
        // The truth hovers at h0 (specific force = gravity there); the loop starts off by x0
        // and takes the baro's reading h0 (1 + S) + B at the interval's start.
        let mut lp = DampingLoop::new(g, h0 + x0[0], x0[1], x0[2], hold);
        lp.baro(h0 * (1.0 + x0[4]) + x0[3]);
        let start = lp.error_signal().abs();
        for _ in 0..substeps {
            lp.step(gravity(h0), step);
        }
        let truth = [lp.channel.h - h0, lp.channel.v, lp.a];
        let x0v = nalgebra::SVector::<f64, 5>::from_row_slice(&x0);
        let predict = |m: LoopModel| {
            // Linearised at the true height (the baro's S h uses h0 exactly).
            model(m).steps::<5>().unwrap().at(h0).unwrap().phi() * x0v
        };
        let sampled = predict(LoopModel::Sampled);
        // The INS integrator (step δt) holds the compensator and the loop's signal at each
        // step's start. The compensator rises by K3 e δt within a step, the held
        // measurement's signal e = δh - z moves at |ė| <= |δv| + K1 |e|: per step
        // `|Δδv| <= (K3 |e| + K2 |ė|) δt² / 2`, `|Δδh| <= K1 |ė| δt² / 2` and
        // `|Δδa| <= K3 |ė| δt² / 2`, so over the
        // interval `Δt/δt` times that, and δv's error carried into δh over Δt (`|e|` the larger
        // of the signal's ends). These are first order; the second-order terms (gravity at
        // each step's start, `2 ω_s² |δv| δt²` per step) stay below 1% of them here, and the
        // nonlinear gravity gradient (`3 g0 δh² / R²` per second) and the rounding of
        // `h0 + δh` (`ε h0`) below the 1e-9 floor.
        let e = start.max(lp.error_signal().abs());
        let edot = match hold {
            BaroHold::Error => 0.0,
            BaroHold::Measurement => x0[1].abs().max(truth[1].abs()) + g.k1 * e,
        };
        let dv = 1.01 * (g.k3 * e + g.k2 * edot) * step * dt / 2.0 + 1e-9;
        let lag = |k: f64| 1.01 * k * edot * step * dt / 2.0;
        let tol = [lag(g.k1) + dv * dt + 1e-9, dv, lag(g.k3) + 1e-9];
        for i in 0..3 {
            assert!(
                (sampled[i] - truth[i]).abs() <= tol[i],
                "{hold:?}: state {i}: sampled model {} against the loop {} (tolerance {:e})",
                sampled[i],
                truth[i],
                tol[i]
            );
        }
        if hold == BaroHold::Error {
            // Eq. 7 compares continuously: its δh misses the held loop's by about
            // (K1 Δt)² e / 2, far beyond the integrator's error.
            let miss = (predict(LoopModel::Continuous)[0] - truth[0]).abs();
            assert!(
                miss > 100.0 * tol[0],
                "eq. 7 within {miss:e} of the held-error loop"
            );
        }
    }
}
