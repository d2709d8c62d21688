//! Parameter sweeps: keys address the scenario as it prints, the grid is the product of its
//! axes, every point is validated before any runs, and the points share their random numbers.

use kestrel::vertical::Scenario;
use kestrel::vertical::reproduce::{TrajectoryResult, simulate};
use kestrel::vertical::sweep::{self, Axis, SweepError};

/// The points of a one-axis sweep of [`short`] and their results.
fn sweep_of(axis: &str) -> (Vec<sweep::Point>, Vec<Vec<TrajectoryResult>>) {
    let points = sweep::points(
        &short(),
        sweep::grid(&[Axis::parse(axis).unwrap()]).unwrap(),
    )
    .unwrap();
    let results = points
        .iter()
        .map(|p| simulate(&p.scenario.resolve().unwrap(), 1, |_, _, _| {}).unwrap())
        .collect();
    (points, results)
}

fn short() -> Scenario {
    let mut sc = Scenario::paper();
    sc.run.runs = 6;
    sc.run.duration = 60.0;
    sc.run.windows = vec![[0.0, 30.0], [30.0, 60.0]];
    sc.trajectory.truncate(1);
    sc
}

#[test]
fn keys_address_tables_array_elements_by_name_or_index() {
    let sc = short();
    let a = |s: &str| Axis::parse(s).unwrap();
    let grid = sweep::grid(&[
        a("sensor.baro.noise_sigma=1,2.5"),
        a("variant.proposed-feedback.gate=0.999"),
        a("trajectory.0.h0=500"),
        a("run.form=joseph,ud"),
    ])
    .unwrap();
    // 2 × 1 × 1 × 2 points, the last axis fastest.
    assert_eq!(grid.len(), 4);
    let forms: Vec<String> = grid.iter().map(|p| sweep::show(&p[3].1)).collect();
    assert_eq!(forms, ["joseph", "ud", "joseph", "ud"]);
    let points = sweep::points(&sc, grid).unwrap();
    let p = &points[3].scenario;
    assert_eq!(p.sensor[0].noise_sigma.to_bits(), 2.5f64.to_bits());
    assert_eq!(p.run.form, "ud");
    assert_eq!(p.trajectory[0].h0.map(f64::to_bits), Some(500f64.to_bits()));
    let gated = p.variant.iter().find(|v| v.name == "proposed-feedback");
    assert_eq!(
        gated.and_then(|v| v.gate).map(f64::to_bits),
        Some(0.999f64.to_bits())
    );
    // The base is untouched, and point 0 has the first values.
    assert_eq!(
        points[0].scenario.sensor[0].noise_sigma.to_bits(),
        1f64.to_bits()
    );
    assert_eq!(sc.sensor[0].noise_sigma.to_bits(), 3f64.to_bits());
    assert_eq!(
        points[1].label(),
        "sensor.baro.noise_sigma=1 variant.proposed-feedback.gate=0.999 trajectory.0.h0=500 run.form=ud"
    );
}

