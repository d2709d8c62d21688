//! The UD form: `P = U D U^T` with unit upper-triangular `U` and diagonal `D >= 0`, never
//! re-forming `P` in predict or update.
//!
//! Time update (Thornton 1976): with `Q_d = U_q D_q U_q^T`,
//! `P⁻ = [Φ U, U_q] diag(D, D_q) [Φ U, U_q]^T`, re-factorised by modified weighted
//! Gram-Schmidt ([`kestrel_core::linalg::mwgs_upper`]: `U_q` is upper triangular). A diagonal
//! `Q_d` is used as is (`U_q = I`).
//!
//! Scalar measurement update (Bierman 1977, §V.3), for `z = h^T x + v`, `E[v²] = r`:
//!
//! ```text
//! f = U^T h,  v_j = D_j f_j,  α_0 = r
//! for j = 1..N:  α_j = α_{j-1} + v_j f_j
//!                D_j ← D_j α_{j-1} / α_j,   b_j ← v_j,   p_j = -f_j / α_{j-1}
//!                for i < j:  U_ij ← U_ij + b_i p_j,   b_i ← b_i + U_ij(old) v_j
//! K = b / α_N
//! ```
//!
//! Vector measurements are processed sequentially after whitening `R`. Cost per scalar:
//! `O(N²)`; per time update `O(N³)`. References: Bierman, *Factorization Methods for Discrete
//! Sequential Estimation* (1977); Thornton, NASA TM-33-798 (1976); Grewal & Andrews §6.5–6.6.

use kestrel_core::linalg::{Udu, all_finite, min_eigenvalue, mwgs_upper, udu_reconstruct};
use kestrel_core::scalar::to_f64;
use kestrel_core::{DiscreteStep, MeasurementModel, Scalar};
use nalgebra::{SMatrix, SVector};

use crate::error::FilterError;
use crate::innovation::{Gate, UpdateOutcome};
use crate::traits::{
    FormKind, Health, KalmanFilter, Prior, check_variance, measurement, passes, reset_states,
    sequential, sequential_innovation, validate_prior, variance_bound,
};

/// A Kalman filter in Bierman-Thornton UD form.
#[derive(Debug, Clone, PartialEq)]
pub struct UdFilter<T: Scalar, const N: usize> {
    x: SVector<T, N>,
    u: SMatrix<T, N, N>,
    d: SVector<T, N>,
    /// `(rcond, variance margin)` of the last accepted update.
    last: Option<(T, Option<T>)>,
}

impl<T: Scalar, const N: usize> UdFilter<T, N> {
    /// A filter with prior `(x, P)`; `P` is factorised once here.
    ///
    /// # Errors
    ///
    /// [`FilterError::NonFinite`] for a non-finite state; [`FilterError::Core`] for a `P` that
    /// is not finite, symmetric to rounding and positive semi-definite
    /// ([`kestrel_core::linalg::factor_psd`]: the same verdict for every form).
    pub fn new(x: SVector<T, N>, p: SMatrix<T, N, N>) -> Result<Self, FilterError> {
        let Prior {
            x,
            factor: Udu { u, d },
            ..
        } = validate_prior(&x, &p)?;
        Ok(Self {
            x,
            u,
            d,
            last: None,
        })
    }

    /// A filter from factors the caller already has: `P = U D U^T` with `U` unit upper
    /// triangular (its strict lower triangle must be zero and its diagonal one) and
    /// `D >= 0`, all finite. Nothing is re-factorised: the filter carries exactly these.
    ///
    /// # Errors
    ///
    /// [`FilterError::NonFinite`] for a non-finite state or factor,
    /// [`FilterError::NotUnitUpperTriangular`] for a `U` of another shape,
    /// [`FilterError::NegativeOrNonFiniteUdDiagonal`] for a negative `D_j`.
    pub fn from_ud(
        x: SVector<T, N>,
        u: SMatrix<T, N, N>,
        d: SVector<T, N>,
    ) -> Result<Self, FilterError> {
        if !all_finite(&x) {
            return Err(FilterError::NonFinite {
                what: "prior state",
            });
        }
        if !(all_finite(&u) && all_finite(&d)) {
            return Err(FilterError::NonFinite { what: "U or D" });
        }
        for j in 0..N {
            for i in j..N {
                let want = if i == j { T::one() } else { T::zero() };
                if u[(i, j)] != want {
                    return Err(FilterError::NotUnitUpperTriangular { row: i, column: j });
                }
            }
        }
        check_d(&d)?;
        Ok(Self {
            x,
            u,
            d,
            last: None,
        })
    }

