//! A-priori overflow bounds for the covariance form: a proof, in a few flops per step, that a
//! predict or an update cannot have produced a non-finite value, so that the `O(N²)` check of
//! the result runs only when the proof fails.
//!
//! The filter keeps bounds `b_x >= max_i |x_i|` and `b_P >= max_ij |P_ij|` on its stored `x`
//! and `P`. Each step computes the new bounds from the old ones and a few magnitudes of its
//! inputs; if both are finite, the step's results are finite, and the filter commits them
//! without looking at them. Otherwise it measures the results (which is the check: it fails
//! for a non-finite entry) and restarts from the measured bounds.
//!
//! # Why a finite bound proves a finite result
//!
//! A computed inner product of `n` terms satisfies, in any summation order and with or without
//! fused multiply-adds, `|fl(Σ_k a_k b_k)| <= (1 + γ_n) Σ_k |a_k| |b_k|` with
//! `γ_n = n u / (1 - n u)`, `u` the unit roundoff, and each of its partial sums is bounded the
//! same way (Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., §3.1, §3.5).
//! So if that bound is below the largest finite number, no intermediate result overflows, and
//! with finite inputs every result is finite: a NaN needs `∞ - ∞`, `0 · ∞` or `0 / 0`, that
//! is, an overflow or a non-finite input first. Underflow adds at most a subnormal absolute
//! error per operation; each bound adds the smallest normal number to cover it.
//!
//! The inputs are finite: the stored `x`, `P` (kept so by these checks), `Φ` and `Q_d`
//! (checked by `DiscreteStep::new` and `DiscreteStep::with_phi`, which record a finite
//! `||Φ||_∞`), and the update's `K`, `P H^T`, `H`, `R` and residual `ν`,
//! whose magnitude sums `σ(·)` ([`abs_sum`], NaN-propagating) enter the bounds, so that a
//! non-finite one makes the bound non-finite.
//!
//! With `c = ||Φ||_∞` and `q = σ(Q_d) >= max |Q_d|`:
//!
//! - predict, `x⁻ = Φ x`, `P⁻ = Φ P Φ^T + Q_d` ([`congruence`]):
//!   `|x⁻_i| <= (1 + γ_N) c b_x`, `|P⁻_ij| <= (1 + u) ((1 + γ_N)² c² b_P + q)`;
//! - conventional update, `x⁺ = x + K ν`, `P⁺ = P - K (P H^T)^T`:
//!   `|x⁺_i| <= (1 + u) (b_x + (1 + γ_M) σ(K) σ(ν))`,
//!   `|P⁺_ij| <= (1 + u) (b_P + (1 + γ_M) σ(K) σ(P H^T))`;
//! - Joseph update, `B = P - K (H P)`, `P⁺ = B - (B H^T) K^T + (K R) K^T`, with
//!   `a = σ(K) σ(H)`: `|B_ij| <= (1 + u) (1 + γ_N) (1 + γ_M) b_P (1 + a) =: b_B` and
//!   `|P⁺_ij| <= (1 + u)² (1 + γ_N) (1 + γ_M)² (b_B (1 + a) + σ(K)² σ(R))`; `x⁺` as above.
//!
//! Each bound is evaluated in floating point, without its `(1 + u)`, `(1 + γ)` factors, and
//! doubled. The doubling covers those factors, the rounding of the bound's own few
//! operations, and the computed `c` and `σ(·)`, which can fall short of the exact ones by a
//! factor `1 - γ_n` (`n` their number of terms), as long as every `γ` involved is at most
//! 1/63: then all the factors together come to at most `(64/62)³ < 1.1` (the Joseph bound's,
//! the largest), against a computed bound of at least `2 (1 - u)⁶ > 1.99` times the
//! expression. Every inner product and sum here has at most `L = max(N, N M, M²)` terms, so
//! that holds when `L ε <= 1/64` with `ε = 2u` ([`rounding_covered`]): at every size in `f64`,
//! and in `f32` for `N M` up to about 130 000. Beyond, the bounds are `+∞` and every result is
//! checked. A measured bound needs no allowance: a computed sum of non-negative terms is at
//! least its largest term (rounding is monotone).
//!
//! The bounds grow by about `2 c²` per predict, so after enough steps without a measurement
//! they overflow and one full check measures them again: once every 136 steps on the 5-state
//! bench in `f64`, with `c ≈ 7` (callgrind: 735 in 100 000 steps), and by the same growth about
//! eight times as often in `f32`, whose exponent range is an eighth of `f64`'s. A measured
//! bound is the sum of the magnitudes, at most `N²` times the largest one.
//!
//! [`abs_sum`]: kestrel_core::linalg::abs_sum
//! [`congruence`]: kestrel_core::linalg::congruence