#[test]
fn bad_axes_keys_and_points_are_named() {
    let sc = short();
    let key = |s: &str| match sweep::points(&sc, sweep::grid(&[Axis::parse(s).unwrap()]).unwrap()) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted {s}"),
    };
    assert!(key("sensor.sonar.noise_sigma=1").contains("no element named \"sonar\""));
    assert!(key("sensor.sonar.noise_sigma=1").contains("baro, gps"));
    assert!(key("trajectory.7.h0=1").contains("no index 7"));
    assert!(key("rates.filter_hz.x=1").contains("rates.filter_hz is a value"));
    let e = key("nosuch.key=1");
    assert!(
        e.contains("no table nosuch") && e.contains("the tables here are") && e.contains("sensor"),
        "{e}"
    );
    // A sensor's or a variant's name without its array: the key meant is named.
    let e = key("baro.noise_sigma=1");
    assert!(e.contains("did you mean sensor.baro.noise_sigma?"), "{e}");
    let e = key("proposed-feedback.gate=0.99");
    assert!(
        e.contains("did you mean variant.proposed-feedback.gate?"),
        "{e}"
    );
    // A key that parses but is not a scenario key, and a value the scenario refuses: the point
    // and the field are named.
    let e = key("run.runz=3");
    assert!(e.contains("point 0") && e.contains("runz"), "{e}");
    let e = key("sensor.gps.noise_sigma=5,-1");
    assert!(
        e.contains("point 1") && e.contains("sensor[1].noise_sigma"),
        "{e}"
    );
    for bad in ["x", "=1", "a..b=1", "a.b="] {
        assert!(
            matches!(Axis::parse(bad), Err(SweepError::Axis { .. })),
            "{bad}"
        );
    }
    let twice = [Axis::parse("a.b=1").unwrap(), Axis::parse("a.b=2").unwrap()];
    assert!(
        sweep::grid(&twice)
            .unwrap_err()
            .to_string()
            .contains("twice")
    );
    let huge: Vec<Axis> = (0..5)
        .map(|i| Axis::parse(&format!("k{i}.x=1,2,3,4,5,6,7,8,9,10")).unwrap())
        .collect();
    assert!(
        sweep::grid(&huge)
            .unwrap_err()
            .to_string()
            .contains("more than")
    );
}

#[test]
fn a_list_of_points_reads_values_with_commas_inside_brackets() {
    let pts = sweep::list(
        "# a comment\nloop.gains, run.form\n[0.6, 0.12, 0.008], joseph\n\n[0.3, 0.03, 0.001], \"ud\"\n",
    )
    .unwrap();
    assert_eq!(pts.len(), 2);
    assert_eq!(pts[0][0].0, "loop.gains");
    assert_eq!(sweep::show(&pts[1][1].1), "ud");
    assert_eq!(sweep::show(&pts[1][0].1), "[0.3, 0.03, 0.001]");
    // A float is shown in its shortest form that reads back to its bits, not digit by digit.
    for (text, shown) in [
        ("1e308", "1e308"),
        ("1e-300", "1e-300"),
        ("2.5", "2.5"),
        ("inf", "inf"),
    ] {
        let v = Axis::parse(&format!("a.b={text}"))
            .unwrap()
            .values
            .remove(0);
        assert_eq!(sweep::show(&v), shown);
        if let toml::Value::Float(x) = v {
            assert_eq!(shown.parse::<f64>().map(f64::to_bits), Ok(x.to_bits()));
        }
    }
    let points = sweep::points(&short(), pts).unwrap();
    assert_eq!(
        points[0].scenario.loop_.gains.map(|g| g.map(f64::to_bits)),
        Some([0.6f64, 0.12, 0.008].map(f64::to_bits))
    );
    let e = sweep::list("a.b, c.d\n1\n").unwrap_err().to_string();
    assert!(
        e.contains("line 2") && e.contains("1 fields for 2 keys"),
        "{e}"
    );
    assert!(sweep::list("a.b\n").is_err());
}

/// Common random numbers: a key the conventional filter does not read (the loop's time
/// constant) leaves its figures the same to the bit at every point, while the proposed
/// filter's move; and the baro noise moves both.
#[test]
fn the_points_share_their_random_numbers() {
    let run = |axis: &str| sweep_of(axis).1;
    let rms = |res: &[TrajectoryResult], v: &str| {
        res[0]
            .summary
            .window_stats
            .iter()
            .filter(|w| w.variant == v)
            .map(|w| w.rms.to_bits())
            .collect::<Vec<_>>()
    };
    let t = run("loop.time_constant=3,5");
    assert_eq!(
        rms(&t[0], "conventional-feedback"),
        rms(&t[1], "conventional-feedback")
    );
    assert_ne!(
        rms(&t[0], "proposed-feedback"),
        rms(&t[1], "proposed-feedback")
    );
    let n = run("sensor.baro.noise_sigma=2,4");
    assert_ne!(
        rms(&n[0], "conventional-feedback"),
        rms(&n[1], "conventional-feedback")
    );
}

