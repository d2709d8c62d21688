//! Loop gains: the paper's values from T = 5 s, and the characteristic polynomial's roots.

use kestrel::ins::constants::SCHULER_W2;
use kestrel::ins::gains::{LoopGains, LoopOrder};
use nalgebra::Complex;

#[test]
fn time_constant_gives_a_triple_root() {
    let g = LoopGains::from_time_constant(LoopOrder::Third, 5.0).unwrap();
    // The paper's printed gains, to its printed precision.
    assert!(
        (g.k1 - 0.6).abs() < 5e-7 && (g.k2 - 0.120003).abs() < 5e-7 && (g.k3 - 0.008).abs() < 5e-7
    );
    // (s + 1/T)³ = s³ + 0.6 s² + 0.12 s + 0.008: the characteristic polynomial, exactly.
    let c = g.characteristic_polynomial();
    let want = [1.0, 0.6, 0.12, 0.008];
    for (a, b) in c.iter().zip(want) {
        assert!((a - b).abs() <= 4.0 * f64::EPSILON, "{c:?}");
    }
    assert!((g.k2 - 0.12 - 2.0 * SCHULER_W2).abs() < 1e-17);
    // Second order, T = 10 s: (s + 0.1)².
    let g2 = LoopGains::from_time_constant(LoopOrder::Second, 10.0).unwrap();
    let c2 = g2.characteristic_polynomial();
    assert!((c2[1] - 0.2).abs() < 1e-15 && (c2[2] - 0.01).abs() < 1e-15);
}

#[test]
fn chosen_poles_are_the_loops_poles() {
    for poles in [
        vec![
            Complex::new(-0.5, 0.0),
            Complex::new(-0.2, 0.0),
            Complex::new(-0.05, 0.0),
        ],
        vec![
            Complex::new(-0.1, 0.3),
            Complex::new(-0.1, -0.3),
            Complex::new(-0.4, 0.0),
        ],
        vec![Complex::new(-0.3, 0.1), Complex::new(-0.3, -0.1)],
    ] {
        let g = LoopGains::from_poles(&poles).unwrap();
        let mut got = g.poles().unwrap();
        assert_eq!(got.len(), poles.len());
        // Each requested pole is within the eigenvalue solver's accuracy (simple, well
        // separated roots: ~ε κ with κ < 100) of some computed pole.
        for p in &poles {
            let (i, d) = got
                .iter()
                .enumerate()
                .map(|(i, q)| (i, (q - p).norm()))
                .fold((0, f64::MAX), |a, b| if b.1 < a.1 { b } else { a });
            assert!(d < 1e-12, "{p} missing from {got:?}");
            got.remove(i);
        }
    }
}
