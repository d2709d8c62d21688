//! Finiteness and structure: [`all_finite`], [`is_diagonal`].

use nalgebra::SMatrix;

use crate::scalar::Scalar;

/// Whether every entry is finite (no NaN, no ±∞). Branch-free over the entries, so that it
/// vectorises: it runs on every predict and update.
#[inline]
pub fn all_finite<T: Scalar, const R: usize, const C: usize>(m: &SMatrix<T, R, C>) -> bool {
    m.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// Whether every off-diagonal entry is exactly zero (branch-free: this runs on every predict
/// of the factored forms, which use a diagonal `Q_d` without factorising it).
#[inline]
pub fn is_diagonal<T: Scalar, const N: usize>(m: &SMatrix<T, N, N>) -> bool {
    let mut off = false;
    for j in 0..N {
        for i in 0..N {
            off |= (i != j) & (m[(i, j)] != T::zero());
        }
    }
    !off
}
