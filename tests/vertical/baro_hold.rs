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
        lp.step(truth.a[k] + gravity(truth.h[k]), dt);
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
