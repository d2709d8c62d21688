//! Discretisation: turning `(F, G, Q_c, Δt)` into `(Φ, Q_d)`.
//!
//! For `dx/dt = F x + G w`, `E[w w^T] = Q_c δ`, over a step `Δt` (with `F`, `G`, `Q_c` held
//! constant over the step):
//!
//! ```text
//!   Φ   = exp(F Δt)
//!   Q_d = ∫_0^Δt exp(F s) G Q_c G^T exp(F^T s) ds
//! ```
//!
//! Three discretisers, each returning an estimate of its own error ([`ErrorEstimate`]):
//!
//! - [`VanLoan`] (exact up to rounding): `M = [[-F, G Q_c G^T], [0, F^T]] Δt`,
//!   `exp(M) = [[·, Φ^{-1} Q_d], [0, Φ^T]]`, so `Φ = (E_22)^T`, `Q_d = Φ E_12`.
//!   Van Loan (1978), *Computing integrals involving the matrix exponential*, IEEE TAC 23(3).
//!   The matrix exponential is nalgebra's scaling-and-squaring Padé (Higham 2005).
//! - [`Taylor`] of order `p`: `Φ ≈ Σ_{k=0}^{p} (FΔt)^k / k!` and, from the Lyapunov ODE
//!   `dQ/dt = F Q + Q F^T + G Q_c G^T`, `Q_d ≈ Σ_{k=0}^{p-1} Δt^{k+1}/(k+1)! L^k(G Q_c G^T)`
//!   with `L(X) = F X + X F^T`. Its error estimate is the first omitted term, scaled by the
//!   geometric tail bound `1 / (1 - ||FΔt|| / (p+2))` when that is below 1.
//! - [`FirstOrder`]: Taylor of order 1, `Φ = I + FΔt`, `Q_d = G Q_c G^T Δt`; the form most
//!   navigation filters ship. Its error is `O(||FΔt||²)`.
//!
//! See `docs/discretisation.md` for the derivations and when each is adequate.

use nalgebra::{DMatrix, SMatrix};
use num_traits::Float;

use crate::error::CoreError;
use crate::model::{ContinuousModel, DiscreteStep, SpectralDensity};
use crate::scalar::{Scalar, c, eps, to_f64};

/// A discretiser's estimate of its own relative error (Frobenius norms).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorEstimate<T: Scalar> {
    /// Estimated `||Φ_computed - Φ_exact||_F / ||Φ||_F`.
    pub phi: T,
    /// Estimated `||Q_d,computed - Q_d,exact||_F / ||Q_d||_F` (0 if `Q_d = 0`).
    pub qd: T,
}

/// A discrete step with the discretiser's error estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discretised<T: Scalar, const N: usize> {
    /// `Φ` and `Q_d`.
    pub step: DiscreteStep<T, N>,
    /// The discretiser's estimate of its own error.
    pub error: ErrorEstimate<T>,
}

/// Turns a continuous model over a step into a discrete one.
pub trait Discretiser<T: Scalar> {
    /// Discretises `(F, G, Q_c)` over `dt`.
    ///
    /// Errors: [`CoreError::NonPositiveStep`] for `dt <= 0` or non-finite `dt`,
    /// [`CoreError::NonFinite`] for non-finite `F`/`G`/`Q_c` or a `Φ`/`Q_d` that overflowed, and
    /// a non-PSD `Q_c` ([`CoreError::NotPositiveSemiDefinite`], [`CoreError::NotSymmetric`]).
    fn discretise<const N: usize, const W: usize>(
        &self,
        f: &SMatrix<T, N, N>,
        g: &SMatrix<T, N, W>,
        qc: &SpectralDensity<T, W>,
        dt: T,
    ) -> Result<Discretised<T, N>, CoreError>;

    /// Discretises a [`ContinuousModel`] linearised at `op`.
    fn discretise_model<M, const N: usize, const W: usize>(
        &self,
        model: &M,
        op: &M::Op,
        dt: T,
    ) -> Result<Discretised<T, N>, CoreError>
    where
        M: ContinuousModel<T, N, W> + ?Sized,
    {
        self.discretise(&model.f(op), &model.g(op), &model.qc(op), dt)
    }
}

/// Validates the inputs every discretiser shares and returns `G Q_c G^T`.
fn validate<T: Scalar, const N: usize, const W: usize>(
    f: &SMatrix<T, N, N>,
    g: &SMatrix<T, N, W>,
    qc: &SpectralDensity<T, W>,
    dt: T,
) -> Result<SMatrix<T, N, N>, CoreError> {
    if !(dt.is_finite() && dt > T::zero()) {
        return Err(CoreError::NonPositiveStep { dt: to_f64(dt) });
    }
    if !f.iter().all(|v| v.is_finite()) {
        return Err(CoreError::NonFinite { what: "F" });
    }
    if !g.iter().all(|v| v.is_finite()) {
        return Err(CoreError::NonFinite { what: "G" });
    }
    qc.validate()?;
    let q = qc.to_matrix();
    Ok(g * q * g.transpose())
}

