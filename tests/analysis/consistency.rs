//! Consistency statistics: published chi-square bounds, and whiteness tests that accept
//! white sequences and reject a first-order Markov sequence at the expected rates.

use kestrel::analysis::consistency::{
    anees, autocorrelation_test, average_chi_square_bounds, ljung_box, time_averaged_nis,
};
use kestrel::core::noise::white;
use rand::SeedableRng;

#[test]
fn anees_bounds_match_bar_shalom() {
    // Bar-Shalom, Li & Kirubarajan (2001) §5.4: 2 states, 50 runs, 95%: [1.484, 2.591]
    // (3 decimals published: half a unit of the last place).
    let (lo, hi) = average_chi_square_bounds(2, 50, 0.05).unwrap();
    assert!(
        (lo - 1.484).abs() < 5e-4 && (hi - 2.591).abs() < 5e-4,
        "{lo} {hi}"
    );
    let t = anees(&[2.0; 50], 2, 0.05).unwrap();
    assert!(t.pass && (t.statistic - 2.0).abs() < 1e-15);
    assert!(!anees(&[3.0; 50], 2, 0.05).unwrap().pass);
    assert!(time_averaged_nis(&[1.0; 100], 1, 0.05).unwrap().pass);
    assert!(anees(&[], 2, 0.05).is_err());
    assert!(anees(&[f64::NAN], 2, 0.05).is_err());
    assert!(average_chi_square_bounds(2, 50, 1.5).is_err());
}

/// Rejection rates over `trials` seeded sequences of length `k`.
fn rejection_rates(phi: f64, trials: u64, k: usize) -> (f64, f64) {
    let (mut rej_ac, mut rej_lb) = (0, 0);
    for s in 0..trials {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1000 + s);
        let mut x = 0.0;
        let nu: Vec<f64> = (0..k)
            .map(|_| {
                x = phi * x + white(1.0, &mut rng);
                x
            })
            .collect();
        rej_ac += usize::from(!autocorrelation_test(&nu, 1, 0.05).unwrap().pass);
        rej_lb += usize::from(!ljung_box(&nu, 10, 0.05).unwrap().pass);
    }
    (rej_ac as f64 / trials as f64, rej_lb as f64 / trials as f64)
}

#[test]
fn whiteness_tests_have_their_size_and_power() {
    // White: the rejection rate estimates the test's size, 5%; over 1000 trials its binomial
    // SE is sqrt(0.05·0.95/1000) = 0.69%, so it lies in 5% ± 3.5 SE = [2.6%, 7.4%] (and the
    // asymptotic approximations at K = 400 are accurate to well within that).
    let (ac, lb) = rejection_rates(0.0, 1000, 400);
    assert!(
        (0.026..=0.074).contains(&ac),
        "autocorrelation test size {ac}"
    );
    assert!((0.026..=0.074).contains(&lb), "Ljung-Box size {lb}");
    // First-order Markov with φ = 0.3: ρ(1) = 0.3 against a bound of 1.96/√400 = 0.098, a
    // 6-sigma shift (sd 1/√K = 0.05): power ≈ 1. Require 99% of 1000 (binomial: the
    // expected power is above 0.9999).
    let (ac, lb) = rejection_rates(0.3, 1000, 400);
    assert!(ac >= 0.99, "autocorrelation test power {ac}");
    assert!(lb >= 0.99, "Ljung-Box power {lb}");
    assert!(autocorrelation_test(&[1.0, 2.0], 1, 0.05).is_err());
    assert!(ljung_box(&[1.0; 30], 5, 0.05).is_err());
}

/// A sequence of zero variance has no autocorrelation: a typed error, not a NaN statistic.
#[test]
fn a_zero_variance_sequence_is_refused_not_nan() {
    let zeros = vec![0.0; 50];
    assert!(matches!(
        autocorrelation_test(&zeros, 1, 0.05),
        Err(kestrel::analysis::AnalysisError::InvalidParameter { .. })
    ));
    assert!(matches!(
        ljung_box(&zeros, 5, 0.05),
        Err(kestrel::analysis::AnalysisError::InvalidParameter { .. })
    ));
}
