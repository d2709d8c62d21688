//! Scalar noise processes, usable both to build filter models and to simulate truth.
//!
//! | process | continuous model | exact discrete step over Δt |
//! |---|---|---|
//! | [`GaussMarkov`] (first order) | `ẋ = -x/τ + w`, `E[w w] = q δ` | `φ = e^{-Δt/τ}`, `q_d = (qτ/2)(1 - e^{-2Δt/τ})` |
//! | [`RandomWalk`] | `ẋ = w`, `E[w w] = q δ` | `φ = 1`, `q_d = q Δt` |
//! | [`RandomConstant`] | `ẋ = 0` | `φ = 1`, `q_d = 0` |
//!
//! The steady-state variance of the Gauss-Markov process is `qτ/2`. Reference: Brown & Hwang,
//! *Introduction to Random Signals and Applied Kalman Filtering*, 4th ed., §2.9 and §3.9;
//! Gelb, *Applied Optimal Estimation*, Table 3.8-1.
//!
//! Simulation uses an explicit `rand::Rng` passed by the caller: there is no global generator.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::CoreError;

/// A scalar linear noise process with an exact discrete form.
pub trait ScalarProcess {
    /// Continuous system coefficient `f` in `ẋ = f x + w`.
    fn f(&self) -> f64;
    /// Spectral density `q` of the driving noise `w`.
    fn q(&self) -> f64;
    /// Exact discrete transition `φ(Δt)`.
    fn phi(&self, dt: f64) -> f64;
    /// Exact discrete noise variance `q_d(Δt)`.
    fn qd(&self, dt: f64) -> f64;
    /// One exact simulation step: `x ← φ x + sqrt(q_d) n`, `n ~ N(0, 1)`.
    fn step<R: Rng + ?Sized>(&self, x: f64, dt: f64, rng: &mut R) -> f64 {
        let n: f64 = StandardNormal.sample(rng);
        self.phi(dt) * x + self.qd(dt).sqrt() * n
    }
}

fn positive(name: &'static str, v: f64) -> Result<f64, CoreError> {
    crate::check::positive(v).map_err(|reason| CoreError::InvalidParameter { name, reason })
}

fn non_negative(name: &'static str, v: f64) -> Result<f64, CoreError> {
    crate::check::non_negative(v).map_err(|reason| CoreError::InvalidParameter { name, reason })
}

/// First-order Gauss-Markov process `ẋ = -x/τ + w`, `E[w(t) w(s)] = q δ(t-s)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussMarkov {
    tau: f64,
    q: f64,
}

impl GaussMarkov {
    /// From the correlation time `τ` and the driving-noise spectral density `q`.
    ///
    /// # Errors
    ///
    /// [`CoreError::InvalidParameter`] for `tau` not positive and finite or `q` negative or not
    /// finite.
    pub fn new(tau: f64, q: f64) -> Result<Self, CoreError> {
        Ok(Self {
            tau: positive("tau", tau)?,
            q: non_negative("q", q)?,
        })
    }
    /// From `τ` and the steady-state standard deviation `σ` (`q = 2σ²/τ`).
    ///
    /// # Errors
    ///
    /// [`CoreError::InvalidParameter`] for `tau` not positive and finite or `sigma` negative or
    /// not finite.
    pub fn from_steady_state(tau: f64, sigma: f64) -> Result<Self, CoreError> {
        let tau = positive("tau", tau)?;
        let sigma = non_negative("sigma", sigma)?;
        Ok(Self {
            tau,
            q: 2.0 * sigma * sigma / tau,
        })
    }
    /// Correlation time `τ`.
    pub fn tau(&self) -> f64 {
        self.tau
    }
    /// Steady-state variance `qτ/2`.
    pub fn steady_state_variance(&self) -> f64 {
        0.5 * self.q * self.tau
    }
}

