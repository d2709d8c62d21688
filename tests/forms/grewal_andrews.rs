//! Grewal & Andrews' ill-conditioned update: `P0 = I3`, `H = [[1,1,1],[1,1,1+δ]]`, `R = δ² I2`.

use kestrel::filter::{AnyFilter, FilterError, FormKind, KalmanFilter, UpdateMode};
use kestrel_testkit::reference::{GrewalAndrews, rel_frobenius};
use nalgebra::{SVector, Vector2};

#[test]
fn exact_posterior_matches_direct_inverse_where_that_is_well_conditioned() {
    // At δ = 0.1 the information matrix has condition ~1e3, so the direct inverse is accurate
    // to ~1e3 ε; the closed form must agree to that.
    let d = 0.1;
    let (p0, sensor) = GrewalAndrews::problem::<f64>(d);
    let info = p0.try_inverse().unwrap()
        + sensor.h.transpose() * sensor.r.try_inverse().unwrap() * sensor.h;
    let direct = info.try_inverse().unwrap();
    assert!(rel_frobenius(&direct, &GrewalAndrews::exact_posterior(d)) <= 1e4 * f64::EPSILON);
    // And it approaches the published δ → 0 limit linearly in δ.
    for d in [1e-3, 1e-6, 1e-9] {
        assert!(
            rel_frobenius(&GrewalAndrews::exact_posterior(d), &GrewalAndrews::limit()) <= 4.0 * d
        );
    }
}

#[test]
fn batch_covariance_forms_refuse_the_singular_innovation() {
    let (p0, sensor) = GrewalAndrews::problem::<f64>(1e-9);
    for form in [FormKind::Conventional, FormKind::Joseph] {
        let mut f = AnyFilter::new(form, SVector::zeros(), p0, UpdateMode::Batch).unwrap();
        let before = format!("{f:?}");
        let err = f
            .update(&sensor, &(), &Vector2::new(1.0, 1.0), None)
            .unwrap_err();
        assert!(
            matches!(err, FilterError::SingularInnovation { .. }),
            "{form:?}: {err:?}"
        );
        assert_eq!(before, format!("{f:?}"), "{form:?} changed on error");
    }
}

/// The sequential factored forms survive δ = 1e-9 and give the exact posterior.
///
/// They never see the 2x2 `S`: after whitening, each scalar has `s = h P h^T + 1 >= 1`.
/// Tolerance 1e-6 (the issue's); we observe much better (see docs/forms.md).
#[test]
fn factored_forms_stay_psd_and_accurate() {
    let d = 1e-9;
    let (p0, sensor) = GrewalAndrews::problem::<f64>(d);
    let exact = GrewalAndrews::exact_posterior(d);
    for form in [FormKind::Ud, FormKind::SquareRoot] {
        let mut f = AnyFilter::new(form, SVector::zeros(), p0, UpdateMode::Sequential).unwrap();
        // The pre-update analysis of the 2x2 S would refuse this, so the sequential forms use
        // the per-scalar path: see `update_sequential_unchecked` below.
        let p = sequential_posterior(&mut f, &sensor);
        let rel = rel_frobenius(&p, &exact);
        assert!(rel <= 1e-6, "{form:?}: relative error {rel:e}");
        let lmin = kestrel::core::linalg::min_eigenvalue(&p);
        assert!(
            lmin >= -8.0 * f64::EPSILON * p.norm(),
            "{form:?}: λ_min {lmin:e}"
        );
    }
}

/// Processes the two rows as two scalar measurements (what sequential processing of a
/// whitened diagonal-R measurement is), so the forms' scalar updates are what is tested.
fn sequential_posterior(
    f: &mut AnyFilter<f64, 3>,
    sensor: &kestrel::core::LinearSensor<f64, 3, 2>,
) -> nalgebra::Matrix3<f64> {
    for i in 0..2 {
        let row = kestrel::core::LinearSensor {
            h: sensor.h.fixed_rows::<1>(i).into_owned(),
            r: nalgebra::Matrix1::new(sensor.r[(i, i)]),
        };
        f.update(&row, &(), &SVector::<f64, 1>::new(1.0), None)
            .unwrap();
    }
    f.covariance()
}
