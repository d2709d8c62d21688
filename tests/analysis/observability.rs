//! Observability: analytic cases, similarity invariance, a closed-form Gramian.

use kestrel::analysis::AnalysisError;
use kestrel::analysis::observability::{
    Segment, Step, correlation, degree_of_observability, gramian, gramian_report,
    observability_matrix, posterior, rank_report, stacked, stripped,
};
use kestrel::faer::Mat;
use kestrel::faer::linalg::solvers::DenseSolveCore;
use proptest::prelude::*;

fn mat(rows: usize, cols: usize, v: &[f64]) -> Mat<f64> {
    Mat::from_fn(rows, cols, |i, j| v[i * cols + j])
}

const DOUBLE_INTEGRATOR: [f64; 4] = [0.0, 1.0, 0.0, 0.0];

#[test]
fn double_integrator_in_position_is_observable() {
    let o = observability_matrix(&mat(2, 2, &DOUBLE_INTEGRATOR), &mat(1, 2, &[1.0, 0.0])).unwrap();
    let r = rank_report(&o, &[1.0, 1.0], 1e-3).unwrap();
    // O = I: both singular values 1, condition 1.
    assert_eq!(r.rank, 2);
    assert!((r.condition - 1.0).abs() < 4.0 * f64::EPSILON);
    assert!(r.unobservable_basis.is_empty());
}

#[test]
fn double_integrator_in_velocity_has_position_unobservable() {
    let o = observability_matrix(&mat(2, 2, &DOUBLE_INTEGRATOR), &mat(1, 2, &[0.0, 1.0])).unwrap();
    let r = rank_report(&o, &[10.0, 1.0], 1e-3).unwrap();
    assert_eq!(r.rank, 1);
    assert_eq!(r.unobservable_basis.len(), 1);
    let v = &r.unobservable_basis[0];
    // The null direction is exactly the position axis (O = [[0,1],[0,0]]: no rounding at all).
    assert!(
        (v[0] - 1.0).abs() < 4.0 * f64::EPSILON && v[1].abs() < 4.0 * f64::EPSILON,
        "{v:?}"
    );
    assert!((r.per_state[0].unobservable_fraction - 1.0).abs() < 4.0 * f64::EPSILON);
    assert!(r.per_state[1].unobservable_fraction < 4.0 * f64::EPSILON);
}

#[test]
fn bias_entering_only_as_a_sum_is_unobservable() {
    // x = [p, v, b1, b2], z = p + b1 + b2: the difference b1 - b2 is invisible.
    let mut a = vec![0.0; 16];
    a[1] = 1.0;
    let o = observability_matrix(&mat(4, 4, &a), &mat(1, 4, &[1.0, 0.0, 1.0, 1.0])).unwrap();
    let r = rank_report(&o, &[1.0; 4], 1e-3).unwrap();
    assert_eq!(r.rank, 2);
    // Two unobservable directions: b1 - b2 and p - (b1 + b2)-type combinations; the bias
    // difference lies entirely in the unobservable subspace.
    let d = [
        0.0,
        0.0,
        std::f64::consts::FRAC_1_SQRT_2,
        -std::f64::consts::FRAC_1_SQRT_2,
    ];
    let in_null: f64 = r
        .unobservable_basis
        .iter()
        .map(|v| v.iter().zip(&d).map(|(a, b)| a * b).sum::<f64>().powi(2))
        .sum();
    assert!((in_null - 1.0).abs() < 1e-12, "{in_null}");
}

