//! The square-root covariance form: `P = S S^T`, with `S` never squared in predict or update.
//!
//! Time update (array form): `[Φ S, Q_d^{1/2}] Θ = [S⁻, 0]` for an orthogonal `Θ` built of
//! Householder reflections ([`kestrel_core::linalg::householder_lower`]), so
//! `S⁻ S⁻^T = Φ P Φ^T + Q_d` with `S⁻` lower triangular. `Q_d^{1/2} = U_q D_q^{1/2}` from the
//! UDU^T factorisation, valid for singular `Q_d`.
//!
//! Scalar measurement update (Potter 1963; Bierman 1977 §V.2), for `z = h^T x + v`, `E[v²]=r`:
//!
//! ```text
//! φ = S^T h,   a = 1 / (φ^T φ + r),   γ = a / (1 + sqrt(a r))
//! K = a S φ,   S⁺ = S - γ (S φ) φ^T
//! ```
//!
//! Vector measurements are whitened and processed sequentially. The Potter update leaves `S`
//! full (not triangular); the next time update re-triangularises it. References: Potter &
//! Stern (1963); Verhaegen & Van Dooren, IEEE TAC 31(10), 1986; Grewal & Andrews §6.5.

use kestrel_core::linalg::{all_finite, householder_lower, min_eigenvalue};
use kestrel_core::{DiscreteStep, MeasurementModel, Scalar};
use nalgebra::{SMatrix, SVector};
use num_traits::Float;

use crate::error::FilterError;
use crate::innovation::{Gate, UpdateOutcome};
use crate::traits::{
    FormKind, Health, KalmanFilter, Prior, check_variance, measurement, passes, reset_states,
    sequential, sequential_innovation, validate_prior, variance_bound,
};

/// A Kalman filter in square-root covariance form.
#[derive(Debug, Clone, PartialEq)]
pub struct SqrtFilter<T: Scalar, const N: usize> {
    x: SVector<T, N>,
    s: SMatrix<T, N, N>,
    /// `(rcond, variance margin)` of the last accepted update.
    last: Option<(T, Option<T>)>,
}

impl<T: Scalar, const N: usize> SqrtFilter<T, N> {
    /// A filter with prior `(x, P)`; a square root of `P` is taken once here.
    ///
    /// # Errors
    ///
    /// [`FilterError::NonFinite`] for a non-finite state; [`FilterError::Core`] for a `P` that
    /// is not finite, symmetric to rounding and positive semi-definite
    /// ([`kestrel_core::linalg::factor_psd`]: the same verdict for every form).
    pub fn new(x: SVector<T, N>, p: SMatrix<T, N, N>) -> Result<Self, FilterError> {
        let Prior { x, factor, .. } = validate_prior(&x, &p)?;
        Ok(Self {
            x,
            s: factor.sqrt(),
            last: None,
        })
    }

    /// A filter from a square root the caller already has: any finite `S` with `P = S S^T`
    /// (triangular or not; the next time update re-triangularises it). Nothing is
    /// re-factorised: the filter carries exactly this `S`.
    ///
    /// # Errors
    ///
    /// [`FilterError::NonFinite`] for a non-finite state or factor.
    pub fn from_sqrt(x: SVector<T, N>, s: SMatrix<T, N, N>) -> Result<Self, FilterError> {
        if !all_finite(&x) {
            return Err(FilterError::NonFinite {
                what: "prior state",
            });
        }
        if !all_finite(&s) {
            return Err(FilterError::NonFinite { what: "S" });
        }
        Ok(Self { x, s, last: None })
    }

    /// The square-root factor `S` with `P = S S^T`.
    pub fn s(&self) -> &SMatrix<T, N, N> {
        &self.s
    }
}

