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
//! The time update computes the upper triangle of `Φ P Φ^T` and mirrors it
//! ([`congruence`](kestrel_core::linalg::congruence)), so `P⁻` is exactly symmetric; only the
//! measurement update can leave rounding-level asymmetry in the stored `P`.
//!
//! Every result is proved or checked finite before it is stored, and a step that fails leaves
//! the filter unchanged. The proof is an a-priori bound on the entries' magnitudes, carried
//! from step to step in a few flops (the `bound` module); the `O(N²)` check of the result runs
//! only when the bound does not prove it finite.

use kestrel_core::linalg::congruence;
use kestrel_core::{DiscreteStep, MeasurementModel, Scalar};
use nalgebra::{SMatrix, SVector};

use crate::bound::Bounds;
use crate::error::FilterError;
use crate::innovation::{Gate, UpdateOutcome};
use crate::traits::{
    FormKind, Health, KalmanFilter, Prior, UpdateMode, batch_analysis, check_variance,
    covariance_health, measurement, passes, reset_states, sequential, sequential_innovation,
    validate_prior,
};

/// Which covariance update formula to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CovarianceUpdate {
    /// `P⁺ = P⁻ - K H P⁻`.
    Conventional,
    /// `P⁺ = (I - K H) P⁻ (I - K H)^T + K R K^T`.
    Joseph,
}

/// A Kalman filter storing the full covariance matrix.
///
/// Two filters compare equal when their state, covariance, update formula, mode and last
/// `rcond(S)` are equal (the internal magnitude bounds are not compared).
#[derive(Debug, Clone)]
pub struct CovarianceFilter<T: Scalar, const N: usize> {
    x: SVector<T, N>,
    p: SMatrix<T, N, N>,
    update: CovarianceUpdate,
    mode: UpdateMode,
    /// `(rcond, variance margin)` of the last accepted update.
    last: Option<(T, Option<T>)>,
    bounds: Bounds<T>,
}

impl<T: Scalar, const N: usize> PartialEq for CovarianceFilter<T, N> {
    fn eq(&self, other: &Self) -> bool {
        self.x == other.x
            && self.p == other.p
            && self.update == other.update
            && self.mode == other.mode
            && self.last == other.last
    }
}

impl<T: Scalar, const N: usize> CovarianceFilter<T, N> {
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
        let Prior { x, p, .. } = validate_prior(&x, &p)?;
        Ok(Self {
            x,
            p,
            update,
            mode,
            last: None,
            bounds: Bounds::measure(&x, &p).unwrap_or_else(Bounds::unknown),
        })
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

    /// The predict when the bounds do not prove its result finite: on copies, checked.
    #[cold]
    #[inline(never)]
    fn predict_checked(&mut self, step: &DiscreteStep<T, N>) -> Result<(), FilterError> {
        let x = *step.phi() * self.x;
        let p = congruence(step.phi(), &self.p, step.qd());
        let bounds = Bounds::measure(&x, &p).ok_or(FilterError::NonFinite {
            what: "predicted state or covariance",
        })?;
        self.x = x;
        self.p = p;
        self.bounds = bounds;
        Ok(())
    }

    /// The stored covariance, by reference.
    pub fn p(&self) -> &SMatrix<T, N, N> {
        &self.p
    }
}

/// Joseph's update `(I - K H) P (I - K H)^T + K R K^T` without forming `I - K H`:
/// `B = P - K (H P)`, `P⁺ = B - (B H^T) K^T + (K R) K^T`.
///
/// `H P` is computed from `P` itself (not as `(P H^T)^T`), so a stored `P` that rounding has made
/// slightly asymmetric is treated exactly as the full product would treat it.
///
/// Always inlined: `update` is fused into the caller's loop, and an out-of-line call there, even
/// on the branch a conventional filter never takes, slows the conventional step measurably
/// (every `xmm` register is caller-saved, so the loop keeps fewer values in registers around
/// the call; measured where it was introduced, in the git history).
#[inline(always)]
pub(crate) fn joseph<T: Scalar, const N: usize, const M: usize>(
    p: &SMatrix<T, N, N>,
    h: &SMatrix<T, M, N>,
    k: &SMatrix<T, N, M>,
    r: &SMatrix<T, M, M>,
) -> SMatrix<T, N, N> {
    let b = p - k * (h * p);
    b - (b * h.transpose()) * k.transpose() + (k * r) * k.transpose()
}

/// The rounding error bound of `s = h^T (P h) + r` as the covariance form computes it:
/// `|fl(s) - s| <= 2 γ_N |h|^T |P| |h| + u s`, within `(2N + 2) ε |h|^T |P| |h|` (Higham,
/// *Accuracy and Stability of Numerical Algorithms*, §3.1, for the two inner products; the
/// `u s` of the last addition cannot make `s` reach the bound alone).
#[inline]
fn s_rounding_bound<T: Scalar, const N: usize>(p: &SMatrix<T, N, N>, h: &SVector<T, N>) -> T {
    let ah = h.abs();
    let w = ah.dot(&(p.abs() * ah));
    kestrel_core::scalar::c::<T>((2 * N + 2) as f64) * kestrel_core::scalar::eps::<T>() * w
}

