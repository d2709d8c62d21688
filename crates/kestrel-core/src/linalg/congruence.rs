//! The covariance time update `Φ P Φ^T + Q` as one triangle, mirrored: exactly symmetric.

use nalgebra::SMatrix;

use super::UNROLL_MAX;
use crate::scalar::Scalar;

/// The covariance time update `Φ P Φ^T + Q` (a congruence transform of `P`, plus `Q`), with
/// the upper triangle computed and the lower one mirrored from it.
///
/// `T = Φ P` is the full product (nalgebra's); then column `j` of the result, rows `0..=j`,
/// is `Q_{0..=j, j} + T_{0..=j, :} Φ_{j, :}^T`, and `out_ij = out_ji` below the diagonal. The
/// second product costs `N (N + 1) / 2` inner products instead of `N²`, and the result is
/// symmetric exactly, whatever asymmetry rounding has left in `P` (which enters through
/// `T`). Each upper entry is the full product's entry computed the same way, in the same order
/// (the tests compare them bit for bit).
///
/// For `N <= UNROLL_MAX` (16) each column is a fixed-size matrix-vector product whose row
/// count is a constant (`j + 1`, written out per column), so it is vectorised like the full
/// product; above, a loop over the columns (the measurements behind this choice:
/// measured where it was introduced, in the git history).
#[inline(always)]
pub fn congruence<T: Scalar, const N: usize>(
    phi: &SMatrix<T, N, N>,
    p: &SMatrix<T, N, N>,
    q: &SMatrix<T, N, N>,
) -> SMatrix<T, N, N> {
    let t = *phi * *p;
    let mut out = *q;
    macro_rules! upper_columns {
        ($($j:literal)*) => {$(
            if $j < N {
                let v = t.fixed_view::<{ $j + 1 }, N>(0, 0) * phi.row($j).transpose();
                let mut col = out.fixed_view_mut::<{ $j + 1 }, 1>(0, $j);
                col += v;
            }
        )*};
    }
    const {
        assert!(
            UNROLL_MAX == 16,
            "one written-out column per index up to UNROLL_MAX"
        )
    };
    if N <= UNROLL_MAX {
        upper_columns!(0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);
    } else {
        for j in 0..N {
            for i in 0..=j {
                let mut acc = t[(i, 0)] * phi[(j, 0)];
                for k in 1..N {
                    acc += t[(i, k)] * phi[(j, k)];
                }
                out[(i, j)] += acc;
            }
        }
    }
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
    /// lower triangle is its mirror: for the written-out columns (`N <= 16`) and the loop
    /// (`N = 17`), with an asymmetric `P` (whose asymmetry both must treat alike).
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
