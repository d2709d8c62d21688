//! Observability of the paper's filters: the structural facts the analysis must find.

use kestrel::vertical::Scenario;
use kestrel::vertical::observability::{Config, along, at_height};

#[test]
fn scale_factor_is_unobservable_at_zero_height_and_observable_above() {
    let r = Scenario::paper().resolve().unwrap();
    // At h = 0 the baro error B + S h does not contain S: one null direction, exactly S.
    let a = at_height(&r, Config::ConventionalBaroGps, 0.0).unwrap();
    assert_eq!(a.report.rank, 3);
    assert!(
        (a.report.unobservable_basis[0][3] - 1.0).abs() < 1e-12,
        "{:?}",
        a.report.unobservable_basis
    );
    let a = at_height(&r, Config::ConventionalBaroGps, 1000.0).unwrap();
    assert_eq!(a.report.rank, 4);
    // GPS alone never sees the baro errors: B and S both unobservable (rank 2).
    assert_eq!(
        at_height(&r, Config::ConventionalGps, 1000.0)
            .unwrap()
            .report
            .rank,
        2
    );
    // The proposed filter sees B and S through the loop dynamics (F(h) couples them in).
    assert_eq!(
        at_height(&r, Config::ProposedGps, 1000.0)
            .unwrap()
            .report
            .rank,
        5
    );
}

#[test]
fn manoeuvres_separate_bias_and_scale_factor() {
    let r = Scenario::paper().resolve().unwrap();
    let level = along(&r, Config::ConventionalBaroGps, 0, 60.0).unwrap();
    let climbs = along(&r, Config::ConventionalBaroGps, 1, 60.0).unwrap();
    let rho_level = level.windows[3].rho_bias_scale.abs();
    // Window 60-120 s of trajectory II contains the first 1980 m climb.
    let rho_climb = climbs.windows[1].rho_bias_scale.abs();
    assert!(climbs.windows[1].height_change > 1000.0);
    assert!(
        rho_level > 0.9 && rho_climb < 0.5,
        "level {rho_level}, climb {rho_climb}"
    );
    // Identical windows give identical answers (the analysis is deterministic).
    assert_eq!(
        format!("{:?}", level.windows[0].gramian),
        format!("{:?}", level.windows[5].gramian)
    );
}

/// A trajectory index beyond the scenario's is a typed error, in the analysis and in the
/// experiment (it was an index panic).
#[test]
fn an_out_of_range_trajectory_is_an_error_not_a_panic() {
    let r = Scenario::paper().resolve().unwrap();
    let n = r.trajectories.len();
    assert!(along(&r, Config::ConventionalBaroGps, n, 60.0).is_err());
    assert!(matches!(
        kestrel::vertical::experiment::VerticalExperiment::new(&r, n),
        Err(kestrel::vertical::experiment::RunError::NoSuchTrajectory { index, count }) if index == n && count == n
    ));
}

/// The declared variants of `scenarios/radar.toml`, analysed on their assembled models: the
/// structural facts of the radar altimeter.
#[test]
fn declared_variants_are_analysed_with_their_state_names() {
    use kestrel::vertical::observability::variant_reports;
    let r = Scenario::from_toml(include_str!("../../scenarios/radar.toml"))
        .unwrap()
        .resolve()
        .unwrap();
    let reps = variant_reports(&r, &[0.0, 1000.0], 60.0, false).unwrap();
    assert_eq!(reps.len(), 4);
    let conv = &reps[0];
    assert_eq!(conv.variant, "conventional-radar");
    assert_eq!(
        conv.states,
        [
            "δh",
            "δv",
            "baro.bias",
            "baro.scale",
            "radar.bias",
            "radar.scale"
        ]
    );
    // At h = 0 (and terrain 0 at t = 0) both scale factors multiply a zero quantity: their
    // columns of H vanish and they are exactly the unobservable states; at 1000 m the model
    // is observable.
    assert_eq!(conv.at_heights[0].report.report.rank, 4);
    assert_eq!(
        conv.at_heights[0].report.unobservable,
        ["baro.scale", "radar.scale"]
    );
    assert_eq!(conv.at_heights[1].report.report.rank, 6);
    // Along trajectory II, the 120-180 s window is spent above 1500 m over the terrain: the
    // radar delivers nothing, its bias gains no information and its posterior sigma is its
    // prior (0.5 m; its Gauss-Markov process noise is not in the information), to rounding.
    let t2 = &conv.along[1];
    assert_eq!(t2.trajectory, "trajectory-2");
    let w = t2
        .windows
        .iter()
        .find(|w| (w.start - 120.0).abs() < 1e-6)
        .unwrap();
    let sigma = w.window.posterior_sigma[4];
    assert!(
        (sigma - 0.5).abs() < 1e-9,
        "radar.bias posterior sigma {sigma}"
    );
    // In the 0-60 s window at 1000 m it reads every epoch and its bias is better known.
    assert!(t2.windows[0].window.posterior_sigma[4] < 0.49);
}

/// Cumulative windows: the information `W_k` only grows (in the Loewner order), so every
/// state's posterior sigma `sqrt(diag((P0^-1 + W_k)^-1))` never increases from one window to
/// the next, to the rounding of the inverse (relative 1e-9 is far above it for these
/// condition numbers, 1e7 at most: κ ε ≈ 2e-9 on the variance, 1e-9 on the sigma).
#[test]
fn cumulative_windows_only_add_information() {
    use kestrel::vertical::observability::variant_reports;
    let r = Scenario::from_toml(include_str!("../../scenarios/radar.toml"))
        .unwrap()
        .resolve()
        .unwrap();
    let reps = variant_reports(&r, &[1000.0], 60.0, true).unwrap();
    for v in &reps {
        for t in &v.along {
            assert!(t.windows.iter().all(|w| w.start.abs() < 1e-12));
            for pair in t.windows.windows(2) {
                for (i, (a, b)) in pair[0]
                    .window
                    .posterior_sigma
                    .iter()
                    .zip(&pair[1].window.posterior_sigma)
                    .enumerate()
                {
                    assert!(
                        *b <= a * (1.0 + 1e-9),
                        "{} on {}: {} rose from {a} to {b}",
                        v.variant,
                        t.trajectory,
                        v.states[i]
                    );
                }
            }
        }
    }
}
