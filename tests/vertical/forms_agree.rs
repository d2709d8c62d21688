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

/// A declared feedforward variant is a forms-lab case under its own name, replayed through
/// the experiment's loop with its assembled model: seven states whose names reach the report,
/// and every form in f64 within the bound above of the double-double reference (the same
/// argument: `κ(P)` below 1e9, so `64 ε κ ≈ 1.4e-5`).
#[test]
fn a_declared_feedforward_variant_is_a_lab_case_with_its_state_names() {
    use kestrel::lab::{Config, Precision};
    use kestrel::vertical::VariantSpec;
    let mut sc = Scenario::from_toml(include_str!("../../scenarios/radar.toml")).unwrap();
    sc.variant.push(VariantSpec {
        name: "proposed-radar-ff".into(),
        sensors: vec!["gps".into(), "radar".into()],
        ..kestrel::vertical::Variant::ProposedFeedforward.spec()
    });
    sc.run.variants = vec!["proposed-feedback".into(), "proposed-radar-ff".into()];
    sc.run.duration = 60.0;
    sc.run.windows = vec![[0.0, 60.0]];
    sc.trajectory.truncate(1);
    let r = sc.resolve().unwrap();
    let cfg = Config {
        precisions: vec![Precision::F64],
        ..Config::default()
    };
    let cases = kestrel::vertical::forms::cases(&r, &cfg, |_| true).unwrap();
    // The feedback variant is not a fixed problem; the declared one is the only case.
    assert_eq!(cases.len(), 1);
    assert_eq!(cases[0].id, "proposed-radar-ff");
    let report = &cases[0].points[0].report;
    assert_eq!((report.n, report.epochs), (7, 601));
    let names = [
        "δh",
        "δv",
        "δa",
        "baro.bias",
        "baro.scale",
        "radar.bias",
        "radar.scale",
    ];
    let tol = 64.0 * f64::EPSILON * 1e9;
    assert!(!report.rows.is_empty());
    for row in &report.rows {
        assert!(row.failure.is_none(), "{}: {:?}", row.label(), row.failure);
        assert!(row.max_rel_p < tol, "{}: {}", row.label(), row.max_rel_p);
        let (state, _) = row.worst_variance.as_ref().unwrap();
        assert!(names.contains(&state.as_str()), "{}: {state}", row.label());
    }
}

/// The lab's `paper-conventional` case (f64) of the paper's scenario as `edit` changes it,
/// over the first 30 s of trajectory I. The recording flight runs no filter, so whatever the
/// forms do with the problem, it is recorded.
fn paper_conventional_case(edit: impl FnOnce(&mut Scenario)) -> kestrel::lab::CaseReport {
    use kestrel::lab::{Config, Precision};
    let mut sc = Scenario::paper();
    edit(&mut sc);
    sc.run.duration = 30.0;
    sc.run.windows = vec![[0.0, 30.0]];
    sc.trajectory.truncate(1);
    let r = sc.resolve().unwrap();
    let cfg = Config {
        precisions: vec![Precision::F64],
        ..Config::default()
    };
    let mut cases = kestrel::vertical::forms::cases(&r, &cfg, |id| id == "paper-conventional")
        .expect("recorded whatever the forms do");
    assert_eq!(cases.len(), 1);
    let case = cases.remove(0);
    assert_eq!(case.points[0].report.epochs, 301);
    case
}

/// A scenario on which some forms fail is still a lab case: the recording flight runs no
/// filter (a feedforward variant's inputs do not depend on one), so the lab reports each
/// form's verdict instead of stopping at the first form that fails.
///
/// The case: a height prior of σ = 1e30 m. The epoch-0 updates (barometer, GPS with σ = 15 m)
/// must bring a 1e60 m² variance down to a few hundred m²; a covariance form forms that by
/// subtraction with a rounding of about ε·1e60 ≈ 2e44 m², so the conventional and Joseph
/// forms must refuse, while the UD and square-root forms carry the prior's square root
/// (1e30) and complete. Every configuration must either refuse or be flagged by its health
/// verdict: with a 1e30 m residual, f64's rounding of the state alone (ε·1e30 m) is far
/// beyond the posterior σ.
#[test]
fn a_scenario_some_forms_fail_on_is_still_a_lab_case() {
    let case = paper_conventional_case(|sc| sc.initial.height_sigma = 1e30);
    let report = &case.points[0].report;
    for row in &report.rows {
        let covariance = row.form == "conventional" || row.form == "joseph";
        if covariance {
            assert!(
                row.failure.is_some(),
                "{} took a 1e60 cancellation",
                row.label()
            );
        }
        if row.form == "ud" || row.form == "sqrt" {
            assert!(row.failure.is_none(), "{}: {:?}", row.label(), row.failure);
        }
        assert!(
            row.failure.is_some() || row.flag.is_some(),
            "{} is wrong by {:.1e} σ and not flagged",
            row.label(),
            row.max_x_sigma
        );
    }
    // Astronomical figures are shown in exponent notation, not as fifty digits.
    let md = case.markdown();
    assert!(!md.contains("0000000000"), "{md}");
    // A configuration whose verdict turned failing is shown failing, also when it turned
    // degraded earlier within the same epoch (the square-root form here: degraded after the
    // barometer, failing after the GPS update at epoch 0).
    let mut failing_at_its_first_flag = 0;
    for row in &report.rows {
        let Some(ff) = &row.failing_flag else {
            continue;
        };
        let cells = format!("| {} | {} | {} |", row.form, row.mode, row.precision);
        let line = md.lines().find(|l| l.starts_with(&cells)).unwrap();
        assert!(line.contains(&format!("failing @ {}", ff.epoch)), "{line}");
        if row.flag.as_ref().is_some_and(|f| f.epoch == ff.epoch) {
            failing_at_its_first_flag += 1;
        }
    }
    assert!(failing_at_its_first_flag > 0, "{md}");
}

/// The scenario's own form does not decide whether the lab can record it: with the
/// information form chosen and a barometer scale factor of σ = 1e-300 (a variance that
/// underflows to an exact zero, which that form refuses as a prior), the case is still
/// recorded, the information form's row is its refusal, and every other form runs.
#[test]
fn the_scenarios_form_does_not_stop_the_recording() {
    let case = paper_conventional_case(|sc| {
        sc.run.form = "srif".into();
        sc.sensor[0].scale_sigma = Some(1e-300);
    });
    let report = &case.points[0].report;
    for row in &report.rows {
        let refused = row
            .failure
            .as_ref()
            .is_some_and(|f| f.error.starts_with("prior refused"));
        assert_eq!(
            refused,
            row.form == "srif",
            "{}: {:?}",
            row.label(),
            row.failure
        );
    }
}
