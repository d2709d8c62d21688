//! Finiteness and magnitude: [`all_finite`] (one add per entry), [`abs_sum`] (a
//! NaN-propagating bound on the largest entry), [`is_diagonal`].

use nalgebra::SMatrix;
use num_traits::Float;

use crate::scalar::Scalar;

/// Whether every entry is finite.
///
/// Fast path: the plain sum of the entries. Non-finiteness is absorbing under addition
/// (`∞ + a = ∞` for finite `a`, `∞ + (-∞) = NaN`, `NaN + a = NaN`), so if any entry is ±∞ or
/// NaN the sum is not finite, in any association order. A finite sum therefore proves every
/// entry finite with one add per entry (this check runs on every predict and update). A
/// non-finite sum is either a non-finite entry or an overflow of the sum of finite entries;
/// only then are the entries tested one by one.
#[inline(always)]
pub fn all_finite<T: Scalar, const R: usize, const C: usize>(m: &SMatrix<T, R, C>) -> bool {
    let s = m.as_slice();
    let sum = if R * C <= 32 {
        sum_lanes::<T, 2>(s)
    } else {
        sum_lanes::<T, 8>(s)
    };
    sum.is_finite() || s.iter().all(|v| v.is_finite())
}

/// `Σ |m_ij|`, the sum of the entries' magnitudes: an upper bound on the largest `|m_ij|`
/// (and on `||m||_∞`, `||m||_1`), computed in two interleaved partial sums.
///
/// Not finite exactly when an entry is not finite or the sum overflows: a NaN or ±∞ entry
/// makes every sum it enters NaN or +∞, as in [`all_finite`]. Rounding: the computed sum is
/// at least `(1 - γ_n)` times the exact one, `n = R C`, `γ_n = n ε / (1 - n ε)` (Higham,
/// *Accuracy and Stability of Numerical Algorithms*, §4.2); the callers' safety factors cover
/// it (`kestrel_filter`'s `bound` module).
#[inline(always)]
pub fn abs_sum<T: Scalar, const R: usize, const C: usize>(m: &SMatrix<T, R, C>) -> T {
    let s = m.as_slice();
    // `-0` is the additive identity (`-0 + a = a` for every `a`, where `+0 + -0 = +0`), so the
    // first add folds away.
    let mut acc = [-T::zero(); 2];
    let mut chunks = s.chunks_exact(2);
    for chunk in &mut chunks {
        acc[0] += Float::abs(chunk[0]);
        acc[1] += Float::abs(chunk[1]);
    }
    for v in chunks.remainder() {
        acc[0] += Float::abs(*v);
    }
    acc[0] + acc[1]
}

/// `Σ s_i` in `L` interleaved partial sums (partial sum `k` takes the entries at positions
/// `k mod L`), which the compiler keeps in SSE2 registers (`L / 2` of them for `f64`).
///
/// [`all_finite`] takes `L = 2` for up to 32 entries and `L = 8` above. One register does the
/// fewest instructions, which decides a small fused step; but its adds form one dependency
/// chain of `len / 2` adds, which decides a large matrix checked alone (`L = 2` for all sizes
/// made the large out-of-line predicts slower and no size faster; measured where it was introduced, in the git history).
#[inline(always)]
fn sum_lanes<T: Scalar, const L: usize>(s: &[T]) -> T {
    let mut acc = [T::zero(); L];
    let mut chunks = s.chunks_exact(L);
    for chunk in &mut chunks {
        for k in 0..L {
            acc[k] += chunk[k];
        }
    }
    for (k, v) in chunks.remainder().iter().enumerate() {
        acc[k] += *v;
    }
    let mut width = L;
    while width > 1 {
        width /= 2;
        for k in 0..width {
            acc[k] += acc[k + width];
        }
    }
    acc[0]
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

#[cfg(test)]
mod tests {
    use super::*;

    /// [`abs_sum`] against its definition (exact here: small integers), and NaN, ±∞ and
    /// overflow make it non-finite, wherever they sit (the pairs and the odd remainder).
    #[test]
    fn abs_sum_bounds_and_propagates() {
        let m = SMatrix::<f64, 3, 3>::from_fn(|i, j| (i as f64 - 1.0) * (j as f64 + 1.0));
        assert_eq!(
            abs_sum(&m).to_bits(),
            m.iter().map(|v| v.abs()).sum::<f64>().to_bits()
        );
        for k in 0..9 {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut b = m;
                b[k] = bad;
                assert!(!abs_sum(&b).is_finite(), "entry {k} = {bad}");
            }
        }
        let big = SMatrix::<f64, 1, 3>::repeat(f64::MAX);
        assert_eq!(abs_sum(&big).to_bits(), f64::INFINITY.to_bits());
        assert_eq!(abs_sum(&SMatrix::<f64, 2, 2>::repeat(-0.0)).to_bits(), 0);
    }
}
