//! Consistency tests of a filter: NEES/ANEES and NIS bounds, innovation whiteness.
//!
//! - ANEES over `N` Monte Carlo runs of an `n`-state filter: `N · ANEES ~ χ²(N n)`, so the
//!   two-sided `1-α` band is `[χ²_{Nn}(α/2), χ²_{Nn}(1-α/2)] / N` (e.g. `n = 2`, `N = 50`,
//!   95%: [1.484, 2.591]). The same formula with the measurement dimension bounds the average
//!   NIS, and with `N = K` steps the time-averaged NIS of a single run.
//!   Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking and Navigation*
//!   (2001), §5.4.
//! - Whiteness: the normalised time-averaged autocorrelation at lag `j`,
//!   `ρ(j) = Σ_k ν_k ν_{k+j} / sqrt(Σ_k ν_k² Σ_k ν_{k+j}²)`, is approximately `N(0, 1/K)` for a
//!   white sequence of length `K`: bounds `±1.96/sqrt(K)` at 95% (Bar-Shalom et al. §5.4.2);
//!   and the Ljung-Box portmanteau `Q = K (K+2) Σ_{j=1}^{h} r_j² / (K - j)` over `h` lags,
//!   `~ χ²(h)` (Ljung & Box, Biometrika 65, 1978), with the sample autocorrelations `r_j` of
//!   the mean-removed sequence.

use kestrel_core::stats::chi_square_quantile;
use serde::Serialize;

use crate::error::AnalysisError;

/// A test's statistic, its acceptance region and the verdict.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TestResult {
    /// The statistic.
    pub statistic: f64,
    /// Lower bound of the acceptance region.
    pub lower: f64,
    /// Upper bound of the acceptance region.
    pub upper: f64,
    /// Whether the statistic lies in the acceptance region.
    pub pass: bool,
}

impl TestResult {
    fn new(statistic: f64, lower: f64, upper: f64) -> Self {
        Self {
            statistic,
            lower,
            upper,
            pass: statistic >= lower && statistic <= upper,
        }
    }
}

fn check_alpha(alpha: f64) -> Result<(), AnalysisError> {
    if alpha > 0.0 && alpha < 1.0 {
        Ok(())
    } else {
        Err(AnalysisError::InvalidParameter {
            name: "alpha",
            reason: "must lie in (0, 1)",
        })
    }
}

/// Two-sided `1-α` bounds of the average of `count` independent `χ²(dof)` values.
///
/// # Errors
///
/// [`AnalysisError::InvalidParameter`] for `dof = 0`, `count = 0` or `alpha` outside `(0, 1)`.
pub fn average_chi_square_bounds(
    dof: usize,
    count: usize,
    alpha: f64,
) -> Result<(f64, f64), AnalysisError> {
    check_alpha(alpha)?;
    if dof == 0 || count == 0 {
        return Err(AnalysisError::InvalidParameter {
            name: "dof/count",
            reason: "must be >= 1",
        });
    }
    let k = (dof * count) as f64;
    let q = |p| {
        chi_square_quantile(k, p).map_err(|_| AnalysisError::InvalidParameter {
            name: "alpha",
            reason: "quantile failed",
        })
    };
    Ok((
        q(alpha / 2.0)? / count as f64,
        q(1.0 - alpha / 2.0)? / count as f64,
    ))
}

/// ANEES test: `values` are the NEES of `N` runs at one epoch of an `n`-state filter.
///
/// # Errors
///
/// As [`average_chi_square_bounds`] with `count` the number of values (so no values is
/// [`AnalysisError::InvalidParameter`]); [`AnalysisError::NonFinite`] for a value that is not
/// finite.
pub fn anees(values: &[f64], dof: usize, alpha: f64) -> Result<TestResult, AnalysisError> {
    let (lo, hi) = average_chi_square_bounds(dof, values.len(), alpha)?;
    let mean = finite_mean(values, "NEES values")?;
    Ok(TestResult::new(mean, lo, hi))
}

/// Time-averaged NIS test of one run: `values` are the NIS of `K` updates of dimension `m`.
///
/// # Errors
///
/// As [`anees`].
pub fn time_averaged_nis(
    values: &[f64],
    dim: usize,
    alpha: f64,
) -> Result<TestResult, AnalysisError> {
    let (lo, hi) = average_chi_square_bounds(dim, values.len(), alpha)?;
    let mean = finite_mean(values, "NIS values")?;
    Ok(TestResult::new(mean, lo, hi))
}

