//! The square-root information form: diffuse priors against closed forms, the data kept pending
//! until every state is determined, and what it refuses. (Its agreement with the other forms
//! on random problems and its verdicts on bad input are in the cross-form suites.)

use kestrel::core::{DiscreteStep, LinearSensor};
use kestrel::filter::{FilterError, KalmanFilter, SrifFilter};
use nalgebra::{Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};

/// `|a - b| <= k ε |b|`.
fn close(a: f64, b: f64, k: f64) -> bool {
    (a - b).abs() <= k * f64::EPSILON * b.abs()
}

/// Height and vertical speed both diffuse, two height fixes `dt` apart, no process noise: the
/// estimate is the two-point fit `h = z1`, `v = (z1 - z0) / dt`, with covariance
/// `[[r, r/dt], [r/dt, 2r/dt²]]` — exactly what no covariance form can start from.
///
/// Tolerance: the first fix leaves `z` pending (one reflection, exact here: it moves `h` into
/// an empty row); the predict and the second fix each round every entry a few times (at most
/// `4 (N + 1)` roundings of `ε/2` on the way to the state and covariance): `16 ε` relative.
#[test]
fn a_diffuse_prior_gives_the_two_point_fit() {
    let (r, dt, z0, z1) = (4.0, 0.5, 100.0, 103.0);
    let mut kf = SrifFilter::diffuse(Vector2::new(7.0, -3.0), Matrix2::zeros(), &[0, 1]).unwrap();
    let fix = LinearSensor {
        h: Matrix1x2::new(1.0, 0.0),
        r: Matrix1::new(r),
    };
    let step = DiscreteStep::new(Matrix2::new(1.0, dt, 0.0, 1.0), Matrix2::zeros()).unwrap();
    kf.update(&fix, &(), &Vector1::new(z0), None).unwrap();
    // One fix does not determine the speed: no estimate, no covariance, no NEES, no number.
    assert!(!kf.factors().determined());
    assert!(kf.covariance().iter().all(|v| *v == f64::INFINITY));
    assert_eq!(kf.nees(&Vector2::new(1.0, 1.0)), None);
    assert_eq!(
        kf.state(),
        &Vector2::new(7.0, -3.0),
        "the reference is kept"
    );
    kf.predict(&step).unwrap();
    assert!(!kf.factors().determined());
    let out = kf.update(&fix, &(), &Vector1::new(z1), None).unwrap();
    assert!(kf.factors().determined());
    let (x, p) = (kf.state(), kf.covariance());
    assert!(close(x[0], z1, 16.0), "h = {}", x[0]);
    assert!(close(x[1], (z1 - z0) / dt, 16.0), "v = {}", x[1]);
    assert!(close(p[(0, 0)], r, 16.0), "{p}");
    assert!(close(p[(0, 1)], r / dt, 16.0), "{p}");
    assert!(close(p[(1, 1)], 2.0 * r / (dt * dt), 16.0), "{p}");
    // Two data for two unknowns: nothing left over, NIS 0 (to rounding of the residuals).
    assert!(out.innovation().nis <= 1e-20, "{}", out.innovation().nis);
    assert!(kf.factors().z().iter().all(|v| *v == 0.0));
}

/// The usual substitute for a diffuse prior, a large variance in a covariance form, against the
/// information form on the same data: the substitute's error is the ratio of `r` to the large
/// variance (the prior it pretends to have), and nothing smaller.
#[test]
fn a_large_prior_variance_is_only_an_approximation() {
    use kestrel::filter::{CovarianceFilter, CovarianceUpdate, UpdateMode};
    let (r, z) = (4.0f64, 120.0f64);
    let fix = LinearSensor {
        h: Matrix1x2::new(1.0, 0.0),
        r: Matrix1::new(r),
    };
    let p = Matrix2::new(0.0, 0.0, 0.0, 0.01);
    let mut exact = SrifFilter::diffuse(Vector2::zeros(), p, &[0]).unwrap();
    exact.update(&fix, &(), &Vector1::new(z), None).unwrap();
    for big in [1e6, 1e10] {
        let mut approx = CovarianceFilter::new(
            Vector2::zeros(),
            Matrix2::new(big, 0.0, 0.0, 0.01),
            CovarianceUpdate::Joseph,
            UpdateMode::Batch,
        )
        .unwrap();
        approx.update(&fix, &(), &Vector1::new(z), None).unwrap();
        // Exact: P⁺_hh = big r / (big + r), x⁺_h = big z / (big + r).
        let rel = (approx.covariance()[(0, 0)] - exact.covariance()[(0, 0)]).abs() / r;
        let want = r / (big + r);
        assert!(
            (rel - want).abs() <= 0.01 * want,
            "{big:e}: {rel:e} against {want:e}"
        );
    }
    assert!(close(exact.covariance()[(0, 0)], r, 4.0));
    assert!(close(exact.state()[0], z, 4.0));
}

