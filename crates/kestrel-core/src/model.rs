//! Model traits: what a system *is*, independent of the numerical form that carries its
//! covariance.
//!
//! A continuous-time linear(ised) system model
//!
//! ```text
//!   dx/dt = F(op) x + G(op) w,        E[w(t) w(s)^T] = Q_c δ(t - s)
//! ```
//!
//! and a measurement model
//!
//! ```text
//!   z = h(x; op) + v ≈ ẑ(x̂; op) + H(op) (x - x̂) + v,   E[v v^T] = R(op)
//! ```
//!
//! `op` is the operating point the linearisation depends on (for the vertical channel, the INS
//! height: it appears in `H` of the conventional filter and in `F` of the proposed filter).
//! Models for linear time-invariant systems use `Op = ()`.
//!
//! A new aiding sensor is one `impl MeasurementModel` with `h` and `r`; the predicted measurement
//! defaults to `H x̂` and the residual to `z - ẑ`, and a nonlinear sensor overrides either.

use nalgebra::{SMatrix, SVector};

use crate::error::CoreError;
use crate::linalg::{Udu, all_finite, factor_psd};
use crate::scalar::Scalar;

/// Spectral density of the continuous white noise `w`: diagonal where the physics allows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpectralDensity<T: Scalar, const W: usize> {
    /// Independent noise inputs with the given spectral densities (units²/Hz each).
    Diagonal(SVector<T, W>),
    /// A full symmetric positive semi-definite spectral density matrix.
    Full(SMatrix<T, W, W>),
}

impl<T: Scalar, const W: usize> SpectralDensity<T, W> {
    /// The density as a dense `W x W` matrix.
    pub fn to_matrix(&self) -> SMatrix<T, W, W> {
        match self {
            SpectralDensity::Diagonal(d) => SMatrix::from_diagonal(d),
            SpectralDensity::Full(m) => *m,
        }
    }

    /// Checks finiteness, symmetry and positive semi-definiteness (a full density by
    /// [`factor_psd`], the same test every covariance input meets).
    ///
    /// # Errors
    ///
    /// [`CoreError::NonFinite`], [`CoreError::NotSymmetric`], [`CoreError::NegativePivot`] or,
    /// for a negative diagonal density, [`CoreError::NotPositiveSemiDefinite`], naming `Q_c`.
    pub fn validate(&self) -> Result<(), CoreError> {
        match self {
            SpectralDensity::Diagonal(d) => {
                if !d.iter().all(|v| v.is_finite()) {
                    return Err(CoreError::NonFinite { what: "Q_c" });
                }
                if let Some(v) = d.iter().copied().find(|v| *v < T::zero()) {
                    return Err(CoreError::NotPositiveSemiDefinite {
                        what: "Q_c",
                        min_eigenvalue: crate::scalar::to_f64(v),
                    });
                }
                Ok(())
            }
            SpectralDensity::Full(m) => crate::linalg::factor_psd(m, "Q_c").map(|_| ()),
        }
    }
}

/// A continuous-time linear(ised) system model `dx/dt = F(op) x + G(op) w`, `E[w w^T] = Q_c`.
///
/// `N` is the state dimension, `W` the number of white-noise inputs.
pub trait ContinuousModel<T: Scalar, const N: usize, const W: usize> {
    /// The operating point the linearisation depends on (`()` for LTI models).
    type Op: ?Sized;

    /// System matrix `F(op)`.
    fn f(&self, op: &Self::Op) -> SMatrix<T, N, N>;

    /// Noise input matrix `G(op)`.
    fn g(&self, op: &Self::Op) -> SMatrix<T, N, W>;

    /// Spectral density `Q_c` of the white noise `w`.
    fn qc(&self, op: &Self::Op) -> SpectralDensity<T, W>;
}

/// A measurement model `z = h(x; op) + v`, linearised as `H(op)`, `E[v v^T] = R(op)`.
///
/// `N` is the state dimension, `M` the measurement dimension.
pub trait MeasurementModel<T: Scalar, const N: usize, const M: usize> {
    /// The operating point the linearisation depends on (`()` for linear sensors).
    type Op: ?Sized;

    /// Measurement (Jacobian) matrix `H(op)`.
    fn h(&self, op: &Self::Op) -> SMatrix<T, M, N>;

    /// Measurement noise covariance `R(op)` (symmetric positive definite).
    fn r(&self, op: &Self::Op) -> SMatrix<T, M, M>;

    /// Predicted measurement `ẑ` at the estimate `x̂`; defaults to the linear `H x̂`.
    fn predict(&self, x: &SVector<T, N>, op: &Self::Op) -> SVector<T, M> {
        self.h(op) * x
    }

    /// Residual `z - ẑ`; override for angles or other non-Euclidean measurements.
    fn residual(&self, z: &SVector<T, M>, predicted: &SVector<T, M>) -> SVector<T, M> {
        z - predicted
    }
}

