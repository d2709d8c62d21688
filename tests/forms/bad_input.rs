//! Bad measurement input is reported as itself, in the documented order, by every form, with
//! and without a gate, for scalar and vector measurements; the filter is left bit-identical.
//!
//! The order (the driver's validation, `kestrel_filter::Filter`'s pipeline, which every form
//! and mode goes through): a non-finite residual is reported as `"innovation"`, then a
//! non-finite `H` as `"H"`, then a non-finite `R` as `"R"`.

use kestrel::core::MeasurementModel;
use kestrel::filter::{FilterError, Gate, KalmanFilter};
use kestrel_testkit::forms::all_forms;
use nalgebra::{SMatrix, SVector};

const N: usize = 4;

/// A measurement model returning exactly the `H`, `R` and predicted measurement it is given,
/// so that `H` or `R` can be non-finite while the residual is finite.
struct Rigged<const M: usize> {
    h: SMatrix<f64, M, N>,
    r: SMatrix<f64, M, M>,
    predicted: SVector<f64, M>,
}

impl<const M: usize> MeasurementModel<f64, N, M> for Rigged<M> {
    type Op = ();
    fn h(&self, _: &()) -> SMatrix<f64, M, N> {
        self.h
    }
    fn r(&self, _: &()) -> SMatrix<f64, M, M> {
        self.r
    }
    fn predict(&self, _: &SVector<f64, N>, _: &()) -> SVector<f64, M> {
        self.predicted
    }
}

/// The first failing check in the documented order, restated from its definition.
fn expected<const M: usize>(model: &Rigged<M>, z: &SVector<f64, M>) -> &'static str {
    let finite = |s: &[f64]| s.iter().all(|v| v.is_finite());
    if !finite((z - model.predicted).as_slice()) {
        "innovation"
    } else if !finite(model.h.as_slice()) {
        "H"
    } else {
        "R"
    }
}

/// Every way to spoil one input entry of a well-posed `M`-dimensional measurement, and pairs
/// of spoiled inputs (where the order decides what is reported).
fn cases<const M: usize>() -> Vec<(Rigged<M>, SVector<f64, M>)> {
    let good = || Rigged::<M> {
        h: SMatrix::from_fn(|i, j| if i == j { 1.0 } else { 0.25 }),
        r: SMatrix::from_fn(|i, j| if i == j { 2.0 } else { 0.5 / M as f64 }),
        predicted: SVector::from_fn(|i, _| 0.1 * i as f64),
    };
    let z = SVector::<f64, M>::from_fn(|i, _| 1.0 + i as f64);
    let mut out = Vec::new();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for i in 0..M {
            let mut zb = z;
            zb[i] = bad;
            out.push((good(), zb));
            let mut m = good();
            m.predicted[i] = bad;
            out.push((m, z));
            for j in 0..M {
                let mut m = good();
                m.r[(i, j)] = bad;
                out.push((m, z));
            }
            for j in 0..N {
                let mut m = good();
                m.h[(i, j)] = bad;
                out.push((m, z));
                // H and z both bad: the residual is reported.
                let mut m = good();
                m.h[(i, j)] = bad;
                let mut zb = z;
                zb[i] = bad;
                out.push((m, zb));
                // H and R both bad: H is reported.
                let mut m = good();
                m.h[(i, j)] = bad;
                m.r[(i, i)] = bad;
                out.push((m, z));
            }
        }
    }
    out
}

fn check<const M: usize>() {
    let p0 = SMatrix::<f64, N, N>::from_fn(|i, j| if i == j { 4.0 } else { 0.5 });
    // No gate; a gate that passes even an infinite NIS (so the bad input reaches the result
    // check); a gate that passes every finite NIS; a gate every update fails. A NaN or infinite
    // NIS must never turn a bad input into a rejection.
    let gates = [
        None,
        Some(Gate {
            threshold: f64::INFINITY,
        }),
        Some(Gate {
            threshold: f64::MAX,
        }),
        Some(Gate { threshold: 0.0 }),
    ];
    for (model, z) in cases::<M>() {
        let want = expected(&model, &z);
        for (variant, mut f) in all_forms(SVector::from_element(0.3), p0).unwrap() {
            let before = format!("{f:?}");
            for gate in gates {
                match f.update(&model, &(), &z, gate) {
                    Err(FilterError::NonFinite { what }) => assert_eq!(
                        what,
                        want,
                        "{} M = {M}, gate {gate:?}: H {:?}, R {:?}, ẑ {:?}, z {:?}",
                        variant.name(),
                        model.h,
                        model.r,
                        model.predicted,
                        z
                    ),
                    other => panic!(
                        "{} M = {M}, gate {gate:?}: expected NonFinite {want:?}, got {other:?}",
                        variant.name()
                    ),
                }
                assert_eq!(before, format!("{f:?}"), "{} changed", variant.name());
            }
        }
    }
}

#[test]
fn scalar_measurement_reports_the_first_bad_input() {
    check::<1>();
}

#[test]
fn vector_measurement_reports_the_first_bad_input() {
    check::<2>();
    check::<3>();
}