/// What the information form cannot do is refused, typed, and leaves it unchanged: a singular
/// transition (its time update needs `Φ^{-1}`), one singular to working precision (1-norm
/// condition `>= 1/(N ε)`), a factor that is not upper triangular.
#[test]
fn what_the_information_form_cannot_do_is_refused() {
    let mut kf = SrifFilter::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    let before = format!("{kf:?}");
    for phi in [
        Matrix2::new(1.0, 0.0, 0.0, 0.0),
        Matrix2::new(1.0, 1.0, 1.0, 1.0 + 1e-17),
        Matrix2::new(1.0, 0.0, 0.0, 1e-16),
    ] {
        let step = DiscreteStep::new(phi, Matrix2::identity()).unwrap();
        assert!(
            matches!(
                kf.predict(&step),
                Err(FilterError::SingularTransition { .. })
            ),
            "{phi}"
        );
        assert_eq!(before, format!("{kf:?}"));
    }
    // Well conditioned but far from I: taken.
    let step = DiscreteStep::new(Matrix2::new(0.0, 2.0, -3.0, 0.0), Matrix2::zeros()).unwrap();
    kf.predict(&step).unwrap();
    let p = kf.covariance();
    assert!(close(p[(0, 0)], 4.0, 8.0) && close(p[(1, 1)], 9.0, 8.0) && p[(0, 1)].abs() <= 1e-15);
    assert!(matches!(
        SrifFilter::from_information(Vector2::zeros(), Matrix2::new(1.0, 0.0, 0.5, 1.0)),
        Err(FilterError::NotUpperTriangular { row: 1, column: 0 })
    ));
    assert!(matches!(
        SrifFilter::diffuse(Vector2::<f64>::zeros(), Matrix2::identity(), &[2]),
        Err(FilterError::StateIndexOutOfRange { index: 2, .. })
    ));
}

/// `from_information` keeps the factor exactly, and an information form built from `P` gives
/// back `P`'s own NEES `e^T P^{-1} e = ||R e||²` without a solve.
#[test]
fn information_given_directly_is_kept() {
    let r = Matrix2::new(2.0, -1.0, 0.0, 0.5);
    let kf = SrifFilter::from_information(Vector2::zeros(), r).unwrap();
    assert_eq!(kf.factors().r(), &r);
    let e = Vector2::new(0.3, -0.7);
    let y = r.transpose() * r;
    assert!(close(
        kf.nees(&e).unwrap(),
        (e.transpose() * y * e)[(0, 0)],
        4.0
    ));
    // P = Y^{-1}.
    let p = y.try_inverse().unwrap();
    let got = kf.covariance();
    for (g, w) in got.iter().zip(p.iter()) {
        assert!(close(*g, *w, 16.0), "{got} against {p}");
    }
}

