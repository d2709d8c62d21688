//! One verdict across forms: a table of bad or hopeless inputs, each run through every form in
//! every update mode (conventional and Joseph in batch and sequential mode, UD, square root),
//! asserting that every one refuses it with the expected typed error and is left bit-identical
//! (the strong guarantee), and that what is refused at construction (a prior, a `Q_d`) is
//! refused for every form alike.

use kestrel::core::{CoreError, DiscreteStep, LinearSensor, MeasurementModel};
use kestrel::filter::{AnyFilter, FilterError, FormKind, KalmanFilter, UpdateMode};
use kestrel_testkit::forms::all_forms;
use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2, Vector3};

const N: usize = 3;

/// Which error every form must give.
#[derive(Debug, Clone, Copy)]
enum Want {
    NotPdR,
    NotSymmetricR,
    Empty,
    /// Any error at all: the forms fail differently but all refuse (a batch form's singular
    /// `S`, a sequential form's lost innovation variance, an overflowing NIS).
    Refused,
}

fn matches(want: Want, got: &FilterError) -> bool {
    match want {
        Want::NotPdR => matches!(got, FilterError::NotPositiveDefiniteR),
        Want::NotSymmetricR => matches!(
            got,
            FilterError::Core(CoreError::NotSymmetric { what: "R", .. })
        ),
        Want::Empty => matches!(got, FilterError::EmptyMeasurement),
        Want::Refused => true,
    }
}

/// Runs one measurement through every form and mode from a correlated prior.
fn every_form_refuses<Mm, const M: usize>(name: &str, model: &Mm, z: &SVector<f64, M>, want: Want)
where
    Mm: MeasurementModel<f64, N, M, Op = ()>,
{
    let p0 = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
    for (variant, mut f) in all_forms(Vector3::new(0.1, -0.2, 0.3), p0).unwrap() {
        let before = format!("{f:?}");
        match f.update(model, &(), z, None) {
            Err(e) => assert!(
                matches(want, &e),
                "{name}: {} gave {e:?}, want {want:?}",
                variant.name()
            ),
            Ok(o) => panic!("{name}: {} accepted it: {o:?}", variant.name()),
        }
        assert_eq!(
            before,
            format!("{f:?}"),
            "{name}: {} changed",
            variant.name()
        );
    }
}

fn sensor<const M: usize>(h: SMatrix<f64, M, N>, r: SMatrix<f64, M, M>) -> LinearSensor<f64, N, M> {
    LinearSensor { h, r }
}

#[test]
fn bad_measurement_noise_gets_one_verdict() {
    let h2 = SMatrix::<f64, 2, N>::new(1.0, 0.0, 0.0, 0.0, 1.0, 1.0);
    let z2 = Vector2::new(0.5, -0.5);
    let cases = [
        (
            "R = diag(-1, 0.5)",
            Matrix2::new(-1.0, 0.0, 0.0, 0.5),
            Want::NotPdR,
        ),
        (
            "R = [[1, 2], [2, 1]]",
            Matrix2::new(1.0, 2.0, 2.0, 1.0),
            Want::NotPdR,
        ),
        ("R singular", Matrix2::new(1.0, 1.0, 1.0, 1.0), Want::NotPdR),
        ("R = 0", Matrix2::zeros(), Want::NotPdR),
        (
            "R asymmetric",
            Matrix2::new(1.0, 0.5, 0.0, 1.0),
            Want::NotSymmetricR,
        ),
    ];
    for (name, r, want) in cases {
        every_form_refuses(name, &sensor(h2, r), &z2, want);
    }
    let h1 = SMatrix::<f64, 1, N>::new(1.0, -1.0, 0.5);
    for r in [0.0, -1.0, -f64::MIN_POSITIVE] {
        every_form_refuses(
            &format!("scalar r = {r}"),
            &sensor(h1, SMatrix::<f64, 1, 1>::new(r)),
            &SVector::<f64, 1>::new(1.0),
            Want::NotPdR,
        );
    }
    // Rounding-level asymmetry (what forming B D B^T leaves) is accepted, and every form
    // then uses the same symmetrised R.
    let b = Matrix2::new(1.0, 0.3, -0.7, 2.0);
    let mut r = b * Matrix2::from_diagonal(&Vector2::new(0.3, 1.7)) * b.transpose();
    r[(0, 1)] *= 1.0 + f64::EPSILON;
    for (variant, mut f) in all_forms(Vector3::zeros(), Matrix3::identity()).unwrap() {
        assert!(
            f.update(&sensor(h2, r), &(), &z2, None).is_ok(),
            "{}",
            variant.name()
        );
    }
}

/// A measurement with no components: one typed error everywhere (it was a panic in the batch
/// forms and a changed `rcond` in the others).
#[test]
fn an_empty_measurement_is_refused_by_every_form() {
    let h0 = SMatrix::<f64, 0, N>::zeros();
    every_form_refuses(
        "M = 0",
        &sensor(h0, SMatrix::<f64, 0, 0>::zeros()),
        &SVector::<f64, 0>::zeros(),
        Want::Empty,
    );
}

/// Contradictory, nearly noise-free rows (rows 2 and 3 of H equal, R = 1e-300 I,
/// z = (1, 2, 3)): no form may commit (UD committed x = (1.59, -9.0e15, 9.0e15) with NIS
/// 1.5e32); and a measurement of 1.7e308 overflows its NIS in every form.
#[test]
fn hopeless_measurements_are_refused_by_every_form() {
    let h = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0);
    every_form_refuses(
        "contradictory rows",
        &sensor(h, Matrix3::identity() * 1e-300),
        &Vector3::new(1.0, 2.0, 3.0),
        Want::Refused,
    );
    let h1 = SMatrix::<f64, 1, N>::new(1.0, 0.0, 0.0);
    every_form_refuses(
        "z = 1.7e308",
        &sensor(h1, SMatrix::<f64, 1, 1>::new(1.0)),
        &SVector::<f64, 1>::new(1.7e308),
        Want::Refused,
    );
}

/// What is refused when it is built is refused for every form: an indefinite or asymmetric
/// `Q_d` never reaches a predict (the covariance forms committed λ_min < 0 from `Q_d = -I`),
/// and a prior that is not symmetric PSD is refused by every constructor alike.
#[test]
fn bad_process_noise_and_priors_are_refused_at_construction() {
    for (name, qd) in [
        ("Q_d = -I", -Matrix3::<f64>::identity()),
        (
            "Q_d indefinite",
            Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        ),
        (
            "Q_d asymmetric",
            Matrix3::new(1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        ),
    ] {
        assert!(
            DiscreteStep::new(Matrix3::identity(), qd).is_err(),
            "{name}"
        );
    }
    let priors = [
        (
            "indefinite",
            Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        ),
        (
            "asymmetric",
            Matrix3::new(1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        ),
        (
            "negative variance",
            Matrix3::from_diagonal(&Vector3::new(1.0, -1e-300, 1.0)),
        ),
    ];
    for (name, p) in priors {
        let verdicts: Vec<String> = FormKind::ALL
            .iter()
            .flat_map(|&form| {
                [UpdateMode::Batch, UpdateMode::Sequential].map(move |mode| {
                    match AnyFilter::new(form, Vector3::zeros(), p, mode) {
                        Ok(_) => "accepted".to_string(),
                        Err(e) => format!("{e}"),
                    }
                })
            })
            .collect();
        assert!(
            verdicts
                .iter()
                .all(|v| v == &verdicts[0] && v != "accepted"),
            "{name}: {verdicts:?}"
        );
    }
}