fn finite_mean(v: &[f64], what: &'static str) -> Result<f64, AnalysisError> {
    if v.is_empty() {
        return Err(AnalysisError::Empty {
            what,
            need: 1,
            got: 0,
        });
    }
    if !v.iter().all(|x| x.is_finite()) {
        return Err(AnalysisError::NonFinite { what });
    }
    Ok(v.iter().sum::<f64>() / v.len() as f64)
}

/// The normalised time-averaged autocorrelation of a scalar innovation sequence at `lag`,
/// tested against `±z/sqrt(K)` with `z` the two-sided normal quantile of `α` (1.96 at 5%).
///
/// # Errors
///
/// [`AnalysisError::InvalidParameter`] for `alpha` outside `(0, 1)` or a sequence of zero
/// variance; [`AnalysisError::Empty`] for `lag = 0` or a sequence of at most `lag + 1` values;
/// [`AnalysisError::NonFinite`] for a value that is not finite.
pub fn autocorrelation_test(
    nu: &[f64],
    lag: usize,
    alpha: f64,
) -> Result<TestResult, AnalysisError> {
    check_alpha(alpha)?;
    if lag == 0 || nu.len() <= lag + 1 {
        return Err(AnalysisError::Empty {
            what: "innovation sequence (length must exceed lag + 1, lag >= 1)",
            need: lag + 2,
            got: nu.len(),
        });
    }
    if !nu.iter().all(|x| x.is_finite()) {
        return Err(AnalysisError::NonFinite {
            what: "innovations",
        });
    }
    let k = nu.len() - lag;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for i in 0..k {
        sxy += nu[i] * nu[i + lag];
        sxx += nu[i] * nu[i];
        syy += nu[i + lag] * nu[i + lag];
    }
    if !(sxx > 0.0 && syy > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "innovations",
            reason: "a sequence of zero variance has no autocorrelation",
        });
    }
    let rho = sxy / (sxx * syy).sqrt();
    // Two-sided normal quantile from the χ²(1) quantile: z = sqrt(χ²_1(1-α)).
    let z = chi_square_quantile(1.0, 1.0 - alpha)
        .map_err(|_| AnalysisError::InvalidParameter {
            name: "alpha",
            reason: "quantile failed",
        })?
        .sqrt();
    let b = z / (k as f64).sqrt();
    Ok(TestResult::new(rho, -b, b))
}

/// The Ljung-Box test over lags `1..=h` (upper-tail χ²(h) at level `α`).
///
/// # Errors
///
/// [`AnalysisError::InvalidParameter`] for `alpha` outside `(0, 1)` or a constant sequence;
/// [`AnalysisError::Empty`] for `h = 0` or a sequence of at most `h + 1` values;
/// [`AnalysisError::NonFinite`] for a value that is not finite.
pub fn ljung_box(nu: &[f64], h: usize, alpha: f64) -> Result<TestResult, AnalysisError> {
    check_alpha(alpha)?;
    let k = nu.len();
    if h == 0 || k <= h + 1 {
        return Err(AnalysisError::Empty {
            what: "innovation sequence (length must exceed h + 1, h >= 1)",
            need: h + 2,
            got: k,
        });
    }
    let mean = finite_mean(nu, "innovations")?;
    let c0: f64 = nu.iter().map(|x| (x - mean).powi(2)).sum();
    if c0 <= 0.0 {
        return Err(AnalysisError::InvalidParameter {
            name: "innovations",
            reason: "sequence is constant",
        });
    }
    let kf = k as f64;
    let mut q = 0.0;
    for j in 1..=h {
        let cj: f64 = (0..k - j)
            .map(|i| (nu[i] - mean) * (nu[i + j] - mean))
            .sum();
        let r = cj / c0;
        q += r * r / (kf - j as f64);
    }
    q *= kf * (kf + 2.0);
    let upper = chi_square_quantile(h as f64, 1.0 - alpha).map_err(|_| {
        AnalysisError::InvalidParameter {
            name: "alpha",
            reason: "quantile failed",
        }
    })?;
    Ok(TestResult::new(q, 0.0, upper))
}
