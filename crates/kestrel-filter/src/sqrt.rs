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

use kestrel_core::linalg::{all_finite, is_diagonal};
use kestrel_core::linalg::{householder_lower, min_eigenvalue, psd_sqrt};
use kestrel_core::{DiscreteStep, MeasurementModel, Scalar};
use nalgebra::{SMatrix, SVector};
use num_traits::Float;

use crate::error::FilterError;
use crate::innovation::{Gate, UpdateOutcome};
use crate::traits::{
    FormKind, Health, KalmanFilter, linearise, passes, reset_states, sequential,
    sequential_innovation, validate_prior,
};

/// A Kalman filter in square-root covariance form.
#[derive(Debug, Clone, PartialEq)]
pub struct SqrtFilter<T: Scalar, const N: usize> {
    x: SVector<T, N>,
    s: SMatrix<T, N, N>,
    last_rcond: Option<T>,
}

impl<T: Scalar, const N: usize> SqrtFilter<T, N> {
    /// A filter with prior `(x, P)`; a square root of `P` is taken once here.
    pub fn new(x: SVector<T, N>, p: SMatrix<T, N, N>) -> Result<Self, FilterError> {
        validate_prior(&x, &p)?;
        Ok(Self {
            x,
            s: psd_sqrt(&p)?,
            last_rcond: None,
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
        Ok(Self {
            x,
            s,
            last_rcond: None,
        })
    }

    /// The square-root factor `S` with `P = S S^T`.
    pub fn s(&self) -> &SMatrix<T, N, N> {
        &self.s
    }
}

fn potter<T: Scalar, const N: usize>(
    s: &mut SMatrix<T, N, N>,
    h: &SVector<T, N>,
    r: T,
) -> Result<(SVector<T, N>, T), FilterError> {
    let phi = s.transpose() * h;
    let a_inv = phi.dot(&phi) + r;
    if !(a_inv > T::zero() && a_inv.is_finite()) {
        return Err(FilterError::NotPositiveDefiniteInnovation {
            min_eigenvalue: kestrel_core::scalar::to_f64(a_inv),
        });
    }
    let a = T::one() / a_inv;
    let gamma = a / (T::one() + Float::sqrt(a * r));
    let sphi = *s * phi;
    *s -= sphi * phi.transpose() * gamma;
    Ok((sphi * a, a_inv))
}

impl<T: Scalar, const N: usize> KalmanFilter<T, N> for SqrtFilter<T, N> {
    fn form(&self) -> FormKind {
        FormKind::SquareRoot
    }

    fn predict(&mut self, step: &DiscreteStep<T, N>) -> Result<(), FilterError> {
        let x = *step.phi() * self.x;
        let diagonal_q = is_diagonal(step.qd());
        let lq = if diagonal_q {
            if let Some(i) = (0..N).find(|&i| {
                step.qd()[(i, i)]
                    .partial_cmp(&T::zero())
                    .is_none_or(|o| o == std::cmp::Ordering::Less)
            }) {
                return Err(FilterError::Core(
                    kestrel_core::CoreError::NotPositiveSemiDefinite {
                        what: "Q_d",
                        min_eigenvalue: kestrel_core::scalar::to_f64(step.qd()[(i, i)]),
                    },
                ));
            }
            SMatrix::<T, N, N>::from_fn(|i, j| {
                if i == j {
                    Float::sqrt(step.qd()[(i, i)])
                } else {
                    T::zero()
                }
            })
        } else {
            psd_sqrt(step.qd())?
        };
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
        let (h, r, residual) = linearise(model, op, &self.x, z);
        // P H^T = S (S^T H^T) for the byproduct S (for a scalar the Potter pass gives it).
        let pht = (M > 1).then(|| self.s * (self.s.transpose() * h.transpose()));
        let (mut x, mut s) = (self.x, self.s);
        let seq = sequential(&mut x, &h, &r, &residual, |hi, ri| potter(&mut s, hi, ri))?;
        let inn = sequential_innovation(residual, &h, &r, pht.as_ref(), seq);
        if !passes(gate, inn.nis) {
            return Ok(UpdateOutcome::Rejected(inn));
        }
        if !all_finite(&s) {
            return Err(FilterError::NonFinite { what: "updated S" });
        }
        self.x = x;
        self.s = s;
        self.last_rcond = Some(inn.rcond);
        Ok(UpdateOutcome::Accepted(inn))
    }

    fn state(&self) -> &SVector<T, N> {
        &self.x
    }

    fn covariance(&self) -> SMatrix<T, N, N> {
        self.s * self.s.transpose()
    }

    fn reset(&mut self, states: &[usize]) -> Result<SVector<T, N>, FilterError> {
        reset_states(&mut self.x, states)
    }

    fn health(&self) -> Health<T> {
        Health {
            min_eigenvalue: min_eigenvalue(&self.covariance()),
            min_ud_diagonal: None,
            asymmetry: T::zero(),
            innovation_rcond: self.last_rcond,
        }
    }
}
