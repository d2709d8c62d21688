//! Discretisation: turning `(F, G, Q_c, Δt)` into `(Φ, Q_d)`.
//!
//! For `dx/dt = F x + G w`, `E[w w^T] = Q_c δ`, over a step `Δt` (with `F`, `G`, `Q_c` held
//! constant over the step):
//!
//! ```text
//!   Φ   = exp(F Δt)
//!   Q_d = ∫_0^Δt exp(F s) G Q_c G^T exp(F^T s) ds
//! ```
//!
//! Three discretisers, each returning an estimate of its own error ([`ErrorEstimate`]):
//!
//! - [`VanLoan`] (exact up to rounding): `M = [[-F, G Q_c G^T], [0, F^T]] Δt`,
//!   `exp(M) = [[·, Φ^{-1} Q_d], [0, Φ^T]]`, so `Φ = (E_22)^T`, `Q_d = Φ E_12`.
//!   Van Loan (1978), *Computing integrals involving the matrix exponential*, IEEE TAC 23(3).
//!   Evaluated at `Δt / 2^s` (scaling as in Higham 2005) and doubled back as the pair
//!   `(Φ, Q_d)`, so stiff models keep their accuracy; its error estimate is a bound.
//! - [`Taylor`] of order `p`: `Φ ≈ Σ_{k=0}^{p} (FΔt)^k / k!` and, from the Lyapunov ODE
//!   `dQ/dt = F Q + Q F^T + G Q_c G^T`, `Q_d ≈ Σ_{k=0}^{p-1} Δt^{k+1}/(k+1)! L^k(G Q_c G^T)`
//!   with `L(X) = F X + X F^T`. Its error estimate is the first omitted term, scaled by the
//!   geometric tail bound `1 / (1 - ||FΔt|| / (p+2))` when that is below 1.
//! - [`FirstOrder`]: Taylor of order 1, `Φ = I + FΔt`, `Q_d = G Q_c G^T Δt`; the form most
//!   navigation filters ship. Its error is `O(||FΔt||²)`.
//!
//! See `docs/discretisation.md` for the derivations and when each is adequate.

use nalgebra::SMatrix;
use num_traits::Float;

use crate::error::CoreError;
use crate::model::{ContinuousModel, DiscreteStep, SpectralDensity};
use crate::scalar::{Scalar, c, eps, to_f64};

/// A discretiser's estimate of its own relative error (Frobenius norms).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorEstimate<T: Scalar> {
    /// Estimated `||Φ_computed - Φ_exact||_F / ||Φ||_F`.
    pub phi: T,
    /// Estimated `||Q_d,computed - Q_d,exact||_F / ||Q_d||_F` (0 if `Q_d = 0`).
    pub qd: T,
}

/// A discrete step with the discretiser's error estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discretised<T: Scalar, const N: usize> {
    /// `Φ` and `Q_d`.
    pub step: DiscreteStep<T, N>,
    /// The discretiser's estimate of its own error.
    pub error: ErrorEstimate<T>,
}

/// Turns a continuous model over a step into a discrete one.
pub trait Discretiser<T: Scalar> {
    /// Discretises `(F, G, Q_c)` over `dt`.
    ///
    /// Errors: [`CoreError::NonPositiveStep`] for `dt <= 0` or non-finite `dt`,
    /// [`CoreError::NonFinite`] for non-finite `F`/`G`/`Q_c` or a `Φ`/`Q_d` that overflowed, and
    /// a non-PSD `Q_c` ([`CoreError::NotPositiveSemiDefinite`], [`CoreError::NotSymmetric`]).
    fn discretise<const N: usize, const W: usize>(
        &self,
        f: &SMatrix<T, N, N>,
        g: &SMatrix<T, N, W>,
        qc: &SpectralDensity<T, W>,
        dt: T,
    ) -> Result<Discretised<T, N>, CoreError>;

