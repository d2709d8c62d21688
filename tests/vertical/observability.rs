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
