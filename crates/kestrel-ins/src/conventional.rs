//! The conventional Kalman filter mechanization (paper §3, eq. 3–5; Ausman 1991).
//!
//! States `x = [δh, δV_z, B, S]` (INS height and velocity errors, baro bias and scale factor)
//! on the free-inertial channel, with `δh = h_INS - h_T`:
//!
//! ```text
//!        [ 0     1  0     0 ]       [ 0 0 ]
//!   F =  [ 2ω_s² 0  0     0 ]   G = [ 1 0 ]   w = [δA_z, w_B],  Q_c = diag(q_a, q_w)
//!        [ 0     0 -1/τ   0 ]       [ 0 1 ]
//!        [ 0     0  0     0 ]       [ 0 0 ]
//!
//!   m_B   = h_INS - h_B   = [1 0 -1 -h] x + v_B      (eq. 4, h from the INS: the operating point)
//!   m_GPS = h_INS - h_GPS = [1 0  0  0] x + v_GPS    (eq. 5)
//! ```
//!
//! `m_B` follows from `h_B = h_T + B + S h_T + v_B` with `h_T ≈ h`: the model error is
//! `S (h - h_T) = S δh`, which the paper's §3 points to as the weakness of this mechanization
//! when `δh` is large (feedforward on a diverging free-inertial channel).

use kestrel_core::scalar::c;
use kestrel_core::{ContinuousModel, MeasurementModel, Scalar, SpectralDensity};
use nalgebra::{Matrix1, SMatrix, SVector};

use crate::constants::SCHULER_W2;
use crate::sensors::{Accelerometer, Barometer, Gps};

/// The 4-state error model of eq. 3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConventionalModel {
    /// Bias correlation time τ, s.
    pub tau: f64,
    /// Accelerometer noise spectral density `q_a`.
    pub q_accel: f64,
    /// Bias driving-noise spectral density `q_w`.
    pub q_bias: f64,
}

impl ConventionalModel {
    /// From the sensor parameters.
    pub fn new(baro: &Barometer, accel: &Accelerometer) -> Self {
        Self {
            tau: baro.bias_tau,
            q_accel: accel.q(),
            q_bias: baro.bias_driving_sigma.powi(2),
        }
    }
}

impl<T: Scalar> ContinuousModel<T, 4, 2> for ConventionalModel {
    type Op = ();
    fn f(&self, _: &()) -> SMatrix<T, 4, 4> {
        let mut f = SMatrix::<T, 4, 4>::zeros();
        f[(0, 1)] = T::one();
        f[(1, 0)] = c(2.0 * SCHULER_W2);
        f[(2, 2)] = c(-1.0 / self.tau);
        f
    }
    fn g(&self, _: &()) -> SMatrix<T, 4, 2> {
        let mut g = SMatrix::<T, 4, 2>::zeros();
        g[(1, 0)] = T::one();
        g[(2, 1)] = T::one();
        g
    }
    fn qc(&self, _: &()) -> SpectralDensity<T, 2> {
        SpectralDensity::Diagonal(SVector::<T, 2>::new(c(self.q_accel), c(self.q_bias)))
    }
}

/// The baro measurement `m_B = h_INS - h_B` of eq. 4; the operating point is the height `h`
/// used in `H` (the INS height).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaroMeasurement {
    /// Noise variance `σ_B²`.
    pub r: f64,
}

impl BaroMeasurement {
    /// From the barometer parameters.
    pub fn new(baro: &Barometer) -> Self {
        Self {
            r: baro.noise_sigma.powi(2),
        }
    }
}

impl<T: Scalar> MeasurementModel<T, 4, 1> for BaroMeasurement {
    type Op = T;
    fn h(&self, h: &T) -> SMatrix<T, 1, 4> {
        SMatrix::<T, 1, 4>::new(T::one(), T::zero(), -T::one(), -*h)
    }
    fn r(&self, _: &T) -> SMatrix<T, 1, 1> {
        Matrix1::new(c(self.r))
    }
}

/// A GPS altitude measurement `m = h_nav - h_GPS = δh + v` for an `N`-state filter whose first
/// state is `δh` (eq. 5 and eq. 8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsMeasurement {
    /// Noise variance `σ_GPS²`.
    pub r: f64,
}

impl GpsMeasurement {
    /// From the GPS parameters.
    pub fn new(gps: &Gps) -> Self {
        Self {
            r: gps.noise_sigma.powi(2),
        }
    }
}

impl<T: Scalar, const N: usize> MeasurementModel<T, N, 1> for GpsMeasurement {
    type Op = ();
    fn h(&self, _: &()) -> SMatrix<T, 1, N> {
        let mut h = SMatrix::<T, 1, N>::zeros();
        h[(0, 0)] = T::one();
        h
    }
    fn r(&self, _: &()) -> SMatrix<T, 1, 1> {
        Matrix1::new(c(self.r))
    }
}
