//! Symmetric eigenvalues by the cyclic Jacobi method, and what they give: the minimum
//! eigenvalue, the reciprocal condition number, the relative asymmetry. Golub & Van Loan,
//! *Matrix Computations*, §8.5; Demmel & Veselić (1992) for Jacobi's relative accuracy.

use nalgebra::{SMatrix, SVector};
use num_traits::Float;

use crate::scalar::{Scalar, c, eps};

/// Relative asymmetry `||A - A^T||_F / ||A||_F` (0 for the zero matrix).
pub fn asymmetry<T: Scalar, const N: usize>(a: &SMatrix<T, N, N>) -> T {
    let norm = a.norm();
    if norm == T::zero() {
        return T::zero();
    }
    (a - a.transpose()).norm() / norm
}

/// Eigenvalues of the symmetric part `(A + A^T)/2`, ascending, by the cyclic Jacobi method.
///
/// Jacobi rotations are applied until the off-diagonal Frobenius norm falls below
/// `ε ||A||_F`; each sweep is backward stable and the method attains high relative accuracy
/// (Demmel & Veselić 1992). Golub & Van Loan §8.5. Used instead of nalgebra's
/// `symmetric_eigenvalues`, which needs typenum bounds on const-generic sizes.
pub fn symmetric_eigenvalues<T: Scalar, const N: usize>(a: &SMatrix<T, N, N>) -> SVector<T, N> {
    let half = c::<T>(0.5);
    let mut m = (a + a.transpose()) * half;
    let scale = m.norm();
    let tol = eps::<T>() * scale;
    for _sweep in 0..64 {
        let mut off = T::zero();
        for i in 0..N {
            for j in i + 1..N {
                off += m[(i, j)] * m[(i, j)];
            }
        }
        if Float::sqrt(off + off) <= tol || scale == T::zero() {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                let apq = m[(p, q)];
                if apq == T::zero() {
                    continue;
                }
                // Rotation angle: θ = (a_qq - a_pp) / (2 a_pq), t = sign(θ) / (|θ| + sqrt(θ²+1)).
                let theta = (m[(q, q)] - m[(p, p)]) / (apq + apq);
                let t = {
                    let at = Float::abs(theta);
                    let r = T::one() / (at + Float::sqrt(at * at + T::one()));
                    if theta < T::zero() { -r } else { r }
                };
                let cs = T::one() / Float::sqrt(t * t + T::one());
                let sn = t * cs;
                for k in 0..N {
                    let mkp = m[(k, p)];
                    let mkq = m[(k, q)];
                    m[(k, p)] = cs * mkp - sn * mkq;
                    m[(k, q)] = sn * mkp + cs * mkq;
                }
                for k in 0..N {
                    let mpk = m[(p, k)];
                    let mqk = m[(q, k)];
                    m[(p, k)] = cs * mpk - sn * mqk;
                    m[(q, k)] = sn * mpk + cs * mqk;
                }
            }
        }
    }
    let mut ev = SVector::<T, N>::from_fn(|i, _| m[(i, i)]);
    ev.as_mut_slice()
        .sort_by(|x, y| x.partial_cmp(y).unwrap_or(std::cmp::Ordering::Equal));
    ev
}

/// Smallest eigenvalue of the symmetric part of `A`.
pub fn min_eigenvalue<T: Scalar, const N: usize>(a: &SMatrix<T, N, N>) -> T {
    if N == 0 {
        return T::zero();
    }
    symmetric_eigenvalues(a)[0]
}

/// Reciprocal 2-norm condition number `λ_min / λ_max` of a symmetric PSD matrix (0 if singular
/// or indefinite).
pub fn rcond_symmetric<T: Scalar, const N: usize>(a: &SMatrix<T, N, N>) -> T {
    if N == 0 {
        return T::one();
    }
    if N == 1 {
        // A 1x1 matrix is perfectly conditioned if positive, singular otherwise.
        return if a[(0, 0)] > T::zero() {
            T::one()
        } else {
            T::zero()
        };
    }
    let ev = symmetric_eigenvalues(a);
    let (lo, hi) = (ev[0], ev[N - 1]);
    if hi <= T::zero() || lo <= T::zero() {
        T::zero()
    } else {
        lo / hi
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn jacobi_eigenvalues_of_known_matrix() {
        // [[2,1],[1,2]] ⊕ [5]: eigenvalues 1, 3, 5.
        let a = Matrix3::new(2.0, 1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 5.0);
        let ev = symmetric_eigenvalues(&a);
        for (got, want) in ev.iter().zip([1.0, 3.0, 5.0]) {
            assert!((got - want).abs() < 8.0 * f64::EPSILON * 5.0);
        }
    }
}
