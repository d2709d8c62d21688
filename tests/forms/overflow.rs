//! Results near overflow: the driver checks every result finite before committing it. A step
//! with huge inputs must still be committed when its result is finite, and a step that
//! overflows must be caught, leaving the filter unchanged.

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

/// `Φ = 1e150 I` from `P = I`: the first predict (`P = 1e300 I`) is finite; the second
/// overflows (`1e600`) and the check reports it (the state, `1e300`, is still finite).
#[test]
fn an_overflow_after_proved_steps_is_caught_and_changes_nothing() {
    let step = DiscreteStep::new(Matrix2::identity() * 1e150, Matrix2::zeros()).unwrap();
    for mut predict in covariance_filters(Vector2::new(1.0, -1.0), Matrix2::identity()) {
        let (first, after_first) = predict(&step);
        first.unwrap();
        let (second, after_second) = predict(&step);
        assert!(
            matches!(second, Err(FilterError::NonFinite { what: "covariance" })),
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

/// `Φ = [[1, 1e300], [0, 1]]` has `||Φ||_∞² = ∞`, so no magnitude bound proves its result
/// finite; with `P`'s second column zero the result `P = diag(1, 0)`, `x = (1, 0)` is finite
/// (exactly), and it must be committed.
#[test]
fn a_huge_step_with_a_finite_result_is_committed() {
    let step =
        DiscreteStep::new(Matrix2::<f64>::new(1.0, 1e300, 0.0, 1.0), Matrix2::zeros()).unwrap();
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

/// Every form's predict at the edges of the exponent range gives `Φ P Φ^T` to rounding, or a
/// typed error: never a silently different matrix (the square-root form dropped every
/// correlation once its factor's squares overflowed, and skipped rows whose squares
/// underflowed). `P = s [[4, 0.4], [0.4, 1]]`, `Φ = [[1, 0.1], [0, 1]]`, `Q_d = s 1e-3 I`; the
/// expected result is `s (Φ P₁ Φ^T + 1e-3 I)` with `P₁ = P / s` (exact scaling by the test's
/// powers of ten is not needed: every entry is compared relative to its own scale). Each form
/// rounds a few times per entry in factorising, propagating and reconstructing: within
/// `64 ε sqrt(P_ii P_jj)`.
#[test]
fn predict_at_the_edges_of_the_exponent_range_is_right_or_refused() {
    let p1 = Matrix2::<f64>::new(4.0, 0.4, 0.4, 1.0);
    let phi = Matrix2::<f64>::new(1.0, 0.1, 0.0, 1.0);
    for s in [
        1e-300f64, 1e-200, 1e-160, 1.0, 1e150, 1e200, 1e300, 1e307, 3e307, 4e307,
    ] {
        let want1 = phi * p1 * phi.transpose() + Matrix2::identity() * 1e-3;
        let step = DiscreteStep::new(phi, Matrix2::identity() * (1e-3 * s)).unwrap();
        for form in FormKind::ALL {
            let mut f =
                AnyFilter::new(form, Vector2::zeros(), p1 * s, UpdateMode::Sequential).unwrap();
            let before = format!("{f:?}");
            match f.predict(&step) {
                Ok(()) => {
                    let got = f.covariance();
                    for i in 0..2 {
                        for j in 0..2 {
                            let scale = (want1[(i, i)] * want1[(j, j)]).sqrt();
                            let err = (got[(i, j)] / s - want1[(i, j)]).abs();
                            assert!(
                                err <= 64.0 * f64::EPSILON * scale,
                                "{form:?} s = {s:e}: P[{i}{j}] = {:e}, want {:e}",
                                got[(i, j)],
                                want1[(i, j)] * s
                            );
                        }
                    }
                }
                Err(FilterError::NonFinite { .. }) => {
                    assert_eq!(before, format!("{f:?}"), "{form:?} s = {s:e} changed");
                }
                Err(e) => panic!("{form:?} s = {s:e}: {e:?}"),
            }
        }
    }
}

/// An update near the top of the exponent range: `P = diag(1e308, 1)` measured with
/// `r = 1e307`. `P⁺_00 = P r / (P + r) = 1e308 / 11` is finite, but several intermediate
/// products are not if taken in the wrong order (the UD form's `D_j α_{j-1}` before dividing
/// by `α_j`, the square-root form's `(S φ) φ^T` before its factor `γ`, and the rounding bound
/// of the innovation variance before its factor `γ`: all three refused this update once, while
/// the covariance forms accepted it). Every form in every mode must accept it with that
/// variance to rounding: the conventional form's `P - k P` loses about `ε P / P⁺ = 11 ε` to
/// cancellation, the others less; 64 ε covers every form.
#[test]
fn an_update_near_overflow_gets_one_verdict_from_every_form() {
    use kestrel::core::LinearSensor;
    use nalgebra::{Matrix1, Matrix1x2, Vector1};
    let p = Matrix2::new(1e308, 0.0, 0.0, 1.0);
    let sensor = LinearSensor {
        h: Matrix1x2::new(1.0, 0.0),
        r: Matrix1::new(1e307),
    };
    let want: f64 = 1e308 / 11.0;
    for form in FormKind::ALL {
        for mode in [UpdateMode::Batch, UpdateMode::Sequential] {
            let mut f = AnyFilter::new(form, Vector2::zeros(), p, mode).unwrap();
            let out = f.update(&sensor, &(), &Vector1::new(2.0), None);
            let out = out.unwrap_or_else(|e| panic!("{form:?}/{mode:?}: {e}"));
            assert!(out.is_accepted());
            let p00 = f.covariance()[(0, 0)];
            assert!(
                ((p00 - want) / want).abs() <= 64.0 * f64::EPSILON,
                "{form:?}/{mode:?}: {p00:e} vs {want:e}"
            );
        }
    }
}