/// A measurement whose whitened row is far larger than the information it meets, `w = h / σ =
/// (1e200, 1e10)` against `R = I`: the reflection's `β` must not be formed from the unscaled
/// norm (`1 / (ν (ν + |x0|))` is zero at `ν = 1e200`, and the reflection would then silently
/// not be applied, keeping `P_22 = 1e-20` where the answer is 1). Closed form: `Y = I + w w^T`,
/// so `P = I - w w^T / (1 + w^T w)`, whose `P_22 = 1 - 1e20 / (1 + 1e20 + 1e400) = 1` and
/// `P_12 = -1e210 / (1 + 1e20 + 1e400) = -1e-190` to far below rounding. No covariance form can
/// take this update (`h^T P h = 1e380` overflows); the information form can.
///
/// Tolerance: two reflections and the two triangular solves of `P = R^{-1} R^{-T}`, each
/// entry rounded at most `4 (N + 1)` times by `ε/2`: `16 ε` relative; and the second column's
/// `w_2 = 1e10` leaves the rounding of its reflection, up to `4 ε w_2`, below the diagonal,
/// where it adds its square to `R_22² = 1` (`(4 ε 1e10)²`, about `8e-11`).
#[test]
fn a_whitened_row_far_above_the_information_is_reflected() {
    let mut kf = SrifFilter::new(Vector2::zeros(), Matrix2::identity()).unwrap();
    let row = LinearSensor {
        h: Matrix1x2::new(1e190, 1.0),
        r: Matrix1::new(1e-20),
    };
    kf.update(&row, &(), &Vector1::new(0.0), None).unwrap();
    let k = 16.0 + (4.0 * f64::EPSILON * 1e10).powi(2) / f64::EPSILON;
    let p = kf.covariance();
    assert!(close(p[(1, 1)], 1.0, k), "{p:e}");
    assert!(close(p[(0, 1)], -1e-190, k), "{p:e}");
    let r = kf.factors().r();
    // R^T R = Y: its (1, 2) entry is w_1 w_2 = 1e210, so R_12 = w_2 = 1e10, and R_22 = 1.
    assert!(close(r[(0, 1)], 1e10, 16.0), "{r:e}");
    assert!(close(r[(1, 1)], 1.0, k), "{r:e}");
}