    /// The unit upper-triangular factor `U`.
    pub fn u(&self) -> &SMatrix<T, N, N> {
        &self.u
    }

    /// The diagonal factor `D`.
    pub fn d(&self) -> &SVector<T, N> {
        &self.d
    }
}

/// Every `D_j` finite and `>= 0`, or the first offender as a typed error.
///
/// Runs three times per predict-update cycle, so the test itself is branch-free (`0 <= v <= MAX`
/// is false for NaN and ±∞); the offender is searched for only when it fails.
#[inline(always)]
fn check_d<T: Scalar, const N: usize>(d: &SVector<T, N>) -> Result<(), FilterError> {
    let max = <T as num_traits::Float>::max_value();
    let ok = d
        .iter()
        .fold(true, |ok, v| ok & (*v >= T::zero()) & (*v <= max));
    if ok { Ok(()) } else { first_bad_d(d) }
}

/// The slow path of [`check_d`]: the first `D_j` that is negative or not finite, as a typed
/// error.
#[cold]
#[inline(never)]
fn first_bad_d<T: Scalar, const N: usize>(d: &SVector<T, N>) -> Result<(), FilterError> {
    match d.iter().position(|v| !(v.is_finite() && *v >= T::zero())) {
        Some(index) => Err(FilterError::NegativeOrNonFiniteUdDiagonal {
            index,
            value: to_f64(d[index]),
        }),
        None => Ok(()),
    }
}

/// `Φ U` for unit upper-triangular `U`: `(Φ U)_ik = Φ_ik + Σ_{l<k} Φ_il U_lk`
/// (N²(N-1)/2 multiplications instead of N³).
#[inline]
fn phi_times_unit_upper<T: Scalar, const N: usize>(
    phi: &SMatrix<T, N, N>,
    u: &SMatrix<T, N, N>,
) -> SMatrix<T, N, N> {
    let mut out = *phi;
    for k in 1..N {
        for l in 0..k {
            let ulk = u[(l, k)];
            for i in 0..N {
                out[(i, k)] += phi[(i, l)] * ulk;
            }
        }
    }
    out
}

/// Bierman's scalar update on copies of `U`, `D`; returns the gain, `s` and its margin
/// `s / bound`.
///
/// `s = α_N = r + Σ_j D_j f_j²` with `f = U^T h`. Each computed `f̂_j` is within `γ g_j` of the
/// exact `f_j`, `g = |U|^T |h|`, `γ = (N + 1) ε` (twice `γ_N`; Higham, *Accuracy and
/// Stability*, §3.1), so `|f̂_j² - f_j²| <= 2 γ |f̂_j| g_j + 3 γ² g_j²`, and the sum of the
/// `N + 1` positive terms adds `γ Σ D_j f̂_j²`: the bound [`check_variance`] tests `s` against.
/// It uses the computed `f̂`, so it is small where the factors resolve `h` well (the sequential
/// Grewal & Andrews update) and reaches `s` only where the digits are really gone.
fn bierman<T: Scalar, const N: usize>(
    u: &mut SMatrix<T, N, N>,
    d: &mut SVector<T, N>,
    h: &SVector<T, N>,
    r: T,
) -> Result<(SVector<T, N>, T, T), FilterError> {
    // f = U^T h with U unit upper triangular: f_j = h_j + Σ_{i<j} U_ij h_i; g likewise in |·|.
    let mut f = *h;
    let mut g = h.abs();
    for j in 1..N {
        for i in 0..j {
            f[j] += u[(i, j)] * h[i];
            g[j] += <T as num_traits::Float>::abs(u[(i, j)] * h[i]);
        }
    }
    let bound = variance_bound(d, &f, &g);
    let v = d.component_mul(&f);
    let mut b = SVector::<T, N>::zeros();
    let mut alpha = r;
    // One reciprocal per α (N + 1 divisions instead of 3N): `1/α_{j-1}` serves `p_j` and,
    // with `1/α_j`, the `D_j` ratio; `1/α_N` the gain.
    let mut inv_prev = T::one() / r;
    let max = <T as num_traits::Float>::max_value();
    for j in 0..N {
        let alpha_prev = alpha;
        alpha = alpha_prev + v[j] * f[j];
        // `0 < α <= MAX` is `α > 0 and finite` (false for NaN) in two float compares;
        // `is_finite` compiled to about 15 integer instructions per `α`.
        if !(alpha > T::zero() && alpha <= max) {
            return Err(FilterError::NotPositiveDefiniteInnovation {
                min_eigenvalue: to_f64(alpha),
            });
        }
        let inv = T::one() / alpha;
        d[j] = d[j] * alpha_prev * inv;
        b[j] = v[j];
        let pj = -f[j] * inv_prev;
        for i in 0..j {
            let uij = u[(i, j)];
            u[(i, j)] = uij + b[i] * pj;
            b[i] += uij * v[j];
        }
        inv_prev = inv;
    }
    let margin = check_variance(alpha, bound)?;
    Ok((b * inv_prev, alpha, margin))
}