impl ScalarProcess for GaussMarkov {
    fn f(&self) -> f64 {
        -1.0 / self.tau
    }
    fn q(&self) -> f64 {
        self.q
    }
    fn phi(&self, dt: f64) -> f64 {
        (-dt / self.tau).exp()
    }
    fn qd(&self, dt: f64) -> f64 {
        // -expm1(-2Δt/τ) = 1 - e^{-2Δt/τ} without cancellation for small Δt/τ.
        0.5 * self.q * self.tau * (-(-2.0 * dt / self.tau).exp_m1())
    }
}

/// Random walk `ẋ = w`, `E[w(t) w(s)] = q δ(t-s)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomWalk {
    q: f64,
}

impl RandomWalk {
    /// From the spectral density `q` (units²/s).
    ///
    /// # Errors
    ///
    /// [`CoreError::InvalidParameter`] for `q` negative or not finite.
    pub fn new(q: f64) -> Result<Self, CoreError> {
        Ok(Self {
            q: non_negative("q", q)?,
        })
    }
}

impl ScalarProcess for RandomWalk {
    fn f(&self) -> f64 {
        0.0
    }
    fn q(&self) -> f64 {
        self.q
    }
    fn phi(&self, _dt: f64) -> f64 {
        1.0
    }
    fn qd(&self, dt: f64) -> f64 {
        self.q * dt
    }
}

/// Random constant `ẋ = 0`, drawn once from `N(0, σ²)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomConstant {
    sigma: f64,
}

impl RandomConstant {
    /// From the standard deviation of the initial draw.
    ///
    /// # Errors
    ///
    /// [`CoreError::InvalidParameter`] for `sigma` negative or not finite.
    pub fn new(sigma: f64) -> Result<Self, CoreError> {
        Ok(Self {
            sigma: non_negative("sigma", sigma)?,
        })
    }
    /// Standard deviation of the initial draw.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }
    /// Draws the constant.
    pub fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        let n: f64 = StandardNormal.sample(rng);
        self.sigma * n
    }
}

impl ScalarProcess for RandomConstant {
    fn f(&self) -> f64 {
        0.0
    }
    fn q(&self) -> f64 {
        0.0
    }
    fn phi(&self, _dt: f64) -> f64 {
        1.0
    }
    fn qd(&self, _dt: f64) -> f64 {
        0.0
    }
}

/// Draws `σ n`, `n ~ N(0, 1)`: white measurement noise of standard deviation `σ` per sample.
pub fn white<R: Rng + ?Sized>(sigma: f64, rng: &mut R) -> f64 {
    let n: f64 = StandardNormal.sample(rng);
    sigma * n
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn gauss_markov_discrete_form_matches_continuous_limit() {
        let gm = GaussMarkov::new(100.0, 1e-4).unwrap();
        // For Δt << τ, q_d → q Δt and φ → 1 - Δt/τ: relative error O(Δt/τ) = 1e-5 here.
        let dt = 1e-3;
        assert!((gm.qd(dt) / (1e-4 * dt) - 1.0).abs() < 2.0 * dt / 100.0);
        assert!((gm.phi(dt) - (1.0 - dt / 100.0)).abs() < (dt / 100.0f64).powi(2));
        // Over Δt → ∞ the variance reaches the steady state qτ/2.
        assert!((gm.qd(1e6) - gm.steady_state_variance()).abs() < 1e-15);
        assert!(GaussMarkov::new(0.0, 1.0).is_err());
        assert!(GaussMarkov::new(1.0, -1.0).is_err());
        assert!(GaussMarkov::new(f64::NAN, 1.0).is_err());
    }

    #[test]
    fn gauss_markov_simulation_has_steady_state_variance() {
        // 20_000 samples spaced 5τ apart are independent: the sample variance has relative
        // standard error sqrt(2/n) = 1%; allow 4 standard errors.
        let gm = GaussMarkov::from_steady_state(2.0, 3.0).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 20_000;
        let mut x = 0.0;
        let mut s2 = 0.0;
        for _ in 0..n {
            x = gm.step(x, 10.0, &mut rng);
            s2 += x * x;
        }
        let var = s2 / n as f64;
        assert!((var / 9.0 - 1.0).abs() < 4.0 * (2.0 / n as f64).sqrt());
    }
}
