//! Implementing a new aiding sensor: a radar altimeter with its own bias state, in a few lines,
//! run through all four numerical forms.
//!
//! States `[h, V, b]`: height, vertical velocity (constant velocity driven by white
//! acceleration noise) and the altimeter's bias (first-order Gauss-Markov, τ = 60 s). The
//! altimeter measures `h + b + v`, the GPS `h + v`. The only sensor-specific code is the
//! `impl MeasurementModel for RadarAltimeter` below; the continuous model is discretised with
//! Van Loan, and the filter is any form. The table shows, per form, the RMS height error
//! against the filter's own predicted sigma over 200 seeded runs (they should agree) and the
//! final bias estimate error.
//!
//! Run: `cargo run --release --example 03_new_aiding_sensor`

use kestrel::core::noise::{GaussMarkov, ScalarProcess, white};
use kestrel::prelude::*;
use nalgebra::{Matrix1, Matrix3, SMatrix, SVector, Vector1, Vector2};
use rand::SeedableRng;

/// The new sensor: height plus bias, noise `σ`.
struct RadarAltimeter {
    sigma: f64,
}

impl MeasurementModel<f64, 3, 1> for RadarAltimeter {
    type Op = ();
    fn h(&self, _: &()) -> SMatrix<f64, 1, 3> {
        SMatrix::<f64, 1, 3>::new(1.0, 0.0, 1.0)
    }
    fn r(&self, _: &()) -> Matrix1<f64> {
        Matrix1::new(self.sigma * self.sigma)
    }
}

fn main() {
    let (dt, q_acc, tau, bias_sigma) = (0.1, 0.05, 60.0, 2.0);
    let bias = GaussMarkov::from_steady_state(tau, bias_sigma).expect("valid");
    let model = LtiModel {
        f: Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, bias.f()),
        g: SMatrix::<f64, 3, 2>::new(0.0, 0.0, 1.0, 0.0, 0.0, 1.0),
        qc: SpectralDensity::Diagonal(Vector2::new(q_acc, bias.q())),
    };
    let step = VanLoan
        .discretise_model(&model, &(), dt)
        .expect("valid model")
        .step;
    let radar = RadarAltimeter { sigma: 0.3 };
    let gps = LinearSensor {
        h: SMatrix::<f64, 1, 3>::new(1.0, 0.0, 0.0),
        r: Matrix1::new(25.0),
    };
    let p0 = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(
        100.0,
        1.0,
        bias_sigma * bias_sigma,
    ));
    let (runs, steps) = (200, 1200);
    println!(
        "| form | RMS height error at 120 s [m] | predicted σ [m] | RMS bias error [m] | predicted σ_b [m] |"
    );
    println!("|---|---|---|---|---|");
    for form in FormKind::ALL {
        let (mut se_h, mut se_b, mut p_h, mut p_b) = (0.0, 0.0, 0.0, 0.0);
        for run in 0..runs {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(run);
            let mut x = SVector::<f64, 3>::new(
                white(10.0, &mut rng),
                white(1.0, &mut rng),
                white(bias_sigma, &mut rng),
            );
            let mut kf = AnyFilter::new(form, SVector::zeros(), p0, UpdateMode::Sequential)
                .expect("valid prior");
            for k in 1..=steps {
                x[0] += x[1] * dt;
                x[1] += white((q_acc * dt).sqrt(), &mut rng);
                x[2] = bias.step(x[2], dt, &mut rng);
                kf.predict(&step).expect("finite");
                let z = Vector1::new(x[0] + x[2] + white(radar.sigma, &mut rng));
                kf.update(&radar, &(), &z, None).expect("radar update");
                if k % 10 == 0 {
                    let zg = Vector1::new(x[0] + white(5.0, &mut rng));
                    kf.update(&gps, &(), &zg, None).expect("gps update");
                }
            }
            let e = x - kf.state();
            let p = kf.covariance();
            se_h += e[0] * e[0];
            se_b += e[2] * e[2];
            p_h += p[(0, 0)];
            p_b += p[(2, 2)];
        }
        let n = runs as f64;
        println!(
            "| {} | {:.3} | {:.3} | {:.3} | {:.3} |",
            form.id(),
            (se_h / n).sqrt(),
            (p_h / n).sqrt(),
            (se_b / n).sqrt(),
            (p_b / n).sqrt()
        );
    }
}
