//! Gain design of the baro-inertial damping loops (paper eq. 1, fig. 1).
//!
//! The loop's error dynamics (eq. 6 with `δh_B = 0`) have the state matrix
//!
//! ```text
//!       [ -K1       1   0 ]
//!   A = [ 2ω_s²-K2  0  -1 ]      det(sI - A) = s³ + K1 s² + (K2 - 2ω_s²) s + K3
//!       [  K3       0   0 ]
//! ```
//!
//! (third order; the second-order loop drops `a` and `K3`: `s² + K1 s + (K2 - 2ω_s²)`).
//! Placing all roots at `-1/T` (Siouris 1993, §4.3) gives `K1 = 3/T`, `K2 = 3/T² + 2ω_s²`,
//! `K3 = 1/T³`; for `T = 5 s`: `0.6, 0.120003, 0.008`, the paper's values. Arbitrary poles `p_i`
//! give `K1 = -Σ p_i`, `K2 = Σ_{i<j} p_i p_j + 2ω_s²`, `K3 = -Π p_i`.

use nalgebra::{Complex, Matrix2, Matrix3};

use crate::constants::SCHULER_W2;
use crate::error::InsError;

/// Order of the damping loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoopOrder {
    /// Height and velocity feedback (`K1`, `K2`).
    Second,
    /// Height, velocity and compensator feedback (`K1`, `K2`, `K3`).
    Third,
}

/// Feedback gains of the damping loop.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoopGains {
    /// Height feedback gain, 1/s.
    pub k1: f64,
    /// Velocity feedback gain, 1/s².
    pub k2: f64,
    /// Compensator gain, 1/s³ (0 for the second-order loop).
    pub k3: f64,
}

fn finite_positive(name: &'static str, v: f64) -> Result<f64, InsError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(InsError::InvalidParameter {
            name,
            reason: "must be finite and > 0",
        })
    }
}

impl LoopGains {
    /// Gains given directly (all finite; the loop must be stable: checked via its poles).
    pub fn new(k1: f64, k2: f64, k3: f64) -> Result<Self, InsError> {
        let g = Self { k1, k2, k3 };
        if ![k1, k2, k3].iter().all(|v| v.is_finite()) {
            return Err(InsError::InvalidParameter {
                name: "gains",
                reason: "must be finite",
            });
        }
        if g.poles().iter().any(|p| p.re >= 0.0) {
            return Err(InsError::UnstableLoop { k1, k2, k3 });
        }
        Ok(g)
    }

    /// Gains placing every root at `-1/T` for the given loop order.
    pub fn from_time_constant(order: LoopOrder, t: f64) -> Result<Self, InsError> {
        let t = finite_positive("time_constant", t)?;
        Ok(match order {
            LoopOrder::Third => Self {
                k1: 3.0 / t,
                k2: 3.0 / (t * t) + 2.0 * SCHULER_W2,
                k3: 1.0 / (t * t * t),
            },
            LoopOrder::Second => Self {
                k1: 2.0 / t,
                k2: 1.0 / (t * t) + 2.0 * SCHULER_W2,
                k3: 0.0,
            },
        })
    }

    /// Gains from the closed-loop poles (2 for a second-order, 3 for a third-order loop).
    /// Complex poles must come in conjugate pairs; all must lie in the open left half plane.
    pub fn from_poles(poles: &[Complex<f64>]) -> Result<Self, InsError> {
        if !poles.iter().all(|p| p.re.is_finite() && p.im.is_finite()) {
            return Err(InsError::InvalidParameter {
                name: "poles",
                reason: "must be finite",
            });
        }
        if poles.iter().any(|p| p.re >= 0.0) {
            return Err(InsError::InvalidParameter {
                name: "poles",
                reason: "must have negative real parts",
            });
        }
        // Conjugate check: the product Π (s - p_i) must have real coefficients.
        let (c2, c1, c0) = match poles {
            [a, b] => {
                let (s, p) = (a + b, a * b);
                (Complex::new(0.0, 0.0), s, p)
            }
            [a, b, c] => (a + b + c, a * b + a * c + b * c, a * b * c),
            _ => {
                return Err(InsError::InvalidParameter {
                    name: "poles",
                    reason: "give 2 (second-order) or 3 (third-order) poles",
                });
            }
        };
        let scale = poles.iter().map(|p| p.norm()).fold(1.0, f64::max).powi(3);
        if [c2, c1, c0].iter().any(|c| c.im.abs() > 1e-12 * scale) {
            return Err(InsError::InvalidParameter {
                name: "poles",
                reason: "complex poles must come in conjugate pairs",
            });
        }
        Ok(if poles.len() == 2 {
            Self {
                k1: -c1.re,
                k2: c0.re + 2.0 * SCHULER_W2,
                k3: 0.0,
            }
        } else {
            Self {
                k1: -c2.re,
                k2: c1.re + 2.0 * SCHULER_W2,
                k3: -c0.re,
            }
        })
    }

