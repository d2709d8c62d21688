//! Property tests over random predict/update sequences, including ill-conditioned inputs
//! (condition numbers up to 1e10) and unstable `Φ`. Case counts come from `PROPTEST_CASES`.
//!
//! Tolerance model: the first-order rounding-error propagation of
//! `kestrel_testkit::conformance::RoundingBound` (each step adds `c N ε` times the size of
//! the terms it forms and amplifies the error already present, and the square-root
//! information form's bound adds the information-domain term of its updates; its rustdoc has
//! the formulas), which users' own suites get from the testkit. For agreement *between* forms
//! each is within its own bound of the truth, so their difference is within the sum.
use kestrel::core::linalg::min_eigenvalue;
use kestrel::core::{DiscreteStep, LinearSensor};
use kestrel::filter::{
    AnyFilter, CovarianceFilter, FilterError, FormKind, Gate, KalmanFilter, UpdateMode,
    UpdateOutcome,
};
use kestrel_testkit::conformance::RoundingBound;
use kestrel_testkit::forms::all_forms;
use kestrel_testkit::strategies::{Op, measurement_row, op_sequence, spd};
use nalgebra::{Matrix1, SMatrix, SVector};
use proptest::prelude::*;

const N: usize = 4;
const EPS: f64 = f64::EPSILON;

fn sensor(h: &SMatrix<f64, 1, N>, r: f64) -> LinearSensor<f64, N, 1> {
    LinearSensor {
        h: *h,
        r: Matrix1::new(r),
    }
}

/// Runs `ops` through `f`, checking symmetry/PSD after every step and `P⁺ <= P⁻` after every
/// update, against the propagated rounding bound of its form (the square-root information
/// form's carries its information term, `RoundingBound::srif`). Returns the final bound.
fn run_checked(f: &mut AnyFilter<f64, N>, ops: &[Op<N>]) -> Result<f64, TestCaseError> {
    let mut bound = RoundingBound::new(N, EPS, f.covariance().norm());
    let own = |b: &RoundingBound, f: &AnyFilter<f64, N>| {
        if f.form() == FormKind::Srif {
            b.srif()
        } else {
            b.e
        }
    };
    for op in ops {
        let before = f.covariance();
        let lambda = min_eigenvalue(&before);
        match op {
            Op::Predict(phi, qd) => {
                f.predict(&DiscreteStep::new(*phi, *qd).unwrap()).unwrap();
                if matches!(f.form(), FormKind::Conventional | FormKind::Joseph) {
                    // The covariance forms' time update mirrors its upper triangle.
                    let p = f.covariance();
                    prop_assert_eq!(p.map(f64::to_bits), p.transpose().map(f64::to_bits));
                }
                bound.predict(phi.norm(), qd.norm(), before.norm());
                bound.information_predict(lambda, phi, qd, f.covariance().norm());
            }
            Op::Update(h, r, z) => {
                let out = f.update(&sensor(h, *r), &(), &SVector::<f64, 1>::new(*z), None);
                let gain = match out {
                    Ok(UpdateOutcome::Accepted(inn)) => inn.gain,
                    // A singular S can arise legitimately when P is nearly singular along h and
                    // r is tiny; the filter must then be unchanged (checked elsewhere).
                    Err(FilterError::SingularInnovation { .. }) => continue,
                    other => return Err(TestCaseError::fail(format!("update failed: {other:?}"))),
                };
                bound.update(gain.norm(), h.norm(), before.norm());
                let after = f.covariance();
                bound.information_update(lambda, h, &Matrix1::new(*r), after.norm());
                let e = own(&bound, f);
                // P⁻ - P⁺ = K S K^T is PSD.
                let dmin = min_eigenvalue(&(before - after));
                prop_assert!(
                    dmin >= -2.0 * e,
                    "{:?}: P+ > P- by {dmin:e} (bound {e:e})",
                    f.form()
                );
            }
        }
        let e = own(&bound, f);
        let p = f.covariance();
        let asym = (p - p.transpose()).norm();
        prop_assert!(asym <= e, "{:?}: asymmetry {asym:e} > {e:e}", f.form());
        prop_assert!(
            min_eigenvalue(&p) >= -e,
            "{:?}: λ_min {:e} < -{e:e}",
            f.form(),
            min_eigenvalue(&p)
        );
    }
    Ok(own(&bound, f))
}