use kestrel_core::linalg::{abs_sum, all_finite};
use kestrel_core::scalar::{eps, to_f64};
use kestrel_core::{DiscreteStep, Scalar};
use nalgebra::{SMatrix, SVector};
use num_traits::Float;

/// Upper bounds on the magnitudes of the stored state and covariance entries (`+∞`: unknown).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bounds<T> {
    x: T,
    p: T,
}

/// Whether the doubling in the bounds covers their rounding factors (module documentation).
#[inline(always)]
fn rounding_covered<T: Scalar, const N: usize, const M: usize>() -> bool {
    let terms = N.max(N * M).max(M * M);
    (terms as f64) * to_f64(eps::<T>()) <= 1.0 / 64.0
}

/// `2 v + λ`, `λ` the smallest normal number: a computed bound's doubling and its allowance
/// for underflow.
#[inline(always)]
fn doubled<T: Scalar>(v: T) -> T {
    (v + v) + <T as Float>::min_positive_value()
}

impl<T: Scalar> Bounds<T> {
    /// No bound known: the next step checks its result.
    #[inline(always)]
    pub(crate) fn unknown() -> Self {
        Self {
            x: <T as Float>::infinity(),
            p: <T as Float>::infinity(),
        }
    }

    /// The bounds of `x` and `P` as measured (their magnitude sums, each at least the largest
    /// magnitude), or `None` if an entry is not finite. If a sum overflows although every entry
    /// is finite, the bounds are unknown.
    #[inline(always)]
    pub(crate) fn measure<const N: usize>(x: &SVector<T, N>, p: &SMatrix<T, N, N>) -> Option<Self> {
        let (bx, bp) = (abs_sum(x), abs_sum(p));
        if bx.is_finite() && bp.is_finite() {
            Some(Self { x: bx, p: bp })
        } else if all_finite(x) && all_finite(p) {
            Some(Self::unknown())
        } else {
            None
        }
    }

    /// Whether both bounds are finite, which proves the values they bound finite.
    #[inline(always)]
    pub(crate) fn proven(&self) -> bool {
        self.x <= <T as Float>::max_value() && self.p <= <T as Float>::max_value()
    }

    /// These bounds if they prove the values finite, else the measured bounds of `x` and `P`
    /// (`None`: an entry is not finite).
    #[inline(always)]
    pub(crate) fn or_measure<const N: usize>(
        self,
        x: &SVector<T, N>,
        p: &SMatrix<T, N, N>,
    ) -> Option<Self> {
        if self.proven() {
            Some(self)
        } else {
            Self::measure(x, p)
        }
    }

    /// The bounds after `x⁻ = Φ x`, `P⁻ = Φ P Φ^T + Q_d`.
    #[inline(always)]
    pub(crate) fn predict<const N: usize>(self, step: &DiscreteStep<T, N>) -> Self {
        if !rounding_covered::<T, N, 0>() {
            return Self::unknown();
        }
        let c = step.phi_norm();
        Self {
            x: doubled(c * self.x),
            p: doubled(c * c * self.p + step.qd_abs_sum()),
        }
    }

    /// The bounds after the conventional update `x⁺ = x + K ν`, `P⁺ = P - K (P H^T)^T`.
    #[inline(always)]
    pub(crate) fn conventional<const N: usize, const M: usize>(
        self,
        gain: &SMatrix<T, N, M>,
        pht: &SMatrix<T, N, M>,
        residual: &SVector<T, M>,
    ) -> Self {
        if !rounding_covered::<T, N, M>() {
            return Self::unknown();
        }
        let sk = abs_sum(gain);
        self.updated(sk, residual, doubled(self.p + sk * abs_sum(pht)))
    }

