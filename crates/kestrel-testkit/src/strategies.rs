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