/// Exact discretisation by Van Loan's block matrix exponential.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct VanLoan;

impl<T: Scalar> Discretiser<T> for VanLoan {
    fn discretise<const N: usize, const W: usize>(
        &self,
        f: &SMatrix<T, N, N>,
        g: &SMatrix<T, N, W>,
        qc: &SpectralDensity<T, W>,
        dt: T,
    ) -> Result<Discretised<T, N>, CoreError> {
        let gqg = validate(f, g, qc, dt)?;
        let mut m = DMatrix::<T>::zeros(2 * N, 2 * N);
        for i in 0..N {
            for j in 0..N {
                m[(i, j)] = -f[(i, j)] * dt;
                m[(i, N + j)] = gqg[(i, j)] * dt;
                m[(N + i, N + j)] = f[(j, i)] * dt;
            }
        }
        let e = m.exp();
        let mut phi = SMatrix::<T, N, N>::zeros();
        let mut e12 = SMatrix::<T, N, N>::zeros();
        for i in 0..N {
            for j in 0..N {
                phi[(i, j)] = e[(N + j, N + i)];
                e12[(i, j)] = e[(i, N + j)];
            }
        }
        let qd_raw = phi * e12;
        // Q_d is symmetric in exact arithmetic; Φ E_12 leaves rounding-level asymmetry, which we
        // project out here (on the *input* noise, never on a filter's covariance).
        let qd = (qd_raw + qd_raw.transpose()) * c::<T>(0.5);
        if !phi.iter().chain(qd.iter()).all(|v| v.is_finite()) {
            return Err(CoreError::NonFinite {
                what: "exp(M dt) (overflow)",
            });
        }
        // Rounding estimate: scaling and squaring is backward stable to about ε per squaring,
        // the forward relative error grows like ε (2N) (1 + ||M dt||_F) (Higham 2005, §3).
        let mnorm = m.norm();
        let est = eps::<T>() * c::<T>((2 * N) as f64) * (T::one() + mnorm);
        Ok(Discretised {
            step: DiscreteStep::new(phi, qd)?,
            error: ErrorEstimate { phi: est, qd: est },
        })
    }
}

/// Truncated Taylor series of a chosen order (`order >= 1`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Taylor {
    /// Highest power of `FΔt` kept in `Φ` (the `Q_d` series keeps the matching `order` terms).
    pub order: usize,
}

impl Taylor {
    /// A Taylor discretiser of the given order; errors for `order == 0`.
    pub fn new(order: usize) -> Result<Self, CoreError> {
        if order == 0 {
            return Err(CoreError::InvalidParameter {
                name: "order",
                reason: "a Taylor discretiser needs order >= 1",
            });
        }
        Ok(Self { order })
    }
}

impl<T: Scalar> Discretiser<T> for Taylor {
    fn discretise<const N: usize, const W: usize>(
        &self,
        f: &SMatrix<T, N, N>,
        g: &SMatrix<T, N, W>,
        qc: &SpectralDensity<T, W>,
        dt: T,
    ) -> Result<Discretised<T, N>, CoreError> {
        let gqg = validate(f, g, qc, dt)?;
        let p = self.order.max(1);
        let fdt = f * dt;
        // Φ = Σ_{k=0}^{p} (FΔt)^k / k!
        let mut phi = SMatrix::<T, N, N>::identity();
        let mut term = SMatrix::<T, N, N>::identity();
        for k in 1..=p {
            term = term * fdt / c::<T>(k as f64);
            phi += term;
        }
        let next_phi = term * fdt / c::<T>((p + 1) as f64);
        // Q_d = Σ_{k=0}^{p-1} Δt^{k+1}/(k+1)! L^k(S), L(X) = F X + X F^T: iterate
        // T_k = Δt/(k+1) (FΔt T_{k-1}/Δt ... ) written with X_k = Δt^{k+1}/(k+1)! L^k(S):
        // X_0 = S Δt, X_k = (FΔt X_{k-1} + X_{k-1} (FΔt)^T) / (k+1).
        let mut x = gqg * dt;
        let mut qd = x;
        for k in 1..p {
            x = (fdt * x + x * fdt.transpose()) / c::<T>((k + 1) as f64);
            qd += x;
        }
        let next_qd = (fdt * x + x * fdt.transpose()) / c::<T>((p + 1) as f64);
        let r = fdt.norm() / c::<T>((p + 2) as f64);
        let tail = if r < T::one() {
            T::one() / (T::one() - r)
        } else {
            c::<T>(f64::INFINITY)
        };
        let rel = |omitted: T, kept: T| {
            if kept == T::zero() {
                if omitted == T::zero() {
                    T::zero()
                } else {
                    c::<T>(f64::INFINITY)
                }
            } else {
                Float::max(omitted * tail / kept, eps::<T>())
            }
        };
        Ok(Discretised {
            step: DiscreteStep::new(phi, qd)?,
            error: ErrorEstimate {
                phi: rel(next_phi.norm(), phi.norm()),
                qd: rel(next_qd.norm(), qd.norm()),
            },
        })
    }
}

