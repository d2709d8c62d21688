//! Chi-square distribution: CDF and quantiles, for gating and consistency bounds.
//!
//! `F(x; k) = P(k/2, x/2)`, the regularised lower incomplete gamma function, evaluated by its
//! power series for `x < a + 1` and by Lentz's continued fraction otherwise (Press et al.,
//! *Numerical Recipes*, 3rd ed., §6.2). `ln Γ` by the Lanczos approximation (g = 7, 9 terms,
//! relative error below 1e-15). Quantiles by bisection on the CDF, memoised per thread: a
//! Monte Carlo study asks for the same few quantiles once per run.

use crate::error::CoreError;

fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const COEF: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1-x) = π / sin(πx).
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = COEF[0];
    let t = x + G + 0.5;
    for (i, c) in COEF.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularised lower incomplete gamma `P(a, x)`.
fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let gln = ln_gamma(a);
    if x < a + 1.0 {
        let mut ap = a;
        let mut sum = 1.0 / a;
        let mut del = sum;
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (sum.ln() - x + a * x.ln() - gln).exp().min(1.0)
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut cc = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            cc = b + an / cc;
            if cc.abs() < tiny {
                cc = tiny;
            }
            d = 1.0 / d;
            let del = d * cc;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (1.0 - (-x + a * x.ln() - gln).exp() * h).max(0.0)
    }
}

/// Chi-square CDF with `k` degrees of freedom (`k > 0`, not necessarily an integer).
pub fn chi_square_cdf(k: f64, x: f64) -> f64 {
    gamma_p(0.5 * k, 0.5 * x)
}

/// Chi-square quantile: the `x` with `F(x; k) = p`, for `0 < p < 1`, `k > 0`.
///
/// # Errors
///
/// [`CoreError::InvalidParameter`] for `k` not positive and finite, or `p` outside `(0, 1)`.
pub fn chi_square_quantile(k: f64, p: f64) -> Result<f64, CoreError> {
    if !(k.is_finite() && k > 0.0) {
        return Err(CoreError::InvalidParameter {
            name: "degrees of freedom",
            reason: "must be finite and > 0",
        });
    }
    if !(p > 0.0 && p < 1.0) {
        return Err(CoreError::InvalidParameter {
            name: "probability",
            reason: "must lie in (0, 1)",
        });
    }
    let key = (k.to_bits(), p.to_bits());
    if let Some(x) = QUANTILES.with_borrow(|m| m.iter().find(|(q, _)| *q == key).map(|e| e.1)) {
        return Ok(x);
    }
    let x = bisect_quantile(k, p);
    QUANTILES.with_borrow_mut(|m| {
        if m.len() < MEMO_CAPACITY {
            m.push((key, x));
        }
    });
    Ok(x)
}

/// At most this many `(k, p)` pairs are memoised per thread; later ones are computed each time.
const MEMO_CAPACITY: usize = 32;

std::thread_local! {
    /// The quantiles computed so far on this thread, by the bits of `(k, p)`. The quantile is a
    /// pure function of them, so a memoised value is the value computed again, to the bit.
    static QUANTILES: std::cell::RefCell<Vec<((u64, u64), f64)>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// The bisection of [`chi_square_quantile`], for valid `k` and `p`.
fn bisect_quantile(k: f64, p: f64) -> f64 {
    // Bracket [lo, hi] with F(lo) <= p <= F(hi), then bisect; 200 halvings of a bracket of
    // width below 1e4 k reach the f64 resolution.
    let (mut lo, mut hi) = (0.0, k.max(1.0));
    while chi_square_cdf(k, hi) < p {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi_square_cdf(k, mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 4.0 * f64::EPSILON * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn published_quantiles() {
        // Abramowitz & Stegun Table 26.8 / any chi-square table, 3-4 significant digits shown,
        // so the comparison tolerance is half a unit in the last published place.
        assert!((chi_square_quantile(1.0, 0.95).unwrap() - 3.841).abs() < 5e-4);
        assert!((chi_square_quantile(2.0, 0.95).unwrap() - 5.991).abs() < 5e-4);
        assert!((chi_square_quantile(10.0, 0.025).unwrap() - 3.247).abs() < 5e-4);
        assert!((chi_square_quantile(100.0, 0.975).unwrap() - 129.561).abs() < 5e-4);
        assert!((chi_square_quantile(100.0, 0.025).unwrap() - 74.222).abs() < 5e-4);
        // k = 2 has the closed form F(x) = 1 - e^{-x/2}.
        for x in [0.1, 1.0, 5.0, 30.0] {
            assert!((chi_square_cdf(2.0, x) - (1.0 - (-x / 2.0f64).exp())).abs() < 1e-14);
        }
        assert!(chi_square_quantile(0.0, 0.5).is_err());
        assert!(chi_square_quantile(3.0, 1.0).is_err());
    }

    #[test]
    fn memoised_quantiles_are_the_bisections_bits_past_the_memos_capacity() {
        // Twice as many pairs as the memo holds, each asked for twice: the first ask fills the
        // memo (or finds it full), the second reads it (or computes again). Both must be the
        // bisection's value to the bit, and the memo must stop at its capacity.
        let pairs: Vec<(f64, f64)> = (1..=2 * MEMO_CAPACITY)
            .map(|i| {
                (
                    i as f64 * 0.75,
                    0.01 + 0.97 * (i as f64 / (2 * MEMO_CAPACITY) as f64),
                )
            })
            .collect();
        for _ in 0..2 {
            for &(k, p) in &pairs {
                let got = chi_square_quantile(k, p).unwrap();
                assert_eq!(
                    got.to_bits(),
                    bisect_quantile(k, p).to_bits(),
                    "k = {k}, p = {p}"
                );
            }
        }
        assert_eq!(QUANTILES.with_borrow(Vec::len), MEMO_CAPACITY);
        // A refused pair is never memoised.
        assert!(chi_square_quantile(f64::NAN, 0.5).is_err());
    }
}
