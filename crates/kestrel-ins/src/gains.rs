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

use nalgebra::{Complex, DMatrix, Schur};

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
    kestrel_core::check::positive(v).map_err(|reason| InsError::InvalidParameter { name, reason })
}

impl LoopGains {
    /// Gains given directly (all finite; the loop must be stable: checked via its poles).
    ///
    /// # Errors
    ///
    /// [`InsError::InvalidParameter`] for a non-finite gain, [`InsError::UnstableLoop`] for a
    /// loop that is not stable ([`LoopGains::is_stable`]).
    pub fn new(k1: f64, k2: f64, k3: f64) -> Result<Self, InsError> {
        let g = Self { k1, k2, k3 };
        if ![k1, k2, k3].iter().all(|v| v.is_finite()) {
            return Err(InsError::InvalidParameter {
                name: "gains",
                reason: "must be finite",
            });
        }
        if !g.is_stable() {
            return Err(InsError::UnstableLoop { k1, k2, k3 });
        }
        Ok(g)
    }

    /// Gains placing every root at `-1/T` for the given loop order.
    ///
    /// # Errors
    ///
    /// [`InsError::InvalidParameter`] naming `time_constant` if `T` is not finite and
    /// positive, or so small that a gain (`1/T³` for the third-order loop) overflows.
    pub fn from_time_constant(order: LoopOrder, t: f64) -> Result<Self, InsError> {
        let t = finite_positive("time_constant", t)?;
        let g = match order {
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
        };
        if ![g.k1, g.k2, g.k3].iter().all(|v| v.is_finite()) {
            return Err(InsError::InvalidParameter {
                name: "time_constant",
                reason: "is so small that the gains overflow",
            });
        }
        Ok(g)
    }

    /// Gains from the closed-loop poles (2 for a second-order, 3 for a third-order loop).
    /// Complex poles must come in conjugate pairs; all must lie in the open left half plane.
    ///
    /// # Errors
    ///
    /// [`InsError::InvalidParameter`] naming `poles` for non-finite poles, poles outside the
    /// left half plane, the wrong count, unpaired complex poles, or poles so large that a
    /// gain overflows.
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
        if ![c2, c1, c0]
            .iter()
            .all(|c| c.re.is_finite() && c.im.is_finite())
        {
            return Err(InsError::InvalidParameter {
                name: "poles",
                reason: "are so large that the gains overflow",
            });
        }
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

    /// Whether the loop is stable, by the Routh-Hurwitz criterion on its characteristic
    /// polynomial `s³ + a s² + b s + c` (`a > 0`, `c > 0`, `a b > c`) or `s² + a s + b`
    /// (`a > 0`, `b > 0`): exact in the coefficients, with no iteration to fail.
    pub fn is_stable(&self) -> bool {
        let (a, b) = (self.k1, self.k2 - 2.0 * SCHULER_W2);
        match self.order() {
            LoopOrder::Third => a > 0.0 && self.k3 > 0.0 && a * b > self.k3,
            LoopOrder::Second => a > 0.0 && b > 0.0,
        }
    }

    /// Closed-loop poles: the roots of the characteristic polynomial, as the eigenvalues of
    /// its companion matrix scaled to unit size (`s = σ t`, `σ` the largest of `|c_k|^{1/k}`),
    /// by nalgebra's real Schur decomposition with a bounded number of QR iterations.
    ///
    /// The roots are then checked against the coefficients they must reproduce
    /// (`Σ p_i = -c_1`, `Σ_{i<j} p_i p_j = c_2`, `Π p_i = -c_3`), to a componentwise relative
    /// backward error: the roots returned are the exact roots of a polynomial whose every
    /// coefficient is within `256 ε` of the loop's, up to the rounding of the check itself
    /// (`256 ε` of the magnitudes it sums: `Σ |p_i|`, `Σ |p_i p_j|`, `Π |p_i|`). That holds for
    /// any well-scaled loop, multiple roots included (their roots move by `ε^{1/k}`, their
    /// coefficients do not). Gains of extreme dynamic range (a pole at `-1e300` next to poles
    /// at `-1`, whose small roots the scaled companion matrix cannot resolve) fail the check
    /// rather than return roots that are wrong.
    ///
    /// # Errors
    ///
    /// [`InsError::InvalidParameter`] naming `gains` if a gain is not finite, the iteration
    /// does not converge, or the roots fail the check.
    pub fn poles(&self) -> Result<Vec<Complex<f64>>, InsError> {
        /// Francis QR converges in a few iterations per eigenvalue; a thousand means it will not.
        const MAX_ITERATIONS: usize = 1000;
        let failed = InsError::InvalidParameter {
            name: "gains",
            reason: "the loop's poles cannot be computed accurately (non-finite or extreme gains)",
        };
        let coeffs = self.characteristic_polynomial();
        if !coeffs.iter().all(|v| v.is_finite()) {
            return Err(failed);
        }
        let c = &coeffs[1..];
        let sigma = c
            .iter()
            .enumerate()
            .map(|(k, v)| v.abs().powf(1.0 / (k + 1) as f64))
            .fold(0.0, f64::max);
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(failed);
        }
        // Coefficients of t^n + Σ (c_k / σ^k) t^(n-k).
        let scaled: Vec<f64> = c
            .iter()
            .enumerate()
            .map(|(k, v)| v / sigma.powi(k as i32 + 1))
            .collect();
        // The companion matrix of the scaled polynomial: its first row `-c_k / σ^k`, ones on
        // the subdiagonal.
        let n = scaled.len();
        let companion = DMatrix::from_fn(n, n, |i, j| {
            if i == 0 {
                -scaled[j]
            } else if i == j + 1 {
                1.0
            } else {
                0.0
            }
        });
        let roots: Vec<Complex<f64>> = Schur::try_new(companion, f64::EPSILON, MAX_ITERATIONS)
            .ok_or(failed.clone())?
            .complex_eigenvalues()
            .iter()
            .map(|t| t * sigma)
            .collect();
        if !roots.iter().all(|p| p.re.is_finite() && p.im.is_finite()) {
            return Err(failed);
        }
        // Elementary symmetric functions e_k of the roots, and the same of their magnitudes.
        let mut e = vec![Complex::new(1.0, 0.0)];
        let mut mag = vec![1.0];
        for p in &roots {
            let (prev, prev_mag) = (e.clone(), mag.clone());
            e.push(Complex::new(0.0, 0.0));
            mag.push(0.0);
            for k in 1..e.len() {
                e[k] = prev.get(k).copied().unwrap_or_default() + prev[k - 1] * p;
                mag[k] = prev_mag.get(k).copied().unwrap_or(0.0) + prev_mag[k - 1] * p.norm();
            }
        }
        let tol = 256.0 * f64::EPSILON;
        for (k, ck) in c.iter().enumerate() {
            // c_k = (-1)^k e_k.
            let sign = if k % 2 == 0 { -1.0 } else { 1.0 };
            let got = e[k + 1] * sign;
            let allowed = tol * (ck.abs() + mag[k + 1]);
            if !allowed.is_finite() || (got.re - ck).abs() > allowed || got.im.abs() > allowed {
                return Err(failed);
            }
        }
        Ok(roots)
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
        for p in g.poles().unwrap() {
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
        let mut got = g.poles().unwrap();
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