/// First-order discretisation `Φ = I + FΔt`, `Q_d = G Q_c G^T Δt` (Taylor of order 1).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FirstOrder;

impl<T: Scalar> Discretiser<T> for FirstOrder {
    fn discretise<const N: usize, const W: usize>(
        &self,
        f: &SMatrix<T, N, N>,
        g: &SMatrix<T, N, W>,
        qc: &SpectralDensity<T, W>,
        dt: T,
    ) -> Result<Discretised<T, N>, CoreError> {
        Taylor { order: 1 }.discretise(f, g, qc, dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector1, Vector2};

    /// Brown & Hwang, *Introduction to Random Signals and Applied Kalman Filtering*, example
    /// of Van Loan's method: F = [[0,1],[-1,0]], G = [0;2], unit white noise, Δt = 0.1.
    #[test]
    fn van_loan_brown_hwang() {
        let f = Matrix2::new(0.0, 1.0, -1.0, 0.0);
        let g = Vector2::new(0.0, 2.0);
        let q = SpectralDensity::Diagonal(Vector1::new(1.0));
        let d = VanLoan.discretise(&f, &g, &q, 0.1).unwrap();
        let expect = Matrix2::new(0.0013306692, 0.0199334222, 0.0199334222, 0.3986693308);
        // The published values carry 10 decimals: agreement to half a unit in the last place.
        assert!((d.step.qd() - expect).abs().max() < 5e-11);
        let phi = Matrix2::new(0.1f64.cos(), 0.1f64.sin(), -(0.1f64.sin()), 0.1f64.cos());
        assert!((d.step.phi() - phi).abs().max() < 8.0 * f64::EPSILON);
    }

    #[test]
    fn rejects_bad_input() {
        let f = Matrix2::new(0.0, 1.0, 0.0, 0.0);
        let g = Vector2::new(0.0, 1.0);
        let q = SpectralDensity::Diagonal(Vector1::new(1.0));
        assert!(matches!(
            VanLoan.discretise(&f, &g, &q, 0.0),
            Err(CoreError::NonPositiveStep { .. })
        ));
        assert!(matches!(
            VanLoan.discretise(&f, &g, &q, f64::NAN),
            Err(CoreError::NonPositiveStep { .. })
        ));
        let bad = SpectralDensity::Diagonal(Vector1::new(-1.0));
        assert!(matches!(
            FirstOrder.discretise(&f, &g, &bad, 0.1),
            Err(CoreError::NotPositiveSemiDefinite { .. })
        ));
        let f_nan = Matrix2::new(f64::NAN, 1.0, 0.0, 0.0);
        assert!(matches!(
            Taylor::new(3).unwrap().discretise(&f_nan, &g, &q, 0.1),
            Err(CoreError::NonFinite { .. })
        ));
        assert!(Taylor::new(0).is_err());
    }

    #[test]
    fn taylor_error_estimate_brackets_true_error() {
        let f = Matrix2::new(0.0, 1.0, -4.0, -0.4);
        let g = Vector2::new(0.0, 1.0);
        let q = SpectralDensity::Diagonal(Vector1::new(2.0));
        let exact = VanLoan.discretise(&f, &g, &q, 0.2).unwrap();
        for order in 1..6 {
            let d = Taylor::new(order)
                .unwrap()
                .discretise(&f, &g, &q, 0.2)
                .unwrap();
            let true_phi = (d.step.phi() - exact.step.phi()).norm() / exact.step.phi().norm();
            // The first omitted term dominates the remainder: the estimate is within a factor
            // of a few of the truth (not a bound on the exact value, an order of magnitude).
            assert!(true_phi <= 3.0 * d.error.phi + 1e-15, "order {order}");
            assert!(true_phi >= d.error.phi / 30.0, "order {order}");
        }
    }
}
