//! The covariance form: `P` stored as a full matrix, with the conventional or Joseph update.
//!
//! Time update: `x⁻ = Φ x`, `P⁻ = Φ P Φ^T + Q_d`.
//!
//! Measurement update with `K = P⁻ H^T S^{-1}`, `S = H P⁻ H^T + R`:
//!
//! - conventional: `P⁺ = P⁻ - K (H P⁻)` — `O(N² M)`, but loses symmetry and definiteness under
//!   rounding when `K H P` nearly cancels `P` (Grewal & Andrews, §6.2);
//! - Joseph: `P⁺ = (I - K H) P⁻ (I - K H)^T + K R K^T` — a sum of PSD terms, so it stays
//!   symmetric PSD for *any* gain and is first-order insensitive to gain errors (Bucy & Joseph
//!   1968). `I - K H` is never formed: `B = (I - K H) P⁻ = P⁻ - K (H P⁻)`, then
//!   `B (I - K H)^T = B - (B H^T) K^T`, the rank-`M` mechanisation of Bierman (1977) — `O(N² M)`
//!   like the conventional update (about three times its work) instead of the `O(N³)` of two
//!   full products.
//!
//! Both support the batch update and the sequential (scalar-by-scalar) update.
//! At the optimal gain the two are algebraically equal.
//!
//! The time update mirrors the upper triangle of `Φ P Φ^T`
//! ([`congruence`]), so `P⁻` is exactly symmetric; only the
//! measurement update can leave rounding-level asymmetry in the stored `P`.

use kestrel_core::linalg::{all_finite, asymmetry, congruence, mahalanobis_sq, min_eigenvalue};
use kestrel_core::scalar::{c, eps, to_f64};
use kestrel_core::{DiscreteStep, Scalar};
use nalgebra::{SMatrix, SVector};
use num_traits::Float;

use crate::error::FilterError;
use crate::form::{FactorHealth, Form, Prior, ScalarUpdate};
use crate::pipeline::Filter;
use crate::traits::{FormKind, UpdateMode};

/// Which covariance update formula to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CovarianceUpdate {
    /// `P⁺ = P⁻ - K H P⁻`.
    Conventional,
    /// `P⁺ = (I - K H) P⁻ (I - K H)^T + K R K^T`.
    Joseph,
}

/// The covariance form's factor: `P` itself, and the update formula.
#[derive(Debug, Clone, PartialEq)]
pub struct CovarianceForm<T: Scalar, const N: usize> {
    p: SMatrix<T, N, N>,
    update: CovarianceUpdate,
    /// Joseph's last update: `(P⁻_ii, P⁺_ii)` of its largest unmeasured reduction
    /// ([`unmeasured_reduction`]); `(0, 1)` otherwise.
    unmeasured: (T, T),
}

impl<T: Scalar, const N: usize> CovarianceForm<T, N> {
    /// The stored covariance.
    pub fn p(&self) -> &SMatrix<T, N, N> {
        &self.p
    }

    /// The update formula.
    pub fn update(&self) -> CovarianceUpdate {
        self.update
    }
}

/// A Kalman filter storing the full covariance matrix.
pub type CovarianceFilter<T, const N: usize> = Filter<T, N, CovarianceForm<T, N>>;

impl<T: Scalar, const N: usize> Filter<T, N, CovarianceForm<T, N>> {
    /// A filter with the given prior, update formula and vector-update mode.
    ///
    /// # Errors
    ///
    /// [`FilterError::NonFinite`] for a non-finite state; [`FilterError::Core`] for a `P` that
    /// is not finite, symmetric to rounding and positive semi-definite
    /// ([`kestrel_core::linalg::factor_psd`]: the same verdict for every form).
    pub fn new(
        x: SVector<T, N>,
        p: SMatrix<T, N, N>,
        update: CovarianceUpdate,
        mode: UpdateMode,
    ) -> Result<Self, FilterError> {
        Self::with_form(x, p, update, mode)
    }

