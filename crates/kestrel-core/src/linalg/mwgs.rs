//! Thornton's modified weighted Gram-Schmidt re-factorisation `W D_w W^T = U D U^T`, the UD
//! time update. Thornton (1976), NASA TM-33-798; Grewal & Andrews, *Kalman Filtering*, §6.6;
//! Björck (1967) and Higham §19.8 for its backward stability.

use nalgebra::{SMatrix, SVector};

use super::{UNROLL_MAX, Udu};
use crate::scalar::Scalar;

/// Modified weighted Gram-Schmidt (Thornton 1976): given `W = [A B]` (`N x 2N`, as two blocks)
/// and weights `D_w = diag(da, db)`, returns unit upper-triangular `U` and diagonal `D` with
/// `U D U^T = A diag(da) A^T + B diag(db) B^T`.
///
/// For `j = N-1, …, 0`: `D_j = ||w_j||²_{D_w}`; for `i < j`: `U_ij = <w_i, w_j>_{D_w} / D_j`,
/// `w_i ← w_i - U_ij w_j`. A zero `D_j` (the row is weighted-orthogonal to nothing) leaves
/// column `j` of `U` as the unit vector. The weights must be `>= 0` (the caller's factors).
///
/// The rows are processed in an order that shortens the dependency chain, which bounds the
/// speed at small `N` (each pivot `j` waits for row `j` to be final, then for one division):
/// the rows `i < j` are updated from `i = j - 1` down, so the next pivot row is final first
/// and the other rows' updates overlap with its norm and division; the `A` part of each inner
/// product runs in two interleaved partial sums and the `B` part in a third. Each row's
/// arithmetic is the same whatever the row order; the partial sums change only the rounding,
/// within the same `γ_{2N}` bound (Higham §3.1).
///
/// The pivot sweep is one pivot step run by `sweep!`: written out with constant indices for
/// `N <= 16` (so its inner loops are unrolled, and the upper-triangular `B` case, whose `B`
/// bounds depend on the pivot, is a separate instantiation with constant bounds), a loop above.
#[inline]
pub fn mwgs<T: Scalar, const N: usize>(
    a: SMatrix<T, N, N>,
    da: &SVector<T, N>,
    b: SMatrix<T, N, N>,
    db: &SVector<T, N>,
) -> Udu<T, N> {
    if (0..N).all(|i| (0..i).all(|k| b[(i, k)] == T::zero())) {
        mwgs_upper(a, da, b, db)
    } else {
        Mwgs::new(a, b).sweep::<false>(da, db)
    }
}

/// [`mwgs`] for an upper-triangular `B` (as a noise factor `U_q` or the identity is): the
/// strict lower triangle of `b` is taken as zero and not read. The row operations
/// `w_i -= U_ij w_j` (`j > i`) keep row `i` of `B` zero left of column `i`, so every `B`-part
/// inner product and update of the pair `(i, j)` starts at column `j`: about half the `B` work.
///
/// Always inlined into its caller (the UD predict, whose `B` is always upper triangular): an
/// out-of-line call slows the 5-state UD step measurably (measured where it was introduced, in the git history).
#[inline(always)]
pub fn mwgs_upper<T: Scalar, const N: usize>(
    a: SMatrix<T, N, N>,
    da: &SVector<T, N>,
    b: SMatrix<T, N, N>,
    db: &SVector<T, N>,
) -> Udu<T, N> {
    Mwgs::new(a, b).sweep::<true>(da, db)
}

/// The working state of [`mwgs`]: the rows of `W` (as the blocks `A`, `B`) and the factors
/// being built.
struct Mwgs<T: Scalar, const N: usize> {
    a: SMatrix<T, N, N>,
    b: SMatrix<T, N, N>,
    u: SMatrix<T, N, N>,
    d: SVector<T, N>,
}

impl<T: Scalar, const N: usize> Mwgs<T, N> {
    #[inline(always)]
    fn new(a: SMatrix<T, N, N>, b: SMatrix<T, N, N>) -> Self {
        Self {
            a,
            b,
            u: SMatrix::<T, N, N>::identity(),
            d: SVector::<T, N>::zeros(),
        }
    }

