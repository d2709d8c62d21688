//! The ceiling of flying Monte Carlo runs in SIMD lanes (structure of arrays across runs).
//!
//! One epoch of a filter's arithmetic, as a study performs it per run and variant: the Joseph
//! time update `P = Φ P Φ^T + Q`, one scalar Joseph update (`B = P - k (h P)`,
//! `P⁺ = B - (B h^T) k^T + k r k^T`) and the NEES's Cholesky pass, on the 5-state benchmark
//! model (`kestrel_testkit::reference::Bench5`), for four independent runs. Each benchmark
//! iteration is 100 epochs of the four runs.
//!
//! - `lanes/kestrel`: kestrel's Joseph form (`AnyFilter`, with its checks and health) on each
//!   run, one run after another, as a study flies them;
//! - `lanes/generic-f64`: the arithmetic written once over a generic scalar with nalgebra's
//!   fixed-size matrices, unchecked, on `f64`, one run after another;
//! - `lanes/generic-lanes`: the same generic code on a scalar of four lanes (`[f64; 4]`, one
//!   run per lane): what the forms as written would do, given a lane type;
//! - `lanes/soa`: the arithmetic written out as loops over arrays of lanes, which the compiler
//!   vectorises;
//! - `.../avx2`: the two lane versions compiled for AVX2 (only on a CPU that has it; the
//!   baseline x86-64 target has two `f64` lanes per instruction, AVX2 four).
//!
//! Before any timing, every lane of the lane versions must equal its run's `generic-f64`
//! result to the bit (the same IEEE operations in the same order, lane by lane).
//!
//! Run: `cargo bench --bench lanes`. What it says about issue 17's target: `docs/performance.md`.

use std::hint::black_box;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

use criterion::{Criterion, criterion_group, criterion_main};
use kestrel::filter::{AnyFilter, FormKind, KalmanFilter, UpdateMode};
use kestrel_testkit::reference::Bench5;
use nalgebra::{SMatrix, SVector, Vector1};
use num_traits::{One, Zero};

const EPOCHS: usize = 100;
const RUNS: usize = 4;

/// Four `f64` lanes, one run each.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(align(32))]
struct L4([f64; RUNS]);

macro_rules! lane_op {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $op:tt) => {
        impl $tr for L4 {
            type Output = L4;
            #[inline(always)]
            fn $f(self, o: L4) -> L4 {
                let mut r = [0.0; RUNS];
                for i in 0..RUNS {
                    r[i] = self.0[i] $op o.0[i];
                }
                L4(r)
            }
        }
        impl $atr for L4 {
            #[inline(always)]
            fn $af(&mut self, o: L4) {
                *self = *self $op o;
            }
        }
    };
}
lane_op!(Add, add, AddAssign, add_assign, +);
lane_op!(Sub, sub, SubAssign, sub_assign, -);
lane_op!(Mul, mul, MulAssign, mul_assign, *);
lane_op!(Div, div, DivAssign, div_assign, /);

impl Neg for L4 {
    type Output = L4;
    #[inline(always)]
    fn neg(self) -> L4 {
        L4(self.0.map(|v| -v))
    }
}
impl Zero for L4 {
    #[inline(always)]
    fn zero() -> L4 {
        L4([0.0; RUNS])
    }
    fn is_zero(&self) -> bool {
        self.0.iter().all(|v| *v == 0.0)
    }
}
impl One for L4 {
    #[inline(always)]
    fn one() -> L4 {
        L4([1.0; RUNS])
    }
}

/// What the generic epoch needs of its scalar.
trait Lane:
    nalgebra::Scalar
    + Copy
    + Zero
    + One
    + nalgebra::ClosedAddAssign
    + nalgebra::ClosedSubAssign
    + nalgebra::ClosedMulAssign
    + nalgebra::ClosedDivAssign
{
    fn sqrt(self) -> Self;
    fn splat(v: f64) -> Self;
}
impl Lane for f64 {
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    fn splat(v: f64) -> f64 {
        v
    }
}
impl Lane for L4 {
    #[inline(always)]
    fn sqrt(self) -> L4 {
        L4(self.0.map(f64::sqrt))
    }
    fn splat(v: f64) -> L4 {
        L4([v; RUNS])
    }
}

