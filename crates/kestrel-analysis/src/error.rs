//! Typed errors of the analysis crate.

/// Errors from the observability and consistency analyses.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AnalysisError {
    /// An input contained NaN or infinity.
    #[error("{what} contains a non-finite value")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// Matrix dimensions do not fit together.
    #[error("dimension mismatch: {what} (expected {expected}, got {got})")]
    DimensionMismatch {
        /// What was compared.
        what: &'static str,
        /// Expected size.
        expected: usize,
        /// Actual size.
        got: usize,
    },
    /// A window or sequence was empty or too short.
    #[error("{what} is empty or too short (need at least {need}, got {got})")]
    Empty {
        /// Which input.
        what: &'static str,
        /// Minimum length.
        need: usize,
        /// Actual length.
        got: usize,
    },
    /// A parameter was outside its valid range.
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter {
        /// Parameter.
        name: &'static str,
        /// Why.
        reason: &'static str,
    },
    /// The SVD or eigen-decomposition did not converge.
    #[error("{0} did not converge")]
    NoConvergence(&'static str),
}