    /// Discretises a [`ContinuousModel`] linearised at `op`.
    fn discretise_model<M, const N: usize, const W: usize>(
        &self,
        model: &M,
        op: &M::Op,
        dt: T,
    ) -> Result<Discretised<T, N>, CoreError>
    where
        M: ContinuousModel<T, N, W> + ?Sized,
    {
        self.discretise(&model.f(op), &model.g(op), &model.qc(op), dt)
    }
}

/// Validates the inputs every discretiser shares and returns `G Q_c G^T`.
fn validate<T: Scalar, const N: usize, const W: usize>(
    f: &SMatrix<T, N, N>,
    g: &SMatrix<T, N, W>,
    qc: &SpectralDensity<T, W>,
    dt: T,
) -> Result<SMatrix<T, N, N>, CoreError> {
    if !(dt.is_finite() && dt > T::zero()) {
        return Err(CoreError::NonPositiveStep { dt: to_f64(dt) });
    }
    if !f.iter().all(|v| v.is_finite()) {
        return Err(CoreError::NonFinite { what: "F" });
    }
    if !g.iter().all(|v| v.is_finite()) {
        return Err(CoreError::NonFinite { what: "G" });
    }
    qc.validate()?;
    let q = qc.to_matrix();
    Ok(g * q * g.transpose())
}

/// Exact discretisation by Van Loan's block matrix exponential, evaluated at a scaled step
/// and carried to `Δt` by doubling the pair `(Φ, Q_d)`, with a rigorous first-order bound on
/// its own error.
///
/// ## Algorithm
///
/// With `X = [[-F, G Q_c G^T], [0, F^T]] h` and `exp(X) = [[·, E12], [0, E22]]` (Van Loan
/// 1978), `Φ(h) = E22^T` and `Q_d(h) = Φ(h) E12`. The step is scaled as in Higham's
/// scaling-and-squaring (Higham 2005, *SIAM J. Matrix Anal. Appl.* 26(4)): `h = Δt / 2^s`
/// with the smallest `s` that makes `||F h||_F <= 1/2` (the noise block enters linearly and does
/// not set the scaling), and `exp(X)` at that step is a Taylor
/// series in block form (`P_k = B^k / k!`, `T_k = (A T_{k-1} + Q P_{k-1}) / k`, `A = -F h`,
/// `B = F^T h`, `Q = G Q_c G^T h`), summed until the terms fall below `ε/16` (14 terms in
/// `f64`, 8 in `f32`). Instead of squaring the block exponential — whose `exp(-F Δt)` block
/// grows like `e^{||F|| Δt}` for a stiff stable model, so that `Q_d = Φ E12` cancels
/// catastrophically — the *pair* is doubled `s` times:
///
/// ```text
///   Φ(2h) = Φ(h) Φ(h),     Q_d(2h) = Φ(h) Q_d(h) Φ(h)^T + Q_d(h)
/// ```
///
/// (the semigroup property of the integral), a sum of PSD terms with no cancellation.
///
/// ## Error bound
///
/// Alongside, error bounds are carried through every operation from the computed values: in
/// the Taylor part as Frobenius norms (the tails, and the rounding of each product,
/// `||fl(A B) - A B||_F <= γ_N ||A||_2 ||B||_F`, Higham, *Accuracy and Stability of Numerical
/// Algorithms*, §3.5, with `||A||_2 <= ρ(A) = sqrt(||A||_1 ||A||_∞)`), then through the
/// doublings entry by entry (`|fl(A B) - A B| <= γ_N |A| |B|`), which follows the structure of
/// `Φ` where a norm bound would grow like `||Φ||` per doubling. The reported
/// [`ErrorEstimate`] is the bound's Frobenius norm over the result's: a bound to first order
/// in `ε`, not an estimate of the order of magnitude. A result whose bound
/// exceeds `sqrt(ε)` (half the digits) is refused with [`CoreError::Inaccurate`]; a `Φ` or
/// `Q_d` that overflows with [`CoreError::NonFinite`].
///
/// ```
/// use kestrel_core::{Discretiser, LtiModel, SpectralDensity, VanLoan};
/// use nalgebra::{Matrix2, Vector1, Vector2};
///
/// // Position driven by a Gauss-Markov rate with τ = 1 ms, stepped at 0.1 s: stiff.
/// let tau: f64 = 1e-3;
/// let model = LtiModel {
///     f: Matrix2::new(0.0, 1.0, 0.0, -1.0 / tau),
///     g: Vector2::new(0.0, 1.0),
///     qc: SpectralDensity::Diagonal(Vector1::new(1.0)),
/// };
/// let d = VanLoan.discretise_model(&model, &(), 0.1)?;
/// // Q_bb = (q τ / 2)(1 - e^{-2 Δt/τ}): the steady-state variance, to the bound reported.
/// let qbb = 0.5 * tau;
/// assert!((d.step.qd()[(1, 1)] - qbb).abs() <= 2.0 * d.error.qd * d.step.qd().norm());
/// assert!(d.error.qd < 1e-9);
/// # Ok::<(), kestrel_core::CoreError>(())
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct VanLoan;