/// Potter's scalar update on a copy of `S`; returns the gain, `s = φ^T φ + r` and its
/// margin `s / bound`.
///
/// Each computed `φ̂_j` (`φ = S^T h`) is within `γ g_j` of the exact one, `g = |S|^T |h|`,
/// `γ = (N + 1) ε`; [`variance_bound`] with unit weights bounds the rounding of `φ^T φ` from
/// that, and [`check_variance`] tests `s` against it.
fn potter<T: Scalar, const N: usize>(
    s: &mut SMatrix<T, N, N>,
    h: &SVector<T, N>,
    r: T,
) -> Result<(SVector<T, N>, T, T), FilterError> {
    let phi = s.transpose() * h;
    let a_inv = phi.dot(&phi) + r;
    let g = s.abs().transpose() * h.abs();
    let margin = check_variance(a_inv, variance_bound(&SVector::repeat(T::one()), &phi, &g))?;
    let a = T::one() / a_inv;
    let gamma = a / (T::one() + Float::sqrt(a * r));
    let sphi = *s * phi;
    *s -= sphi * phi.transpose() * gamma;
    Ok((sphi * a, a_inv, margin))
}

impl<T: Scalar, const N: usize> KalmanFilter<T, N> for SqrtFilter<T, N> {
    fn form(&self) -> FormKind {
        FormKind::SquareRoot
    }

    fn predict(&mut self, step: &DiscreteStep<T, N>) -> Result<(), FilterError> {
        let x = *step.phi() * self.x;
        // Q_d^{1/2} from the factors validated once when the step was built.
        let lq = step.qd_factor().sqrt();
        let s = householder_lower(*step.phi() * self.s, lq);
        if !(all_finite(&x) && all_finite(&s)) {
            return Err(FilterError::NonFinite {
                what: "predicted state or S",
            });
        }
        self.x = x;
        self.s = s;
        Ok(())
    }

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
        let h = m.h;
        // P H^T = S (S^T H^T) for the byproduct S (for a scalar the Potter pass gives it).
        let pht = (M > 1).then(|| self.s * (self.s.transpose() * h.transpose()));
        let (mut x, mut s) = (self.x, self.s);
        let seq = sequential(&mut x, &m, |hi, ri| potter(&mut s, hi, ri))?;
        let inn = sequential_innovation(&m, pht.as_ref(), seq);
        if !passes(gate, inn.nis) {
            return Ok(UpdateOutcome::Rejected(inn));
        }
        if !all_finite(&s) {
            return Err(FilterError::NonFinite { what: "updated S" });
        }
        self.x = x;
        self.s = s;
        self.last = Some((inn.rcond, inn.variance_margin));
        Ok(UpdateOutcome::Accepted(inn))
    }

    fn state(&self) -> &SVector<T, N> {
        &self.x
    }

    fn covariance(&self) -> SMatrix<T, N, N> {
        self.s * self.s.transpose()
    }

    /// `||L^{-1} e||²` with `L L^T = S S^T` lower triangular (`S` re-triangularised by the
    /// Householder kernel the time update uses, then forward substitution).
    fn nees(&self, e: &SVector<T, N>) -> Option<T> {
        let l = householder_lower(self.s, SMatrix::<T, N, N>::zeros());
        let mut y = *e;
        let mut sum = T::zero();
        for i in 0..N {
            for k in 0..i {
                let yk = y[k];
                y[i] -= l[(i, k)] * yk;
            }
            if l[(i, i)].partial_cmp(&T::zero()) != Some(std::cmp::Ordering::Greater) {
                return None;
            }
            y[i] /= l[(i, i)];
            sum += y[i] * y[i];
        }
        Some(sum)
    }

    fn reset(&mut self, states: &[usize]) -> Result<SVector<T, N>, FilterError> {
        reset_states(&mut self.x, states)
    }

    fn health(&self) -> Health<T> {
        Health {
            min_eigenvalue: min_eigenvalue(&self.covariance()),
            min_ud_diagonal: None,
            asymmetry: T::zero(),
            innovation_rcond: self.last.map(|l| l.0),
            innovation_digits: self.last.and_then(|l| l.1).map(num_traits::Float::log10),
        }
    }
}
