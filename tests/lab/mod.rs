//! The forms lab: its reference against closed forms, its report on problems with known
//! answers, and the health verdict scored on the (reduced) catalogue.

use kestrel::filter::FormKind;
use kestrel::lab::catalogue::{Size, find};
use kestrel::lab::{Config, Precision, Problem, Score, Update, compare};
use kestrel_testkit::reference::RandomWalk;
use nalgebra::{Matrix1, Matrix2, Vector1, Vector2};

/// A scalar random walk `x ← x + w` (`q`), measured every epoch (`r`): the Riccati recursion
/// `P⁻ ← P⁺ + q`, `P⁺ = P⁻ r / (P⁻ + r)` converges to the closed form of
/// `RandomWalk::steady_state` at the rate `ρ = (r / (P⁻ + r))²` per epoch.
#[test]
fn the_lab_reaches_the_random_walk_steady_state_in_every_form() {
    let rw = RandomWalk {
        q: 1.0,
        r: 1.0,
        dt: 1.0,
    };
    let problem = Problem::<1, 1>::lti(
        Vector1::new(0.0),
        Matrix1::new(10.0),
        200,
        Matrix1::new(1.0),
        Matrix1::new(rw.q),
        move |k, u| {
            u.push(Update {
                h: Matrix1::new(1.0),
                r: Matrix1::new(rw.r),
                z: Vector1::new((k % 7) as f64 - 3.0),
            })
        },
    );
    let report = compare(&problem, &Config::default());
    assert!(report.reference_failure.is_none());
    // Each epoch rounds P at most c = 8 times by ε relative; the recursion damps an error by
    // ρ = (1 / 2.618)² = 0.146 per epoch, so the accumulated error is at most 8 ε / (1 - ρ)
    // < 10 ε relative to the reference (whose own error is below 1e-30).
    for row in &report.rows {
        let eps = kestrel::lab::epsilon_of(row.precision.parse::<Precision>().unwrap());
        assert!(row.failure.is_none(), "{}", row.label());
        assert_eq!(row.epochs_run, 200, "{}", row.label());
        assert!(
            row.max_rel_p <= 10.0 * eps,
            "{}: {:e}",
            row.label(),
            row.max_rel_p
        );
        assert_eq!(row.not_psd_epochs, 0, "{}", row.label());
        assert!(row.ns_per_epoch.is_some_and(|t| t > 0.0), "{}", row.label());
    }
    // Factored forms run once (sequential), covariance forms in both modes: 7 per precision.
    assert_eq!(report.rows.len(), 14);
}

/// The reference itself against the closed form: after 200 epochs the convergence error
/// `ρ^200` is far below rounding, so the reference's P⁺ equals the steady state to the
/// closed form's own f64 rounding (a square root and four operations: 8 ε).
#[test]
fn the_reference_is_the_closed_form() {
    use kestrel::core::{Dd, LinearSensor};
    use kestrel::filter::{AnyFilter, KalmanFilter, UpdateMode};
    let rw = RandomWalk {
        q: 1.0,
        r: 1.0,
        dt: 1.0,
    };
    let mut f = AnyFilter::<Dd, 1>::new(
        FormKind::SquareRoot,
        Vector1::new(Dd::ZERO),
        Matrix1::new(Dd::from(10.0)),
        UpdateMode::Sequential,
    )
    .unwrap();
    let step =
        kestrel::core::DiscreteStep::new(Matrix1::new(Dd::ONE), Matrix1::new(Dd::ONE)).unwrap();
    let sensor = LinearSensor {
        h: Matrix1::new(Dd::ONE),
        r: Matrix1::new(Dd::ONE),
    };
    for _ in 0..200 {
        f.predict(&step).unwrap();
        f.update(&sensor, &(), &Vector1::new(Dd::ZERO), None)
            .unwrap();
    }
    let (_, p_plus) = rw.steady_state();
    // Exactly: P⁺ = (√5 - 1) / 2.
    let exact = (Dd::from(5.0).sqrt() - Dd::ONE).ldexp(-1);
    let got = f.covariance()[(0, 0)];
    assert!(((got - exact).abs() / exact).hi() <= 64.0 * Dd::EPSILON.hi());
    assert!((got.hi() - p_plus).abs() <= 8.0 * f64::EPSILON * p_plus);
}

