//! Every numerical form gives the same Monte Carlo result on the paper's problem.
//!
//! The forms differ only by rounding. Per step that perturbs the covariance by `c N ε κ(P)`
//! relative (Verhaegen & Van Dooren 1986); the Riccati recursion contracts, so the errors do
//! not accumulate beyond a few steps' worth. The vertical-channel covariances have `κ(P)`
//! below 1e9 (the scale-factor state: σ 1e-3 against metres), so we require agreement within
//! 64 ε · 1e9 ≈ 1.4e-5 relative on every window statistic (measured: 2e-13).

use kestrel::vertical::Scenario;
use kestrel::vertical::reproduce::simulate;

#[test]
fn every_form_gives_the_same_monte_carlo_result() {
    let window_rms = |form: &str| {
        let mut sc = Scenario::paper();
        sc.run.form = form.into();
        sc.run.duration = 120.0;
        sc.run.windows = vec![[0.0, 60.0], [60.0, 120.0]];
        sc.trajectory
            .retain(|t| t.preset.as_deref() == Some("paper-2"));
        let r = super::with_runs(&sc, 6);
        simulate(&r, 1, |_, _, _| {}).unwrap()[0]
            .summary
            .window_stats
            .iter()
            .map(|w| (w.rms, w.predicted_sigma))
            .collect::<Vec<_>>()
    };
    let reference = window_rms("joseph");
    let tol = 64.0 * f64::EPSILON * 1e9;
    for form in ["conventional", "ud", "sqrt"] {
        for ((a, sa), (b, sb)) in reference.iter().zip(window_rms(form)) {
            assert!((a - b).abs() <= tol * a.abs(), "{form}: RMS {a} vs {b}");
            if sa.is_finite() {
                assert!((sa - sb).abs() <= tol * sa.abs(), "{form}: σ {sa} vs {sb}");
            }
        }
    }
}