/// Scalar covariance update on a copy: returns the gain, `s` and its margin `s / bound`.
fn scalar_update<T: Scalar, const N: usize>(
    p: &mut SMatrix<T, N, N>,
    h: &SVector<T, N>,
    r: T,
    update: CovarianceUpdate,
) -> Result<(SVector<T, N>, T, T), FilterError> {
    let ph = *p * h;
    let s = h.dot(&ph) + r;
    let margin = check_variance(s, s_rounding_bound(p, h))?;
    let k = ph / s;
    match update {
        CovarianceUpdate::Conventional => {
            *p -= k * ph.transpose();
        }
        CovarianceUpdate::Joseph => {
            *p = joseph(p, &h.transpose(), &k, &SMatrix::<T, 1, 1>::new(r));
        }
    }
    Ok((k, s, margin))
}

impl<T: Scalar, const N: usize> KalmanFilter<T, N> for CovarianceFilter<T, N> {
    fn form(&self) -> FormKind {
        match self.update {
            CovarianceUpdate::Conventional => FormKind::Conventional,
            CovarianceUpdate::Joseph => FormKind::Joseph,
        }
    }

    #[inline(always)]
    fn predict(&mut self, step: &DiscreteStep<T, N>) -> Result<(), FilterError> {
        // The new bounds depend only on the stored ones and the step, so they are known before
        // the products: a step they prove finite writes its results straight into the filter,
        // as the hand-written loop does, without holding `P⁻` in registers and on the stack
        // for a check (measured where it was introduced, in the git history). The rest run out
        // of line, checked.
        let bounds = self.bounds.predict(step);
        if !bounds.proven() {
            return self.predict_checked(step);
        }
        self.x = *step.phi() * self.x;
        self.p = congruence(step.phi(), &self.p, step.qd());
        self.bounds = bounds;
        debug_assert!(
            self.bounds.hold(&self.x, &self.p),
            "predict: {:?}",
            self.bounds
        );
        Ok(())
    }

    #[inline(always)]
    fn update<Mm, const M: usize>(
        &mut self,
        model: &Mm,
        op: &Mm::Op,
        z: &SVector<T, M>,
        gate: Option<Gate<T>>,
    ) -> Result<UpdateOutcome<T, N, M>, FilterError>
    where
        Mm: MeasurementModel<T, N, M> + ?Sized,
    {
        let m = measurement(model, op, &self.x, z)?;
        let (h, r) = (m.h, m.r);
        let pht = self.p * h.transpose();
        // The updated copies are built as new values (never `let mut p = self.p`, whose copy
        // the optimiser may turn into a `memcpy` call).
        let (x, p, inn, bounds) = match self.mode {
            UpdateMode::Batch => {
                let (inn, accepted) = batch_analysis(&m, &pht, gate)?;
                if M == 1 {
                    // A scalar is the same computation in either mode: the same test.
                    check_variance(
                        inn.s[(0, 0)],
                        s_rounding_bound(&self.p, &h.transpose().column(0).into_owned()),
                    )?;
                }
                if !accepted {
                    return Ok(UpdateOutcome::Rejected(inn));
                }
                let x = self.x + inn.gain * inn.residual;
                let (p, bounds) = match self.update {
                    CovarianceUpdate::Conventional => (
                        self.p - inn.gain * pht.transpose(),
                        self.bounds.conventional(&inn.gain, &pht, &inn.residual),
                    ),
                    CovarianceUpdate::Joseph => (
                        joseph(&self.p, &h, &inn.gain, &r),
                        self.bounds.joseph(&inn.gain, &h, &r, &inn.residual),
                    ),
                };
                (x, p, inn, bounds)
            }
            UpdateMode::Sequential => {
                let update = self.update;
                let (mut x, mut p) = (self.x, self.p);
                let seq = sequential(&mut x, &m, |hi, ri| scalar_update(&mut p, hi, ri, update))?;
                let inn = sequential_innovation(&m, Some(&pht), seq);
                if !passes(gate, inn.nis) {
                    return Ok(UpdateOutcome::Rejected(inn));
                }
                (x, p, inn, Bounds::unknown())
            }
        };
        let Some(bounds) = bounds.or_measure(&x, &p) else {
            return Err(FilterError::NonFinite {
                what: "updated state or covariance",
            });
        };
        self.x = x;
        self.p = p;
        self.bounds = bounds;
        debug_assert!(
            self.bounds.hold(&self.x, &self.p),
            "update: {:?}",
            self.bounds
        );
        self.last = Some((inn.rcond, inn.variance_margin));
        Ok(UpdateOutcome::Accepted(inn))
    }

    fn state(&self) -> &SVector<T, N> {
        &self.x
    }

    fn covariance(&self) -> SMatrix<T, N, N> {
        self.p
    }

    fn nees(&self, e: &SVector<T, N>) -> Option<T> {
        kestrel_core::linalg::mahalanobis_sq(e, &self.p)
    }

    fn reset(&mut self, states: &[usize]) -> Result<SVector<T, N>, FilterError> {
        reset_states(&mut self.x, states)
    }

    fn health(&self) -> Health<T> {
        covariance_health(&self.p, self.last)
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
