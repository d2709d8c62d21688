//! `U D U^T` (the `L D L^T` of the reversed order; Bierman 1977, Appendix III.A) with rank
//! decisions relative to each pivot's own diagonal, the one validation of covariance-like
//! inputs built on it ([`factor_psd`]), square roots from it ([`Udu::sqrt`], [`psd_sqrt`]),
//! and the Mahalanobis norm by a fused Cholesky pass ([`mahalanobis_sq`]; Golub & Van Loan
//! §4.2, Higham §10.1).

use nalgebra::{SMatrix, SVector};
use num_traits::Float;

use crate::error::CoreError;
use crate::scalar::{Scalar, c, eps, to_f64};

/// `U D U^T` factors of a symmetric PSD matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Udu<T: Scalar, const N: usize> {
    /// Unit upper-triangular factor.
    pub u: SMatrix<T, N, N>,
    /// Diagonal factor, `D_j >= 0`.
    pub d: SVector<T, N>,
}

impl<T: Scalar, const N: usize> Udu<T, N> {
    /// `U D^{1/2}`, an upper-triangular square root of `U D U^T` (valid for a singular `D`,
    /// unlike Cholesky).
    pub fn sqrt(&self) -> SMatrix<T, N, N> {
        let mut l = self.u;
        for j in 0..N {
            let s = Float::sqrt(self.d[j]);
            for i in 0..=j {
                l[(i, j)] *= s;
            }
        }
        l
    }
}

/// Factorises a symmetric PSD matrix as `P = U D U^T` (Bierman 1977, Appendix III.A).
///
/// Working from the last column back:
/// `D_j = P_jj - Σ_{k>j} D_k U_jk²`, `U_ij = (P_ij - Σ_{k>j} D_k U_ik U_jk) / D_j` for `i < j`.
///
/// Rank decisions are made relative to each pivot's own scale, never to the largest diagonal:
/// the computed `D_j` carries an absolute rounding error of at most `γ_N (P_jj + Σ D_k U_jk²)
/// <= 2 γ_N P_jj` (for PSD `P` the subtracted sum is at most `P_jj`; Higham, *Accuracy and
/// Stability of Numerical Algorithms*, §10.1 and §11.1), so a pivot with
/// `|D_j| <= 2 (N + 1) ε P_jj` cannot be told from zero: it is set to zero and column `j` of `U`
/// to the unit vector (the factor of a PSD matrix with a null direction). A pivot below
/// `-2 (N + 1) ε P_jj` means `P` is indefinite: [`CoreError::NegativePivot`]. A diagonal `P`
/// is therefore represented exactly, whatever the ratio of its variances, and any PSD `P`
/// to rounding: `|U D U^T - P|_ij <= γ_{N+1} sqrt(P_ii P_jj)` to first order, because the rows
/// of `U D^{1/2}` have norms `sqrt(P_ii)` (Higham, Theorem 10.3, for `L L^T`).
/// Only the upper triangle of `P` is read.
///
/// # Errors
///
/// [`CoreError::NonFinite`] for a non-finite entry or factor (an overflow),
/// [`CoreError::NegativePivot`] for an indefinite `P`.
pub fn udu<T: Scalar, const N: usize>(p: &SMatrix<T, N, N>) -> Result<Udu<T, N>, CoreError> {
    udu_of(p, "matrix to factorise")
}