/// Grewal & Andrews at δ = 1e-9 in f64: the factored forms are within 1e-6 of the reference and
/// never refuse; each covariance-form configuration is refused with a typed error or flagged.
#[test]
fn grewal_andrews_at_1e_9_is_refused_or_flagged_by_the_covariance_forms() {
    let case = find("grewal-andrews").unwrap();
    let cfg = Config {
        precisions: vec![Precision::F64],
        ..Config::default()
    };
    let report = case.run(&cfg, Size::Reduced);
    let point = report
        .points
        .iter()
        .find(|p| p.value == Some(1e-9))
        .unwrap();
    for row in &point.report.rows {
        match row.form.as_str() {
            "ud" | "sqrt" => {
                assert!(row.failure.is_none(), "{}", row.label());
                assert!(
                    row.max_rel_p <= 1e-6,
                    "{}: {:e}",
                    row.label(),
                    row.max_rel_p
                );
            }
            _ => assert!(
                row.failure.is_some() || row.flag.is_some(),
                "{}: neither refused nor flagged",
                row.label()
            ),
        }
    }
}

/// Bad input gets the same verdict from every form: an indefinite prior is refused by each,
/// with the same typed error, and the report says so instead of numbers.
#[test]
fn an_indefinite_prior_is_refused_alike() {
    let problem = Problem::<2, 1>::lti(
        Vector2::zeros(),
        Matrix2::new(1.0, 2.0, 2.0, 1.0),
        10,
        Matrix2::identity(),
        Matrix2::identity() * 1e-3,
        |_, u| {
            u.push(Update {
                h: nalgebra::Matrix1x2::new(1.0, 0.0),
                r: Matrix1::new(1.0),
                z: Vector1::new(0.0),
            })
        },
    );
    let report = compare(&problem, &Config::default());
    let errors: Vec<&str> = report
        .rows
        .iter()
        .map(|r| {
            r.failure
                .as_ref()
                .map(|f| f.error.as_str())
                .unwrap_or("none")
        })
        .collect();
    assert!(
        errors.iter().all(|e| e.starts_with("prior refused")),
        "{errors:?}"
    );
    assert!(errors.windows(2).all(|w| w[0] == w[1]), "{errors:?}");
    assert!(report.rows.iter().all(|r| !r.has_results()));
}

/// A state known exactly (a zero prior variance that no noise reaches) is scored like any
/// other: the information form, which cannot hold infinite information, refuses the prior,
/// and that is its failure, flagged in time by the refusal; every other form keeps the zero
/// exactly, is compared along it exactly, and counts as accurate.
#[test]
fn a_state_known_exactly_is_scored() {
    let problem = Problem::<2, 1>::lti(
        Vector2::zeros(),
        Matrix2::new(1.0, 0.0, 0.0, 0.0),
        10,
        Matrix2::identity(),
        Matrix2::new(1e-3, 0.0, 0.0, 0.0),
        |_, u| {
            u.push(Update {
                h: nalgebra::Matrix1x2::new(1.0, 0.0),
                r: Matrix1::new(1.0),
                z: Vector1::new(0.5),
            })
        },
    );
    let cfg = Config {
        precisions: vec![Precision::F64],
        ..Config::default()
    };
    let report = compare(&problem, &cfg);
    let srif = report.rows.iter().find(|r| r.form == "srif").unwrap();
    assert!(
        srif.failure
            .as_ref()
            .is_some_and(|f| f.error.starts_with("prior refused")),
        "{srif:?}"
    );
    assert_eq!(srif.flagged_in_time(), Some(true));
    for row in report.rows.iter().filter(|r| r.form != "srif") {
        assert!(row.accurate(), "{}: {row:?}", row.label());
    }
    let refused = report.rows.iter().filter(|r| r.failure.is_some()).count();
    let report_rows = report.rows.len();
    let case = kestrel::lab::CaseReport {
        id: "zero-variance".into(),
        title: String::new(),
        source: String::new(),
        parameter: None,
        points: vec![kestrel::lab::report::Point {
            value: None,
            label: None,
            report,
        }],
    };
    let score = Score::of(&[case]);
    assert!(score.failing >= refused && refused >= 1, "{score:?}");
    assert_eq!(score.flagged_in_time, score.failing, "{score:?}");
    assert_eq!(score.accurate, report_rows - refused, "{score:?}");
}