impl<T: Scalar, const N: usize> KalmanFilter<T, N> for UdFilter<T, N> {
    fn form(&self) -> FormKind {
        FormKind::Ud
    }

    /// Always inlined, like the covariance form's: a call from the caller's loop slows the
    /// 5-state UD step measurably.
    #[inline(always)]
    fn predict(&mut self, step: &DiscreteStep<T, N>) -> Result<(), FilterError> {
        // Q_d = U_q D_q U_q^T, validated and factorised once when the step was built.
        let Udu { u: uq, d: dq } = *step.qd_factor();
        // `U_q` is upper triangular (the identity for a diagonal `Q_d`).
        let Udu { u, d } = mwgs_upper(phi_times_unit_upper(step.phi(), &self.u), &self.d, uq, &dq);
        let x = *step.phi() * self.x;
        if !(all_finite(&x) && all_finite(&u)) {
            return Err(FilterError::NonFinite {
                what: "predicted state or U",
            });
        }
        check_d(&d)?;
        self.x = x;
        self.u = u;
        self.d = d;
        Ok(())
    }

    fn update<Mm, const M: usize>(
        &mut self,
        model: &Mm,
        op: &Mm::Op,
        z: &SVector<T, M>,
        gate: Option<Gate<T>>,
    ) -> Result<UpdateOutcome<T, N, M>, FilterError>
    where
        Mm: MeasurementModel<T, N, M> + ?Sized,
    {
        let m = measurement(model, op, &self.x, z)?;
        let h = m.h;
        // P H^T = U D (U^T H^T), from the factors, for the byproduct S (for a scalar the
        // Bierman pass gives it: P h = K s).
        let pht = (M > 1).then(|| {
            let mut df = self.u.transpose() * h.transpose();
            for j in 0..N {
                for k in 0..M {
                    df[(j, k)] *= self.d[j];
                }
            }
            self.u * df
        });
        let (mut x, mut u, mut d) = (self.x, self.u, self.d);
        let seq = sequential(&mut x, &m, |hi, ri| bierman(&mut u, &mut d, hi, ri))?;
        let inn = sequential_innovation(&m, pht.as_ref(), seq);
        if !passes(gate, inn.nis) {
            return Ok(UpdateOutcome::Rejected(inn));
        }
        if !all_finite(&u) {
            return Err(FilterError::NonFinite { what: "updated U" });
        }
        check_d(&d)?;
        self.x = x;
        self.u = u;
        self.d = d;
        self.last = Some((inn.rcond, inn.variance_margin));
        Ok(UpdateOutcome::Accepted(inn))
    }

    fn state(&self) -> &SVector<T, N> {
        &self.x
    }

    fn covariance(&self) -> SMatrix<T, N, N> {
        udu_reconstruct(&self.u, &self.d)
    }

    /// `e^T (U D U^T)^{-1} e = Σ_j y_j² / D_j` with `U y = e` (back substitution on the unit
    /// upper-triangular `U`).
    fn nees(&self, e: &SVector<T, N>) -> Option<T> {
        let mut y = *e;
        for i in (0..N).rev() {
            for k in i + 1..N {
                let yk = y[k];
                y[i] -= self.u[(i, k)] * yk;
            }
        }
        let mut sum = T::zero();
        for j in 0..N {
            if self.d[j].partial_cmp(&T::zero()) != Some(std::cmp::Ordering::Greater) {
                return None;
            }
            sum += y[j] * y[j] / self.d[j];
        }
        Some(sum)
    }

    fn reset(&mut self, states: &[usize]) -> Result<SVector<T, N>, FilterError> {
        reset_states(&mut self.x, states)
    }

    fn health(&self) -> Health<T> {
        Health {
            min_eigenvalue: min_eigenvalue(&self.covariance()),
            min_ud_diagonal: Some(self.d.min()),
            asymmetry: T::zero(),
            innovation_rcond: self.last.map(|l| l.0),
            innovation_digits: self.last.and_then(|l| l.1).map(num_traits::Float::log10),
        }
    }
}