/// The model in the scalar `T`.
struct Model<T: Lane> {
    phi: SMatrix<T, 5, 5>,
    q: SMatrix<T, 5, 5>,
    h: SMatrix<T, 1, 5>,
    r: T,
}

impl<T: Lane> Model<T> {
    fn new() -> Self {
        let (phi, q) = Bench5::step::<f64>();
        Model {
            phi: phi.map(T::splat),
            q: q.map(T::splat),
            h: Bench5::sensor::<f64>().h.map(T::splat),
            r: T::splat(225.0),
        }
    }
}

/// Run `i`'s measurement and error vector at epoch `k`.
fn inputs(i: usize, k: usize) -> (f64, SVector<f64, 5>) {
    let e = SVector::<f64, 5>::from_fn(|j, _| 0.1 * (j + 1) as f64 + 0.01 * i as f64);
    (Bench5::measurement(k) + i as f64, e)
}

/// One epoch, written once over the scalar: predict, Joseph update, NEES of `e`.
#[inline(always)]
fn epoch<T: Lane>(
    x: &mut SVector<T, 5>,
    p: &mut SMatrix<T, 5, 5>,
    m: &Model<T>,
    z: T,
    e: &SVector<T, 5>,
) -> T {
    *x = m.phi * *x;
    *p = m.phi * *p * m.phi.transpose() + m.q;
    let ph = *p * m.h.transpose();
    let s = (m.h * ph)[(0, 0)] + m.r;
    let k = ph / s;
    *x += k * (z - (m.h * *x)[(0, 0)]);
    let b = *p - k * (m.h * *p);
    *p = b - (b * m.h.transpose()) * k.transpose() + (k * m.r) * k.transpose();
    cholesky_nees(&|i, j| p[(i, j)], &|i| e[i])
}

/// `e^T P^{-1} e` by the Cholesky pass of `kestrel_core::linalg::mahalanobis_sq`.
#[inline(always)]
fn cholesky_nees<T: Lane>(p: &impl Fn(usize, usize) -> T, e: &impl Fn(usize) -> T) -> T {
    let mut l = [[T::zero(); 5]; 5];
    let mut y = [T::zero(); 5];
    let mut sum = T::zero();
    for i in 0..5 {
        for j in 0..i {
            let mut s = p(i, j);
            for (lik, ljk) in l[i][..j].iter().zip(&l[j][..j]) {
                s -= *lik * *ljk;
            }
            l[i][j] = s / l[j][j];
        }
        let (mut d, mut r) = (p(i, i), e(i));
        for k in 0..i {
            d -= l[i][k] * l[i][k];
            r -= l[i][k] * y[k];
        }
        l[i][i] = d.sqrt();
        y[i] = r / l[i][i];
        sum += y[i] * y[i];
    }
    sum
}

/// The four runs of the generic code on `f64`, one after another.
fn generic_f64(m: &Model<f64>) -> [(SMatrix<f64, 5, 5>, f64); RUNS] {
    let (_, p0) = Bench5::prior::<f64>();
    std::array::from_fn(|i| {
        let (mut x, mut p, mut nees) = (SVector::zeros(), p0, 0.0);
        for k in 0..EPOCHS {
            let (z, e) = inputs(i, k);
            nees += epoch(&mut x, &mut p, m, z, &e);
        }
        (p, nees)
    })
}

/// The lanes' inputs at epoch `k`.
fn lane_inputs(k: usize) -> (L4, SVector<L4, 5>) {
    let per_run: [(f64, SVector<f64, 5>); RUNS] = std::array::from_fn(|i| inputs(i, k));
    (
        L4(per_run.map(|(z, _)| z)),
        SVector::from_fn(|j, _| L4(std::array::from_fn(|i| per_run[i].1[j]))),
    )
}