/// The paper's conventional filter (height, vertical speed, baro bias and scale factor) with
/// a height prior of `σ = 1 … 1e-150` (information up to `1e150` on the height), through a
/// baro and a GPS update per epoch and three time updates, against the square-root form in
/// double-double. One step of process noise leaves the height a variance near `1e-2`
/// whatever its prior, so the time update forms what is left of `R Φ^{-1}` by cancellation:
/// at `σ = 1e-30` it kept nothing but rounding (a height variance of 16 where the answer is
/// 0.01, reported `ok`), and from `σ = 1e-100` a reflection formed from the unscaled norm
/// divided by an underflowed square (`R is not finite`). Now every step either stays within
/// its bound or is refused as [`FilterError::InformationCancelled`]; the prior information
/// the covariance forms handle easily (`σ >= 1e-8` here) is taken, and a step that keeps
/// under one digit by its own bound is reported `failing`.
///
/// Tolerance of a taken result: the rounding of each step, backward stable column by column
/// with `γ = 4 (N + 1) ε` of each column's norm (Higham, *Accuracy and Stability*, Thm 19.4),
/// moves each variance by at most `2 γ cond(R)` relative per step, with
/// `cond(R) = || |R^{-1}| |R| ||_∞` Skeel's condition number (which the information's range
/// does not change), computed from the final `R`; and each time update's cancellation adds its
/// own bound, [`SrifForm::cancellation`](kestrel::filter::SrifForm::cancellation), relative to
/// `||P⁻||_F` (so `bound · ||P||_F` absolute; the transition here neither grows nor shrinks
/// what earlier steps left, `||Φ|| ≈ 1`).
#[test]
fn information_far_above_what_a_time_update_leaves_is_refused_not_cancelled() {
    use kestrel::core::Dd;
    use kestrel::filter::{SqrtFilter, Verdict};
    use nalgebra::{Matrix4, SMatrix, Vector4};
    let dt = 0.1;
    let mut phi = Matrix4::identity();
    phi[(0, 1)] = dt;
    phi[(1, 0)] = 3.08e-6 * dt;
    phi[(2, 2)] = (-dt / 100.0f64).exp();
    let qa = 2.5e-5;
    let mut qd = Matrix4::zeros();
    qd[(0, 0)] = qa * dt * dt * dt / 3.0;
    qd[(0, 1)] = qa * dt * dt / 2.0;
    qd[(1, 0)] = qd[(0, 1)];
    qd[(1, 1)] = qa * dt;
    qd[(2, 2)] = 1e-4 * dt;
    let baro = SMatrix::<f64, 1, 4>::new(1.0, 0.0, 1.0, 1000.0);
    let gps = SMatrix::<f64, 1, 4>::new(1.0, 0.0, 0.0, 0.0);
    let step = DiscreteStep::new(phi, qd).unwrap();
    let step_dd = DiscreteStep::new(phi.map(Dd::from), qd.map(Dd::from)).unwrap();
    let gamma = 4.0 * 5.0 * f64::EPSILON;
    for sigma in [1.0, 1e-4, 1e-8, 1e-12, 1e-15, 1e-30, 1e-100, 1e-150] {
        let p0 = Matrix4::from_diagonal(&Vector4::new(sigma * sigma, 1.0, 100.0, 1e-4));
        let mut kf = SrifFilter::new(Vector4::zeros(), p0).unwrap();
        let mut reference = SqrtFilter::new(Vector4::zeros(), p0.map(Dd::from)).unwrap();
        let mut refused = None;
        // Σ over the steps of `γ` and of the time updates' cancellation bounds.
        let (mut rounding, mut cancelled) = (0.0, 0.0);
        'epochs: for epoch in 0..4 {
            if epoch > 0 {
                reference.predict(&step_dd).unwrap();
                let before = format!("{kf:?}");
                match kf.predict(&step) {
                    Ok(()) => {
                        rounding += gamma;
                        cancelled += kf.factors().cancellation();
                    }
                    Err(e) => {
                        assert!(
                            matches!(e, FilterError::InformationCancelled { .. }),
                            "σ = {sigma:e}, epoch {epoch}: {e}"
                        );
                        assert_eq!(before, format!("{kf:?}"), "a refusal changes nothing");
                        refused = Some(epoch);
                        break 'epochs;
                    }
                }
            }
            for (h, r) in [(baro, 9.0), (gps, 225.0)] {
                let z = 1.0;
                let row = LinearSensor {
                    h,
                    r: Matrix1::new(r),
                };
                kf.update(&row, &(), &Vector1::new(z), None)
                    .unwrap_or_else(|e| panic!("σ = {sigma:e}, epoch {epoch}: {e}"));
                rounding += gamma;
                let row = LinearSensor {
                    h: h.map(Dd::from),
                    r: Matrix1::new(Dd::from(r)),
                };
                reference
                    .update(&row, &(), &Vector1::new(Dd::from(z)), None)
                    .unwrap();
            }
        }
        if sigma >= 1e-8 {
            assert_eq!(refused, None, "σ = {sigma:e}: refused a prior it can take");
        }
        if sigma <= 1e-30 {
            assert_eq!(
                refused,
                Some(1),
                "σ = {sigma:e}: its first time update cancels"
            );
        }
        if refused.is_some() {
            continue;
        }
        let r = kf.factors().r();
        let inv = r
            .solve_upper_triangular(&Matrix4::identity())
            .expect("determined");
        let cond = (inv.abs() * r.abs())
            .row_iter()
            .map(|row| row.sum())
            .fold(0.0, f64::max);
        let (p, want) = (kf.covariance(), reference.covariance());
        let want = want.map(kestrel::core::scalar::to_f64);
        let mut worst = 0.0f64;
        for i in 0..4 {
            let w = want[(i, i)];
            let bound = 2.0 * cond * rounding * w + cancelled * want.norm();
            let e = (p[(i, i)] - w).abs();
            assert!(
                e <= bound,
                "σ = {sigma:e}: P_{i}{i} = {:e} against {w:e}: {e:e} above {bound:e}",
                p[(i, i)]
            );
            worst = worst.max(e / w);
        }
        // A result whose own bound keeps under one digit says so.
        if kf.factors().cancellation() >= 0.1 {
            assert_eq!(kf.health().verdict, Verdict::Failing, "σ = {sigma:e}");
        }
        assert!(
            worst <= 1e-3 || kf.health().verdict != Verdict::Ok,
            "σ = {sigma:e}: {worst:e} wrong and reported ok"
        );
    }
}