/// The table's paired differences from the first point: zero to the bit, with a zero-width
/// interval, for a filter the swept key does not touch; for one it moves, an interval around
/// the difference that is narrower than the two points' own RMS intervals put together (the
/// point of common random numbers: the run-to-run variation cancels).
#[test]
fn the_table_gives_paired_differences_from_the_first_point() {
    let rows_of = |axis: &str| {
        let (points, results) = sweep_of(axis);
        sweep::rows(&points, &results)
    };
    let rows = rows_of("sensor.baro.noise_sigma=2,4");
    assert!(
        rows.iter()
            .filter(|r| r.point == 0)
            .all(|r| r.difference.is_none())
    );
    let second: Vec<_> = rows.iter().filter(|r| r.point == 1).collect();
    assert!(!second.is_empty());
    let mut moved = 0;
    for r in second {
        let first = rows
            .iter()
            .find(|f| {
                f.point == 0
                    && f.trajectory == r.trajectory
                    && f.variant == r.variant
                    && f.channel == r.channel
                    && f.window == r.window
            })
            .unwrap();
        let (d, (lo, hi)) = r.difference.unwrap();
        // The difference of the two rows' own RMS.
        assert_eq!(d.to_bits(), (r.rms - first.rms).to_bits(), "{r:?}");
        if r.variant == "baro-loop" || d == 0.0 {
            continue;
        }
        moved += 1;
        assert!(lo <= d && d <= hi, "{r:?}");
        let unpaired = (r.interval.1 - r.interval.0) + (first.interval.1 - first.interval.0);
        assert!(
            hi - lo < unpaired,
            "{r:?}: paired width {} vs {unpaired}",
            hi - lo
        );
    }
    assert!(moved > 0);
    // A key the conventional filter does not read: its difference is exactly zero.
    for r in rows_of("loop.time_constant=3,5")
        .iter()
        .filter(|r| r.point == 1 && r.variant.starts_with("conventional"))
    {
        assert_eq!(r.difference, Some((0.0, (0.0, 0.0))), "{r:?}");
    }
}

/// A table entry shows what it holds: an exact zero as `0`, a rounding-size difference with
/// its two significant digits instead of `+0.000` or `-0.000`, anything larger to three
/// decimals.
#[test]
fn table_entries_show_rounding_size_differences() {
    let e = sweep::entry;
    assert_eq!(e(0.0, true), "0");
    assert_eq!(e(-0.0, false), "0");
    assert_eq!(e(3.14159e-13, true), "+3.1e-13");
    assert_eq!(e(-2.0e-15, true), "-2.0e-15");
    assert_eq!(e(4.9e-4, false), "4.9e-4");
    assert_eq!(e(5e-4, false), "0.001");
    assert_eq!(e(12.5084, false), "12.508");
    assert_eq!(e(-0.0123, true), "-0.012");
    assert_eq!(e(f64::NAN, false), "NaN");
    // Two numerical forms of the same filters on the same random numbers: their
    // differences are rounding, and the table must not show them as zeros to three decimals.
    let (points, results) = sweep_of("run.form=joseph,ud");
    let rows = sweep::rows(&points, &results);
    let md = sweep::markdown(&["run.form".into()], &rows, "kestrel sweep");
    let table: Vec<&str> = md.lines().filter(|l| l.starts_with("| ")).collect();
    assert!(table.len() > 2, "{md}");
    assert!(table.iter().all(|l| !l.contains("0.000")), "{md}");
    let second = rows
        .iter()
        .filter(|r| r.point == 1 && r.variant != "baro-loop");
    assert!(
        second
            .clone()
            .any(|r| r.difference.is_some_and(|(d, _)| d != 0.0)),
        "the forms differ by rounding somewhere"
    );
    assert!(second.clone().all(|r| {
        r.difference
            .is_some_and(|(d, _)| d.abs() < 1e-9 * r.rms.max(1.0))
    }));
}