/// [`udu`], with errors naming `what`.
fn udu_of<T: Scalar, const N: usize>(
    p: &SMatrix<T, N, N>,
    what: &'static str,
) -> Result<Udu<T, N>, CoreError> {
    if !p.iter().all(|v| v.is_finite()) {
        return Err(CoreError::NonFinite { what });
    }
    let mut u = SMatrix::<T, N, N>::identity();
    let mut d = SVector::<T, N>::zeros();
    let rel = c::<T>(2.0 * (N + 1) as f64) * eps::<T>();
    for j in (0..N).rev() {
        let mut dj = p[(j, j)];
        for k in j + 1..N {
            dj -= d[k] * u[(j, k)] * u[(j, k)];
        }
        let tol = rel * Float::abs(p[(j, j)]);
        if dj < -tol || p[(j, j)] < T::zero() {
            return Err(CoreError::NegativePivot {
                what,
                index: j,
                value: to_f64(dj),
            });
        }
        if dj <= tol {
            d[j] = T::zero();
            continue;
        }
        d[j] = dj;
        for i in (0..j).rev() {
            let mut s = p[(i, j)];
            for k in j + 1..N {
                s -= d[k] * u[(i, k)] * u[(j, k)];
            }
            u[(i, j)] = s / dj;
        }
    }
    if !(u.iter().all(|v| v.is_finite()) && d.iter().all(|v| v.is_finite())) {
        return Err(CoreError::NonFinite { what });
    }
    Ok(Udu { u, d })
}

/// Validates a covariance-like matrix once, for every form alike: finite, symmetric to
/// rounding, positive semi-definite by [`udu`]'s pivots. Returns the symmetrised matrix
/// `(A + A^T) / 2` (what every form then uses, so that they see one matrix) and its factors.
///
/// Symmetry tolerance: `|A_ij - A_ji| <= 4 N ε sqrt(|A_ii A_jj|)`. A matrix formed as
/// `B D B^T` in floating point has `|fl(A)_ij - fl(A)_ji| <= 2 γ_N (|B| D |B|^T)_ij`, and
/// `(|B| D |B|^T)_ij <= sqrt(A_ii A_jj)` by Cauchy-Schwarz (the diagonal of `|B| D |B|^T` is the
/// diagonal of `A`); `4 N ε` is twice `2 γ_N`.
///
/// # Errors
///
/// [`CoreError::NonFinite`], [`CoreError::NotSymmetric`] or [`CoreError::NegativePivot`],
/// each naming `what`.
#[allow(clippy::type_complexity)]
pub fn factor_psd<T: Scalar, const N: usize>(
    a: &SMatrix<T, N, N>,
    what: &'static str,
) -> Result<(SMatrix<T, N, N>, Udu<T, N>), CoreError> {
    if !a.iter().all(|v| v.is_finite()) {
        return Err(CoreError::NonFinite { what });
    }
    let tol = c::<T>(4.0 * N.max(1) as f64) * eps::<T>();
    let mut worst = T::zero();
    let mut sym = *a;
    for j in 0..N {
        for i in 0..j {
            let d = Float::abs(a[(i, j)] - a[(j, i)]);
            if d > T::zero() {
                let scale = Float::sqrt(Float::abs(a[(i, i)])) * Float::sqrt(Float::abs(a[(j, j)]));
                let ratio = if scale > T::zero() {
                    d / scale
                } else {
                    <T as Float>::infinity()
                };
                worst = Float::max(worst, ratio);
                let m = (a[(i, j)] + a[(j, i)]) * c::<T>(0.5);
                sym[(i, j)] = m;
                sym[(j, i)] = m;
            }
        }
    }
    if worst > tol {
        return Err(CoreError::NotSymmetric {
            what,
            asymmetry: to_f64(worst),
        });
    }
    let f = udu_of(&sym, what)?;
    Ok((sym, f))
}

/// Reconstructs `U D U^T`.
pub fn udu_reconstruct<T: Scalar, const N: usize>(
    u: &SMatrix<T, N, N>,
    d: &SVector<T, N>,
) -> SMatrix<T, N, N> {
    let mut ud = *u;
    for j in 0..N {
        for i in 0..N {
            ud[(i, j)] *= d[j];
        }
    }
    ud * u.transpose()
}

/// An upper-triangular square root `L = U D^{1/2}` with `L L^T = P` of a symmetric PSD `P`
/// ([`udu`] then [`Udu::sqrt`]; valid for singular `P`, unlike Cholesky).
///
/// # Errors
///
/// As [`udu`].
pub fn psd_sqrt<T: Scalar, const N: usize>(
    p: &SMatrix<T, N, N>,
) -> Result<SMatrix<T, N, N>, CoreError> {
    Ok(udu(p)?.sqrt())
}

