//! The Monte Carlo result is bit-for-bit the same with 1 thread or many.

use kestrel::vertical::Scenario;
use kestrel::vertical::reproduce::{Overrides, resolve, simulate};

#[test]
fn same_result_with_any_thread_count() {
    let mut sc = Scenario::paper();
    sc.run.duration = 120.0;
    sc.run.windows = vec![[0.0, 60.0], [60.0, 120.0]];
    sc.trajectory.truncate(2);
    // 37 runs: more than two engine chunks, and not a multiple of the chunk size.
    let resolved = super::with_runs(&sc, 37);
    let fingerprint = |threads| {
        let r = simulate(&resolved, threads, |_, _, _| {}).unwrap();
        r.iter()
            .map(|t| format!("{:?}{:?}", t.summary.series, t.summary.window_stats))
            .collect::<String>()
    };
    let one = fingerprint(1);
    assert_eq!(one, fingerprint(2));
    assert_eq!(one, fingerprint(3));
    // And a different seed gives a different result (the seed is used).
    let other = resolve(
        &sc,
        &Overrides {
            runs: Some(37),
            seed: Some(7),
        },
    )
    .unwrap();
    let r = simulate(&other, 2, |_, _, _| {}).unwrap();
    assert_ne!(
        one,
        r.iter()
            .map(|t| format!("{:?}{:?}", t.summary.series, t.summary.window_stats))
            .collect::<String>()
    );
}