    /// Conventional update, batch mode.
    ///
    /// # Errors
    ///
    /// As [`CovarianceFilter::new`].
    pub fn conventional(x: SVector<T, N>, p: SMatrix<T, N, N>) -> Result<Self, FilterError> {
        Self::new(x, p, CovarianceUpdate::Conventional, UpdateMode::Batch)
    }

    /// Joseph update, batch mode.
    ///
    /// # Errors
    ///
    /// As [`CovarianceFilter::new`].
    pub fn joseph(x: SVector<T, N>, p: SMatrix<T, N, N>) -> Result<Self, FilterError> {
        Self::new(x, p, CovarianceUpdate::Joseph, UpdateMode::Batch)
    }

    /// The stored covariance, by reference.
    pub fn p(&self) -> &SMatrix<T, N, N> {
        &self.factors().p
    }
}

/// Joseph's update `(I - K H) P (I - K H)^T + K R K^T` without forming `I - K H`:
/// `B = P - K (H P)`, `P⁺ = B - (B H^T) K^T + (K R) K^T`.
///
/// `H P` is computed from `P` itself (not as `(P H^T)^T`), so a stored `P` that rounding has made
/// slightly asymmetric is treated exactly as the full product would treat it.
// `inline(always)`: docs/architecture.md, decision 24.
#[inline(always)]
fn joseph<T: Scalar, const N: usize, const M: usize>(
    p: &SMatrix<T, N, N>,
    h: &SMatrix<T, M, N>,
    k: &SMatrix<T, N, M>,
    r: &SMatrix<T, M, M>,
) -> SMatrix<T, N, N> {
    let b = p - k * (h * p);
    b - (b * h.transpose()) * k.transpose() + (k * r) * k.transpose()
}

/// Joseph's update `P⁺ = B (I - H^T K^T) + K R K^T` with `B = P - K (H P)`: the rounding of `B`
/// (`ε (|P| + |K| |H P|)`, terms of the prior's size) reaches `P⁺_ii` multiplied by column `i`
/// of `I - H^T K^T`, `e_i - H^T K_i`. For a state `i` that `H` measures that factor damps it
/// (`1 - K_i H_i`, the posterior's own share); for a state no row of `H` touches it passes
/// whole: the relative error of `P⁺_ii` is then `ε P⁻_ii / P⁺_ii`, the digits the update's
/// reduction of that state cancels. Returns `(P⁻_ii, P⁺_ii)` of the largest ratio (compared
/// without dividing), `(0, 1)` if every state is measured.
// `inline(always)`: docs/architecture.md, decision 24.
#[inline(always)]
fn unmeasured_reduction<T: Scalar, const N: usize, const M: usize>(
    prior: &SMatrix<T, N, N>,
    posterior: &SMatrix<T, N, N>,
    h: &SMatrix<T, M, N>,
) -> (T, T) {
    let mut worst = (T::zero(), T::one());
    for i in 0..N {
        let (a, b) = (prior[(i, i)], posterior[(i, i)]);
        if a * worst.1 > worst.0 * b && h.column(i).iter().all(|v| *v == T::zero()) {
            worst = (a, b);
        }
    }
    worst
}

/// The rounding error bound of `s = h^T (P h) + r` as the covariance form computes it:
/// `|fl(s) - s| <= 2 γ_N |h|^T |P| |h| + u s`, within `(2N + 2) ε |h|^T |P| |h|` (Higham,
/// *Accuracy and Stability of Numerical Algorithms*, §3.1, for the two inner products; the
/// `u s` of the last addition cannot make `s` reach the bound alone). `|h|^T |P| |h|` is bounded
/// in turn by `(Σ_i |h_i| sqrt(P_ii))²` (Cauchy-Schwarz, `|P_ij| <= sqrt(P_ii P_jj)` for a
/// positive semi-definite `P`), which needs `N` square roots instead of the product `|P| |h|`:
/// equal for a measurement of one state, at most `N` times larger otherwise. The sum is formed
/// in `f64` whatever `T` (a bound needs no more digits than that: its relative error, below
/// `2^-50` after the conversions, is covered many times by the slack of `2N + 2` over the
/// `2N + 1` of the derivation), so that it costs the reference precision no square roots.
// `inline(always)`: docs/architecture.md, decision 24.
#[inline(always)]
fn s_rounding_bound<T: Scalar, const N: usize>(p: &SMatrix<T, N, N>, h: &SVector<T, N>) -> T {
    // |h|^T |P| |h| <= (Σ_i |h_i| sqrt(P_ii))² for a PSD P (|P_ij| <= sqrt(P_ii P_jj)).
    let mut w = 0.0f64;
    for i in 0..N {
        w += to_f64(h[i]).abs() * to_f64(p[(i, i)]).abs().sqrt();
    }
    // `ε` first, so that no intermediate overflows where the bound itself does not.
    c::<T>((2 * N + 2) as f64 * to_f64(eps::<T>()) * w * w)
}