#[test]
fn closed_form_gramian_of_constant_velocity() {
    // Φ = [[1, Δt], [0, 1]], H = [1, 0], R = r, K steps: Ψ_k = Φ^k, H Φ^k = [1, kΔt], so
    // W = (1/r) [[K, Δt Σk], [Δt Σk, Δt² Σk²]], Σk = K(K-1)/2, Σk² = (K-1)K(2K-1)/6.
    let (dt, r, k) = (0.5, 4.0, 40usize);
    let steps: Vec<Step> = (0..k)
        .map(|_| Step {
            phi: mat(2, 2, &[1.0, dt, 0.0, 1.0]),
            h: mat(1, 2, &[1.0, 0.0]),
            r: mat(1, 1, &[r]),
        })
        .collect();
    let w = gramian(&steps).unwrap();
    let kf = k as f64;
    let s1 = kf * (kf - 1.0) / 2.0;
    let s2 = (kf - 1.0) * kf * (2.0 * kf - 1.0) / 6.0;
    let want = [kf / r, dt * s1 / r, dt * s1 / r, dt * dt * s2 / r];
    for (i, wv) in want.iter().enumerate() {
        // Sums of K exactly representable terms: exact up to a few ulps of the result.
        assert!(
            (w[(i / 2, i % 2)] - wv).abs() <= 8.0 * f64::EPSILON * wv.abs(),
            "{i}: {} vs {wv}",
            w[(i / 2, i % 2)]
        );
    }
    // The stacked matrix gives the same information: O^T O / r = W.
    let o = stacked(&steps).unwrap();
    let oto = o.transpose() * &o;
    for i in 0..2 {
        for j in 0..2 {
            assert!(
                (oto[(i, j)] / r - w[(i, j)]).abs()
                    <= 8.0 * f64::EPSILON * w[(i, j)].abs().max(1.0)
            );
        }
    }
    // Unstable systems are fine: x_{k+1} = 1.5 x_k, H = 1: W = Σ 1.5^{2k} = (2.25^K - 1)/1.25.
    let unstable: Vec<Step> = (0..20)
        .map(|_| Step {
            phi: mat(1, 1, &[1.5]),
            h: mat(1, 1, &[1.0]),
            r: mat(1, 1, &[1.0]),
        })
        .collect();
    let wu = gramian(&unstable).unwrap()[(0, 0)];
    let exact = (2.25f64.powi(20) - 1.0) / 1.25;
    assert!((wu - exact).abs() <= 32.0 * f64::EPSILON * exact);
    let rep = gramian_report(&w, &[1.0, 1.0]).unwrap();
    assert_eq!(rep.rank, 2);
    let post = posterior(&mat(2, 2, &[100.0, 0.0, 0.0, 100.0]), &w).unwrap();
    assert!(correlation(&post, 0, 1).unwrap().abs() < 1.0);
}

#[test]
fn stripped_matrix_and_degree_of_observability() {
    // Double integrator F = [[0,1],[0,0]], observed in velocity, then in position. The velocity
    // segment's Q = [[0,1],[0,0]] has null(Q) = span(e1) and F e1 = 0, so the rank-equivalence
    // condition holds; stacked with the position segment the SOM has rank 2.
    let f = mat(2, 2, &DOUBLE_INTEGRATOR);
    let (som, cond) = stripped(&[
        Segment {
            a: f.clone(),
            h: mat(1, 2, &[0.0, 1.0]),
        },
        Segment {
            a: f.clone(),
            h: mat(1, 2, &[1.0, 0.0]),
        },
    ])
    .unwrap();
    assert!(cond);
    assert_eq!(rank_report(&som, &[1.0, 1.0], 1e-3).unwrap().rank, 2);
    // F = [[1,0],[0,0]] observed in v: null(Q) = span(e1) but F e1 = e1 != 0: the condition fails.
    let (_, cond2) = stripped(&[Segment {
        a: mat(2, 2, &[1.0, 0.0, 0.0, 0.0]),
        h: mat(1, 2, &[0.0, 1.0]),
    }])
    .unwrap();
    assert!(!cond2);
    // Ham & Brown: prior I, posterior diag(0.01, 1): eigenvalues 0.01 (resolved) and 1.
    let d = degree_of_observability(
        &mat(2, 2, &[1.0, 0.0, 0.0, 1.0]),
        &mat(2, 2, &[0.01, 0.0, 0.0, 1.0]),
    )
    .unwrap();
    assert!((d.eigenvalues[0] - 0.01).abs() < 1e-15 && (d.eigenvalues[1] - 1.0).abs() < 1e-15);
    assert!((d.directions[0][0].abs() - 1.0).abs() < 1e-15);
    assert_eq!(d.per_state_ratio, vec![0.01, 1.0]);
}