/// The target for the health verdict, on the reduced catalogue CI runs: every failing
/// configuration (e_P above 1e-3, an indefinite P, a refusal) flagged in time, none that stays
/// within 1e-6 flagged as failing, and every configuration more than 1e-3 wrong in its worst
/// direction flagged in time too.
#[test]
fn the_health_verdict_scores_on_the_catalogue() {
    let cfg = Config::default();
    let cases: Vec<_> = kestrel::lab::catalogue()
        .iter()
        .map(|c| c.run(&cfg, Size::Reduced))
        .collect();
    let score = Score::of(&cases);
    assert!(
        score.failing > 0,
        "the catalogue must contain failures to score: {score:?}"
    );
    assert_eq!(score.flagged_in_time, score.failing, "{score:?}");
    assert_eq!(score.false_alarms, 0, "{score:?}");
    assert!(score.direction_failing > 0, "{score:?}");
    assert_eq!(
        score.direction_flagged_in_time, score.direction_failing,
        "{score:?}"
    );
}

use proptest::prelude::*;

proptest! {
    // A prior with κ near 1e10 is often indefinite once rounded to f32, and then refused by
    // the reference too: such cases are rejected (`prop_assume!`), hence the reject budget.
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64),
        max_global_rejects: 1 << 20,
        ..ProptestConfig::default()
    })]

    /// The health score beyond the catalogue: on random 3-state problems (priors with `κ` up to
    /// 1e10 and variances scaled over 12 decades, transitions `I + A` with `|A_ij| <= 0.2`,
    /// stable and unstable, measurement noise from 1e-8 to 1e2 against the prior, 150 epochs
    /// from a simulated truth), every configuration more than 1e-3 wrong (in `e_P`) is flagged
    /// at or before that epoch or refused, and none that stays within 1e-6 (in `e_P` and in
    /// its worst direction, positive semi-definite) is called failing, in f32 and f64.
    ///
    /// This test found the prior's verdict missing from the lab's record, a condition
    /// estimate `max D / min D` 30 times below `κ`, and a factor bound without the `4` of an
    /// epoch's two roundings; it holds on 4096 cases since. (Its problems have scalar
    /// measurements; the worst direction is held on the catalogue, whose batch updates it
    /// needed.)
    #[test]
    fn the_health_verdict_holds_on_random_problems(
        p0 in kestrel_testkit::strategies::spd::<3>(1e10, 1.0),
        scale in -6.0f64..6.0,
        phi in kestrel_testkit::strategies::transition::<3>(0.2),
        q in kestrel_testkit::strategies::spd::<3>(1e4, 1e-3),
        h in kestrel_testkit::strategies::measurement_row::<3>(),
        log_r in -8.0f64..2.0,
        seed in 0u64..1000,
    ) {
        let p0 = p0 * 10f64.powf(scale);
        let problem = Problem::<3, 1>::simulated(
            nalgebra::Vector3::zeros(), p0, 150, phi, q, h, Matrix1::new(10f64.powf(log_r)),
            |_| true, seed,
        ).unwrap();
        let report = compare(&problem, &Config { timing_epochs: 0, ..Config::default() });
        prop_assume!(report.reference_failure.is_none());
        flagged_in_time(&report, true)?;
    }

    /// The same score where the prior is far more certain than one step of process noise
    /// leaves the state: prior variances scaled by `10^-60 … 10^-8` against the process noise
    /// above (`1e-3` and below), in f64 (f32 cannot hold such a prior). The information form's
    /// time update forms what is left of that information by cancellation; it once kept only
    /// rounding there, a variance wrong by orders of magnitude reported `ok`, which this
    /// property fails on. Every form must be within 1e-3 of the reference, flagged in time,
    /// or refused.
    #[test]
    fn the_health_verdict_holds_when_the_prior_is_far_more_certain_than_the_process_noise(
        p0 in kestrel_testkit::strategies::spd::<3>(1e4, 1.0),
        scale in -60.0f64..-8.0,
        phi in kestrel_testkit::strategies::transition::<3>(0.2),
        q in kestrel_testkit::strategies::spd::<3>(1e4, 1e-3),
        h in kestrel_testkit::strategies::measurement_row::<3>(),
        log_r in -2.0f64..2.0,
        seed in 0u64..1000,
    ) {
        let p0 = p0 * 10f64.powf(scale);
        let problem = Problem::<3, 1>::simulated(
            nalgebra::Vector3::zeros(), p0, 20, phi, q, h, Matrix1::new(10f64.powf(log_r)),
            |_| true, seed,
        ).unwrap();
        let config = Config {
            timing_epochs: 0,
            precisions: vec![Precision::F64],
            ..Config::default()
        };
        let report = compare(&problem, &config);
        prop_assume!(report.reference_failure.is_none());
        flagged_in_time(&report, false)?;
    }
}