    /// The bounds after the Joseph update `x⁺ = x + K ν`,
    /// `P⁺ = B - (B H^T) K^T + (K R) K^T`, `B = P - K (H P)`.
    #[inline(always)]
    pub(crate) fn joseph<const N: usize, const M: usize>(
        self,
        gain: &SMatrix<T, N, M>,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
        residual: &SVector<T, M>,
    ) -> Self {
        if !rounding_covered::<T, N, M>() {
            return Self::unknown();
        }
        let sk = abs_sum(gain);
        let grow = T::one() + sk * abs_sum(h);
        let b = doubled(self.p * grow);
        self.updated(sk, residual, doubled(b * grow + sk * sk * abs_sum(r)))
    }

    /// The bounds after an update `x⁺ = x + K ν` (`sk = σ(K)`) whose `P⁺` is bounded by `p`.
    #[inline(always)]
    fn updated<const M: usize>(self, sk: T, residual: &SVector<T, M>, p: T) -> Self {
        Self {
            x: doubled(self.x + sk * abs_sum(residual)),
            p,
        }
    }

    /// Whether `x` and `P` are finite and within these bounds. Debug builds assert it after
    /// every step the filter commits, so every test that runs a covariance filter also tests
    /// the bounds' derivation.
    pub(crate) fn hold<const N: usize>(&self, x: &SVector<T, N>, p: &SMatrix<T, N, N>) -> bool {
        let within = |v: &T, b: T| v.is_finite() && Float::abs(*v) <= b;
        x.iter().all(|v| within(v, self.x)) && p.iter().all(|v| within(v, self.p))
    }
}

#[cfg(test)]
mod tests {
    //! Each bound holds on random inputs across the exponent range, and is attained within its
    //! doubling on inputs built to attain it, so that a bound missing one of its terms fails.
    use super::*;
    use crate::covariance::joseph;
    use kestrel_core::linalg::congruence;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const N: usize = 4;
    const M: usize = 2;

    /// Entries `± 10^e` for `e` uniform in `[-scale, scale]`, some exactly zero.
    fn wild<const R: usize, const C: usize>(
        rng: &mut ChaCha8Rng,
        scale: f64,
    ) -> SMatrix<f64, R, C> {
        SMatrix::from_fn(|_, _| {
            if rng.random_bool(0.1) {
                0.0
            } else {
                let sign = if rng.random_bool(0.5) { -1.0 } else { 1.0 };
                sign * 10f64.powf(rng.random_range(-scale..scale))
            }
        })
    }

    fn max_abs<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> f64 {
        m.iter().fold(0.0, |a, v| a.max(v.abs()))
    }

    /// The exact bounds of `x`, `P` (their largest magnitudes), not the measured sums.
    fn tight(x: &SVector<f64, N>, p: &SMatrix<f64, N, N>) -> Bounds<f64> {
        Bounds {
            x: max_abs(x),
            p: max_abs(p),
        }
    }

    /// Asserts `|result| <= bound` and, when `attained`, `bound <= 2.01 |result|` (the
    /// doubling, plus the rounding of the bound's few operations).
    fn check(what: &str, bound: f64, result: f64, attained: bool) {
        assert!(
            result <= bound,
            "{what}: {result:e} above its bound {bound:e}"
        );
        if attained {
            assert!(
                bound <= 2.01 * result,
                "{what}: bound {bound:e} loose for {result:e}"
            );
        }
    }

