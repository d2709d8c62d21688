//! Test helpers shared by the kernels' unit tests.

use nalgebra::{SMatrix, SVector};

/// A reproducible pseudo-random test matrix, entries uniform in [-1, 1).
pub(crate) fn random_matrix<const N: usize>(seed: u64) -> SMatrix<f64, N, N> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    SMatrix::from_fn(|_, _| rng.random_range(-1.0..1.0))
}

/// Non-negative weights for [`mwgs_upper`](super::mwgs_upper): the squares of a random vector.
pub(crate) fn random_weights<const N: usize>(seed: u64) -> SVector<f64, N> {
    random_matrix::<N>(seed).column(0).map(|v| v * v)
}

/// Asserts that two sequences of values are identical bit for bit.
pub(crate) fn assert_same_bits<'a>(
    got: impl IntoIterator<Item = &'a f64>,
    want: impl IntoIterator<Item = &'a f64>,
    what: &str,
) {
    let bits = |v: &f64| v.to_bits();
    let got: Vec<u64> = got.into_iter().map(bits).collect();
    let want: Vec<u64> = want.into_iter().map(bits).collect();
    assert_eq!(got, want, "{what}");
}

/// `Q diag(λ) Q^T` with `Q` orthogonal (from the QR of a random matrix) and `λ` spread
/// geometrically over `[1, κ]`: an SPD matrix of 2-norm condition number `κ`.
pub(crate) fn spd_with_condition<const N: usize>(seed: u64, kappa: f64) -> SMatrix<f64, N, N> {
    // nalgebra's QR needs a typenum dimension, so it runs on the dynamic copy.
    let a = random_matrix::<N>(seed);
    let qd = nalgebra::DMatrix::from_fn(N, N, |i, j| a[(i, j)]).qr().q();
    let q = SMatrix::<f64, N, N>::from_fn(|i, j| qd[(i, j)]);
    let lambda = SVector::<f64, N>::from_fn(|i, _| {
        kappa.powf(if N > 1 {
            i as f64 / (N - 1) as f64
        } else {
            0.0
        })
    });
    let p = q * SMatrix::from_diagonal(&lambda) * q.transpose();
    (p + p.transpose()) * 0.5
}
