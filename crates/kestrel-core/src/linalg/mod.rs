//! Small dense kernels the numerical forms need, on fixed-size nalgebra matrices.
//!
//! - [`udu()`]: the `U D U^T` factorisation (unit upper-triangular `U`, diagonal `D`) of a
//!   symmetric positive semi-definite matrix, and [`udu_reconstruct`]. Bierman (1977),
//!   *Factorization Methods for Discrete Sequential Estimation*, §III.
//! - [`mwgs_upper`]: Thornton's modified weighted Gram-Schmidt re-factorisation
//!   `W D_w W^T = U D U^T`, with `W = [A B]` given as two `N x N` blocks, `B` upper triangular
//!   (as in the UD time update). Thornton (1976),
//!   *Triangular covariance factorizations for Kalman filtering*, NASA TM-33-798; Grewal &
//!   Andrews, *Kalman Filtering: Theory and Practice*, §6.6.
//! - [`householder_lower`]: an orthogonal (Householder) triangularisation `[A B] Θ = [S 0]`
//!   giving a lower-triangular `S` with `S S^T = A A^T + B B^T`: the array time update of the
//!   square-root covariance filter. Golub & Van Loan, *Matrix Computations*, §5.1; Verhaegen &
//!   Van Dooren (1986), IEEE TAC 31(10).
//! - [`congruence()`]: the covariance time update `Φ P Φ^T + Q`, computed as one triangle and
//!   mirrored (an exactly symmetric result for less work than the full product).
//! - finiteness and structure: [`all_finite`], [`is_diagonal`].
//! - [`mahalanobis_sq`]: `e^T P^{-1} e` by one fused Cholesky factorisation and forward
//!   substitution (the NEES of a Monte Carlo run, every epoch).
//! - [`factor_psd`]: the one validation of a covariance-like input (finite, symmetric to
//!   rounding, PSD by its `U D U^T` pivots) that every form shares.
//! - symmetric helpers: asymmetry, minimum eigenvalue, reciprocal condition.

/// The largest `N` whose MWGS pivot sweep ([`mwgs_upper`]) is written out one step per index
/// (`sweep!`).
pub(crate) const UNROLL_MAX: usize = 16;

/// `for $i in 0..$n { $body }`, written out one step per index when `$n <= UNROLL_MAX`.
///
/// With `$n` a const generic, each written-out step has a constant index after
/// monomorphisation, so every loop inside `$body` whose bounds depend on the index gets a
/// constant trip count and is unrolled, and the steps past `$n` vanish. Above the bound the
/// same body runs in a plain loop. Both are the same arithmetic in the same order (the tests
/// compare them bit for bit). Why it is kept: docs/architecture.md, decision 24.
macro_rules! sweep {
    ($n:expr, |$i:ident| $body:expr) => {{
        const { assert!(UNROLL_MAX == 16, "one written-out step per index up to UNROLL_MAX") };
        if $n <= UNROLL_MAX {
            sweep!(@steps $n, $i, $body, 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);
        } else {
            for $i in 0..$n {
                $body;
            }
        }
    }};
    (@steps $n:expr, $i:ident, $body:expr, $($c:literal)*) => {$(
        if $c < $n {
            let $i: usize = $c;
            $body;
        }
    )*};
}

mod congruence;
mod eigen;
mod exact_psd;
mod householder;
mod mwgs;
mod norms;
#[cfg(test)]
mod testing;
mod udu;

pub use congruence::congruence;
pub use eigen::{asymmetry, min_eigenvalue, rcond_symmetric, symmetric_eigenvalues};
pub use exact_psd::{is_psd_dd, is_psd_exact, to_dd};
pub use householder::householder_lower;
pub use mwgs::mwgs_upper;
pub use norms::{all_finite, is_diagonal};
pub use udu::{Udu, factor_psd, mahalanobis_sq, psd_sqrt, udu, udu_reconstruct};