/// The four runs in lanes through the generic code.
#[inline(always)]
fn generic_lanes_body(m: &Model<L4>) -> (SMatrix<L4, 5, 5>, L4) {
    let (_, p0) = Bench5::prior::<f64>();
    let (mut x, mut p, mut nees) = (SVector::zeros(), p0.map(L4::splat), L4::zero());
    for k in 0..EPOCHS {
        let (z, e) = lane_inputs(k);
        nees += epoch(&mut x, &mut p, m, z, &e);
    }
    (p, nees)
}

type M5 = [[L4; 5]; 5];
/// The structure-of-arrays model: `Φ`, `Q` (rows), `h`, `r`.
type SoaModel = (M5, M5, [L4; 5], L4);

/// The epoch written out over arrays of lanes (row-major `[[L4; 5]; 5]`), the loops in the
/// order of the generic code's products.
#[inline(always)]
fn soa_epoch(x: &mut [L4; 5], p: &mut M5, m: &SoaModel, z: L4, e: &[L4; 5]) -> L4 {
    let (phi, q, h, r) = (&m.0, &m.1, &m.2, m.3);
    let zero = L4::zero();
    let mut xp = [zero; 5];
    for i in 0..5 {
        for k in 0..5 {
            xp[i] += phi[i][k] * x[k];
        }
    }
    // Φ P, then (Φ P) Φ^T + Q.
    let mut a = [[zero; 5]; 5];
    let mut pp = [[zero; 5]; 5];
    for i in 0..5 {
        for j in 0..5 {
            for k in 0..5 {
                a[i][j] += phi[i][k] * p[k][j];
            }
        }
    }
    for i in 0..5 {
        for j in 0..5 {
            for k in 0..5 {
                pp[i][j] += a[i][k] * phi[j][k];
            }
            pp[i][j] += q[i][j];
        }
    }
    let mut ph = [zero; 5];
    for i in 0..5 {
        for k in 0..5 {
            ph[i] += pp[i][k] * h[k];
        }
    }
    let mut s = zero;
    for k in 0..5 {
        s += h[k] * ph[k];
    }
    s += r;
    let mut k = [zero; 5];
    let mut hx = zero;
    for i in 0..5 {
        k[i] = ph[i] / s;
        hx += h[i] * xp[i];
    }
    let nu = z - hx;
    for i in 0..5 {
        x[i] = xp[i] + k[i] * nu;
    }
    let mut hp = [zero; 5];
    for j in 0..5 {
        for i in 0..5 {
            hp[j] += h[i] * pp[i][j];
        }
    }
    let mut bh = [zero; 5];
    for i in 0..5 {
        for j in 0..5 {
            pp[i][j] -= k[i] * hp[j];
            bh[i] += pp[i][j] * h[j];
        }
    }
    for i in 0..5 {
        for j in 0..5 {
            p[i][j] = pp[i][j] - bh[i] * k[j] + (k[i] * r) * k[j];
        }
    }
    cholesky_nees(&|i, j| p[i][j], &|i| e[i])
}

#[inline(always)]
fn soa_body(m: &SoaModel) -> (M5, L4) {
    let (_, p0) = Bench5::prior::<f64>();
    let mut x = [L4::zero(); 5];
    let mut p: M5 = std::array::from_fn(|i| std::array::from_fn(|j| L4::splat(p0[(i, j)])));
    let mut nees = L4::zero();
    for k in 0..EPOCHS {
        let (z, e) = lane_inputs(k);
        let e: [L4; 5] = std::array::from_fn(|i| e[i]);
        nees += soa_epoch(&mut x, &mut p, m, z, &e);
    }
    (p, nees)
}

fn soa_model(m: &Model<L4>) -> SoaModel {
    let rows = |a: &SMatrix<L4, 5, 5>| std::array::from_fn(|i| std::array::from_fn(|j| a[(i, j)]));
    (
        rows(&m.phi),
        rows(&m.q),
        std::array::from_fn(|j| m.h[j]),
        m.r,
    )
}

#[inline(never)]
fn generic_lanes(m: &Model<L4>) -> (SMatrix<L4, 5, 5>, L4) {
    generic_lanes_body(m)
}

