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

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2x3;

    #[test]
    fn round_trips_are_exact() {
        let m = Matrix2x3::new(1.0, -2.5, 3.0, 4.0, 5.5, -6.0);
        let f = to_faer(&m);
        assert_eq!((f.nrows(), f.ncols()), (2, 3));
        let back = to_nalgebra(&f);
        assert_eq!(
            format!("{:?}", back.as_slice()),
            format!("{:?}", m.as_slice())
        );
        let again = dyn_to_faer(&back);
        assert_eq!(format!("{:?}", to_nalgebra(&again)), format!("{:?}", back));
        let mut bad = f.clone();
        bad[(1, 2)] = f64::NAN;
        assert!(check_finite(&bad, "m").is_err() && check_finite(&f, "m").is_ok());
    }
}
