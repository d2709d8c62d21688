//! The covariance time update `Φ P Φ^T + Q` as one triangle, mirrored: exactly symmetric.

use nalgebra::SMatrix;

use crate::scalar::Scalar;

/// The covariance time update `Φ P Φ^T + Q` (a congruence transform of `P`, plus `Q`), with
/// the lower triangle mirrored from the upper one: the result is symmetric exactly, whatever
/// asymmetry rounding has left in `P` (which enters through `Φ P`). The upper triangle is
/// nalgebra's full product, entry for entry.
// `inline(always)`: docs/architecture.md, decision 24.
#[inline(always)]
pub fn congruence<T: Scalar, const N: usize>(
    phi: &SMatrix<T, N, N>,
    p: &SMatrix<T, N, N>,
    q: &SMatrix<T, N, N>,
) -> SMatrix<T, N, N> {
    let mut out = *phi * *p * phi.transpose() + q;
    for j in 0..N {
        for i in j + 1..N {
            out[(i, j)] = out[(j, i)];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::testing::{assert_same_bits, random_matrix};
    use super::*;

    /// Each upper entry of [`congruence`] is the full product's entry, bit for bit, and the
    /// lower triangle is its mirror, with an asymmetric `P` (whose asymmetry both must treat
    /// alike).
    fn congruence_is_the_full_products_upper_triangle<const N: usize>() {
        let phi = random_matrix::<N>(400 + N as u64);
        let p = random_matrix::<N>(500 + N as u64);
        let q = random_matrix::<N>(600 + N as u64);
        let got = congruence(&phi, &p, &q);
        let full = phi * p * phi.transpose() + q;
        let upper = |m: &SMatrix<f64, N, N>| -> Vec<f64> {
            (0..N)
                .flat_map(|j| (0..=j).map(move |i| (i, j)))
                .map(|ij| m[ij])
                .collect()
        };
        let what = format!("N = {N}");
        assert_same_bits(&upper(&got), &upper(&full), &what);
        assert_same_bits(got.iter(), got.transpose().iter(), &what);
    }

    #[test]
    fn congruence_matches_the_full_product() {
        congruence_is_the_full_products_upper_triangle::<1>();
        congruence_is_the_full_products_upper_triangle::<2>();
        congruence_is_the_full_products_upper_triangle::<5>();
        congruence_is_the_full_products_upper_triangle::<8>();
        congruence_is_the_full_products_upper_triangle::<16>();
        congruence_is_the_full_products_upper_triangle::<17>();
    }
}
