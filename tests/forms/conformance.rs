//! The conformance harness: one generic runner, invoked per (reference model x form).
//!
//! Each reference model runs `K` predict/update cycles with a deterministic measurement
//! sequence through all six variants. Agreement tolerance: the forms differ only by rounding,
//! whose effect on the Riccati recursion is bounded per step by about `c N ε κ(P)` relative
//! (Verhaegen & Van Dooren 1986, for the conventional form the worst of them). With the
//! recursion contracting (these models are detectable and stabilisable), errors do not
//! accumulate beyond a few steps' worth; we take `tol = 64 N ε κ_max` with `κ_max` the largest
//! condition number of `P` seen along the run.

use kestrel::core::{ContinuousModel, Discretiser, MeasurementModel, VanLoan};
use kestrel::filter::{AnyFilter, KalmanFilter};
use kestrel_testkit::forms::all_forms;
use kestrel_testkit::reference::{BrownHwang, ConstantVelocity, RandomWalk, UnobservableBiases};
use nalgebra::{SMatrix, SVector};

const EPS: f64 = f64::EPSILON;

struct Run<const N: usize> {
    name: String,
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
    kappa_max: f64,
}

/// Runs every variant over `k` cycles; returns the final estimates.
fn run_all<C, S, const N: usize, const W: usize>(
    model: &C,
    sensor: &S,
    p0: SMatrix<f64, N, N>,
    dt: f64,
    k: usize,
) -> Vec<Run<N>>
where
    C: ContinuousModel<f64, N, W, Op = ()>,
    S: MeasurementModel<f64, N, 1, Op = ()>,
{
    let step = VanLoan.discretise_model(model, &(), dt).unwrap().step;
    all_forms(SVector::zeros(), p0)
        .unwrap()
        .into_iter()
        .map(|(variant, mut f): (_, AnyFilter<f64, N>)| {
            let mut kappa_max = 1.0f64;
            for i in 0..k {
                f.predict(&step).unwrap();
                let z = SVector::<f64, 1>::new((0.3 * i as f64).sin() * 5.0);
                assert!(f.update(sensor, &(), &z, None).unwrap().is_accepted());
                let ev = kestrel::core::linalg::symmetric_eigenvalues(&f.covariance());
                kappa_max = kappa_max.max(ev[N - 1] / ev[0].max(f64::MIN_POSITIVE));
            }
            Run {
                name: variant.name(),
                x: *f.state(),
                p: f.covariance(),
                kappa_max,
            }
        })
        .collect()
}

fn assert_agree<const N: usize>(runs: &[Run<N>]) {
    let reference = &runs[0];
    let kappa = runs.iter().map(|r| r.kappa_max).fold(1.0, f64::max);
    let tol = 64.0 * N as f64 * EPS * kappa;
    for r in &runs[1..] {
        let dp = (r.p - reference.p).norm() / reference.p.norm();
        let dx = (r.x - reference.x).norm() / reference.x.norm().max(1e-300);
        assert!(
            dp <= tol,
            "{} vs {}: covariance differs by {dp:e} > {tol:e}",
            r.name,
            reference.name
        );
        assert!(
            dx <= tol,
            "{} vs {}: state differs by {dx:e} > {tol:e}",
            r.name,
            reference.name
        );
    }
}

#[test]
fn random_walk_reaches_closed_form_steady_state() {
    let rw = RandomWalk {
        q: 0.5,
        r: 4.0,
        dt: 0.1,
    };
    let runs = run_all(
        &rw.model::<f64>(),
        &rw.sensor::<f64>(),
        SMatrix::<f64, 1, 1>::new(100.0),
        rw.dt,
        400,
    );
    assert_agree(&runs);
    let (_, p_plus) = rw.steady_state();
    for r in &runs {
        // The Riccati recursion contracts by (r/(P⁻+r))² ≈ 0.7 per step: after 400 steps the
        // transient is below 1e-60 of the start, so only rounding remains (a few ε).
        assert!(
            (r.p[(0, 0)] - p_plus).abs() <= 16.0 * EPS * p_plus,
            "{}: {} vs {}",
            r.name,
            r.p[(0, 0)],
            p_plus
        );
    }
}

#[test]
fn constant_velocity_agrees_across_forms() {
    let cv = ConstantVelocity { q: 0.01, r: 1.0 };
    let p0 = SMatrix::<f64, 2, 2>::from_diagonal(&SVector::<f64, 2>::new(100.0, 10.0));
    let runs = run_all(&cv.model::<f64>(), &cv.sensor::<f64>(), p0, 1.0, 200);
    assert_agree(&runs);
}

#[test]
fn brown_hwang_oscillator_agrees_across_forms() {
    let sensor = kestrel::core::LinearSensor {
        h: nalgebra::Matrix1x2::new(1.0, 0.0),
        r: nalgebra::Matrix1::new(0.1),
    };
    let runs = run_all(
        &BrownHwang::model::<f64>(),
        &sensor,
        SMatrix::<f64, 2, 2>::identity(),
        BrownHwang::DT,
        300,
    );
    assert_agree(&runs);
}

#[test]
fn unobservable_direction_keeps_its_prior_variance() {
    let model = UnobservableBiases::model::<f64>(1e-3);
    let sensor = UnobservableBiases::sensor::<f64>(0.5);
    let p0 = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(10.0, 1.0, 4.0, 4.0));
    let runs = run_all(&model, &sensor, p0, 1.0, 200);
    let v = UnobservableBiases::unobservable_direction::<f64>();
    let prior = (v.transpose() * p0 * v)[(0, 0)];
    for r in &runs {
        let post = (v.transpose() * r.p * v)[(0, 0)];
        // b1 - b2 is uncorrelated with everything the sensor sees, so no update or predict
        // changes its variance; only rounding of the O(||P||) entries enters: 64 ε ||P||.
        assert!(
            (post - prior).abs() <= 64.0 * EPS * r.p.norm(),
            "{}: {post} vs {prior}",
            r.name
        );
    }
    // The observable part converges, so the agreement check uses the observable subspace's
    // conditioning; the unobservable direction is checked above instead.
    let basis = SMatrix::<f64, 4, 3>::from_columns(&[
        SVector::<f64, 4>::new(1.0, 0.0, 0.0, 0.0),
        SVector::<f64, 4>::new(0.0, 1.0, 0.0, 0.0),
        SVector::<f64, 4>::new(0.0, 0.0, 1.0, 1.0) * std::f64::consts::FRAC_1_SQRT_2,
    ]);
    let projected: Vec<Run<3>> = runs
        .iter()
        .map(|r| Run {
            name: r.name.clone(),
            x: basis.transpose() * r.x,
            p: basis.transpose() * r.p * basis,
            kappa_max: r.kappa_max,
        })
        .collect();
    assert_agree(&projected);
}