#[inline(never)]
fn soa(m: &SoaModel) -> (M5, L4) {
    soa_body(m)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn generic_lanes_avx2(m: &Model<L4>) -> (SMatrix<L4, 5, 5>, L4) {
    generic_lanes_body(m)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn soa_avx2(m: &SoaModel) -> (M5, L4) {
    soa_body(m)
}

/// The two lane versions, as function pointers.
type LaneFns = (
    fn(&Model<L4>) -> (SMatrix<L4, 5, 5>, L4),
    fn(&SoaModel) -> (M5, L4),
);

/// The AVX2 versions, `None` on a CPU without AVX2.
#[allow(unsafe_code)]
fn avx2() -> Option<LaneFns> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above), the only requirement of these
        // `target_feature` functions.
        return Some((
            |m| unsafe { generic_lanes_avx2(m) },
            |m| unsafe { soa_avx2(m) },
        ));
    }
    None
}

/// Every lane must be its run's `generic-f64` result to the bit.
fn check(
    name: &str,
    runs: &[(SMatrix<f64, 5, 5>, f64); RUNS],
    p: impl Fn(usize, usize) -> L4,
    nees: L4,
) {
    for (i, (pr, nr)) in runs.iter().enumerate() {
        let same = (0..25).all(|k| p(k / 5, k % 5).0[i].to_bits() == pr[(k / 5, k % 5)].to_bits());
        assert!(
            same && nees.0[i].to_bits() == nr.to_bits(),
            "{name}: lane {i} differs from its run"
        );
    }
}

fn lanes(c: &mut Criterion) {
    let (mf, ml) = (Model::<f64>::new(), Model::<L4>::new());
    let ms = soa_model(&ml);
    let runs = generic_f64(&mf);
    let (p, n) = generic_lanes(&ml);
    check("generic-lanes", &runs, |i, j| p[(i, j)], n);
    let (p, n) = soa(&ms);
    check("soa", &runs, |i, j| p[i][j], n);
    let fast = avx2();
    if let Some((g, s)) = fast {
        let (p, n) = g(&ml);
        check("generic-lanes/avx2", &runs, |i, j| p[(i, j)], n);
        let (p, n) = s(&ms);
        check("soa/avx2", &runs, |i, j| p[i][j], n);
    }

    let mut group = c.benchmark_group("lanes");
    let (x0, p0) = Bench5::prior::<f64>();
    let (phi, qd) = Bench5::step::<f64>();
    let step = kestrel::core::DiscreteStep::new(phi, qd).expect("a valid step");
    let sensor = Bench5::sensor::<f64>();
    group.bench_function("kestrel", |b| {
        b.iter(|| {
            let mut nees = 0.0;
            for i in 0..RUNS {
                let mut f = AnyFilter::new(FormKind::Joseph, x0, p0, UpdateMode::Sequential)
                    .expect("prior");
                for k in 0..EPOCHS {
                    let (z, e) = inputs(i, k);
                    f.predict(&step).expect("predict");
                    f.update(&sensor, &(), &Vector1::new(z), None)
                        .expect("update");
                    nees += f.nees(&e).expect("nees");
                }
            }
            black_box(nees)
        });
    });
    group.bench_function("generic-f64", |b| b.iter(|| black_box(generic_f64(&mf))));
    group.bench_function("generic-lanes", |b| {
        b.iter(|| black_box(generic_lanes(&ml)))
    });
    group.bench_function("soa", |b| b.iter(|| black_box(soa(&ms))));
    if let Some((g, s)) = fast {
        group.bench_function("generic-lanes/avx2", |b| b.iter(|| black_box(g(&ml))));
        group.bench_function("soa/avx2", |b| b.iter(|| black_box(s(&ms))));
    }
    group.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(40)
        .measurement_time(std::time::Duration::from_secs(3))
        .warm_up_time(std::time::Duration::from_secs(1))
}

criterion_group! {
    name = benches;
    config = config();
    targets = lanes
}
criterion_main!(benches);