    /// Pivots `j = N-1, …, 0`; `B_UPPER`: the `B` block is upper triangular.
    #[inline(always)]
    fn sweep<const B_UPPER: bool>(mut self, da: &SVector<T, N>, db: &SVector<T, N>) -> Udu<T, N> {
        sweep!(N, |c| self.pivot::<B_UPPER>(N - 1 - c, da, db));
        Udu {
            u: self.u,
            d: self.d,
        }
    }

    /// Pivot `j`: `D_j`, then `U_ij` and the row update for every `i < j`.
    #[inline(always)]
    fn pivot<const B_UPPER: bool>(&mut self, j: usize, da: &SVector<T, N>, db: &SVector<T, N>) {
        let (a, b) = (&mut self.a, &mut self.b);
        let kb = if B_UPPER { j } else { 0 };
        let (mut va, mut vb) = ([T::zero(); N], [T::zero(); N]);
        // v_j = D_w w_j once per j; D_j = <w_j, v_j>, U_ij = <w_i, v_j> / D_j.
        let (mut acc, mut sb) = ([T::zero(); 2], T::zero());
        for k in 0..N {
            va[k] = a[(j, k)] * da[k];
            acc[k & 1] += a[(j, k)] * va[k];
        }
        for k in kb..N {
            vb[k] = b[(j, k)] * db[k];
            sb += b[(j, k)] * vb[k];
        }
        let dj = (acc[0] + acc[1]) + sb;
        self.d[j] = dj;
        if j == 0 || dj <= T::zero() {
            return;
        }
        let inv_dj = T::one() / dj;
        for i in (0..j).rev() {
            let (mut acc, mut sb) = ([T::zero(); 2], T::zero());
            for k in 0..N {
                acc[k & 1] += a[(i, k)] * va[k];
            }
            for k in kb..N {
                sb += b[(i, k)] * vb[k];
            }
            let uij = ((acc[0] + acc[1]) + sb) * inv_dj;
            self.u[(i, j)] = uij;
            for k in 0..N {
                let aj = a[(j, k)];
                a[(i, k)] -= uij * aj;
            }
            for k in kb..N {
                let bj = b[(j, k)];
                b[(i, k)] -= uij * bj;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{assert_same_bits, random_matrix, random_weights};
    use super::super::udu_reconstruct;
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    #[test]
    fn mwgs_matches_weighted_product() {
        let a = Matrix3::new(1.0, 0.2, 0.0, 0.5, 1.0, 0.3, 0.0, 0.1, 2.0);
        let b = Matrix3::new(0.1, 0.0, 0.0, 0.0, 0.2, 0.0, 0.3, 0.0, 0.1);
        let da = Vector3::new(2.0, 1.0, 0.5);
        let db = Vector3::new(1.0, 0.0, 3.0);
        let expect = a * Matrix3::from_diagonal(&da) * a.transpose()
            + b * Matrix3::from_diagonal(&db) * b.transpose();
        let f = mwgs(a, &da, b, &db);
        // An upper-triangular B takes the shortened path; the result must be the same product.
        let upper_b = Matrix3::new(1.0, 0.5, -0.3, 0.0, 1.0, 0.7, 0.0, 0.0, 1.0);
        let expect_u = a * Matrix3::from_diagonal(&da) * a.transpose()
            + upper_b * Matrix3::from_diagonal(&db) * upper_b.transpose();
        let fu = mwgs(a, &da, upper_b, &db);
        assert!(
            (udu_reconstruct(&fu.u, &fu.d) - expect_u).norm()
                < 64.0 * f64::EPSILON * expect_u.norm()
        );
        assert!(
            (udu_reconstruct(&f.u, &f.d) - expect).norm() < 64.0 * f64::EPSILON * expect.norm()
        );
    }

    /// The sweep of [`mwgs`] as a plain loop over the pivots, whatever `N` (the unrolled
    /// sweep's reference).
    fn looped<const N: usize, const B_UPPER: bool>(
        a: SMatrix<f64, N, N>,
        da: &SVector<f64, N>,
        b: SMatrix<f64, N, N>,
        db: &SVector<f64, N>,
    ) -> Udu<f64, N> {
        let mut w = Mwgs::new(a, b);
        for j in (0..N).rev() {
            w.pivot::<B_UPPER>(j, da, db);
        }
        Udu { u: w.u, d: w.d }
    }

    /// The unrolled sweep (`N <= UNROLL_MAX`) and the loop are the same arithmetic in the same
    /// order, so they must agree bit for bit, for an upper-triangular and a general `B`.
    fn unrolled_equals_looped<const N: usize>() {
        let a = random_matrix::<N>(N as u64);
        let b_general = random_matrix::<N>(100 + N as u64);
        let b_upper = b_general.upper_triangle();
        let da = random_weights::<N>(200 + N as u64);
        let db = random_weights::<N>(300 + N as u64);
        for (got, want) in [
            (
                mwgs(a, &da, b_upper, &db),
                looped::<N, true>(a, &da, b_upper, &db),
            ),
            (
                mwgs(a, &da, b_general, &db),
                looped::<N, false>(a, &da, b_general, &db),
            ),
        ] {
            const { assert!(N <= UNROLL_MAX) };
            let what = format!("N = {N}");
            assert_same_bits(
                got.u.iter().chain(&got.d),
                want.u.iter().chain(&want.d),
                &what,
            );
        }
    }

    #[test]
    fn mwgs_unrolled_sweep_equals_the_loop() {
        unrolled_equals_looped::<1>();
        unrolled_equals_looped::<2>();
        unrolled_equals_looped::<5>();
        unrolled_equals_looped::<8>();
        unrolled_equals_looped::<16>();
    }

    /// `mwgs_upper` reads only the upper triangle of `B`: with garbage below the diagonal it
    /// must give, bit for bit, what `mwgs` gives for the upper triangle.
    #[test]
    fn mwgs_upper_ignores_the_strict_lower_triangle() {
        const N: usize = 5;
        let a = random_matrix::<N>(7);
        let b = random_matrix::<N>(8);
        let da = random_weights::<N>(9);
        let db = random_weights::<N>(10);
        let (got, want) = (
            mwgs_upper(a, &da, b, &db),
            mwgs(a, &da, b.upper_triangle(), &db),
        );
        let what = "mwgs_upper against mwgs";
        assert_same_bits(
            got.u.iter().chain(&got.d),
            want.u.iter().chain(&want.d),
            what,
        );
    }

    /// Above `UNROLL_MAX` the loop runs; its result must reproduce the weighted product.
    #[test]
    fn mwgs_looped_sweep_matches_weighted_product() {
        const N: usize = 17;
        const { assert!(N > UNROLL_MAX) };
        let a = random_matrix::<N>(1);
        let b_general = random_matrix::<N>(2);
        let da = random_weights::<N>(3).add_scalar(0.1);
        let db = random_weights::<N>(4);
        for b in [b_general, b_general.upper_triangle()] {
            let expect = a * SMatrix::<f64, N, N>::from_diagonal(&da) * a.transpose()
                + b * SMatrix::<f64, N, N>::from_diagonal(&db) * b.transpose();
            let f = mwgs(a, &da, b, &db);
            // MWGS is backward stable: U D U^T is the Gram matrix of a perturbation of W of
            // relative size O(N ε) per row (Björck 1967; Higham §19.8). Each entry of the
            // Gram matrix is an inner product of 2N terms, with error γ_{2N} |W| D_w |W|^T
            // (Higham §3.1); a factor 4 covers the row updates' own rounding. A worst-case
            // bound: the error measured with these inputs is about 0.3% of it.
            let mag = a.abs() * SMatrix::<f64, N, N>::from_diagonal(&da) * a.abs().transpose()
                + b.abs() * SMatrix::<f64, N, N>::from_diagonal(&db) * b.abs().transpose();
            let tol = 4.0 * (2 * N) as f64 * f64::EPSILON * mag.norm();
            assert!((udu_reconstruct(&f.u, &f.d) - expect).norm() < tol);
        }
    }
}
