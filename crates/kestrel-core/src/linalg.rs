//! Small dense kernels the numerical forms need, on fixed-size nalgebra matrices.
//!
//! - [`udu`]: the `U D U^T` factorisation (unit upper-triangular `U`, diagonal `D`) of a
//!   symmetric positive semi-definite matrix, and [`udu_reconstruct`]. Bierman (1977),
//!   *Factorization Methods for Discrete Sequential Estimation*, §III.
//! - [`mwgs`]: Thornton's modified weighted Gram-Schmidt re-factorisation
//!   `W D_w W^T = U D U^T`, with `W = [A B]` given as two `N x N` blocks ([`mwgs_upper`] when
//!   `B` is upper triangular, as in the UD time update). Thornton (1976),
//!   *Triangular covariance factorizations for Kalman filtering*, NASA TM-33-798; Grewal &
//!   Andrews, *Kalman Filtering: Theory and Practice*, §6.6.
//! - [`householder_lower`]: an orthogonal (Householder) triangularisation `[A B] Θ = [S 0]`
//!   giving a lower-triangular `S` with `S S^T = A A^T + B B^T`: the array time update of the
//!   square-root covariance filter. Golub & Van Loan, *Matrix Computations*, §5.1; Verhaegen &
//!   Van Dooren (1986), IEEE TAC 31(10).
//! - [`congruence`]: the covariance time update `Φ P Φ^T + Q`, computed as one triangle and
//!   mirrored (an exactly symmetric result for less work than the full product).
//! - finiteness and magnitude: [`all_finite`], [`abs_sum`] (a NaN-propagating bound on the
//!   largest entry, for the a-priori overflow bounds of the covariance form).
//! - [`mahalanobis_sq`]: `e^T P^{-1} e` by one fused Cholesky factorisation and forward
//!   substitution (the NEES of a Monte Carlo run, every epoch).
//! - [`factor_psd`]: the one validation of a covariance-like input (finite, symmetric to
//!   rounding, PSD by its `U D U^T` pivots) that every form shares.
//! - symmetric helpers: asymmetry, minimum eigenvalue, reciprocal condition.

use nalgebra::{SMatrix, SVector};
use num_traits::Float;

use crate::error::CoreError;
use crate::scalar::{Scalar, c, eps, to_f64};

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
/// made the out-of-line f64 predict at n = 15 take 935 ns, against 868 ns with this choice, and
/// no size gained from it; `docs/performance.md`).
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

/// `U D U^T` factors of a symmetric PSD matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Udu<T: Scalar, const N: usize> {
    /// Unit upper-triangular factor.
    pub u: SMatrix<T, N, N>,
    /// Diagonal factor, `D_j >= 0`.
    pub d: SVector<T, N>,
}

impl<T: Scalar, const N: usize> Udu<T, N> {
    /// `U D^{1/2}`, an upper-triangular square root of `U D U^T` (valid for a singular `D`,
    /// unlike Cholesky).
    pub fn sqrt(&self) -> SMatrix<T, N, N> {
        let mut l = self.u;
        for j in 0..N {
            let s = Float::sqrt(self.d[j]);
            for i in 0..=j {
                l[(i, j)] *= s;
            }
        }
        l
    }
}

/// Factorises a symmetric PSD matrix as `P = U D U^T` (Bierman 1977, Appendix III.A).
///
/// Working from the last column back:
/// `D_j = P_jj - Σ_{k>j} D_k U_jk²`, `U_ij = (P_ij - Σ_{k>j} D_k U_ik U_jk) / D_j` for `i < j`.
///
/// Rank decisions are made relative to each pivot's own scale, never to the largest diagonal:
/// the computed `D_j` carries an absolute rounding error of at most `γ_N (P_jj + Σ D_k U_jk²)
/// <= 2 γ_N P_jj` (for PSD `P` the subtracted sum is at most `P_jj`; Higham, *Accuracy and
/// Stability of Numerical Algorithms*, §10.1 and §11.1), so a pivot with
/// `|D_j| <= 2 (N + 1) ε P_jj` cannot be told from zero: it is set to zero and column `j` of `U`
/// to the unit vector (the factor of a PSD matrix with a null direction). A pivot below
/// `-2 (N + 1) ε P_jj` means `P` is indefinite: [`CoreError::NegativePivot`]. A diagonal `P`
/// is therefore represented exactly, whatever the ratio of its variances, and any PSD `P`
/// to rounding: `|U D U^T - P|_ij <= γ_{N+1} sqrt(P_ii P_jj)` to first order, because the rows
/// of `U D^{1/2}` have norms `sqrt(P_ii)` (Higham, Theorem 10.3, for `L L^T`).
/// Only the upper triangle of `P` is read.
///
/// # Errors
///
/// [`CoreError::NonFinite`] for a non-finite entry or factor (an overflow),
/// [`CoreError::NegativePivot`] for an indefinite `P`.
pub fn udu<T: Scalar, const N: usize>(p: &SMatrix<T, N, N>) -> Result<Udu<T, N>, CoreError> {
    udu_of(p, "matrix to factorise")
}