#[test]
fn bad_input_is_a_typed_error() {
    let a = mat(2, 2, &DOUBLE_INTEGRATOR);
    assert!(matches!(
        observability_matrix(&a, &mat(1, 3, &[1.0, 0.0, 0.0])),
        Err(AnalysisError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        observability_matrix(
            &mat(2, 2, &[f64::NAN, 0.0, 0.0, 0.0]),
            &mat(1, 2, &[1.0, 0.0])
        ),
        Err(AnalysisError::NonFinite { .. })
    ));
    assert!(matches!(gramian(&[]), Err(AnalysisError::Empty { .. })));
    let o = observability_matrix(&a, &mat(1, 2, &[1.0, 0.0])).unwrap();
    assert!(matches!(
        rank_report(&o, &[1.0], 1e-3),
        Err(AnalysisError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        rank_report(&o, &[1.0, -1.0], 1e-3),
        Err(AnalysisError::InvalidParameter { .. })
    ));
    let bad_r = [Step {
        phi: a.clone(),
        h: mat(1, 2, &[1.0, 0.0]),
        r: mat(1, 1, &[-1.0]),
    }];
    assert!(matches!(
        gramian(&bad_r),
        Err(AnalysisError::InvalidParameter { .. })
    ));
}

proptest! {
    /// Rank is invariant under a similarity transform x = T y (A → T⁻¹ A T, C → C T).
    #[test]
    fn rank_is_similarity_invariant(a in proptest::collection::vec(-1.0f64..1.0, 16), t in proptest::collection::vec(-1.0f64..1.0, 16), c in proptest::collection::vec(-1.0f64..1.0, 4), rank_def in 0usize..3) {
        // Make A rank-structured: zero some couplings so that observability can fail.
        let mut a = a;
        for k in 0..rank_def {
            for j in 0..4 { a[4 * j + (3 - k)] = 0.0; a[4 * (3 - k) + j] = if j == 3 - k { a[4 * (3 - k) + j] } else { 0.0 }; }
        }
        let mut c = c;
        for k in 0..rank_def { c[3 - k] = 0.0; }
        let am = mat(4, 4, &a);
        let cm = mat(1, 4, &c);
        // T = I + 0.3 M keeps T well conditioned (κ < 10 for ||M|| < 2.2).
        let tm = Mat::from_fn(4, 4, |i, j| if i == j { 1.0 } else { 0.0 } + 0.3 * t[4 * i + j] / 2.0);
        let tinv = tm.partial_piv_lu().inverse();
        let a2 = &tinv * &am * &tm;
        let c2 = &cm * &tm;
        let r1 = rank_report(&observability_matrix(&am, &cm).unwrap(), &[1.0; 4], 1e-3).unwrap();
        let r2 = rank_report(&observability_matrix(&a2, &c2).unwrap(), &[1.0; 4], 1e-3).unwrap();
        // Rank decisions can only differ for singular values within κ(T)² of the tolerance:
        // skip cases whose gap around the tolerance is that thin.
        let thin = |r: &kestrel::analysis::observability::RankReport| r.singular_values.iter().any(|&s| s > r.tolerance / 1e4 && s < r.tolerance * 1e4);
        prop_assume!(!thin(&r1) && !thin(&r2));
        prop_assert_eq!(r1.rank, r2.rank);
    }
}

/// A correlation of a state with no variance is undefined: a typed error, not a NaN.
#[test]
fn correlation_with_a_zero_variance_is_refused() {
    let c = mat(2, 2, &[1.0, 0.0, 0.0, 0.0]);
    assert!(matches!(
        kestrel::analysis::observability::correlation(&c, 0, 1),
        Err(AnalysisError::InvalidParameter { .. })
    ));
    let ok = mat(2, 2, &[4.0, 1.0, 1.0, 1.0]);
    let rho = kestrel::analysis::observability::correlation(&ok, 0, 1).unwrap();
    // 1 / sqrt(4 * 1) = 0.5 exactly.
    assert_eq!(rho.to_bits(), 0.5f64.to_bits());
}