/// Every configuration of `report` more than 1e-3 wrong in `e_P` (Frobenius) is flagged at or
/// before its first such epoch (from the series: one point per epoch at these epoch counts)
/// or refused there; with `false_alarms`, none that stays within 1e-6 is called failing.
fn flagged_in_time(report: &kestrel::lab::Report, false_alarms: bool) -> Result<(), TestCaseError> {
    for row in &report.rows {
        let first = row.series.iter().find(|(_, e)| *e > 1e-3).map(|&(k, _)| k);
        let refused = row.failure.as_ref().map(|f| f.epoch);
        if let Some(k) = first.into_iter().chain(refused).min() {
            let in_time = refused == Some(k) || row.flag.as_ref().is_some_and(|f| f.epoch <= k);
            prop_assert!(in_time, "{} failed unflagged: {row:?}", row.label());
        }
        if false_alarms {
            prop_assert!(
                !row.false_alarm(),
                "{} within 1e-6 yet failing: {row:?}",
                row.label()
            );
        }
    }
    Ok(())
}

/// A diffuse prior: the information form holds it exactly (its reference is the same form in
/// `Dd`), the other forms through the substitute variance `V`, whose own error the lab reports.
///
/// Random walk `x ← x + w` (`q = 1`), measured every epoch (`r = 1`), `x` diffuse; the
/// substitute prior `V` gives, after the first update, `P⁺ = V r / (V + r)` against the
/// exact `r`: a relative error `r / (V + r)`, which the recursion then damps by
/// `ρ = (r / (P⁻ + r))² < 0.15` per epoch — so the substitute's `max e_P` is that first error
/// (to 1%), far above rounding for `V = 1e6`. The information form's error is rounding: each
/// epoch's reflections perturb its data by `γ = 8 (N + M) ε` relative (Higham Thm 19.4),
/// `2 γ` in `P` for `κ = 1`, accumulating at most `2 γ / (1 - ρ)`: below `40 ε`.
#[test]
fn a_diffuse_prior_is_exact_in_the_information_form_and_costs_the_others_their_substitute() {
    let v = 1e6;
    let problem = Problem::<1, 1>::lti(
        Vector1::new(5.0),
        Matrix1::new(0.0),
        50,
        Matrix1::new(1.0),
        Matrix1::new(1.0),
        |k, u| {
            u.push(Update {
                h: Matrix1::new(1.0),
                r: Matrix1::new(1.0),
                z: Vector1::new((k % 5) as f64 - 2.0),
            })
        },
    )
    .with_diffuse(&[0], v);
    let report = compare(&problem, &Config::default());
    assert!(report.reference_failure.is_none());
    assert!(
        report.reference.contains("information"),
        "{}",
        report.reference
    );
    for row in &report.rows {
        let eps = kestrel::lab::epsilon_of(row.precision.parse::<Precision>().unwrap());
        assert!(row.failure.is_none(), "{}", row.label());
        if row.form == "srif" {
            assert!(
                row.max_rel_p <= 40.0 * eps,
                "{}: {:e}",
                row.label(),
                row.max_rel_p
            );
        } else if row.precision == "f64" {
            let want = 1.0 / (v + 1.0);
            assert!(
                (row.max_rel_p - want).abs() <= 0.01 * want,
                "{}: {:e} against {want:e}",
                row.label(),
                row.max_rel_p
            );
        }
    }
}
