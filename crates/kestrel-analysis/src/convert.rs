//! Conversions between nalgebra (the fixed-size hot path) and faer (dynamic-size analysis):
//! the one place they meet.

use faer::Mat;
use nalgebra::{DMatrix, SMatrix};

use crate::error::AnalysisError;

/// A fixed-size nalgebra matrix as a faer matrix.
pub fn to_faer<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Mat<f64> {
    Mat::from_fn(R, C, |i, j| m[(i, j)])
}

/// A dynamic nalgebra matrix as a faer matrix.
pub fn dyn_to_faer(m: &DMatrix<f64>) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// A faer matrix as a dynamic nalgebra matrix.
pub fn to_nalgebra(m: &Mat<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// Fails with [`AnalysisError::NonFinite`] if any entry is not finite.
///
/// # Errors
///
/// [`AnalysisError::NonFinite`] naming `what`.
pub fn check_finite(m: &Mat<f64>, what: &'static str) -> Result<(), AnalysisError> {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            if !m[(i, j)].is_finite() {
                return Err(AnalysisError::NonFinite { what });
            }
        }
    }
    Ok(())
}