    #[test]
    fn bounds_hold_on_random_inputs() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let mut proven = 0;
        for case in 0..4000 {
            // Up to 1e75 per entry: products of four such entries stay finite, so the bounds
            // are usually finite and must hold; beyond, they overflow and prove nothing.
            let scale = [2.0, 20.0, 75.0][case % 3];
            let (x, p) = (wild::<N, 1>(&mut rng, scale), wild::<N, N>(&mut rng, scale));
            let phi = wild::<N, N>(&mut rng, scale);
            // A step's Q_d is validated PSD; a diagonal one of any magnitude is.
            let qd = SMatrix::from_diagonal(&wild::<N, 1>(&mut rng, scale).abs());
            let step = DiscreteStep::new(phi, qd).unwrap();
            let b = tight(&x, &p).predict(&step);
            if b.proven() {
                proven += 1;
                check("predict x", b.x, max_abs(&(phi * x)), false);
                check("predict P", b.p, max_abs(&congruence(&phi, &p, &qd)), false);
            }
            let (k, pht) = (wild::<N, M>(&mut rng, scale), wild::<N, M>(&mut rng, scale));
            let (h, r) = (wild::<M, N>(&mut rng, scale), wild::<M, M>(&mut rng, scale));
            let nu = wild::<M, 1>(&mut rng, scale);
            let x_new = max_abs(&(x + k * nu));
            let b = tight(&x, &p).conventional(&k, &pht, &nu);
            if b.proven() {
                proven += 1;
                check("conventional x", b.x, x_new, false);
                check(
                    "conventional P",
                    b.p,
                    max_abs(&(p - k * pht.transpose())),
                    false,
                );
            }
            let b = tight(&x, &p).joseph(&k, &h, &r, &nu);
            if b.proven() {
                proven += 1;
                check("Joseph x", b.x, x_new, false);
                check("Joseph P", b.p, max_abs(&joseph(&p, &h, &k, &r)), false);
            }
        }
        // The test must exercise the bounds, not only their overflow.
        assert!(proven > 4000, "only {proven} of 12000 bounds were finite");
    }

    #[test]
    fn each_bound_is_attained_within_its_doubling() {
        let ones = SMatrix::<f64, N, N>::repeat(1.0);
        let e0 = SVector::<f64, N>::from_fn(|i, _| if i == 0 { 1.0 } else { 0.0 });
        // Predict: Φ = ones (c = N), P = b ones, x = b ones: Φ P Φ^T = N² b ones, Φ x = N b.
        let b = 3.0;
        let step = DiscreteStep::new(ones, SMatrix::zeros()).unwrap();
        let x = SVector::<f64, N>::repeat(b);
        let got = tight(&x, &(ones * b)).predict(&step);
        check("predict x", got.x, max_abs(&(ones * x)), true);
        check(
            "predict P",
            got.p,
            max_abs(&congruence(&ones, &(ones * b), &SMatrix::zeros())),
            true,
        );
        // ... and Q_d alone (P = 0; one entry, so that σ(Q_d) is its largest).
        let q = SMatrix::<f64, N, N>::from_fn(|i, j| if i + j == 0 { 5.0 } else { 0.0 });
        let step = DiscreteStep::new(ones, q).unwrap();
        let z = SMatrix::<f64, N, N>::zeros();
        let got = tight(&SVector::zeros(), &z).predict(&step);
        check("predict Q_d", got.p, 5.0, true);

        // Conventional: P_00 = -b, x_0 = b, K = k e0, P H^T = q e0, ν = n: the update adds
        // -k q to P_00 and k n to x_0, both in the direction of the stored value.
        let (k, q, n) = (2.0, 7.0, 0.5);
        let kk = e0 * k;
        let pht = e0 * q;
        let nu = SVector::<f64, 1>::new(n);
        let p = SMatrix::<f64, N, N>::from_fn(|i, j| if i + j == 0 { -b } else { 0.0 });
        let x = e0 * b;
        let got = tight(&x, &p).conventional(&kk, &pht, &nu);
        check("conventional x", got.x, max_abs(&(x + kk * nu)), true);
        check(
            "conventional P",
            got.p,
            max_abs(&(p - kk * pht.transpose())),
            true,
        );

        // Joseph with P = 0: P⁺ = K R K^T, attained by K = k e0, R = r.
        let h = SMatrix::<f64, 1, N>::from_fn(|_, j| if j == 0 { 1.0 } else { 0.0 });
        let r = SMatrix::<f64, 1, 1>::new(11.0);
        let got = tight(&x, &z).joseph(&kk, &h, &r, &nu);
        check(
            "Joseph K R K^T",
            got.p,
            max_abs(&joseph(&z, &h, &kk, &r)),
            true,
        );
        check("Joseph x", got.x, max_abs(&(x + kk * nu)), true);
    }
}