/// `sqrt(||A||_1 ||A||_∞)`, an upper bound on `||A||_2` (and on `|| |A| ||_2`).
fn rho<T: Scalar, const N: usize>(a: &SMatrix<T, N, N>) -> T {
    let mut n1 = T::zero();
    let mut ninf = T::zero();
    for j in 0..N {
        let (mut col, mut row) = (T::zero(), T::zero());
        for i in 0..N {
            col += Float::abs(a[(i, j)]);
            row += Float::abs(a[(j, i)]);
        }
        n1 = Float::max(n1, col);
        ninf = Float::max(ninf, row);
    }
    Float::sqrt(n1 * ninf)
}

impl<T: Scalar> Discretiser<T> for VanLoan {
    fn discretise<const N: usize, const W: usize>(
        &self,
        f: &SMatrix<T, N, N>,
        g: &SMatrix<T, N, W>,
        qc: &SpectralDensity<T, W>,
        dt: T,
    ) -> Result<Discretised<T, N>, CoreError> {
        let gqg = validate(f, g, qc, dt)?;
        let overflow = CoreError::NonFinite {
            what: "exp(M dt) (overflow)",
        };
        let (one, half) = (T::one(), c::<T>(0.5));
        let u = eps::<T>() * half;
        let gamma = |n: usize| {
            let nu = c::<T>(n as f64) * u;
            nu / (one - nu)
        };
        let (a0, b0, q0) = (-(f * dt), f.transpose() * dt, gqg * dt);
        // The series' convergence is set by ||F Δt|| alone: the noise block enters `E12`
        // linearly, its size scales the result, not the number of terms or doublings.
        let norm = a0.norm();
        if !(norm.is_finite() && q0.norm().is_finite()) {
            return Err(overflow);
        }
        // Scaling: h = Δt / 2^s with ||F h||_F <= 1/2; the factor is an exact power of two.
        let (mut s, mut x, mut scale) = (0usize, norm, one);
        while x > half {
            x *= half;
            scale *= half;
            s += 1;
        }
        if scale < <T as Float>::min_positive_value() {
            return Err(CoreError::InvalidParameter {
                name: "F dt",
                reason: "too large to scale into the exponent range",
            });
        }
        let (a, b, q) = (a0 * scale, b0 * scale, q0 * scale);
        let qn = q.norm();
        // Taylor series of the blocks, with running error bounds (Frobenius).
        let g_step = gamma(N + 2);
        let (mut pk, mut tk) = (SMatrix::<T, N, N>::identity(), SMatrix::<T, N, N>::zeros());
        let (mut e22, mut e12) = (pk, tk);
        let (mut err_p, mut err_t) = (T::zero(), T::zero());
        let (mut err22, mut err12) = (T::zero(), T::zero());
        // With x >= ||A||_F = ||B||_F: x^k / k! bounds ||P_k||, ||Q|| x^(k-1) / (k-1)! bounds ||T_k||
        // (T_k = S_k / k!, S_k = Σ_{i<k} A^i Q B^(k-1-i) has k terms).
        let (mut k, mut xk) = (0usize, one);
        let tiny = eps::<T>() / c::<T>(16.0);
        while k < 64 {
            k += 1;
            let kt = c::<T>(k as f64);
            let (p_prev, t_prev) = (pk, tk);
            let (p_prev_n, t_prev_n) = (p_prev.norm(), t_prev.norm());
            tk = (a * t_prev + q * p_prev) / kt;
            pk = (p_prev * b) / kt;
            err_t = (x * err_t + qn * err_p + g_step * (x * t_prev_n + qn * p_prev_n)) / kt;
            err_p = (x * err_p + g_step * x * p_prev_n) / kt;
            e22 += pk;
            e12 += tk;
            err22 += err_p + u * e22.norm();
            err12 += err_t + u * e12.norm();
            xk = xk * x / kt;
            if xk <= tiny {
                break;
            }
        }
        // Tails: ||Σ_{j>m} P_j|| <= x^{m+1}/(m+1)! / (1 - x/(m+2)), and ||T_j|| <= ||Q|| x^{j-1}/(j-1)!.
        let kt = c::<T>(k as f64);
        let tail_p = xk * x / (kt + one) / (one - x / (kt + one + one));
        let tail_t = qn * xk / (one - x / (kt + one));
        let mut phi = e22.transpose();
        let e0 = err22 + tail_p;
        let r0 = rho(&phi);
        let e12n = e12.norm();
        let qd_raw = phi * e12;
        let mut qd = (qd_raw + qd_raw.transpose()) * half;
        let f0 = e0 * e12n + r0 * (err12 + tail_t) + (gamma(N) + u) * r0 * e12n;
        // Doubling, with entrywise bounds `|ΔΦ| <= E`, `|ΔQ_d| <= F` (the Taylor part's
        // Frobenius bounds bound every entry): `E ← |Φ| E + E |Φ| + γ_N |Φ| |Φ|`,
        // `F ← |Φ| F |Φ|^T + F + E |Q_d| |Φ|^T + |Φ| |Q_d| E^T + γ_{2N+1} (|Φ| |Q_d| |Φ|^T + |Q_d|)`
        // to first order (Higham §3.5: `|fl(A B) - A B| <= γ_n |A| |B|`). Entrywise bounds follow
        // the structure of `Φ`; norm bounds would grow like `||Φ||` per doubling even where
        // `Φ^k` does not (a shear's off-diagonal entry).
        let mut e_m = SMatrix::<T, N, N>::repeat(e0);
        let mut f_m = SMatrix::<T, N, N>::repeat(f0);
        let (g_n, g_dbl) = (gamma(N), gamma(2 * N + 1));
        for _ in 0..s {
            let (ap, aq) = (phi.abs(), qd.abs());
            let next_q = phi * qd * phi.transpose() + qd;
            let apq = ap * aq;
            f_m = ap * f_m * ap.transpose()
                + f_m
                + e_m * aq * ap.transpose()
                + apq * e_m.transpose()
                + (apq * ap.transpose() + aq) * g_dbl;
            e_m = ap * e_m + e_m * ap + (ap * ap) * g_n;
            qd = (next_q + next_q.transpose()) * half;
            phi = phi * phi;
        }
        let (e, fq) = (e_m.norm(), f_m.norm());
        if !phi.iter().chain(qd.iter()).all(|v| v.is_finite()) {
            return Err(overflow);
        }
        let rel = |err: T, m: &SMatrix<T, N, N>| {
            let n = m.norm();
            if err == T::zero() {
                T::zero()
            } else if n > T::zero() {
                err / n
            } else {
                <T as Float>::infinity()
            }
        };
        let error = ErrorEstimate {
            phi: rel(e, &phi),
            qd: rel(fq, &qd),
        };
        let limit = Float::sqrt(eps::<T>());
        let worst = Float::max(error.phi, error.qd);
        if worst.is_nan() || worst > limit {
            return Err(CoreError::Inaccurate {
                what: "Van Loan discretisation",
                bound: to_f64(worst),
                limit: to_f64(limit),
            });
        }
        Ok(Discretised {
            step: DiscreteStep::new(phi, qd)?,
            error,
        })
    }
}

