//! `all_finite` against the entry-by-entry definition, including the cases a summing shortcut
//! would get wrong: sums that overflow although every entry is finite, and `+∞` and `-∞`
//! together.

use kestrel::core::linalg::all_finite;
use nalgebra::SMatrix;
use proptest::prelude::*;

/// An entry: ordinary, near the overflow threshold, or non-finite.
fn entry() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -1e3f64..1e3,
        2 => Just(f64::MAX),
        2 => Just(-f64::MAX),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(f64::NAN),
    ]
}

fn definition<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> bool {
    m.iter().all(|v| v.is_finite())
}

#[test]
fn the_cases_a_summing_shortcut_gets_wrong() {
    // Every entry finite, the sum overflows: must still be finite.
    let big = SMatrix::<f64, 5, 5>::repeat(f64::MAX);
    assert!(all_finite(&big));
    assert!(all_finite(&(-big)));
    // +∞ and -∞ cancel to NaN in the sum; a lone NaN among huge values.
    let mut m = SMatrix::<f64, 2, 3>::zeros();
    m[(0, 0)] = f64::INFINITY;
    m[(1, 2)] = f64::NEG_INFINITY;
    assert!(!all_finite(&m));
    let mut m = SMatrix::<f64, 3, 1>::repeat(f64::MAX);
    m[1] = f64::NAN;
    assert!(!all_finite(&m));
    // The same cases in a larger matrix, with the non-finite entry last and next to last.
    let big = SMatrix::<f64, 15, 15>::repeat(f64::MAX);
    assert!(all_finite(&big));
    for at in [223, 224] {
        // Among huge entries and among ordinary ones.
        for fill in [f64::MAX, 1.0] {
            let mut m = SMatrix::<f64, 15, 15>::repeat(fill);
            m[at] = f64::NAN;
            assert!(!all_finite(&m), "NaN at {at} among {fill}");
        }
    }
    let mut m = SMatrix::<f64, 6, 6>::zeros();
    m[0] = f64::INFINITY;
    m[35] = f64::NEG_INFINITY;
    assert!(!all_finite(&m));
    // f32 as well (its overflow threshold is reached much sooner).
    let big32 = SMatrix::<f32, 4, 4>::repeat(f32::MAX);
    assert!(all_finite(&big32));
    let mut m32 = big32;
    m32[(3, 3)] = f32::INFINITY;
    assert!(!all_finite(&m32));
}

proptest! {
    #[test]
    fn agrees_with_the_definition(v in proptest::collection::vec(entry(), 36)) {
        // Two-lane sums (up to 32 entries), both with a remainder of one.
        let m = SMatrix::<f64, 5, 5>::from_column_slice(&v[..25]);
        prop_assert_eq!(all_finite(&m), definition(&m));
        let m7 = SMatrix::<f64, 7, 1>::from_column_slice(&v[..7]);
        prop_assert_eq!(all_finite(&m7), definition(&m7));
        // Eight-lane sums (above 32 entries), with a remainder of four.
        let m36 = SMatrix::<f64, 6, 6>::from_column_slice(&v);
        prop_assert_eq!(all_finite(&m36), definition(&m36));
    }
}
