//! Statistical consistency with fixed seeds: the filters whose models are right predict
//! their own errors; the two whose models are knowingly wrong are shown to be inconsistent.
//!
//! 300 runs of trajectory II (the hardest manoeuvres), default seed.
//!
//! 1. The time-averaged ANEES lies in the two-sided 95% χ² band (derived in
//!    `kestrel_sim::stats`: conservative whatever the time correlation), and the RMS matches
//!    the predicted sigma.
//! 2. The share of epochs inside the per-epoch band. Epochs of one run are strongly correlated
//!    (the scale factor is a random constant, the bias has τ = 100 s), so the share over the
//!    epochs of the *same* runs is not binomial. We make it so: the 300 runs are split into 10
//!    disjoint groups of 30, each judged at its own epoch. The 10 group ANEES values are then
//!    independent and each exactly `χ²(30 n)/30` for a consistent filter, so the number inside
//!    their 95% bands is Binomial(10, 0.95): at least 8 of 10 with probability 98.8%.

use kestrel::core::stats::chi_square_quantile;
use kestrel::sim::{Experiment, RunRecord, SeedBank};
use kestrel::vertical::Scenario;
use kestrel::vertical::experiment::VerticalExperiment;
use kestrel::vertical::reproduce::simulate;
use kestrel::vertical::scenario::Resolved;

const CONSISTENT: [&str; 3] = [
    "conventional-feedback",
    "proposed-feedback",
    "proposed-feedforward-ekf",
];

/// The paper's scenario on trajectory II only, with 300 runs.
fn resolved() -> Resolved {
    let mut sc = Scenario::paper();
    sc.trajectory
        .retain(|t| t.preset.as_deref() == Some("paper-2"));
    super::with_runs(&sc, 300)
}

#[test]
fn time_averaged_anees_and_sigma_agree_for_consistent_filters() {
    let resolved = resolved();
    let results = simulate(&resolved, 0, |_, _, _| {}).unwrap();
    let summary = &results[0].summary;
    for c in &summary.consistency {
        if CONSISTENT.contains(&c.variant.as_str()) {
            assert!(
                c.inside,
                "{} [{}, {}]: ANEES {} outside {:?}",
                c.variant, c.start, c.end, c.time_averaged_anees, c.band
            );
            // The predicted sigma matches the RMS over the window. For a consistent filter the
            // window mean square and the window mean predicted variance have the same
            // expectation, so the ratio differs from 1 by Monte Carlo noise (3 of its standard
            // errors, rms_se/rms) and, for the proposed filter, by its model's known mismatch:
            // eq. 7 treats the baro error as continuous while the loop holds it for a baro
            // interval, a relative effect of K1 Δt_B / 2 = 0.6 · 0.1 / 2 = 3% (the same term
            // bounds `perturbation::proposed_model_eq7_matches_the_nonlinear_loop`). The
            // conventional filter's model has no such term. (Measured, 300 runs: at most 5.0%
            // against a 3-SE band of 8.4%; the proposed velocity after convergence is 1.23%
            // against a 3-SE band of 1.00%.)
            let mismatch = if c.variant.starts_with("proposed") {
                0.6 * 0.1 / 2.0
            } else {
                0.0
            };
            for ch in ["altitude", "velocity"] {
                let w = summary
                    .window_stats
                    .iter()
                    .find(|w| {
                        w.variant == c.variant
                            && w.channel == ch
                            && (w.start - c.start).abs() < 1e-9
                    })
                    .unwrap();
                let ratio = w.rms / w.predicted_sigma;
                assert!(
                    (ratio - 1.0).abs() <= 3.0 * w.rms_se / w.rms + mismatch,
                    "{} {ch} [{}, {}]: RMS/σ = {ratio}",
                    c.variant,
                    c.start,
                    c.end
                );
            }
        } else if c.start >= 300.0 {
            // conventional-feedforward (eq. 4 with the diverging INS height) and
            // proposed-feedforward (F(h) at the uncorrected loop height) carry the unmodelled
            // term S·δh: after convergence both are far outside the band.
            assert!(
                !c.inside && c.time_averaged_anees > c.band.1,
                "{}: expected inconsistency, ANEES {}",
                c.variant,
                c.time_averaged_anees
            );
        }
    }
}

#[test]
fn independent_epochs_fall_in_the_per_epoch_band_as_the_binomial_law_allows() {
    let resolved = resolved();
    let x = VerticalExperiment::new(&resolved, 0).unwrap();
    let layout = x.layout();
    let (groups, per) = (10usize, 30usize);
    let epochs = layout.epochs();
    let mut sums = vec![vec![0.0; groups]; layout.variants.len()];
    for g in 0..groups {
        // Group g is judged at t_g = 30 + 57 g s (spread over the run, one epoch per group).
        let k = ((30.0 + 57.0 * g as f64) * 10.0) as usize;
        assert!(k < epochs);
        for r in 0..per {
            let mut rec = RunRecord::new(&layout);
            x.run(
                SeedBank {
                    master: resolved.scenario.run.seed,
                    run: (g * per + r) as u64,
                },
                &mut rec,
            )
            .unwrap();
            for (v, s) in sums.iter_mut().enumerate() {
                s[g] += rec.nees[v * epochs + k];
            }
        }
    }
    for (v, name) in layout.variants.iter().enumerate() {
        if !CONSISTENT.contains(&name.as_str()) {
            continue;
        }
        let n = layout.nees_dof[v] as f64 * per as f64;
        let (lo, hi) = (
            chi_square_quantile(n, 0.025).unwrap() / per as f64,
            chi_square_quantile(n, 0.975).unwrap() / per as f64,
        );
        let inside = sums[v]
            .iter()
            .filter(|s| (lo..=hi).contains(&(**s / per as f64)))
            .count();
        assert!(
            inside >= 8,
            "{name}: {inside}/10 independent epochs in [{lo:.3}, {hi:.3}]: {:?}",
            sums[v].iter().map(|s| s / per as f64).collect::<Vec<_>>()
        );
    }
}
