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
//!   1968), at about three times the cost.
//!
//! Both support the batch update and the sequential (scalar-by-scalar) update.
//! At the optimal gain the two are algebraically equal.

use kestrel_core::linalg::all_finite;
use kestrel_core::{DiscreteStep, MeasurementModel, Scalar};
use nalgebra::{SMatrix, SVector};

use crate::error::FilterError;
use crate::innovation::{Gate, UpdateOutcome};
use crate::traits::{
    FormKind, Health, KalmanFilter, UpdateMode, batch_analysis, covariance_health, linearise,
    passes, reset_states, sequential, sequential_innovation, validate_prior,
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
#[derive(Debug, Clone, PartialEq)]
pub struct CovarianceFilter<T: Scalar, const N: usize> {
    x: SVector<T, N>,
    p: SMatrix<T, N, N>,
    update: CovarianceUpdate,
    mode: UpdateMode,
    last_rcond: Option<T>,
}

impl<T: Scalar, const N: usize> CovarianceFilter<T, N> {
    /// A filter with the given prior, update formula and vector-update mode.
    pub fn new(
        x: SVector<T, N>,
        p: SMatrix<T, N, N>,
        update: CovarianceUpdate,
        mode: UpdateMode,
    ) -> Result<Self, FilterError> {
        validate_prior(&x, &p)?;
        Ok(Self {
            x,
            p,
            update,
            mode,
            last_rcond: None,
        })
    }

    /// Conventional update, batch mode.
    pub fn conventional(x: SVector<T, N>, p: SMatrix<T, N, N>) -> Result<Self, FilterError> {
        Self::new(x, p, CovarianceUpdate::Conventional, UpdateMode::Batch)
    }

    /// Joseph update, batch mode.
    pub fn joseph(x: SVector<T, N>, p: SMatrix<T, N, N>) -> Result<Self, FilterError> {
        Self::new(x, p, CovarianceUpdate::Joseph, UpdateMode::Batch)
    }

    /// The same filter with another vector-update mode.
    pub fn with_mode(mut self, mode: UpdateMode) -> Self {
        self.mode = mode;
        self
    }

    /// The stored covariance, by reference.
    pub fn p(&self) -> &SMatrix<T, N, N> {
        &self.p
    }
}

/// Scalar covariance update on a copy: returns the gain.
fn scalar_update<T: Scalar, const N: usize>(
    p: &mut SMatrix<T, N, N>,
    h: &SVector<T, N>,
    r: T,
    update: CovarianceUpdate,
) -> Result<(SVector<T, N>, T), FilterError> {
    let ph = *p * h;
    let s = h.dot(&ph) + r;
    if !(s > T::zero() && s.is_finite()) {
        return Err(FilterError::NotPositiveDefiniteInnovation {
            min_eigenvalue: kestrel_core::scalar::to_f64(s),
        });
    }
    let k = ph / s;
    match update {
        CovarianceUpdate::Conventional => {
            *p -= k * ph.transpose();
        }
        CovarianceUpdate::Joseph => {
            let a = SMatrix::<T, N, N>::identity() - k * h.transpose();
            *p = a * *p * a.transpose() + k * k.transpose() * r;
        }
    }
    Ok((k, s))
}

impl<T: Scalar, const N: usize> KalmanFilter<T, N> for CovarianceFilter<T, N> {
    fn form(&self) -> FormKind {
        match self.update {
            CovarianceUpdate::Conventional => FormKind::Conventional,
            CovarianceUpdate::Joseph => FormKind::Joseph,
        }
    }

    fn predict(&mut self, step: &DiscreteStep<T, N>) -> Result<(), FilterError> {
        let x = step.phi * self.x;
        let p = step.phi * self.p * step.phi.transpose() + step.qd;
        if !(all_finite(&x) && all_finite(&p)) {
            return Err(FilterError::NonFinite {
                what: "predicted state or covariance",
            });
        }
        self.x = x;
        self.p = p;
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
        let pht = self.p * h.transpose();
        let mut x = self.x;
        let mut p = self.p;
        let inn = match self.mode {
            UpdateMode::Batch => {
                let (inn, accepted) = batch_analysis(residual, &h, &r, &pht, gate)?;
                if !accepted {
                    return Ok(UpdateOutcome::Rejected(inn));
                }
                x += inn.gain * inn.residual;
                match self.update {
                    CovarianceUpdate::Conventional => p -= inn.gain * pht.transpose(),
                    CovarianceUpdate::Joseph => {
                        let a = SMatrix::<T, N, N>::identity() - inn.gain * h;
                        p = a * p * a.transpose() + inn.gain * r * inn.gain.transpose();
                    }
                }
                inn
            }
            UpdateMode::Sequential => {
                let update = self.update;
                let seq = sequential(&mut x, &h, &r, &residual, |hi, ri| {
                    scalar_update(&mut p, hi, ri, update)
                })?;
                let inn = sequential_innovation(residual, &h, &r, Some(&pht), seq);
                if !passes(gate, inn.nis) {
                    return Ok(UpdateOutcome::Rejected(inn));
                }
                inn
            }
        };
        if !(all_finite(&x) && all_finite(&p)) {
            return Err(FilterError::NonFinite {
                what: "updated state or covariance",
            });
        }
        self.x = x;
        self.p = p;
        self.last_rcond = Some(inn.rcond);
        Ok(UpdateOutcome::Accepted(inn))
    }

    fn state(&self) -> &SVector<T, N> {
        &self.x
    }

    fn covariance(&self) -> SMatrix<T, N, N> {
        self.p
    }

    fn reset(&mut self, states: &[usize]) -> Result<SVector<T, N>, FilterError> {
        reset_states(&mut self.x, states)
    }

    fn health(&self) -> Health<T> {
        covariance_health(&self.p, self.last_rcond)
    }
}