    /// Loop order implied by the gains.
    pub fn order(&self) -> LoopOrder {
        if self.k3 == 0.0 {
            LoopOrder::Second
        } else {
            LoopOrder::Third
        }
    }

    /// Characteristic polynomial coefficients, highest power first (`[1, K1, K2-2ω_s², K3]`,
    /// or `[1, K1, K2-2ω_s²]` for the second-order loop).
    pub fn characteristic_polynomial(&self) -> Vec<f64> {
        match self.order() {
            LoopOrder::Third => vec![1.0, self.k1, self.k2 - 2.0 * SCHULER_W2, self.k3],
            LoopOrder::Second => vec![1.0, self.k1, self.k2 - 2.0 * SCHULER_W2],
        }
    }

    /// Closed-loop poles: eigenvalues of the loop's error-dynamics matrix.
    pub fn poles(&self) -> Vec<Complex<f64>> {
        let w2 = 2.0 * SCHULER_W2;
        match self.order() {
            LoopOrder::Third => {
                let a = Matrix3::new(
                    -self.k1,
                    1.0,
                    0.0,
                    w2 - self.k2,
                    0.0,
                    -1.0,
                    self.k3,
                    0.0,
                    0.0,
                );
                a.complex_eigenvalues().iter().copied().collect()
            }
            LoopOrder::Second => {
                let a = Matrix2::new(-self.k1, 1.0, w2 - self.k2, 0.0);
                a.complex_eigenvalues().iter().copied().collect()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_gains_from_five_seconds() {
        let g = LoopGains::from_time_constant(LoopOrder::Third, 5.0).unwrap();
        // The paper prints 0.6, 0.120003, 0.008 (6 significant digits for K2).
        assert!((g.k1 - 0.6).abs() < 1e-15);
        assert!((g.k2 - 0.120003).abs() < 5e-7);
        assert!((g.k3 - 0.008).abs() < 1e-15);
        // A triple root is ill-conditioned: perturbations of size ε move it by ε^{1/3} ≈ 6e-6
        // (relative to |p| = 0.2), so the computed poles lie within 1e-5 · 0.2 · 4 of -0.2.
        for p in g.poles() {
            assert!((p - Complex::new(-0.2, 0.0)).norm() < 8e-6, "{p}");
        }
    }

    #[test]
    fn poles_round_trip() {
        let poles = [
            Complex::new(-0.3, 0.2),
            Complex::new(-0.3, -0.2),
            Complex::new(-0.1, 0.0),
        ];
        let g = LoopGains::from_poles(&poles).unwrap();
        let mut got = g.poles();
        got.sort_by(|a, b| (a.re, a.im).partial_cmp(&(b.re, b.im)).unwrap());
        let mut want = poles.to_vec();
        want.sort_by(|a, b| (a.re, a.im).partial_cmp(&(b.re, b.im)).unwrap());
        for (a, b) in got.iter().zip(&want) {
            // Simple roots: the eigenvalue error is ε times the condition number (~10 here).
            assert!((a - b).norm() < 1e-12, "{a} vs {b}");
        }
        assert!(
            LoopGains::from_poles(&[
                Complex::new(-0.3, 0.2),
                Complex::new(-0.1, 0.0),
                Complex::new(-0.2, 0.0)
            ])
            .is_err()
        );
        assert!(LoopGains::from_poles(&[Complex::new(0.1, 0.0), Complex::new(-0.1, 0.0)]).is_err());
        assert!(LoopGains::new(0.6, 0.0, 0.008).is_err());
        assert!(LoopGains::from_time_constant(LoopOrder::Third, -1.0).is_err());
    }
}