/// Truncated Taylor series of a chosen order (`order >= 1`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Taylor {
    /// Highest power of `FΔt` kept in `Φ` (the `Q_d` series keeps the matching `order` terms).
    pub order: usize,
}

impl Taylor {
    /// A Taylor discretiser of the given order; errors for `order == 0`.
    ///
    /// # Errors
    ///
    /// [`CoreError::InvalidParameter`] for `order = 0`.
    pub fn new(order: usize) -> Result<Self, CoreError> {
        if order == 0 {
            return Err(CoreError::InvalidParameter {
                name: "order",
                reason: "a Taylor discretiser needs order >= 1",
            });
        }
        Ok(Self { order })
    }
}

impl<T: Scalar> Discretiser<T> for Taylor {
    fn discretise<const N: usize, const W: usize>(
        &self,
        f: &SMatrix<T, N, N>,
        g: &SMatrix<T, N, W>,
        qc: &SpectralDensity<T, W>,
        dt: T,
    ) -> Result<Discretised<T, N>, CoreError> {
        let gqg = validate(f, g, qc, dt)?;
        let p = self.order.max(1);
        let fdt = f * dt;
        // Φ = Σ_{k=0}^{p} (FΔt)^k / k!
        let mut phi = SMatrix::<T, N, N>::identity();
        let mut term = SMatrix::<T, N, N>::identity();
        for k in 1..=p {
            term = term * fdt / c::<T>(k as f64);
            phi += term;
        }
        let next_phi = term * fdt / c::<T>((p + 1) as f64);
        // Q_d = Σ_{k=0}^{p-1} Δt^{k+1}/(k+1)! L^k(S), L(X) = F X + X F^T: iterate
        // T_k = Δt/(k+1) (FΔt T_{k-1}/Δt ... ) written with X_k = Δt^{k+1}/(k+1)! L^k(S):
        // X_0 = S Δt, X_k = (FΔt X_{k-1} + X_{k-1} (FΔt)^T) / (k+1).
        let mut x = gqg * dt;
        let mut qd = x;
        for k in 1..p {
            x = (fdt * x + x * fdt.transpose()) / c::<T>((k + 1) as f64);
            qd += x;
        }
        let next_qd = (fdt * x + x * fdt.transpose()) / c::<T>((p + 1) as f64);
        let r = fdt.norm() / c::<T>((p + 2) as f64);
        let tail = if r < T::one() {
            T::one() / (T::one() - r)
        } else {
            c::<T>(f64::INFINITY)
        };
        let rel = |omitted: T, kept: T| {
            if kept == T::zero() {
                if omitted == T::zero() {
                    T::zero()
                } else {
                    c::<T>(f64::INFINITY)
                }
            } else {
                Float::max(omitted * tail / kept, eps::<T>())
            }
        };
        Ok(Discretised {
            step: DiscreteStep::new(phi, qd)?,
            error: ErrorEstimate {
                phi: rel(next_phi.norm(), phi.norm()),
                qd: rel(next_qd.norm(), qd.norm()),
            },
        })
    }
}

