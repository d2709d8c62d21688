//! Typed errors of the numerical forms.

use kestrel_core::CoreError;

/// Errors from predict, update or reset. On any error the filter is unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FilterError {
    /// A core kernel failed (factorising `Q_d`, `R` or the prior).
    #[error(transparent)]
    Core(#[from] CoreError),
    /// An input or a result contained NaN or infinity.
    #[error("{what} is not finite")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
    },
    /// The innovation covariance `S = H P H^T + R` is numerically singular:
    /// its reciprocal condition number is at or below `M ε`.
    #[error("innovation covariance is numerically singular (rcond {rcond:e} <= {threshold:e})")]
    SingularInnovation {
        /// `λ_min(S) / λ_max(S)`.
        rcond: f64,
        /// The threshold `M ε`.
        threshold: f64,
    },
    /// The innovation covariance is indefinite beyond rounding.
    #[error(
        "innovation covariance is not positive definite (minimum eigenvalue {min_eigenvalue:e})"
    )]
    NotPositiveDefiniteInnovation {
        /// `λ_min(S)`.
        min_eigenvalue: f64,
    },
    /// The measurement noise covariance `R` is not symmetric positive definite.
    #[error("measurement noise covariance R is not positive definite")]
    NotPositiveDefiniteR,
    /// A UD diagonal element became negative or non-finite.
    #[error("UD diagonal D[{index}] = {value:e} is not a non-negative finite number")]
    NegativeOrNonFiniteUdDiagonal {
        /// Index of the offending element.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A `U` factor given to `UdFilter::from_ud` is not unit upper triangular.
    #[error("U[{row}, {column}] must be {} for a unit upper-triangular U", if row == column { "1" } else { "0" })]
    NotUnitUpperTriangular {
        /// Row of the offending entry.
        row: usize,
        /// Its column.
        column: usize,
    },
    /// A scalar update's innovation variance `s = h^T P h + r` was lost to rounding: its
    /// computed value is within the rounding error its form can make in it (derived from the
    /// form's own factors) of zero, `|s| <= bound`, so no significant digit is left, not even
    /// its sign. Typical of a nearly noise-free measurement of a direction the previous ones
    /// already fixed.
    #[error(
        "innovation variance {variance:e} is within its own rounding error bound {bound:e} of zero: no significant digit left"
    )]
    InnovationVarianceLost {
        /// The computed `s`.
        variance: f64,
        /// The bound on its rounding error.
        bound: f64,
    },
    /// A prior with a zero variance along some direction (`D[index] = 0` in `P = U D U^T`):
    /// infinite information, which the square-root information form cannot represent.
    #[error(
        "prior covariance has a zero variance (D[{index}] = 0): infinite information, which the square-root information form cannot represent"
    )]
    InfiniteInformation {
        /// The index of the zero pivot.
        index: usize,
    },
    /// A transition matrix `Φ` singular to working precision: the square-root information
    /// form's time update needs `Φ^{-1}`.
    #[error(
        "transition matrix is singular to working precision (rcond {rcond:e}): the square-root information form needs its inverse"
    )]
    SingularTransition {
        /// The reciprocal of the 1-norm condition number of `Φ` (0 if exactly singular).
        rcond: f64,
    },
    /// An information factor given to `SrifFilter::from_information` is not upper triangular.
    #[error("R[{row}, {column}] must be 0 for an upper-triangular R")]
    NotUpperTriangular {
        /// Row of the offending entry.
        row: usize,
        /// Its column.
        column: usize,
    },
    /// A square-root information update left a state undetermined to working precision that
    /// the prior determined: its information was lost to the rounding of much larger
    /// information (rows with nearly no noise along a direction already known). Information
    /// only adds up in exact arithmetic, so the update is refused.
    #[error(
        "the update lost a state's information to rounding (a diagonal of R below the rounding of its column)"
    )]
    InformationLost,
    /// A square-root information time update in which the process noise cancelled the prior
    /// information below its own rounding: column `column` of `R Φ^{-1}` (largest entry
    /// `transported`) kept `left` (its largest entry after the process noise's reflections),
    /// and the bound on its rounding, `4 (N + 1) sqrt(N) ε transported`, is at least that, or
    /// the state the prior determined was left undetermined: no digit of it is certain. A
    /// prior far more certain than one step of process noise leaves it (information `1e30`
    /// against a predicted variance near 1); the covariance forms add `Q_d` instead of
    /// cancelling information and compute it.
    #[error(
        "the time update cancelled the prior information below its rounding (column {column} of R Φ^-1: {transported:e} transported, {left:e} left): no significant digit left"
    )]
    InformationCancelled {
        /// The column of `R Φ^{-1}`.
        column: usize,
        /// Its largest entry.
        transported: f64,
        /// Its largest entry after the process noise's reflections.
        left: f64,
    },
    /// A scalar update asked of a square-root information form with data pending (a state not
    /// yet determined): its correction depends on a residual the scalar interface does not
    /// carry; the driver's update uses the form's information update instead.
    #[error(
        "the information form has pending data (a state not yet determined): use the filter's update"
    )]
    Undetermined,
    /// A measurement with no components (`M = 0`): there is nothing to update with.
    #[error("a measurement must have at least one component (M = 0)")]
    EmptyMeasurement,
    /// A state index passed to `reset` is out of range.
    #[error("state index {index} is out of range for a {dimension}-state filter")]
    StateIndexOutOfRange {
        /// The index.
        index: usize,
        /// The state dimension.
        dimension: usize,
    },
}
