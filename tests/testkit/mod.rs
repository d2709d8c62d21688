//! The conformance suite that `kestrel_testkit::conformance` offers users, run on the paper's
//! models (which must pass) and on deliberately broken ones (which must fail, so that no check
//! is one that cannot).

use kestrel::core::{LinearSensor, MeasurementModel, VanLoan};
use kestrel::filter::FormKind;
use kestrel::ins::conventional::{BaroMeasurement, ConventionalModel};
use kestrel::ins::sensors::Barometer;
use kestrel_testkit::conformance::{
    Mismatch, Step, check_consistency, check_forms, check_jacobian,
};
use nalgebra::{Matrix1, Matrix1x2, SMatrix, SVector, Vector1, Vector2};

/// A slant range to a beacon 50 m away horizontally and 100 m up: nonlinear in the height
/// error `x[0]`; `H` is its derivative at `x = 0`, or (broken) that derivative with a wrong sign.
struct Range {
    broken: bool,
}

impl MeasurementModel<f64, 2, 1> for Range {
    type Op = ();
    fn h(&self, _: &()) -> Matrix1x2<f64> {
        let d = (50f64.powi(2) + 100f64.powi(2)).sqrt();
        let g = 100.0 / d;
        Matrix1x2::new(if self.broken { -g } else { g }, 0.0)
    }
    fn r(&self, _: &()) -> Matrix1<f64> {
        Matrix1::new(1.0)
    }
    fn predict(&self, x: &Vector2<f64>, _: &()) -> Vector1<f64> {
        Vector1::new((50f64.powi(2) + (100.0 + x[0]).powi(2)).sqrt())
    }
}

#[test]
fn the_jacobian_check_passes_a_right_h_and_catches_a_wrong_one() {
    let (x, s) = (Vector2::zeros(), Vector2::new(10.0, 1.0));
    check_jacobian(&Range { broken: false }, &(), &x, &s).unwrap();
    assert!(matches!(
        check_jacobian(&Range { broken: true }, &(), &x, &s),
        Err(Mismatch::Jacobian {
            row: 0,
            column: 0,
            ..
        })
    ));
    // The paper's baro measurement at 1000 m (linear: H x is its predict).
    let baro = BaroMeasurement::new(&Barometer::default());
    let x4 = SVector::<f64, 4>::new(3.0, 0.1, 2.0, 1e-3);
    check_jacobian(&baro, &1000.0, &x4, &SVector::repeat(1.0)).unwrap();
    assert!(matches!(
        check_jacobian(&Range { broken: false }, &(), &x, &Vector2::new(0.0, 1.0)),
        Err(Mismatch::Input(_))
    ));
}

/// The paper's conventional filter model and baro at 1000 m, 200 epochs of 0.1 s with a
/// measurement every other epoch: every form agrees within the propagated bound.
#[test]
fn every_form_agrees_on_the_papers_conventional_model() {
    let sc = kestrel::vertical::scenario::Scenario::paper();
    let paper = sc.resolve().unwrap().paper.unwrap();
    let model = ConventionalModel::new(&paper.baro, &sc.accel);
    let baro = BaroMeasurement::new(&paper.baro);
    let p0 =
        SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(625.0, 100.0, 100.0, 1e-4));
    let steps: Vec<Step<1>> = (0..200)
        .map(|k| Step {
            dt: 0.1,
            z: (k % 2 == 0).then(|| Vector1::new(((k % 7) as f64 - 3.0) * 0.5)),
        })
        .collect();
    check_forms(
        &model,
        &(),
        &VanLoan,
        &baro,
        &1000.0,
        SVector::zeros(),
        p0,
        &steps,
    )
    .unwrap();
}

