//! proptest strategies for filter inputs, including ill-conditioned ones.
//!
//! SPD matrices are built as `Q diag(λ) Q^T` with `Q` a product of random Householder
//! reflectors and `λ_i = κ^{t_i}`, `t_i ∈ [0, 1]` (with the extremes forced), so the condition
//! number is exactly the chosen `κ` up to rounding; `κ` is drawn log-uniformly up to 1e10.

use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;

/// An orthogonal `N x N` matrix: a product of three Householder reflectors.
pub fn orthogonal<const N: usize>() -> impl Strategy<Value = SMatrix<f64, N, N>> {
    proptest::collection::vec(proptest::collection::vec(-1.0f64..1.0, N), 3).prop_map(|vs| {
        let mut q = SMatrix::<f64, N, N>::identity();
        for v in vs {
            let v = SVector::<f64, N>::from_vec(v);
            let nv = v.norm_squared();
            if nv > 1e-6 {
                q = (SMatrix::<f64, N, N>::identity() - v * v.transpose() * (2.0 / nv)) * q;
            }
        }
        q
    })
}

/// A symmetric positive-definite matrix with condition number `κ ∈ [1, max_cond]` (log-uniform)
/// and largest eigenvalue `scale`.
pub fn spd<const N: usize>(max_cond: f64, scale: f64) -> impl Strategy<Value = SMatrix<f64, N, N>> {
    (
        orthogonal::<N>(),
        proptest::collection::vec(0.0f64..1.0, N),
        0.0f64..1.0,
    )
        .prop_map(move |(q, t, u)| {
            let kappa = max_cond.powf(u);
            let mut lam = SVector::<f64, N>::from_fn(|i, _| scale * kappa.powf(-t[i]));
            if N >= 2 {
                lam[0] = scale;
                lam[N - 1] = scale / kappa;
            }
            q * SMatrix::from_diagonal(&lam) * q.transpose()
        })
}

/// A transition matrix `I + A` with entries of `A` in `[-a, a]`; `a` near 1 gives unstable `Φ`.
pub fn transition<const N: usize>(a: f64) -> impl Strategy<Value = SMatrix<f64, N, N>> {
    proptest::collection::vec(-a..a, N * N)
        .prop_map(|v| SMatrix::<f64, N, N>::identity() + SMatrix::<f64, N, N>::from_vec(v))
}

/// A measurement row with entries in `[-1, 1]` and norm at least 0.1.
pub fn measurement_row<const N: usize>() -> impl Strategy<Value = SMatrix<f64, 1, N>> {
    proptest::collection::vec(-1.0f64..1.0, N)
        .prop_filter("row norm >= 0.1", |v| {
            v.iter().map(|x| x * x).sum::<f64>() >= 0.01
        })
        .prop_map(SMatrix::<f64, 1, N>::from_vec)
}

/// One step of a random filter run.
#[derive(Debug, Clone)]
pub enum Op<const N: usize> {
    /// Predict with `(Φ, Q_d)`.
    Predict(SMatrix<f64, N, N>, SMatrix<f64, N, N>),
    /// Update with row `h`, noise variance `r` and measurement `z`.
    Update(SMatrix<f64, 1, N>, f64, f64),
}

/// A random sequence of `len` predict/update steps; `max_cond` bounds the condition number of
/// `Q_d` and the spread of `r`, `phi_spread` the entries of `Φ - I`.
pub fn op_sequence<const N: usize>(
    len: usize,
    max_cond: f64,
    phi_spread: f64,
) -> impl Strategy<Value = Vec<Op<N>>> {
    let predict = (transition::<N>(phi_spread), spd::<N>(max_cond, 1.0))
        .prop_map(|(p, q)| Op::Predict(p, q * 1e-2));
    let update = (measurement_row::<N>(), -6.0f64..2.0, -10.0f64..10.0)
        .prop_map(|(h, lr, z)| Op::Update(h, 10f64.powf(lr), z));
    proptest::collection::vec(prop_oneof![predict, update], 1..=len)
}

/// `s` rounded to the scalar type `T` (`f32` or `f64`): the same draws in either precision,
/// so that a property can be checked in both on the same inputs.
pub fn in_precision<T: kestrel_core::Scalar, const R: usize, const C: usize>(
    s: impl Strategy<Value = SMatrix<f64, R, C>>,
) -> impl Strategy<Value = SMatrix<T, R, C>> {
    s.prop_map(|m| m.map(kestrel_core::scalar::c::<T>))
}

/// The error model every aiding sensor shares ([`kestrel_ins::aiding::SensorCommon`]), drawn
/// over what real sensors span: reading noise `σ` log-uniform in `[1e-3, 1e3]`; a bias that
/// is none, a random constant, a first-order Gauss-Markov process (`τ` log-uniform in
/// `[0.1, 1e4]` s, so down to stiff against a 0.1 s step) or a random walk, with initial and
/// driving sigmas log-uniform in `[1e-4, 1e2]`; a scale-factor error absent or log-uniform in
/// `[1e-6, 0.1]`; a rate of `rate_hz`, from `t = 0`, no outage or fault.
pub fn sensor_common(
    name: &'static str,
    rate_hz: f64,
) -> impl Strategy<Value = kestrel_ins::aiding::SensorCommon> {
    use kestrel_ins::aiding::{Bias, SensorCommon};
    let log = |lo: f64, hi: f64| (lo.log10()..hi.log10()).prop_map(|e| 10f64.powf(e));
    let bias = prop_oneof![
        Just(Bias::None),
        log(1e-4, 1e2).prop_map(|initial_sigma| Bias::Constant { initial_sigma }),
        (log(0.1, 1e4), log(1e-4, 1e2), log(1e-4, 1e2)).prop_map(
            |(tau, driving_sigma, initial_sigma)| Bias::GaussMarkov {
                tau,
                driving_sigma,
                initial_sigma,
            }
        ),
        (log(1e-4, 1e2), log(1e-4, 1e2)).prop_map(|(driving_sigma, initial_sigma)| {
            Bias::RandomWalk {
                driving_sigma,
                initial_sigma,
            }
        }),
    ];
    let scale = prop_oneof![Just(None), log(1e-6, 0.1).prop_map(Some)];
    (log(1e-3, 1e3), bias, scale).prop_map(move |(noise_sigma, bias, scale_sigma)| SensorCommon {
        bias,
        scale_sigma,
        ..SensorCommon::white(name, rate_hz, noise_sigma)
    })
}

/// A navigation point of the vertical channel: `t ∈ [0, 600]` s, `h ∈ [-400, 2e4]` m,
/// `v ∈ [-300, 300]` m/s.
pub fn kinematics() -> impl Strategy<Value = kestrel_ins::aiding::Kinematics> {
    (0.0f64..600.0, -400.0f64..2e4, -300.0f64..300.0)
        .prop_map(|(t, h, v)| kestrel_ins::aiding::Kinematics { t, h, v })
}

/// A run of `len` epochs of `dt` for [`crate::conformance::check_forms`] with one scalar
/// measurement: each epoch a time step, then a reading with probability 3/4, its value in
/// `[-z_max, z_max]`.
pub fn scalar_steps(
    len: usize,
    dt: f64,
    z_max: f64,
) -> impl Strategy<Value = Vec<crate::conformance::Step<1>>> {
    proptest::collection::vec((0u8..4, -z_max..z_max), len).prop_map(move |v| {
        v.into_iter()
            .map(|(k, z)| crate::conformance::Step {
                dt,
                z: (k > 0).then(|| SVector::<f64, 1>::new(z)),
            })
            .collect()
    })
}