proptest! {
    /// Symmetry, positive semi-definiteness and `P⁺ <= P⁻` hold for every form.
    #[test]
    fn covariance_stays_symmetric_psd_and_updates_shrink_it(p0 in spd::<N>(1e10, 10.0), ops in op_sequence::<N>(20, 1e10, 0.6)) {
        for (_, mut f) in all_forms(SVector::zeros(), p0).unwrap() {
            run_checked(&mut f, &ops)?;
        }
    }

    /// All forms agree in f64: each is within its propagated rounding bound of the truth, so
    /// any two are within the sum of their bounds.
    #[test]
    fn all_forms_agree_in_f64(p0 in spd::<N>(1e10, 10.0), ops in op_sequence::<N>(20, 1e10, 0.6)) {
        let mut results = Vec::new();
        for (v, mut f) in all_forms(SVector::zeros(), p0).unwrap() {
            let e = run_checked(&mut f, &ops)?;
            results.push((v.name(), f.covariance(), e));
        }
        let (ref name0, p0, e0) = results[0];
        for (name, p, e) in &results[1..] {
            let tol = e0 + e;
            prop_assert!((p - p0).norm() <= tol, "{name} vs {name0}: |ΔP| {:e} > {tol:e}", (p - p0).norm());
        }
    }

    /// At the optimal gain, Joseph's update equals the conventional one.
    #[test]
    fn joseph_equals_conventional_at_optimal_gain(p0 in spd::<N>(1e6, 10.0), h in measurement_row::<N>(), lr in -3.0f64..2.0, z in -5.0f64..5.0) {
        let r = 10f64.powf(lr);
        let mut c = CovarianceFilter::conventional(SVector::zeros(), p0).unwrap();
        let mut j = CovarianceFilter::joseph(SVector::zeros(), p0).unwrap();
        let zv = SVector::<f64, 1>::new(z);
        let oc = c.update(&sensor(&h, r), &(), &zv, None).unwrap();
        let oj = j.update(&sensor(&h, r), &(), &zv, None).unwrap();
        prop_assert_eq!(format!("{:?}", oc.innovation().gain), format!("{:?}", oj.innovation().gain));
        // (I-KH)P(I-KH)^T + KRK^T - (I-KH)P = -(I-KH)P H^T K^T + K R K^T = K(S - HPH^T - R)K^T... = 0
        // at K = PH^T/S; the computed difference is rounding of the O(||P||) terms, amplified by
        // the cancellation in (I-KH), whose norm is at most 1 + ||K|| ||H||.
        let amp = 1.0 + oc.innovation().gain.norm() * h.norm();
        let tol = 32.0 * N as f64 * EPS * p0.norm() * amp * amp;
        prop_assert!((c.covariance() - j.covariance()).norm() <= tol, "{:e} > {tol:e}", (c.covariance() - j.covariance()).norm());
    }

    /// A rejected or failed update leaves every form bit-identical.
    #[test]
    fn rejected_or_failed_update_changes_nothing(p0 in spd::<N>(1e8, 10.0), h in measurement_row::<N>(), z in 1.0f64..5.0) {
        for (_, mut f) in all_forms(SVector::zeros(), p0).unwrap() {
            let before = format!("{f:?}");
            // Gate at threshold 0: any non-zero innovation is rejected.
            let out = f.update(&sensor(&h, 1.0), &(), &SVector::<f64, 1>::new(z), Some(Gate { threshold: 0.0 })).unwrap();
            prop_assert!(!out.is_accepted());
            prop_assert_eq!(&before, &format!("{f:?}"));
            // Non-finite measurement and noise, negative R: typed errors, nothing changed.
            prop_assert!(f.update(&sensor(&h, 1.0), &(), &SVector::<f64, 1>::new(f64::NAN), None).is_err());
            prop_assert!(f.update(&sensor(&h, f64::INFINITY), &(), &SVector::<f64, 1>::new(z), None).is_err());
            let neg = f.update(&sensor(&h, -1e6), &(), &SVector::<f64, 1>::new(z), None);
            prop_assert!(neg.is_err(), "{:?} accepted R < 0", f.form());
            let bad_step = DiscreteStep::new(SMatrix::<f64, N, N>::identity() * f64::MAX, SMatrix::zeros()).unwrap();
            prop_assert!(f.predict(&bad_step).is_err());
            prop_assert!(f.reset(&[N]).is_err());
            prop_assert_eq!(&before, &format!("{f:?}"));
        }
    }

    /// UD and square-root forms stay PSD in f32 on ill-conditioned sequences.
    #[test]
    fn factored_forms_stay_psd_in_f32(p0 in spd::<N>(1e6, 10.0), ops in op_sequence::<N>(20, 1e6, 0.3)) {
        let p0: SMatrix<f32, N, N> = p0.map(|v| v as f32);
        for form in [FormKind::Ud, FormKind::SquareRoot] {
            let mut f = AnyFilter::<f32, N>::new(form, SVector::zeros(), p0, UpdateMode::Sequential).unwrap();
            for op in &ops {
                match op {
                    Op::Predict(phi, qd) => {
                        let step = DiscreteStep::new(phi.map(|v| v as f32), qd.map(|v| v as f32)).unwrap();
                        f.predict(&step).unwrap();
                    }
                    Op::Update(h, r, z) => {
                        let s = LinearSensor { h: h.map(|v| v as f32), r: Matrix1::new(*r as f32) };
                        f.update(&s, &(), &SVector::<f32, 1>::new(*z as f32), None).unwrap();
                    }
                }
                // The factored forms represent P as a product; its eigenvalues are >= 0 up to
                // the rounding of forming that product for the check (N ε_f32 ||P||).
                let p = f.covariance();
                let lmin = min_eigenvalue(&p);
                prop_assert!(lmin >= -(4.0 * N as f32 * f32::EPSILON * p.norm()), "{form:?}: λ_min {lmin:e}");
                if let Some(dmin) = f.health().min_ud_diagonal {
                    prop_assert!(dmin >= 0.0);
                }
            }
        }
    }
}