/// First-order discretisation `Φ = I + FΔt`, `Q_d = G Q_c G^T Δt` (Taylor of order 1).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FirstOrder;

impl<T: Scalar> Discretiser<T> for FirstOrder {
    fn discretise<const N: usize, const W: usize>(
        &self,
        f: &SMatrix<T, N, N>,
        g: &SMatrix<T, N, W>,
        qc: &SpectralDensity<T, W>,
        dt: T,
    ) -> Result<Discretised<T, N>, CoreError> {
        Taylor { order: 1 }.discretise(f, g, qc, dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector1, Vector2};

    /// Brown & Hwang, *Introduction to Random Signals and Applied Kalman Filtering*, example
    /// of Van Loan's method: F = [[0,1],[-1,0]], G = [0;2], unit white noise, Δt = 0.1.
    #[test]
    fn van_loan_brown_hwang() {
        let f = Matrix2::new(0.0, 1.0, -1.0, 0.0);
        let g = Vector2::new(0.0, 2.0);
        let q = SpectralDensity::Diagonal(Vector1::new(1.0));
        let d = VanLoan.discretise(&f, &g, &q, 0.1).unwrap();
        let expect = Matrix2::new(0.0013306692, 0.0199334222, 0.0199334222, 0.3986693308);
        // The published values carry 10 decimals: agreement to half a unit in the last place.
        assert!((d.step.qd() - expect).abs().max() < 5e-11);
        let phi = Matrix2::new(0.1f64.cos(), 0.1f64.sin(), -(0.1f64.sin()), 0.1f64.cos());
        assert!((d.step.phi() - phi).abs().max() < 8.0 * f64::EPSILON);
    }

    #[test]
    fn rejects_bad_input() {
        let f = Matrix2::new(0.0, 1.0, 0.0, 0.0);
        let g = Vector2::new(0.0, 1.0);
        let q = SpectralDensity::Diagonal(Vector1::new(1.0));
        assert!(matches!(
            VanLoan.discretise(&f, &g, &q, 0.0),
            Err(CoreError::NonPositiveStep { .. })
        ));
        assert!(matches!(
            VanLoan.discretise(&f, &g, &q, f64::NAN),
            Err(CoreError::NonPositiveStep { .. })
        ));
        let bad = SpectralDensity::Diagonal(Vector1::new(-1.0));
        assert!(matches!(
            FirstOrder.discretise(&f, &g, &bad, 0.1),
            Err(CoreError::NotPositiveSemiDefinite { .. })
        ));
        let f_nan = Matrix2::new(f64::NAN, 1.0, 0.0, 0.0);
        assert!(matches!(
            Taylor::new(3).unwrap().discretise(&f_nan, &g, &q, 0.1),
            Err(CoreError::NonFinite { .. })
        ));
        assert!(Taylor::new(0).is_err());
    }

    #[test]
    fn taylor_error_estimate_brackets_true_error() {
        let f = Matrix2::new(0.0, 1.0, -4.0, -0.4);
        let g = Vector2::new(0.0, 1.0);
        let q = SpectralDensity::Diagonal(Vector1::new(2.0));
        let exact = VanLoan.discretise(&f, &g, &q, 0.2).unwrap();
        for order in 1..6 {
            let d = match Taylor::new(order).unwrap().discretise(&f, &g, &q, 0.2) {
                Ok(d) => d,
                // Order 2 truncates Q_d to S Δt + (F S + S F^T) Δt²/2 = [[0, 0.04], [0.04, 0.368]]
                // (S = G Q_c G^T = diag(0, 2)): a zero variance with a non-zero covariance, an
                // indefinite matrix, which DiscreteStep refuses rather than hand to a filter.
                Err(CoreError::NegativePivot { what: "Q_d", .. }) if order == 2 => continue,
                Err(e) => panic!("order {order}: {e}"),
            };
            let true_phi = (d.step.phi() - exact.step.phi()).norm() / exact.step.phi().norm();
            // The first omitted term dominates the remainder: the estimate is within a factor
            // of a few of the truth (not a bound on the exact value, an order of magnitude).
            assert!(true_phi <= 3.0 * d.error.phi + 1e-15, "order {order}");
            assert!(true_phi >= d.error.phi / 30.0, "order {order}");
        }
    }
}