/// Constant velocity with position fixes: consistent with the right model; a measurement
/// whose `predict` carries a 3σ offset that its `H` does not (an inconsistent pair) fails NIS.
#[test]
fn the_consistency_check_passes_a_consistent_filter_and_catches_an_offset() {
    use kestrel::core::{LtiModel, SpectralDensity};
    let model = LtiModel {
        f: SMatrix::<f64, 2, 2>::new(0.0, 1.0, 0.0, 0.0),
        g: SMatrix::<f64, 2, 1>::new(0.0, 1.0),
        qc: SpectralDensity::Diagonal(Vector1::new(0.1)),
    };
    let fix = LinearSensor {
        h: Matrix1x2::new(1.0, 0.0),
        r: Matrix1::new(4.0),
    };
    let p0 = SMatrix::<f64, 2, 2>::from_diagonal(&Vector2::new(100.0, 1.0));
    for form in [FormKind::Conventional, FormKind::Ud, FormKind::Srif] {
        let c = check_consistency(
            &model,
            &(),
            &VanLoan,
            1.0,
            &fix,
            &(),
            form,
            Vector2::zeros(),
            p0,
            50,
            40,
            7,
        )
        // `Ok` is the verdict: the mean NEES and NIS are inside their derived bounds.
        .unwrap_or_else(|e| panic!("{form:?}: {e}"));
        assert!(c.mean_nees.is_finite() && c.mean_nis.is_finite(), "{c:?}");
    }
    struct Offset(LinearSensor<f64, 2, 1>);
    impl MeasurementModel<f64, 2, 1> for Offset {
        type Op = ();
        fn h(&self, op: &()) -> Matrix1x2<f64> {
            self.0.h(op)
        }
        fn r(&self, op: &()) -> Matrix1<f64> {
            self.0.r(op)
        }
        fn predict(&self, x: &Vector2<f64>, _: &()) -> Vector1<f64> {
            Vector1::new(x[0] + 6.0)
        }
    }
    assert!(matches!(
        check_consistency(
            &model,
            &(),
            &VanLoan,
            1.0,
            &Offset(fix),
            &(),
            FormKind::Ud,
            Vector2::zeros(),
            p0,
            50,
            40,
            7,
        ),
        Err(Mismatch::Inconsistent {
            what: "NEES" | "NIS",
            ..
        })
    ));
}

/// The square-root information form rounds in the information domain: a state with a tiny
/// prior variance (σ = 2.8e-4, information 1.3e7) and a process noise far above it (a
/// Gauss-Markov bias with τ = 1 s and driving σ = 68, so `Q_d` ≈ 418 over 0.1 s) leaves its
/// time update cancelling information of size 3.6e3 down to 0.05. Its covariance then errs by
/// more than the covariance forms' bound allows (found by the sensor-forms property over
/// random error models), and within the information bound `RoundingBound` derives for it.
#[test]
fn the_srif_needs_its_information_bound_when_process_noise_dwarfs_the_prior() {
    use kestrel::core::Discretiser;
    use kestrel::filter::{AnyFilter, KalmanFilter, UpdateMode};
    use kestrel::ins::aiding::gps::GpsSensor;
    use kestrel::ins::aiding::{Bias, Kinematics, SensorCommon};
    use kestrel_testkit::conformance::RoundingBound;
    use kestrel_testkit::sensor::{Core, check_sensor_forms, sensor_filter};
    let gps = GpsSensor {
        common: SensorCommon {
            bias: Bias::GaussMarkov {
                tau: 1.0,
                driving_sigma: 67.92321616317815,
                initial_sigma: 0.0002787097542936188,
            },
            ..SensorCommon::white("s", 10.0, 133.90651951397697)
        },
    };
    let at = Kinematics {
        t: 0.0,
        h: 0.0,
        v: 0.0,
    };
    let (model, _, p0) = sensor_filter::<f64, 3>(&gps, &at, Core::paper()).unwrap();
    let step = VanLoan.discretise_model(&model, &(), 0.1).unwrap().step;
    let run = |form| {
        let mut f = AnyFilter::new(form, SVector::zeros(), p0, UpdateMode::Sequential).unwrap();
        f.predict(&step).unwrap();
        f.covariance()
    };
    let distance = (run(FormKind::Srif) - run(FormKind::SquareRoot)).norm();
    let mut bound = RoundingBound::new(3, f64::EPSILON, p0.norm());
    bound.predict(step.phi().norm(), step.qd().norm(), p0.norm());
    let covariance_only = 2.0 * bound.e;
    // The prior is diagonal: its smallest eigenvalue is its smallest variance.
    let lambda = p0.diagonal().min();
    bound.information_predict(
        lambda,
        step.phi(),
        step.qd(),
        run(FormKind::SquareRoot).norm(),
    );
    assert!(
        distance > covariance_only,
        "{distance:e} <= {covariance_only:e}: the case no longer needs the information bound"
    );
    assert!(
        distance <= bound.e + bound.srif(),
        "{distance:e} > {:e}",
        bound.e + bound.srif()
    );
    // And the conformance check, which carries the same bound, passes it.
    let steps = [Step {
        dt: 0.1,
        z: Some(Vector1::new(10.0)),
    }];
    check_sensor_forms::<f64>(&gps, &at, Core::paper(), &steps).unwrap();
}