/// The squared Mahalanobis norm `e^T P^{-1} e` of `e` under a symmetric positive-definite `P`
/// (a NEES or NIS), or `None` if `P` is not positive definite to working precision (a
/// Cholesky pivot that is not `> 0`, NaN included).
///
/// One fused pass: the Cholesky factor `P = L L^T`, row by row,
/// `L_ij = (P_ij - Σ_{k<j} L_ik L_jk) / L_jj`, `L_ii = sqrt(P_ii - Σ_{k<i} L_ik²)`, and with
/// each row the forward substitution `y_i = (e_i - Σ_{k<i} L_ik y_k) / L_ii`; then
/// `e^T P^{-1} e = e^T L^{-T} L^{-1} e = ||y||²`. Only the lower triangle of `P` is read.
/// Cost about `N³/3 + N²` flops and `N` square roots, with no back substitution and no stored
/// solution (Golub & Van Loan, *Matrix Computations*, §4.2; Higham, *Accuracy and Stability of
/// Numerical Algorithms*, §10.1, for the backward error `|ΔP| <= γ_{N+1} |L| |L^T|`). A NaN in
/// `e` propagates to the result.
#[inline]
pub fn mahalanobis_sq<T: Scalar, const N: usize>(
    e: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
) -> Option<T> {
    let mut l = [[T::zero(); N]; N];
    let mut y = [T::zero(); N];
    let mut sum = T::zero();
    for i in 0..N {
        for j in 0..i {
            let mut s = p[(i, j)];
            // Slices of length `j`: zipping whole rows and taking `j` kept this sum from
            // being unrolled, which doubled the cost of the whole function.
            for (lik, ljk) in l[i][..j].iter().zip(&l[j][..j]) {
                s -= *lik * *ljk;
            }
            l[i][j] = s / l[j][j];
        }
        let (mut d, mut r) = (p[(i, i)], e[i]);
        for k in 0..i {
            d -= l[i][k] * l[i][k];
            r -= l[i][k] * y[k];
        }
        // Refuses a NaN pivot too (`NaN > 0` is false).
        if d.partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
            return None;
        }
        l[i][i] = Float::sqrt(d);
        y[i] = r / l[i][i];
        sum += y[i] * y[i];
    }
    Some(sum)
}