/// [`udu`], with errors naming `what`.
fn udu_of<T: Scalar, const N: usize>(
    p: &SMatrix<T, N, N>,
    what: &'static str,
) -> Result<Udu<T, N>, CoreError> {
    if !p.iter().all(|v| v.is_finite()) {
        return Err(CoreError::NonFinite { what });
    }
    let mut u = SMatrix::<T, N, N>::identity();
    let mut d = SVector::<T, N>::zeros();
    let rel = c::<T>(2.0 * (N + 1) as f64) * eps::<T>();
    for j in (0..N).rev() {
        let mut dj = p[(j, j)];
        for k in j + 1..N {
            dj -= d[k] * u[(j, k)] * u[(j, k)];
        }
        let tol = rel * Float::abs(p[(j, j)]);
        if dj < -tol || p[(j, j)] < T::zero() {
            return Err(CoreError::NegativePivot {
                what,
                index: j,
                value: to_f64(dj),
            });
        }
        if dj <= tol {
            d[j] = T::zero();
            continue;
        }
        d[j] = dj;
        for i in (0..j).rev() {
            let mut s = p[(i, j)];
            for k in j + 1..N {
                s -= d[k] * u[(i, k)] * u[(j, k)];
            }
            u[(i, j)] = s / dj;
        }
    }
    if !(u.iter().all(|v| v.is_finite()) && d.iter().all(|v| v.is_finite())) {
        return Err(CoreError::NonFinite { what });
    }
    Ok(Udu { u, d })
}

/// Validates a covariance-like matrix once, for every form alike: finite, symmetric to
/// rounding, positive semi-definite by [`udu`]'s pivots. Returns the symmetrised matrix
/// `(A + A^T) / 2` (what every form then uses, so that they see one matrix) and its factors.
///
/// Symmetry tolerance: `|A_ij - A_ji| <= 4 N ε sqrt(|A_ii A_jj|)`. A matrix formed as
/// `B D B^T` in floating point has `|fl(A)_ij - fl(A)_ji| <= 2 γ_N (|B| D |B|^T)_ij`, and
/// `(|B| D |B|^T)_ij <= sqrt(A_ii A_jj)` by Cauchy-Schwarz (the diagonal of `|B| D |B|^T` is the
/// diagonal of `A`); `4 N ε` is twice `2 γ_N`.
///
/// # Errors
///
/// [`CoreError::NonFinite`], [`CoreError::NotSymmetric`] or [`CoreError::NegativePivot`],
/// each naming `what`.
#[allow(clippy::type_complexity)]
pub fn factor_psd<T: Scalar, const N: usize>(
    a: &SMatrix<T, N, N>,
    what: &'static str,
) -> Result<(SMatrix<T, N, N>, Udu<T, N>), CoreError> {
    if !a.iter().all(|v| v.is_finite()) {
        return Err(CoreError::NonFinite { what });
    }
    let tol = c::<T>(4.0 * N.max(1) as f64) * eps::<T>();
    let mut worst = T::zero();
    let mut sym = *a;
    for j in 0..N {
        for i in 0..j {
            let d = Float::abs(a[(i, j)] - a[(j, i)]);
            if d > T::zero() {
                let scale = Float::sqrt(Float::abs(a[(i, i)])) * Float::sqrt(Float::abs(a[(j, j)]));
                let ratio = if scale > T::zero() {
                    d / scale
                } else {
                    <T as Float>::infinity()
                };
                worst = Float::max(worst, ratio);
                let m = (a[(i, j)] + a[(j, i)]) * c::<T>(0.5);
                sym[(i, j)] = m;
                sym[(j, i)] = m;
            }
        }
    }
    if worst > tol {
        return Err(CoreError::NotSymmetric {
            what,
            asymmetry: to_f64(worst),
        });
    }
    let f = udu_of(&sym, what)?;
    Ok((sym, f))
}