/// In f32 the conventional form loses positive definiteness on a problem where UD and square
/// root keep it: the Grewal & Andrews update at δ = 3e-3 (δ² = 9e-6, so the two measurements
/// differ by less than √ε_f32 ≈ 3.5e-4 relative), in the conventional batch update.
/// (Measured: conventional λ_min ≈ -3.8e-7, UD +1.5e-6, square root +1.5e-6; see
/// `examples/02_forms_ill_conditioned.rs`.)
#[test]
fn conventional_loses_psd_in_f32_where_factored_forms_do_not() {
    let (p0, sensor) = kestrel_testkit::reference::GrewalAndrews::problem::<f32>(3e-3);
    let z = nalgebra::Vector2::new(1.0f32, 1.0);
    let lmin = |form, mode| {
        let mut f = AnyFilter::<f32, 3>::new(form, SVector::zeros(), p0, mode).unwrap();
        f.update(&sensor, &(), &z, None).unwrap();
        min_eigenvalue(&f.covariance().map(f64::from))
    };
    assert!(lmin(FormKind::Conventional, UpdateMode::Batch) < 0.0);
    // The exact posterior's λ_min is about 1.5e-6; UD and square root must keep it positive.
    assert!(lmin(FormKind::Ud, UpdateMode::Sequential) > 0.0);
    assert!(lmin(FormKind::SquareRoot, UpdateMode::Sequential) > 0.0);
}