impl<T: Scalar, const N: usize> Form<T, N> for CovarianceForm<T, N> {
    type Options = CovarianceUpdate;
    const BATCH: bool = true;

    fn from_prior(prior: &Prior<T, N>, update: CovarianceUpdate) -> Result<Self, FilterError> {
        Ok(Self {
            p: *prior.p(),
            update,
            unmeasured: (T::zero(), T::one()),
        })
    }

    fn kind(&self) -> FormKind {
        match self.update {
            CovarianceUpdate::Conventional => FormKind::Conventional,
            CovarianceUpdate::Joseph => FormKind::Joseph,
        }
    }

    // `inline(always)`: docs/architecture.md, decision 24.
    #[inline(always)]
    fn predict(&self, step: &DiscreteStep<T, N>) -> Result<Self, FilterError> {
        Ok(Self {
            p: congruence(step.phi(), &self.p, step.qd()),
            update: self.update,
            unmeasured: self.unmeasured,
        })
    }

    // `inline(always)`: docs/architecture.md, decision 24.
    #[inline(always)]
    fn cross_covariance<const M: usize>(&self, h: &SMatrix<T, M, N>) -> SMatrix<T, N, M> {
        self.p * h.transpose()
    }

    // `inline(always)`: docs/architecture.md, decision 24.
    #[inline(always)]
    fn scalar_update(
        &mut self,
        h: &SVector<T, N>,
        r: T,
    ) -> Result<ScalarUpdate<T, N>, FilterError> {
        let ph = self.p * h;
        let s = h.dot(&ph) + r;
        let bound = s_rounding_bound(&self.p, h);
        let k = ph / s;
        match self.update {
            CovarianceUpdate::Conventional => self.p -= k * ph.transpose(),
            CovarianceUpdate::Joseph => {
                let p = joseph(&self.p, &h.transpose(), &k, &SMatrix::<T, 1, 1>::new(r));
                self.unmeasured = unmeasured_reduction(&self.p, &p, &h.transpose());
                self.p = p;
            }
        }
        Ok(ScalarUpdate {
            gain: k,
            variance: s,
            variance_bound: bound,
        })
    }

    // `inline(always)`: docs/architecture.md, decision 24.
    #[inline(always)]
    fn batch_update<const M: usize>(
        &self,
        h: &SMatrix<T, M, N>,
        r: &SMatrix<T, M, M>,
        pht: &SMatrix<T, N, M>,
        gain: &SMatrix<T, N, M>,
    ) -> Option<Self> {
        let (p, unmeasured) = match self.update {
            CovarianceUpdate::Conventional => (self.p - gain * pht.transpose(), self.unmeasured),
            CovarianceUpdate::Joseph => {
                let p = joseph(&self.p, h, gain, r);
                (p, unmeasured_reduction(&self.p, &p, h))
            }
        };
        Some(Self {
            p,
            update: self.update,
            unmeasured,
        })
    }

    // `inline(always)`: docs/architecture.md, decision 24.
    #[inline(always)]
    fn check(&self) -> Result<(), FilterError> {
        if all_finite(&self.p) {
            Ok(())
        } else {
            Err(FilterError::NonFinite { what: "covariance" })
        }
    }