/// Reconstructs `U D U^T`.
pub fn udu_reconstruct<T: Scalar, const N: usize>(
    u: &SMatrix<T, N, N>,
    d: &SVector<T, N>,
) -> SMatrix<T, N, N> {
    let mut ud = *u;
    for j in 0..N {
        for i in 0..N {
            ud[(i, j)] *= d[j];
        }
    }
    ud * u.transpose()
}

/// The largest `N` whose row sweeps ([`mwgs`], [`householder_lower`]) are written out one
/// step per index (`sweep!`).
const UNROLL_MAX: usize = 16;

/// `for $i in 0..$n { $body }`, written out one step per index when `$n <= UNROLL_MAX`.
///
/// With `$n` a const generic, each written-out step has a constant index after
/// monomorphisation, so every loop inside `$body` whose bounds depend on the index gets a
/// constant trip count and is unrolled, and the steps past `$n` vanish. Above the bound the
/// same body runs in a plain loop. Both are the same arithmetic in the same order (the tests
/// compare them bit for bit). On the 5-state bench the UD step went from 118.6 to 97.6 ns
/// (with [`mwgs_upper`], which it came with) and the square-root step from 180.7 to 174.7 ns
/// (`docs/performance.md`, session 5).
macro_rules! sweep {
    ($n:expr, |$i:ident| $body:expr) => {{
        const { assert!(UNROLL_MAX == 16, "one written-out step per index up to UNROLL_MAX") };
        if $n <= UNROLL_MAX {
            sweep!(@steps $n, $i, $body, 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);
        } else {
            for $i in 0..$n {
                $body;
            }
        }
    }};
    (@steps $n:expr, $i:ident, $body:expr, $($c:literal)*) => {$(
        if $c < $n {
            let $i: usize = $c;
            $body;
        }
    )*};
}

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
/// product; above, a loop over the columns. On the 5-state bench the conventional step went
/// from 57.0 to 51.3 ns with this, the covariance form's a-priori bounds and its in-place
/// predict together, and to 55.2 ns with the full product instead (`docs/performance.md`,
/// session 6).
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
/// Always inlined into its caller (the UD predict, whose `B` is always upper triangular): as
/// an out-of-line call it cost about 15 ns of a 155 ns UD step on the 5-state bench.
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

/// Householder triangularisation from the right: returns lower-triangular `S` with non-negative
/// diagonal such that `[A B] Θ = [S 0]` for an orthogonal `Θ`, hence `S S^T = A A^T + B B^T`.
///
/// Row `i` is reduced with one reflector acting on the active columns (columns `i..N` of `A`
/// and all of `B`); rows above `i` are zero there already. Golub & Van Loan §5.1. The rows
/// are run by `sweep!` (written out with constant indices for `N <= 16`, a loop above), as in
/// [`mwgs`].
///
/// Always inlined into its caller (the square-root predict): as an out-of-line call it cost
/// about 28 ns of a 213 ns square-root step on the 5-state bench (`docs/performance.md`).
#[inline(always)]
pub fn householder_lower<T: Scalar, const N: usize>(
    mut a: SMatrix<T, N, N>,
    mut b: SMatrix<T, N, N>,
) -> SMatrix<T, N, N> {
    sweep!(N, |i| householder_row(i, &mut a, &mut b));
    // Zero the strict upper triangle exactly (it is zero up to the writes above).
    a.lower_triangle()
}

