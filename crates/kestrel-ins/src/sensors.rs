//! Sensor error models (paper eq. 2 and table 1), each both a seeded truth simulator and the
//! parameter source of the filter-side models.
//!
//! - Barometer: `h_B = h_T + B + S h_T + v_B`, `Ḃ = -B/τ + w`, `Ṡ = 0`, `v_B` white per sample.
//!   `w` has spectral density `q_w` (m²/s²·s); `B(0) ~ N(0, σ_B0²)`, `S ~ N(0, σ_S²)`.
//! - GPS altitude: `h_GPS = h_T + v_GPS`, white per sample.
//! - Accelerometer: `f_meas = f + b_a + n`, `n` white with spectral density `q_a`
//!   ((m/s²)²/Hz), so a sample over a step `Δt` has variance `q_a / Δt`; `b_a ~ N(0, σ_ba²)`
//!   (optional, 0 in the paper).
//!
//! Units of table 1 (our reading, see `docs/reproduction.md`): baro and GPS noise are 1σ per
//! sample; the Markov driving noise (0.01) and the accelerometer noise (0.005) are `σ` with
//! `q = σ²` per second.

use kestrel_core::noise::{GaussMarkov, ScalarProcess, white};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::InsError;

/// A standard deviation that may be zero ([`kestrel_core::check::sigma`]), named in the error.
///
/// # Errors
///
/// [`InsError::InvalidParameter`] naming `name`.
pub fn check_sigma(name: &'static str, v: f64) -> Result<(), InsError> {
    kestrel_core::check::sigma(v)
        .map(|_| ())
        .map_err(|reason| InsError::InvalidParameter { name, reason })
}

/// A standard deviation a filter divides by ([`kestrel_core::check::positive_sigma`]), named in
/// the error.
///
/// # Errors
///
/// [`InsError::InvalidParameter`] naming `name`.
pub fn check_positive_sigma(name: &'static str, v: f64) -> Result<(), InsError> {
    kestrel_core::check::positive_sigma(v)
        .map(|_| ())
        .map_err(|reason| InsError::InvalidParameter { name, reason })
}

/// Barometer error parameters (eq. 2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Barometer {
    /// White measurement noise, 1σ per sample, m.
    pub noise_sigma: f64,
    /// Correlation time of the bias, s.
    pub bias_tau: f64,
    /// Driving noise `w` of the bias: `σ` with spectral density `q_w = σ²`, m²/s.
    pub bias_driving_sigma: f64,
    /// Initial bias, 1σ, m.
    pub bias_initial_sigma: f64,
    /// Scale-factor error, 1σ (dimensionless).
    pub scale_sigma: f64,
}

impl Default for Barometer {
    /// The paper's value (table 1).
    fn default() -> Self {
        Self::paper()
    }
}

impl Barometer {
    /// Table 1: 3 m noise, τ = 100 s, driving 0.01, initial bias 10 m, scale factor 0.01.
    pub fn paper() -> Self {
        Self {
            noise_sigma: 3.0,
            bias_tau: 100.0,
            bias_driving_sigma: 0.01,
            bias_initial_sigma: 10.0,
            scale_sigma: 0.01,
        }
    }

    /// Validates the parameters.
    ///
    /// # Errors
    ///
    /// [`InsError::InvalidParameter`] naming the first field that is negative, not finite, or
    /// (for a time constant or a noise that a filter divides by) not positive.
    pub fn validate(&self) -> Result<(), InsError> {
        check_sigma("baro.noise_sigma", self.noise_sigma)?;
        check_sigma("baro.bias_driving_sigma", self.bias_driving_sigma)?;
        check_sigma("baro.bias_initial_sigma", self.bias_initial_sigma)?;
        check_sigma("baro.scale_sigma", self.scale_sigma)?;
        kestrel_core::check::positive(self.bias_tau).map_err(|reason| {
            InsError::InvalidParameter {
                name: "baro.bias_tau",
                reason,
            }
        })?;
        Ok(())
    }