    fn covariance(&self) -> SMatrix<T, N, N> {
        self.p
    }

    fn nees(&self, e: &SVector<T, N>) -> Option<T> {
        mahalanobis_sq(e, &self.p)
    }

    /// The conventional `P - k k^T s` forms a posterior variance `r/s` of the prior one along
    /// `h` by subtraction: `ε ρ` relative. Joseph's `B (I - h k^T) + k r k^T` damps the
    /// rounding of `B = P - k (h P)` by `1 - k^T h` along `h` and cancels nothing there; in the
    /// states `h` does not measure it does not (`unmeasured_reduction` in this file, reported as the
    /// factor health's `cancellation`).
    fn update_cancellation(&self, reduction: T) -> T {
        match self.update {
            CovarianceUpdate::Conventional => eps::<T>() * reduction,
            CovarianceUpdate::Joseph => T::zero(),
        }
    }

    fn health(&self) -> FactorHealth<T> {
        FactorHealth {
            min_eigenvalue: min_eigenvalue(&self.p),
            min_ud_diagonal: None,
            asymmetry: asymmetry(&self.p),
            condition: None,
            cancellation: {
                let (a, b) = self.unmeasured;
                if a == T::zero() {
                    T::zero()
                } else if b > T::zero() {
                    eps::<T>() * (a / b)
                } else {
                    <T as Float>::infinity()
                }
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::joseph;
    use nalgebra::SMatrix;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A pseudo-random matrix with entries uniform in [-1, 1).
    fn matrix<const R: usize, const C: usize>(rng: &mut ChaCha8Rng) -> SMatrix<f64, R, C> {
        SMatrix::from_fn(|_, _| rng.random_range(-1.0..1.0))
    }

    /// The rank-`M` mechanisation equals the full-matrix Joseph formula for *any* gain (not
    /// only the optimal one), to rounding.
    ///
    /// Tolerance: each side is a chain of at most `n = 3N + 2M` multiply-adds per entry, so
    /// each differs from the exact value by at most `γ_n (|A| |P| |A|^T + |K| |R| |K|^T)`
    /// entrywise, with `|A| = I + |K| |H|` (Higham, *Accuracy and Stability of Numerical
    /// Algorithms*, §3.5, `γ_n = n ε / (1 - n ε)`); their difference is at most twice that.
    #[test]
    fn rank_m_joseph_matches_the_full_product_for_any_gain() {
        const N: usize = 5;
        const M: usize = 2;
        let n = (3 * N + 2 * M) as f64;
        let gamma = n * f64::EPSILON / (1.0 - n * f64::EPSILON);
        let mut rng = ChaCha8Rng::seed_from_u64(2004);
        for case in 0..200 {
            let a = matrix::<N, N>(&mut rng);
            let p = a * a.transpose() + SMatrix::<f64, N, N>::identity() * 1e-3;
            let h = matrix::<M, N>(&mut rng);
            let k = matrix::<N, M>(&mut rng) * 3.0;
            let b = matrix::<M, M>(&mut rng);
            let r = b * b.transpose() + SMatrix::<f64, M, M>::identity();

            let got = joseph(&p, &h, &k, &r);
            let i_kh = SMatrix::<f64, N, N>::identity() - k * h;
            let full = i_kh * p * i_kh.transpose() + k * r * k.transpose();

            let abs_a = SMatrix::<f64, N, N>::identity() + k.abs() * h.abs();
            let bound =
                abs_a * p.abs() * abs_a.transpose() + k.abs() * r.abs() * k.abs().transpose();
            let diff = (got - full).abs();
            let worst = diff.zip_map(&bound, |d, b| d / (2.0 * gamma * b)).max();
            assert!(
                worst <= 1.0,
                "case {case}: difference {worst} x the rounding bound"
            );
            // And it is not the conventional update: the gain here is not optimal.
            let conventional = p - k * (h * p);
            assert!((got - conventional).norm() > 1e-3 * p.norm(), "case {case}");
        }
    }
}