/// Row `i` of [`householder_lower`].
#[inline(always)]
fn householder_row<T: Scalar, const N: usize>(
    i: usize,
    a: &mut SMatrix<T, N, N>,
    b: &mut SMatrix<T, N, N>,
) {
    // Norm of the active part of row i.
    let mut sigma = T::zero();
    for k in i..N {
        sigma += a[(i, k)] * a[(i, k)];
    }
    for k in 0..N {
        sigma += b[(i, k)] * b[(i, k)];
    }
    // The squares must neither overflow (`v^T v <= 4 σ` must be finite too) nor underflow
    // (a row of 1e-170 would square to zero and be skipped): outside that range the row is
    // scaled by a power of two first (exact), as LAPACK's norms are. The reflector depends on
    // the row's direction only; the new diagonal `α` is scaled back at the end.
    let big = <T as Float>::max_value() / c::<T>(8.0);
    let tiny = <T as Float>::min_positive_value() / eps::<T>();
    let mut unscale = T::one();
    if !(sigma <= big && sigma >= tiny) {
        let m = (i..N)
            .map(|k| Float::abs(a[(i, k)]))
            .chain((0..N).map(|k| Float::abs(b[(i, k)])))
            .fold(T::zero(), Float::max);
        if m == T::zero() || !m.is_finite() {
            if !m.is_finite() {
                // A non-finite row: propagate it (the caller's finiteness check reports it).
                a[(i, i)] = m;
            }
            return;
        }
        unscale = Float::powi(
            c::<T>(2.0),
            Float::floor(Float::log2(m)).to_i32().unwrap_or(0),
        );
        sigma = T::zero();
        for k in i..N {
            a[(i, k)] /= unscale;
            sigma += a[(i, k)] * a[(i, k)];
        }
        for k in 0..N {
            b[(i, k)] /= unscale;
            sigma += b[(i, k)] * b[(i, k)];
        }
    }
    let norm = Float::sqrt(sigma);
    if norm == T::zero() {
        return;
    }
    let x0 = a[(i, i)];
    // alpha = -sign(x0) * norm avoids cancellation in v0 = x0 - alpha.
    let alpha = if x0 >= T::zero() { -norm } else { norm };
    let v0 = x0 - alpha;
    // v = (v0, a[i, i+1..], b[i, ..]); reflector H = I - 2 v v^T / (v^T v),
    // v^T v = sigma - x0² + v0² = -2 alpha v0 (exact identity used for stability).
    let vtv = -(alpha + alpha) * v0;
    if vtv == T::zero() {
        return;
    }
    let two_over = (T::one() + T::one()) / vtv;
    // Row i itself becomes (alpha, 0, ..., 0): written after the other rows are reflected.
    for r in i + 1..N {
        let mut dot = a[(r, i)] * v0;
        for k in i + 1..N {
            dot += a[(r, k)] * a[(i, k)];
        }
        for k in 0..N {
            dot += b[(r, k)] * b[(i, k)];
        }
        let f = dot * two_over;
        a[(r, i)] -= f * v0;
        for k in i + 1..N {
            let vi = a[(i, k)];
            a[(r, k)] -= f * vi;
        }
        for k in 0..N {
            let vi = b[(i, k)];
            b[(r, k)] -= f * vi;
        }
    }
    a[(i, i)] = alpha * unscale;
    for k in i + 1..N {
        a[(i, k)] = T::zero();
    }
    for k in 0..N {
        b[(i, k)] = T::zero();
    }
    if alpha < T::zero() {
        // Flip the sign of column i (rows i..N): a diagonal ±1 factor of Θ.
        for r in i..N {
            a[(r, i)] = -a[(r, i)];
        }
    }
}

/// An upper-triangular square root `L = U D^{1/2}` with `L L^T = P` of a symmetric PSD `P`
/// ([`udu`] then [`Udu::sqrt`]; valid for singular `P`, unlike Cholesky).
///
/// # Errors
///
/// As [`udu`].
pub fn psd_sqrt<T: Scalar, const N: usize>(
    p: &SMatrix<T, N, N>,
) -> Result<SMatrix<T, N, N>, CoreError> {
    Ok(udu(p)?.sqrt())
}

