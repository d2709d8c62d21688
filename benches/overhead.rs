//! What safety costs: the same 5-state predict (`Φ x`, `Φ P Φ^T + Q_d`) as raw products (the
//! full product, and the mirrored product kestrel computes); with the finiteness check of the
//! result and the temporaries that make commit-or-nothing possible; through `CovarianceFilter`
//! (the driver with the covariance form: the same check and commit); and through `AnyFilter`
//! (run-time form selection).
//!
//! Run: `cargo bench --bench overhead`. Results: `docs/performance.md`.

use criterion::{Criterion, criterion_group, criterion_main};
use kestrel::core::DiscreteStep;
use kestrel::core::linalg::{all_finite, congruence};
use kestrel::filter::{AnyFilter, CovarianceFilter, FormKind, KalmanFilter, UpdateMode};
use kestrel_testkit::reference::Bench5;
use nalgebra::{SMatrix, SVector};
use std::hint::black_box;

/// The products alone, `Φ P Φ^T` as nalgebra's full product.
#[inline(never)]
fn raw_full(x: &mut SVector<f64, 5>, p: &mut SMatrix<f64, 5, 5>, s: &DiscreteStep<f64, 5>) {
    *x = *s.phi() * *x;
    *p = *s.phi() * *p * s.phi().transpose() + s.qd();
}
/// The products alone, as kestrel computes them.
#[inline(never)]
fn raw(x: &mut SVector<f64, 5>, p: &mut SMatrix<f64, 5, 5>, s: &DiscreteStep<f64, 5>) {
    *x = *s.phi() * *x;
    *p = congruence(s.phi(), p, s.qd());
}
/// The products, the finiteness check of the result, and the commit.
#[inline(never)]
fn checked(x: &mut SVector<f64, 5>, p: &mut SMatrix<f64, 5, 5>, s: &DiscreteStep<f64, 5>) -> bool {
    let xn = *s.phi() * *x;
    let pn = congruence(s.phi(), p, s.qd());
    if !(all_finite(&xn) && all_finite(&pn)) {
        return false;
    }
    *x = xn;
    *p = pn;
    true
}
fn overhead(c: &mut Criterion) {
    let (phi, q) = Bench5::step::<f64>();
    let step = DiscreteStep::new(phi, q).unwrap();
    let (x0, p0) = Bench5::prior::<f64>();
    c.bench_function("overhead/raw-full-product", |b| {
        let (mut x, mut p) = (x0, p0);
        b.iter(|| {
            raw_full(&mut x, &mut p, black_box(&step));
        })
    });
    c.bench_function("overhead/raw", |b| {
        let (mut x, mut p) = (x0, p0);
        b.iter(|| {
            raw(&mut x, &mut p, black_box(&step));
        })
    });
    c.bench_function("overhead/checked", |b| {
        let (mut x, mut p) = (x0, p0);
        b.iter(|| {
            black_box(checked(&mut x, &mut p, black_box(&step)));
        })
    });
    c.bench_function("overhead/covariance", |b| {
        let mut f = CovarianceFilter::conventional(x0, p0).unwrap();
        b.iter(|| {
            f.predict(black_box(&step)).unwrap();
        })
    });
    c.bench_function("overhead/any", |b| {
        let mut f = AnyFilter::new(FormKind::Conventional, x0, p0, UpdateMode::Batch).unwrap();
        b.iter(|| {
            f.predict(black_box(&step)).unwrap();
        })
    });
}
criterion_group! { name = benches; config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1)); targets = overhead }
criterion_main!(benches);
