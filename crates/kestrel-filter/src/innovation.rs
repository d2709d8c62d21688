//! What every update computes before touching the state: innovation `ν = z - ẑ`, its
//! covariance `S = H P H^T + R`, the normalised innovation squared `NIS = ν^T S^{-1} ν`, and the
//! checks that decide whether the update may proceed.
//!
//! Singularity test: `S` is symmetric, so `rcond(S) = λ_min / λ_max`. The eigenvalues of the
//! computed `S` carry absolute errors of order `ε λ_max` (the rounding in forming `H P H^T`);
//! an `S` with `λ_min <= M ε λ_max` is therefore indistinguishable from a singular matrix and is
//! rejected with [`FilterError::SingularInnovation`] rather than inverted. A `λ_min` below
//! `-M ε λ_max` is a genuinely indefinite `S`: [`FilterError::NotPositiveDefiniteInnovation`].

use kestrel_core::Scalar;
use kestrel_core::linalg::all_finite;
use kestrel_core::linalg::symmetric_eigenvalues;
use kestrel_core::scalar::{c, eps, to_f64};
use nalgebra::{Cholesky, SMatrix, SVector};

use crate::error::FilterError;

/// The byproducts of an update, computed before the state is touched.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Innovation<T: Scalar, const N: usize, const M: usize> {
    /// Innovation `ν = z - ẑ(x̂⁻)`.
    pub residual: SVector<T, M>,
    /// Innovation covariance `S = H P⁻ H^T + R`.
    pub s: SMatrix<T, M, M>,
    /// The (batch-equivalent) Kalman gain `K = P⁻ H^T S^{-1}`.
    pub gain: SMatrix<T, N, M>,
    /// Normalised innovation squared `ν^T S^{-1} ν` (χ²(M) if the filter is consistent).
    pub nis: T,
    /// Reciprocal condition number `λ_min(S) / λ_max(S)`.
    pub rcond: T,
    /// For scalar and sequential updates, the smallest `s_i / bound_i` over the scalar
    /// innovation variances `s_i`, with `bound_i` the rounding error bound of `s_i` derived
    /// from the form's own factors: above 1 (an update with no digit left is refused,
    /// `FilterError::InnovationVarianceLost`), and `10^d` with `d` the significant decimal
    /// digits left ([`Innovation::variance_digits`]). `None` for batch vector updates.
    pub variance_margin: Option<T>,
}

impl<T: Scalar, const N: usize, const M: usize> Innovation<T, N, M> {
    /// The significant decimal digits left in the least accurate scalar innovation variance,
    /// `log10` of [`Innovation::variance_margin`].
    pub fn variance_digits(&self) -> Option<T> {
        self.variance_margin.map(num_traits::Float::log10)
    }
}

/// The outcome of an update that did not fail.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpdateOutcome<T: Scalar, const N: usize, const M: usize> {
    /// The measurement was applied.
    Accepted(Innovation<T, N, M>),
    /// The NIS exceeded the gate; the filter is unchanged.
    Rejected(Innovation<T, N, M>),
}

impl<T: Scalar, const N: usize, const M: usize> UpdateOutcome<T, N, M> {
    /// The innovation byproducts, whichever the outcome.
    pub fn innovation(&self) -> &Innovation<T, N, M> {
        match self {
            UpdateOutcome::Accepted(i) | UpdateOutcome::Rejected(i) => i,
        }
    }
    /// Whether the measurement was applied.
    pub fn is_accepted(&self) -> bool {
        matches!(self, UpdateOutcome::Accepted(_))
    }
}

/// A chi-square innovation gate: reject the update when `NIS > threshold`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate<T: Scalar> {
    /// NIS threshold.
    pub threshold: T,
}

impl<T: Scalar> Gate<T> {
    /// The gate that accepts with probability `p` for a consistent filter: the χ²(`dof`)
    /// quantile at `p`.
    ///
    /// # Errors
    ///
    /// [`FilterError::Core`] for `dof = 0` or `p` outside `(0, 1)`.
    ///
    /// ```
    /// use kestrel_filter::Gate;
    /// // The 99% gate of a scalar measurement: 6.63 (a 2.58 σ innovation).
    /// let g = Gate::<f64>::chi_square(1, 0.99)?;
    /// assert!((g.threshold - 6.635).abs() < 1e-3);
    /// assert!(Gate::<f64>::chi_square(1, 1.0).is_err());
    /// # Ok::<(), kestrel_filter::FilterError>(())
    /// ```
    pub fn chi_square(dof: usize, p: f64) -> Result<Self, FilterError> {
        let q = kestrel_core::stats::chi_square_quantile(dof as f64, p)?;
        Ok(Self { threshold: c(q) })
    }
}

/// Analyses the `M x M` `S` of a batch update (`M > 1`; a scalar takes the sequential path)
/// and `ν` (already checked finite by the driver): returns `(Cholesky factor of S, NIS, rcond)`
/// or the typed failure. The eigenvalues decide singularity; the Cholesky factor solves.
#[inline]
pub(crate) fn analyse<T: Scalar, const M: usize>(
    residual: &SVector<T, M>,
    s: &SMatrix<T, M, M>,
) -> Result<(Cholesky<T, nalgebra::Const<M>>, T, T), FilterError> {
    // The driver has checked `ν`, `H` and `R` (`pipeline::measurement`).
    if !all_finite(s) {
        return Err(FilterError::NonFinite {
            what: "innovation covariance S",
        });
    }
    let ev = symmetric_eigenvalues(s);
    let (lo, hi) = (ev[0], ev[M - 1]);
    let threshold = c::<T>(M as f64) * eps::<T>();
    if hi <= T::zero() || lo < -(threshold * hi) {
        return Err(FilterError::NotPositiveDefiniteInnovation {
            min_eigenvalue: to_f64(lo),
        });
    }
    let rcond = lo / hi;
    if rcond <= threshold {
        return Err(FilterError::SingularInnovation {
            rcond: to_f64(rcond),
            threshold: to_f64(threshold),
        });
    }
    let chol = Cholesky::new(*s).ok_or(FilterError::NotPositiveDefiniteInnovation {
        min_eigenvalue: to_f64(lo),
    })?;
    let nis = residual.dot(&chol.solve(residual));
    if !nis.is_finite() {
        return Err(FilterError::NonFinite { what: "NIS" });
    }
    Ok((chol, nis, rcond))
}