    /// The bias as a Gauss-Markov process.
    ///
    /// # Errors
    ///
    /// [`InsError::InvalidParameter`] for a time constant that is not positive or a driving
    /// noise that is negative or not finite.
    pub fn bias_process(&self) -> Result<GaussMarkov, InsError> {
        GaussMarkov::new(self.bias_tau, self.bias_driving_sigma.powi(2)).map_err(|_| {
            InsError::InvalidParameter {
                name: "baro.bias_tau/bias_driving_sigma",
                reason: "need τ > 0 and a finite driving sigma",
            }
        })
    }

    /// Draws the initial error state of one barometer.
    pub fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> BaroState {
        BaroState {
            bias: white(self.bias_initial_sigma, rng),
            scale: white(self.scale_sigma, rng),
        }
    }

    /// Advances the bias by `dt` with its process (from [`Barometer::bias_process`]; exact
    /// Gauss-Markov step).
    pub fn propagate<R: Rng + ?Sized>(
        process: &GaussMarkov,
        s: &mut BaroState,
        dt: f64,
        rng: &mut R,
    ) {
        s.bias = process.step(s.bias, dt, rng);
    }

    /// One measurement of the true height `h`.
    pub fn measure<R: Rng + ?Sized>(&self, s: &BaroState, h: f64, rng: &mut R) -> f64 {
        h + s.bias + s.scale * h + white(self.noise_sigma, rng)
    }
}

/// The error state of one simulated barometer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaroState {
    /// Bias `B`, m.
    pub bias: f64,
    /// Scale-factor error `S`.
    pub scale: f64,
}

/// GPS altitude error parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Gps {
    /// White noise, 1σ per sample, m.
    pub noise_sigma: f64,
}

impl Default for Gps {
    /// The paper's value (table 1).
    fn default() -> Self {
        Self::paper()
    }
}

impl Gps {
    /// Table 1: 15 m.
    pub fn paper() -> Self {
        Self { noise_sigma: 15.0 }
    }
    /// Validates the parameters. The noise must be positive: a filter cannot use a measurement with `R = 0`.
    ///
    /// # Errors
    ///
    /// [`InsError::InvalidParameter`] naming the first field that is negative, not finite, or
    /// (for a time constant or a noise that a filter divides by) not positive.
    pub fn validate(&self) -> Result<(), InsError> {
        check_positive_sigma("gps.noise_sigma", self.noise_sigma)
    }
    /// One measurement of the true height `h`.
    pub fn measure<R: Rng + ?Sized>(&self, h: f64, rng: &mut R) -> f64 {
        h + white(self.noise_sigma, rng)
    }
}

/// Accelerometer error parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Accelerometer {
    /// White noise `σ` with spectral density `q_a = σ²`, m/s²/√Hz.
    pub noise_sigma: f64,
    /// Random-constant bias, 1σ, m/s² (0: no bias, as in the paper).
    pub bias_sigma: f64,
}

impl Default for Accelerometer {
    /// The paper's value (table 1).
    fn default() -> Self {
        Self::paper()
    }
}

impl Accelerometer {
    /// Table 1: 0.005, no bias.
    pub fn paper() -> Self {
        Self {
            noise_sigma: 0.005,
            bias_sigma: 0.0,
        }
    }
    /// Validates the parameters.
    ///
    /// # Errors
    ///
    /// [`InsError::InvalidParameter`] naming the first field that is negative, not finite, or
    /// (for a time constant or a noise that a filter divides by) not positive.
    pub fn validate(&self) -> Result<(), InsError> {
        check_sigma("accel.noise_sigma", self.noise_sigma)?;
        check_sigma("accel.bias_sigma", self.bias_sigma)
    }
    /// Spectral density `q_a`.
    pub fn q(&self) -> f64 {
        self.noise_sigma * self.noise_sigma
    }
    /// Standard deviation of one noise sample averaged over a step `dt`: `sqrt(q_a / dt)`.
    pub fn sample_sigma(&self, dt: f64) -> f64 {
        (self.q() / dt).sqrt()
    }
}