#[cfg(test)]
mod tests {
    use super::super::testing::{random_matrix, spd_with_condition};
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix3, Vector3};

    fn spd() -> Matrix3<f64> {
        let a = Matrix3::new(2.0, 1.0, 0.5, 0.3, 3.0, -1.0, 0.1, 0.2, 1.5);
        a * a.transpose()
    }

    #[test]
    fn udu_reconstructs_and_is_unit_upper() {
        let p = spd();
        let f = udu(&p).unwrap();
        // Reconstruction error of a backward-stable factorisation: a few ε ||P||.
        let tol = 8.0 * 3.0 * f64::EPSILON * p.norm();
        assert!((udu_reconstruct(&f.u, &f.d) - p).norm() < tol);
        for i in 0..3 {
            assert_relative_eq!(f.u[(i, i)], 1.0);
            for j in 0..i {
                assert_eq!(f.u[(i, j)].to_bits(), 0u64);
            }
        }
    }

    #[test]
    fn udu_rejects_indefinite() {
        let p = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(matches!(udu(&p), Err(CoreError::NegativePivot { .. })));
    }

    #[test]
    fn udu_of_singular_psd() {
        let v = Vector3::new(1.0, 2.0, 3.0);
        let p = v * v.transpose();
        let f = udu(&p).unwrap();
        assert!((udu_reconstruct(&f.u, &f.d) - p).norm() < 64.0 * f64::EPSILON * p.norm());
    }

    fn mahalanobis_matches_cholesky_solve<const N: usize>() {
        for seed in 0..50u64 {
            for kappa in [1.0, 1e3, 1e6] {
                let p = spd_with_condition::<N>(seed, kappa);
                let e = random_matrix::<N>(seed + 1000).column(0).into_owned();
                let ch = nalgebra::Cholesky::new(p).expect("SPD by construction");
                let want = e.dot(&ch.solve(&e));
                let got = mahalanobis_sq(&e, &p).expect("SPD by construction");
                // Each method is Cholesky-backward-stable: it computes e^T (P + ΔP)^{-1} e with
                // ||ΔP||_2 <= N γ_{3N+1} ||P||_2 (Higham Thm 10.4 and ||L|| ||L^T|| <= N ||P||),
                // so its relative error is at most ||ΔP|| ||P^{-1}|| <= N (3N+1) κ ε to first
                // order; the dot products add γ_N. Two methods: twice that, with κ measured
                // from the constructed spectrum (rounding of Q moves it by O(ε)).
                let n = N as f64;
                let tol = 2.0 * n * (3.0 * n + 2.0) * kappa * f64::EPSILON;
                assert!(
                    (got - want).abs() <= tol * want,
                    "N = {N}, seed {seed}, κ = {kappa}: {got} against {want}"
                );
            }
        }
    }

    #[test]
    fn mahalanobis_agrees_with_cholesky_solve() {
        mahalanobis_matches_cholesky_solve::<1>();
        mahalanobis_matches_cholesky_solve::<2>();
        mahalanobis_matches_cholesky_solve::<4>();
        mahalanobis_matches_cholesky_solve::<5>();
        mahalanobis_matches_cholesky_solve::<9>();
    }

    #[test]
    fn mahalanobis_of_known_cases() {
        // Diagonal P: Σ e_i² / p_i, each term rounded twice and the sum three times.
        let p = SMatrix::<f64, 3, 3>::from_diagonal(&Vector3::new(4.0, 0.25, 9.0));
        let e = Vector3::new(2.0, 0.5, -3.0);
        let got = mahalanobis_sq(&e, &p).unwrap();
        assert!((got - 3.0).abs() <= 8.0 * f64::EPSILON * 3.0, "{got}");
        // [[2,1],[1,2]]^{-1} = [[2,-1],[-1,2]]/3: e = (1, 1) gives 2/3, e = (1, -1) gives 2.
        // A dozen roundings of at most ε/2 each (6 ε to first order); the two subtractions,
        // 2 - 1/2 and 1 ∓ 1/2, amplify their inputs' errors at most twofold: under 16 ε
        // (measured: 0.25 ε and 0).
        let p2 = nalgebra::Matrix2::new(2.0, 1.0, 1.0, 2.0);
        for (e, want) in [
            (nalgebra::Vector2::new(1.0, 1.0), 2.0 / 3.0),
            (nalgebra::Vector2::new(1.0, -1.0), 2.0),
        ] {
            let got = mahalanobis_sq(&e, &p2).unwrap();
            assert!(
                (got - want).abs() <= 16.0 * f64::EPSILON * want,
                "{got} against {want}"
            );
        }
        // Only the lower triangle is read: garbage above it changes no bit.
        let mut q = spd_with_condition::<5>(7, 1e2);
        let e5 = random_matrix::<5>(8).column(0).into_owned();
        let before = mahalanobis_sq(&e5, &q).unwrap();
        for i in 0..5 {
            for j in i + 1..5 {
                q[(i, j)] = f64::NAN;
            }
        }
        assert_eq!(mahalanobis_sq(&e5, &q).unwrap().to_bits(), before.to_bits());
    }

    #[test]
    fn mahalanobis_refuses_what_is_not_positive_definite() {
        let e = Vector3::new(1.0, 2.0, 3.0);
        let indefinite = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert_eq!(mahalanobis_sq(&e, &indefinite), None);
        // Singular: the second pivot is exactly 0.
        let singular = Matrix3::new(1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert_eq!(mahalanobis_sq(&e, &singular), None);
        let mut nan = Matrix3::identity();
        nan[(2, 1)] = f64::NAN;
        assert_eq!(mahalanobis_sq(&e, &nan), None);
        // A NaN error vector is not hidden.
        let got = mahalanobis_sq(&Vector3::new(1.0, f64::NAN, 0.0), &Matrix3::identity());
        assert!(got.is_some_and(f64::is_nan));
    }
}