/// The squared Mahalanobis norm `e^T P^{-1} e` of `e` under a symmetric positive-definite `P`
/// (a NEES or NIS), or `None` if `P` is not positive definite to working precision (a
/// Cholesky pivot that is not `> 0`, NaN included).
///
/// One fused pass: the Cholesky factor `P = L L^T`, row by row,
/// `L_ij = (P_ij - Σ_{k<j} L_ik L_jk) / L_jj`, `L_ii = sqrt(P_ii - Σ_{k<i} L_ik²)`, and with
/// each row the forward substitution `y_i = (e_i - Σ_{k<i} L_ik y_k) / L_ii`; then
/// `e^T P^{-1} e = e^T L^{-T} L^{-1} e = ||y||²`. Only the lower triangle of `P` is read.
/// Cost about `N³/3 + N²` flops and `N` square roots, with no back substitution and no stored
/// solution (Golub & Van Loan, *Matrix Computations*, §4.2; Higham, *Accuracy and Stability of
/// Numerical Algorithms*, §10.1, for the backward error `|ΔP| <= γ_{N+1} |L| |L^T|`). A NaN in
/// `e` propagates to the result.
#[inline]
pub fn mahalanobis_sq<T: Scalar, const N: usize>(
    e: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
) -> Option<T> {
    let mut l = [[T::zero(); N]; N];
    let mut y = [T::zero(); N];
    let mut sum = T::zero();
    for i in 0..N {
        for j in 0..i {
            let mut s = p[(i, j)];
            for (lik, ljk) in l[i].iter().zip(&l[j]).take(j) {
                s -= *lik * *ljk;
            }
            l[i][j] = s / l[j][j];
        }
        let (mut d, mut r) = (p[(i, i)], e[i]);
        for k in 0..i {
            d -= l[i][k] * l[i][k];
            r -= l[i][k] * y[k];
        }
        // Refuses a NaN pivot too (`NaN > 0` is false).
        if d.partial_cmp(&T::zero()) != Some(core::cmp::Ordering::Greater) {
            return None;
        }
        l[i][i] = Float::sqrt(d);
        y[i] = r / l[i][i];
        sum += y[i] * y[i];
    }
    Some(sum)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix3, Vector3};

    fn spd() -> Matrix3<f64> {
        let a = Matrix3::new(2.0, 1.0, 0.5, 0.3, 3.0, -1.0, 0.1, 0.2, 1.5);
        a * a.transpose()
    }

    #[test]
    fn udu_reconstructs_and_is_unit_upper() {
        let p = spd();
        let f = udu(&p).unwrap();
        // Reconstruction error of a backward-stable factorisation: a few ε ||P||.
        let tol = 8.0 * 3.0 * f64::EPSILON * p.norm();
        assert!((udu_reconstruct(&f.u, &f.d) - p).norm() < tol);
        for i in 0..3 {
            assert_relative_eq!(f.u[(i, i)], 1.0);
            for j in 0..i {
                assert_eq!(f.u[(i, j)].to_bits(), 0u64);
            }
        }
    }

    #[test]
    fn jacobi_eigenvalues_of_known_matrix() {
        // [[2,1],[1,2]] ⊕ [5]: eigenvalues 1, 3, 5.
        let a = Matrix3::new(2.0, 1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 5.0);
        let ev = symmetric_eigenvalues(&a);
        for (got, want) in ev.iter().zip([1.0, 3.0, 5.0]) {
            assert!((got - want).abs() < 8.0 * f64::EPSILON * 5.0);
        }
    }

    #[test]
    fn udu_rejects_indefinite() {
        let p = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(matches!(udu(&p), Err(CoreError::NegativePivot { .. })));
    }

    #[test]
    fn udu_of_singular_psd() {
        let v = Vector3::new(1.0, 2.0, 3.0);
        let p = v * v.transpose();
        let f = udu(&p).unwrap();
        assert!((udu_reconstruct(&f.u, &f.d) - p).norm() < 64.0 * f64::EPSILON * p.norm());
    }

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

    /// A reproducible pseudo-random test matrix, entries uniform in [-1, 1).
    fn random_matrix<const N: usize>(seed: u64) -> SMatrix<f64, N, N> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        SMatrix::from_fn(|_, _| rng.random_range(-1.0..1.0))
    }

    /// Non-negative weights for [`mwgs`]: the squares of a random vector.
    fn random_weights<const N: usize>(seed: u64) -> SVector<f64, N> {
        random_matrix::<N>(seed).column(0).map(|v| v * v)
    }

    /// Asserts that two sequences of values are identical bit for bit.
    fn assert_same_bits<'a>(
        got: impl IntoIterator<Item = &'a f64>,
        want: impl IntoIterator<Item = &'a f64>,
        what: &str,
    ) {
        let bits = |v: &f64| v.to_bits();
        let got: Vec<u64> = got.into_iter().map(bits).collect();
        let want: Vec<u64> = want.into_iter().map(bits).collect();
        assert_eq!(got, want, "{what}");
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

    /// [`householder_lower`] as a plain loop over the rows, whatever `N`.
    fn householder_looped<const N: usize>(
        mut a: SMatrix<f64, N, N>,
        mut b: SMatrix<f64, N, N>,
    ) -> SMatrix<f64, N, N> {
        for i in 0..N {
            householder_row(i, &mut a, &mut b);
        }
        a.lower_triangle()
    }

    fn householder_unrolled_equals_looped<const N: usize>() {
        const { assert!(N <= UNROLL_MAX) };
        let (a, b) = (
            random_matrix::<N>(400 + N as u64),
            random_matrix::<N>(500 + N as u64),
        );
        let (got, want) = (householder_lower(a, b), householder_looped(a, b));
        assert_same_bits(&got, &want, &format!("N = {N}"));
    }

    #[test]
    fn householder_unrolled_sweep_equals_the_loop() {
        householder_unrolled_equals_looped::<1>();
        householder_unrolled_equals_looped::<2>();
        householder_unrolled_equals_looped::<5>();
        householder_unrolled_equals_looped::<16>();
    }

    /// Above `UNROLL_MAX` the loop runs; `S S^T` must reproduce `A A^T + B B^T`.
    #[test]
    fn householder_looped_sweep_is_a_square_root() {
        const N: usize = 17;
        const { assert!(N > UNROLL_MAX) };
        let (a, b) = (random_matrix::<N>(5), random_matrix::<N>(6));
        let s = householder_lower(a, b);
        let expect = a * a.transpose() + b * b.transpose();
        // Householder QR is backward stable: S S^T = (W + E)(W + E)^T with ||E|| of order
        // N ε ||W|| (Higham §19.3); the product adds γ_{2N} |W||W|^T entrywise. With
        // ||W W^T|| <= ||W||², a factor 4 (2N) ε ||W||² bounds both. A worst-case bound: the
        // error measured with these inputs is about 0.3% of it.
        let w2 = a.norm_squared() + b.norm_squared();
        let tol = 4.0 * (2 * N) as f64 * f64::EPSILON * w2;
        assert!((s * s.transpose() - expect).norm() < tol);
        assert!((0..N).all(|i| s[(i, i)] >= 0.0));
    }

    #[test]
    fn householder_lower_is_a_square_root() {
        let a = Matrix3::new(1.0, 0.2, 0.0, 0.5, 1.0, 0.3, -0.7, 0.1, 2.0);
        let b = Matrix3::new(0.1, 0.0, 0.4, 0.0, 0.2, 0.0, 0.3, 0.0, 0.1);
        let s: Matrix3<f64> = householder_lower(a, b);
        let expect = a * a.transpose() + b * b.transpose();
        assert!((s * s.transpose() - expect).norm() < 64.0 * f64::EPSILON * expect.norm());
        for i in 0..3 {
            assert!(s[(i, i)] >= 0.0);
            for j in i + 1..3 {
                assert_eq!(s[(i, j)].to_bits(), 0u64);
            }
        }
    }

    /// `Q diag(λ) Q^T` with `Q` orthogonal (from the QR of a random matrix) and `λ` spread
    /// geometrically over `[1, κ]`: an SPD matrix of 2-norm condition number `κ`.
    fn spd_with_condition<const N: usize>(seed: u64, kappa: f64) -> SMatrix<f64, N, N> {
        // nalgebra's QR needs a typenum dimension, so it runs on the dynamic copy.
        let a = random_matrix::<N>(seed);
        let qd = nalgebra::DMatrix::from_fn(N, N, |i, j| a[(i, j)]).qr().q();
        let q = SMatrix::<f64, N, N>::from_fn(|i, j| qd[(i, j)]);
        let lambda = SVector::<f64, N>::from_fn(|i, _| {
            kappa.powf(if N > 1 {
                i as f64 / (N - 1) as f64
            } else {
                0.0
            })
        });
        let p = q * SMatrix::from_diagonal(&lambda) * q.transpose();
        (p + p.transpose()) * 0.5
    }

    fn mahalanobis_matches_cholesky_solve<const N: usize>() {
        for seed in 0..50u64 {
            for kappa in [1.0, 1e3, 1e6] {
                let p = spd_with_condition::<N>(seed, kappa);
                let e = random_matrix::<N>(seed + 1000).column(0).into_owned();
                let ch = nalgebra::Cholesky::new(p).expect("SPD by construction");
                let want = e.dot(&ch.solve(&e));
                let got = mahalanobis_sq(&e, &p).expect("SPD by construction");
                // Each method is Cholesky-backward-stable: it computes e^T (P + ΔP)^{-1} e with
                // ||ΔP||_2 <= N γ_{3N+1} ||P||_2 (Higham Thm 10.4 and ||L|| ||L^T|| <= N ||P||),
                // so its relative error is at most ||ΔP|| ||P^{-1}|| <= N (3N+1) κ ε to first
                // order; the dot products add γ_N. Two methods: twice that, with κ measured
                // from the constructed spectrum (rounding of Q moves it by O(ε)).
                let n = N as f64;
                let tol = 2.0 * n * (3.0 * n + 2.0) * kappa * f64::EPSILON;
                assert!(
                    (got - want).abs() <= tol * want,
                    "N = {N}, seed {seed}, κ = {kappa}: {got} against {want}"
                );
            }
        }
    }

    #[test]
    fn mahalanobis_agrees_with_cholesky_solve() {
        mahalanobis_matches_cholesky_solve::<1>();
        mahalanobis_matches_cholesky_solve::<2>();
        mahalanobis_matches_cholesky_solve::<4>();
        mahalanobis_matches_cholesky_solve::<5>();
        mahalanobis_matches_cholesky_solve::<9>();
    }

    #[test]
    fn mahalanobis_of_known_cases() {
        // Diagonal P: Σ e_i² / p_i, each term rounded twice and the sum three times.
        let p = SMatrix::<f64, 3, 3>::from_diagonal(&Vector3::new(4.0, 0.25, 9.0));
        let e = Vector3::new(2.0, 0.5, -3.0);
        let got = mahalanobis_sq(&e, &p).unwrap();
        assert!((got - 3.0).abs() <= 8.0 * f64::EPSILON * 3.0, "{got}");
        // [[2,1],[1,2]]^{-1} = [[2,-1],[-1,2]]/3: e = (1, 1) gives 2/3, e = (1, -1) gives 2.
        // A dozen roundings of at most ε/2 each (6 ε to first order); the two subtractions,
        // 2 - 1/2 and 1 ∓ 1/2, amplify their inputs' errors at most twofold: under 16 ε
        // (measured: 0.25 ε and 0).
        let p2 = nalgebra::Matrix2::new(2.0, 1.0, 1.0, 2.0);
        for (e, want) in [
            (nalgebra::Vector2::new(1.0, 1.0), 2.0 / 3.0),
            (nalgebra::Vector2::new(1.0, -1.0), 2.0),
        ] {
            let got = mahalanobis_sq(&e, &p2).unwrap();
            assert!(
                (got - want).abs() <= 16.0 * f64::EPSILON * want,
                "{got} against {want}"
            );
        }
        // Only the lower triangle is read: garbage above it changes no bit.
        let mut q = spd_with_condition::<5>(7, 1e2);
        let e5 = random_matrix::<5>(8).column(0).into_owned();
        let before = mahalanobis_sq(&e5, &q).unwrap();
        for i in 0..5 {
            for j in i + 1..5 {
                q[(i, j)] = f64::NAN;
            }
        }
        assert_eq!(mahalanobis_sq(&e5, &q).unwrap().to_bits(), before.to_bits());
    }

    #[test]
    fn mahalanobis_refuses_what_is_not_positive_definite() {
        let e = Vector3::new(1.0, 2.0, 3.0);
        let indefinite = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert_eq!(mahalanobis_sq(&e, &indefinite), None);
        // Singular: the second pivot is exactly 0.
        let singular = Matrix3::new(1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert_eq!(mahalanobis_sq(&e, &singular), None);
        let mut nan = Matrix3::identity();
        nan[(2, 1)] = f64::NAN;
        assert_eq!(mahalanobis_sq(&e, &nan), None);
        // A NaN error vector is not hidden.
        let got = mahalanobis_sq(&Vector3::new(1.0, f64::NAN, 0.0), &Matrix3::identity());
        assert!(got.is_some_and(f64::is_nan));
    }
}
