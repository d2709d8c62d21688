//! Typed errors of the core crate.

/// Errors returned by the core kernels (discretisers, factorisations, model validation).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CoreError {
    /// The time step was zero, negative or not finite.
    #[error("time step must be finite and > 0, got {dt:?}")]
    NonPositiveStep {
        /// The rejected step, as f64.
        dt: f64,
    },
    /// An input matrix or vector contained NaN or infinity.
    #[error("{what} contains a non-finite value")]
    NonFinite {
        /// Which input was non-finite.
        what: &'static str,
    },
    /// A matrix that must be symmetric was not (asymmetry above its rounding tolerance).
    #[error("{what} is not symmetric (asymmetry {asymmetry:e} of the scale sqrt(A_ii A_jj))")]
    NotSymmetric {
        /// Which input.
        what: &'static str,
        /// The largest `|A_ij - A_ji| / sqrt(|A_ii A_jj|)` (infinite where that scale is 0).
        asymmetry: f64,
    },
    /// A matrix that must be positive semi-definite has a negative eigenvalue beyond rounding.
    #[error("{what} is not positive semi-definite (minimum eigenvalue {min_eigenvalue:e})")]
    NotPositiveSemiDefinite {
        /// Which input.
        what: &'static str,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
    },
    /// A UDU^T factorisation met a pivot below its rounding tolerance: the matrix is not
    /// positive semi-definite.
    #[error("{what} is not positive semi-definite: UDU^T pivot {index} is {value:e}")]
    NegativePivot {
        /// Which matrix.
        what: &'static str,
        /// Column index of the pivot.
        index: usize,
        /// The pivot value.
        value: f64,
    },
    /// A computation's own error bound exceeds what its result may carry.
    #[error("{what} is inaccurate: error bound {bound:e} exceeds {limit:e}")]
    Inaccurate {
        /// Which computation.
        what: &'static str,
        /// Its relative error bound.
        bound: f64,
        /// The largest bound accepted.
        limit: f64,
    },
    /// A parameter was outside its valid range.
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Why it was rejected.
        reason: &'static str,
    },
}
