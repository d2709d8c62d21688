//! The nalgebra/faer conversions are exact both ways, and a non-finite entry is refused.

use kestrel::analysis::convert::{check_finite, dyn_to_faer, to_faer, to_nalgebra};
use kestrel::nalgebra::Matrix2x3;

#[test]
fn round_trips_are_exact() {
    let m = Matrix2x3::new(1.0, -2.5, 3.0, 4.0, 5.5, -6.0);
    let f = to_faer(&m);
    assert_eq!((f.nrows(), f.ncols()), (2, 3));
    let back = to_nalgebra(&f);
    assert_eq!(
        format!("{:?}", back.as_slice()),
        format!("{:?}", m.as_slice())
    );
    let again = dyn_to_faer(&back);
    assert_eq!(format!("{:?}", to_nalgebra(&again)), format!("{:?}", back));
    let mut bad = f.clone();
    bad[(1, 2)] = f64::NAN;
    assert!(check_finite(&bad, "m").is_err() && check_finite(&f, "m").is_ok());
}