/// A discrete-time linear step `x_{k+1} = Φ x_k + w_k`, `E[w_k w_k^T] = Q_d`.
///
/// Built only through [`DiscreteStep::new`], which validates `Q_d` once, for every form alike
/// ([`factor_psd`]: finite, symmetric to rounding, PSD by its `U_q D_q U_q^T` pivots) and keeps
/// the symmetrised `Q_d` and its factors (which the factored forms' time updates use, so that no
/// predict re-factorises or re-checks it). The fields are private so that the factors cannot
/// disagree with `Q_d`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(try_from = "StepParts<T, N>", into = "StepParts<T, N>")
)]
pub struct DiscreteStep<T: Scalar, const N: usize> {
    phi: SMatrix<T, N, N>,
    noise: Noise<T, N>,
}

/// What a serialised [`DiscreteStep`] holds: `Φ` and `Q_d`; deserialising runs
/// [`DiscreteStep::new`], so a stored step is validated like a built one.
#[cfg(feature = "serde")]
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(bound(
    serialize = "T: serde::Serialize",
    deserialize = "T: serde::Deserialize<'de>"
))]
struct StepParts<T: Scalar, const N: usize> {
    phi: SMatrix<T, N, N>,
    qd: SMatrix<T, N, N>,
}

#[cfg(feature = "serde")]
impl<T: Scalar, const N: usize> TryFrom<StepParts<T, N>> for DiscreteStep<T, N> {
    type Error = CoreError;
    fn try_from(p: StepParts<T, N>) -> Result<Self, CoreError> {
        DiscreteStep::new(p.phi, p.qd)
    }
}

#[cfg(feature = "serde")]
impl<T: Scalar, const N: usize> From<DiscreteStep<T, N>> for StepParts<T, N> {
    fn from(s: DiscreteStep<T, N>) -> Self {
        let (phi, qd) = s.into_parts();
        Self { phi, qd }
    }
}

/// A validated process noise: `Q_d` and its factors.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Noise<T: Scalar, const N: usize> {
    qd: SMatrix<T, N, N>,
    factor: Udu<T, N>,
}

impl<T: Scalar, const N: usize> Noise<T, N> {
    fn new(qd: &SMatrix<T, N, N>) -> Result<Self, CoreError> {
        let (qd, factor) = factor_psd(qd, "Q_d")?;
        Ok(Self { qd, factor })
    }
}

impl<T: Scalar, const N: usize> DiscreteStep<T, N> {
    /// Builds a step from `Φ` and `Q_d`.
    ///
    /// # Errors
    ///
    /// [`CoreError::NonFinite`] naming `Phi` or `Q_d`; [`CoreError::NotSymmetric`] or
    /// [`CoreError::NegativePivot`] naming `Q_d` (see [`factor_psd`] for the tolerances).
    ///
    /// ```
    /// use kestrel_core::DiscreteStep;
    /// use nalgebra::Matrix2;
    ///
    /// let step = DiscreteStep::new(Matrix2::new(1.0, 0.1, 0.0, 1.0), Matrix2::identity() * 1e-3)?;
    /// assert_eq!(step.qd_factor().d[0], 1e-3);
    /// // An indefinite Q_d is refused here, once, not by some forms at predict time.
    /// assert!(DiscreteStep::new(Matrix2::identity(), -Matrix2::<f64>::identity()).is_err());
    /// # Ok::<(), kestrel_core::CoreError>(())
    /// ```
    pub fn new(phi: SMatrix<T, N, N>, qd: SMatrix<T, N, N>) -> Result<Self, CoreError> {
        check_phi(&phi)?;
        Ok(Self {
            phi,
            noise: Noise::new(&qd)?,
        })
    }

    /// The step with another `Φ` and this step's `Q_d` (already validated, with its factors):
    /// for a family of steps that share their process noise, such as the proposed
    /// vertical-channel filter's `Φ(h) = Φ0 + h Φ1`, without validating `Q_d` on every step.
    ///
    /// # Errors
    ///
    /// [`CoreError::NonFinite`] naming `Phi` if `phi` is not finite.
    pub fn with_phi(&self, phi: SMatrix<T, N, N>) -> Result<Self, CoreError> {
        check_phi(&phi)?;
        Ok(Self {
            phi,
            noise: self.noise,
        })
    }

    /// Replaces `Φ` in place, keeping `Q_d` and its factors: [`DiscreteStep::with_phi`]
    /// without copying the noise, for a step family evaluated on every epoch.
    ///
    /// # Errors
    ///
    /// [`CoreError::NonFinite`] naming `Phi` if `phi` is not finite; the step is then
    /// unchanged.
    #[inline]
    pub fn set_phi(&mut self, phi: SMatrix<T, N, N>) -> Result<(), CoreError> {
        check_phi(&phi)?;
        self.phi = phi;
        Ok(())
    }

    /// The state transition matrix `Φ`.
    #[inline]
    pub fn phi(&self) -> &SMatrix<T, N, N> {
        &self.phi
    }

    /// The discrete process noise covariance `Q_d` (symmetric PSD, as validated).
    #[inline]
    pub fn qd(&self) -> &SMatrix<T, N, N> {
        &self.noise.qd
    }

    /// The factors `Q_d = U_q D_q U_q^T` (unit upper-triangular `U_q`, `D_q >= 0`).
    #[inline]
    pub fn qd_factor(&self) -> &Udu<T, N> {
        &self.noise.factor
    }

