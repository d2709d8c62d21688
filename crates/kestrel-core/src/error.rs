//! Typed errors of the core crate.

/// Errors returned by the core kernels (discretisers, factorisations, model validation).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CoreError {
    /// The time step was zero, negative or not finite.
    #[error("time step must be finite and > 0, got {dt}")]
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
    /// A matrix that must be symmetric was not (relative asymmetry above tolerance).
    #[error("{what} is not symmetric (relative asymmetry {asymmetry:e})")]
    NotSymmetric {
        /// Which input.
        what: &'static str,
        /// `||A - A^T||_F / ||A||_F`.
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
    /// A UDU^T factorisation met a negative pivot: the matrix is not PSD.
    #[error("UDU^T factorisation met a negative pivot {value:e} at index {index}")]
    NegativePivot {
        /// Column index of the pivot.
        index: usize,
        /// The pivot value.
        value: f64,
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
