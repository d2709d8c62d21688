//! Results near overflow: the covariance form proves most steps finite by its a-priori
//! magnitude bounds (`kestrel_filter`'s `bound` module) and checks the others. A step whose
//! bound proves nothing must still be committed when its result is finite, and a step that
//! overflows after steps the bounds proved must still be caught, leaving the filter unchanged.
//! (Debug builds also assert, after every step, that the stored values are within their
//! bounds, so every test running a covariance filter checks them.)

use kestrel::core::DiscreteStep;
use kestrel::filter::{
    AnyFilter, CovarianceFilter, FilterError, FormKind, KalmanFilter, UpdateMode,
};
use nalgebra::{Matrix2, Vector2};

/// A filter's predict, returning the result and the filter's state after it (`Debug`).
type Predict = Box<dyn FnMut(&DiscreteStep<f64, 2>) -> (Result<(), FilterError>, String)>;

/// Both covariance forms, as their concrete type and behind `AnyFilter`.
fn covariance_filters(x: Vector2<f64>, p: Matrix2<f64>) -> Vec<Predict> {
    let mut out: Vec<Predict> = Vec::new();
    for joseph in [false, true] {
        let mut f = if joseph {
            CovarianceFilter::joseph(x, p).unwrap()
        } else {
            CovarianceFilter::conventional(x, p).unwrap()
        };
        out.push(Box::new(move |s| (f.predict(s), format!("{f:?}"))));
    }
    for form in [FormKind::Conventional, FormKind::Joseph] {
        let mut f = AnyFilter::new(form, x, p, UpdateMode::Batch).unwrap();
        out.push(Box::new(move |s| (f.predict(s), format!("{f:?}"))));
    }
    out
}

/// `Φ = 1e150 I` from `P = I`: the first predict (`P = 1e300 I`) is proved finite by the
/// bounds; the second overflows (`1e600`), its bound is infinite, and the check reports it.
#[test]
fn an_overflow_after_proved_steps_is_caught_and_changes_nothing() {
    let step = DiscreteStep::new(Matrix2::identity() * 1e150, Matrix2::zeros()).unwrap();
    for mut predict in covariance_filters(Vector2::new(1.0, -1.0), Matrix2::identity()) {
        let (first, after_first) = predict(&step);
        first.unwrap();
        let (second, after_second) = predict(&step);
        assert!(
            matches!(
                second,
                Err(FilterError::NonFinite {
                    what: "predicted state or covariance"
                })
            ),
            "{second:?}"
        );
        assert_eq!(
            after_first, after_second,
            "a failed predict changed the filter"
        );
        // The filter still works: a contracting step is accepted.
        let shrink = DiscreteStep::new(Matrix2::identity() * 1e-150, Matrix2::zeros()).unwrap();
        predict(&shrink).0.unwrap();
    }
}

/// `Φ = [[1, 1e300], [0, 1]]` has `||Φ||_∞² = ∞`, so its bound proves nothing; with `P`'s
/// second column zero the result `P = diag(1, 0)`, `x = (1, 0)` is finite (exactly), and it
/// must be committed.
#[test]
fn a_bound_that_proves_nothing_falls_back_to_the_check() {
    let step =
        DiscreteStep::new(Matrix2::<f64>::new(1.0, 1e300, 0.0, 1.0), Matrix2::zeros()).unwrap();
    assert!((step.phi_norm() * step.phi_norm()).is_infinite());
    let p0 = Matrix2::new(1.0, 0.0, 0.0, 0.0);
    let x0 = Vector2::new(1.0, 0.0);
    for joseph in [false, true] {
        let mut f = if joseph {
            CovarianceFilter::joseph(x0, p0).unwrap()
        } else {
            CovarianceFilter::conventional(x0, p0).unwrap()
        };
        f.predict(&step).unwrap();
        assert_eq!(f.p().map(f64::to_bits), p0.map(f64::to_bits));
        assert_eq!(f.state().map(f64::to_bits), x0.map(f64::to_bits));
    }
}