    /// The two matrices `(Φ, Q_d)`.
    pub fn into_parts(self) -> (SMatrix<T, N, N>, SMatrix<T, N, N>) {
        (self.phi, self.noise.qd)
    }
}

/// `Φ` finite, or the error naming it.
fn check_phi<T: Scalar, const N: usize>(phi: &SMatrix<T, N, N>) -> Result<(), CoreError> {
    if all_finite(phi) {
        Ok(())
    } else {
        Err(CoreError::NonFinite { what: "Phi" })
    }
}

/// A linear time-invariant continuous model given by its matrices (`Op = ()`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LtiModel<T: Scalar, const N: usize, const W: usize> {
    /// System matrix `F`.
    pub f: SMatrix<T, N, N>,
    /// Noise input matrix `G`.
    pub g: SMatrix<T, N, W>,
    /// Spectral density `Q_c`.
    pub qc: SpectralDensity<T, W>,
}

impl<T: Scalar, const N: usize, const W: usize> ContinuousModel<T, N, W> for LtiModel<T, N, W> {
    type Op = ();
    fn f(&self, _: &()) -> SMatrix<T, N, N> {
        self.f
    }
    fn g(&self, _: &()) -> SMatrix<T, N, W> {
        self.g
    }
    fn qc(&self, _: &()) -> SpectralDensity<T, W> {
        self.qc
    }
}

/// A linear sensor `z = H x + v`, `E[v v^T] = R`, given by its matrices (`Op = ()`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearSensor<T: Scalar, const N: usize, const M: usize> {
    /// Measurement matrix `H`.
    pub h: SMatrix<T, M, N>,
    /// Noise covariance `R`.
    pub r: SMatrix<T, M, M>,
}

impl<T: Scalar, const N: usize, const M: usize> MeasurementModel<T, N, M>
    for LinearSensor<T, N, M>
{
    type Op = ();
    fn h(&self, _: &()) -> SMatrix<T, M, N> {
        self.h
    }
    fn r(&self, _: &()) -> SMatrix<T, M, M> {
        self.r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    /// A step gives back the matrices it was built from.
    #[test]
    fn step_keeps_its_matrices() {
        let phi = Matrix3::<f64>::new(1.0, -2.0, 3.0, -4.0, 5.0, 0.0, 0.5, 0.0, -0.25);
        let qd = Matrix3::<f64>::new(2.0, -1.0, 0.0, -1.0, 3.0, 0.0, 0.0, 0.0, 0.0);
        let s = DiscreteStep::new(phi, qd).unwrap();
        assert_eq!(s.into_parts(), (phi, qd));
    }

    /// A serialised step round-trips, and one whose `Q_d` is indefinite does not deserialise.
    #[cfg(feature = "serde")]
    #[test]
    fn a_deserialised_step_is_validated() {
        let s = DiscreteStep::new(Matrix3::<f64>::identity(), Matrix3::identity() * 0.5).unwrap();
        let text = serde_json::to_string(&s).unwrap();
        let back: DiscreteStep<f64, 3> = serde_json::from_str(&text).unwrap();
        assert_eq!(back, s);
        let bad = text.replace("0.5", "-0.5");
        assert!(serde_json::from_str::<DiscreteStep<f64, 3>>(&bad).is_err());
    }

    /// `with_phi` keeps the validated noise; a non-finite `Φ` is refused.
    #[test]
    fn with_phi_shares_the_noise() {
        let qd = Matrix3::<f64>::new(2.0, -1.0, 0.0, -1.0, 3.0, 0.0, 0.0, 0.0, 0.5);
        let s = DiscreteStep::new(Matrix3::identity(), qd).unwrap();
        let phi = Matrix3::new(1.0, -2.0, 3.0, -4.0, 5.0, 0.0, 0.5, 0.0, -0.25);
        let t = s.with_phi(phi).unwrap();
        assert_eq!(t, DiscreteStep::new(phi, qd).unwrap());
        let mut bad = phi;
        bad[(1, 2)] = f64::NAN;
        assert!(matches!(
            s.with_phi(bad),
            Err(CoreError::NonFinite { what: "Phi" })
        ));
    }

    /// A non-finite entry anywhere is an error naming its matrix; finite entries whose sums
    /// overflow are a valid step.
    #[test]
    fn step_rejects_non_finite_entries_only() {
        for k in 0..9 {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut m = Matrix3::<f64>::identity();
                m[k] = bad;
                let e = DiscreteStep::new(m, Matrix3::zeros()).unwrap_err();
                assert!(
                    matches!(e, CoreError::NonFinite { what: "Phi" }),
                    "{k}: {e:?}"
                );
                let e = DiscreteStep::new(Matrix3::identity(), m).unwrap_err();
                assert!(
                    matches!(e, CoreError::NonFinite { what: "Q_d" }),
                    "{k}: {e:?}"
                );
            }
        }
        let huge = Matrix3::repeat(f64::MAX);
        assert!(DiscreteStep::new(huge, Matrix3::identity()).is_ok());
    }
}
