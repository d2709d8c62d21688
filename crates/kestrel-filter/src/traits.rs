//! The one trait every numerical form implements, and the helpers the forms share.

use kestrel_core::linalg::{Udu, all_finite, factor_psd, is_diagonal, rcond_symmetric};
use kestrel_core::linalg::{asymmetry, min_eigenvalue};
use kestrel_core::scalar::{c, eps, to_f64};
use kestrel_core::{CoreError, DiscreteStep, MeasurementModel, Scalar};
use nalgebra::{SMatrix, SVector};
use num_traits::Float;

use crate::error::FilterError;
use crate::innovation::{Gate, Innovation, UpdateOutcome, analyse};

/// Which numerical form carries the covariance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum FormKind {
    /// Covariance form with the conventional update `P⁺ = (I - K H) P⁻`.
    Conventional,
    /// Covariance form with Joseph's stabilised update.
    Joseph,
    /// Bierman-Thornton `U D U^T` factorisation.
    Ud,
    /// Square-root covariance `P = S S^T` (Householder time update, Potter update).
    #[cfg_attr(feature = "serde", serde(rename = "sqrt"))]
    SquareRoot,
}

impl FormKind {
    /// All forms, in a fixed order.
    pub const ALL: [FormKind; 4] = [
        FormKind::Conventional,
        FormKind::Joseph,
        FormKind::Ud,
        FormKind::SquareRoot,
    ];

    /// A short lower-case identifier (`conventional`, `joseph`, `ud`, `sqrt`).
    pub fn id(self) -> &'static str {
        match self {
            FormKind::Conventional => "conventional",
            FormKind::Joseph => "joseph",
            FormKind::Ud => "ud",
            FormKind::SquareRoot => "sqrt",
        }
    }
}

impl std::fmt::Display for FormKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

/// An identifier that names no form or mode; its message lists the known ones.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} {given:?}; known: {known}")]
pub struct UnknownName {
    /// `form` or `update mode`.
    pub what: &'static str,
    /// The identifier given.
    pub given: String,
    /// The known identifiers, comma-separated.
    pub known: &'static str,
}

impl std::str::FromStr for FormKind {
    type Err = UnknownName;
    /// Parses [`FormKind::id`].
    ///
    /// ```
    /// use kestrel_filter::FormKind;
    /// assert_eq!("ud".parse::<FormKind>(), Ok(FormKind::Ud));
    /// assert!("kalman".parse::<FormKind>().unwrap_err().to_string().contains("joseph"));
    /// ```
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        FormKind::ALL
            .into_iter()
            .find(|f| f.id() == s)
            .ok_or_else(|| UnknownName {
                what: "form",
                given: s.to_string(),
                known: "conventional, joseph, ud, sqrt",
            })
    }
}

impl UpdateMode {
    /// `batch` or `sequential`.
    pub fn id(self) -> &'static str {
        match self {
            UpdateMode::Batch => "batch",
            UpdateMode::Sequential => "sequential",
        }
    }
}

impl std::fmt::Display for UpdateMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

impl std::str::FromStr for UpdateMode {
    type Err = UnknownName;
    /// Parses [`UpdateMode::id`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [UpdateMode::Batch, UpdateMode::Sequential]
            .into_iter()
            .find(|m| m.id() == s)
            .ok_or_else(|| UnknownName {
                what: "update mode",
                given: s.to_string(),
                known: "batch, sequential",
            })
    }
}

/// How a vector measurement is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum UpdateMode {
    /// All components at once with the `M x M` innovation covariance.
    #[default]
    Batch,
    /// One scalar at a time after whitening `R` (exact for linear(ised) models).
    Sequential,
}

/// A per-step numerical-health report.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Health<T: Scalar> {
    /// Smallest eigenvalue of the (symmetric part of the) represented covariance.
    pub min_eigenvalue: T,
    /// Smallest `D` element (UD form only).
    pub min_ud_diagonal: Option<T>,
    /// Relative asymmetry `||P - P^T||_F / ||P||_F` of the stored covariance (0 by construction
    /// for factored forms).
    pub asymmetry: T,
    /// `rcond(S)` of the last update, if any.
    pub innovation_rcond: Option<T>,
    /// The significant decimal digits left in the last update's least accurate scalar
    /// innovation variance, `log10(s / bound)` with `bound` the rounding error bound of `s`
    /// derived from the form's own factors ([`Innovation::variance_digits`]); `None` before
    /// any update and for batch vector updates (whose `rcond` speaks for them).
    pub innovation_digits: Option<T>,
}

impl<T: Scalar> std::fmt::Display for Health<T> {
    /// One line: `λ_min …, min D …, asymmetry …, rcond(S) …, digits …` (absent fields as `-`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let opt = |v: Option<T>| v.map_or("-".to_string(), |v| format!("{:.3e}", to_f64(v)));
        write!(
            f,
            "λ_min {:.3e}, min D {}, asymmetry {:.3e}, rcond(S) {}, innovation digits {}",
            to_f64(self.min_eigenvalue),
            opt(self.min_ud_diagonal),
            to_f64(self.asymmetry),
            opt(self.innovation_rcond),
            self.innovation_digits
                .map_or("-".to_string(), |v| format!("{:.1}", to_f64(v)))
        )
    }
}

/// A Kalman filter in some numerical form.
///
/// Every update computes the innovation, its covariance and the NIS *before* touching the
/// state, can gate on a NIS threshold, and commits state and covariance together or not at
/// all: on `Err` or [`UpdateOutcome::Rejected`] the filter is bit-identical to before.
pub trait KalmanFilter<T: Scalar, const N: usize> {
    /// Which form this is.
    fn form(&self) -> FormKind;

    /// Time update `x ← Φ x`, `P ← Φ P Φ^T + Q_d`.
    fn predict(&mut self, step: &DiscreteStep<T, N>) -> Result<(), FilterError>;

    /// Measurement update with `model` linearised at `op`, measurement `z`, optional gate.
    fn update<Mm, const M: usize>(
        &mut self,
        model: &Mm,
        op: &Mm::Op,
        z: &SVector<T, M>,
        gate: Option<Gate<T>>,
    ) -> Result<UpdateOutcome<T, N, M>, FilterError>
    where
        Mm: MeasurementModel<T, N, M> + ?Sized;

    /// Current state estimate.
    fn state(&self) -> &SVector<T, N>;

    /// The represented covariance (reconstructed from the factors for factored forms; a read,
    /// never fed back into the filter).
    fn covariance(&self) -> SMatrix<T, N, N>;

    /// The squared Mahalanobis norm `e^T P^{-1} e` of an error `e` (a NEES), computed from the
    /// form's own representation (never from a re-formed `P` for the factored forms); `None`
    /// if the represented `P` is singular or not positive definite to working precision.
    fn nees(&self, e: &SVector<T, N>) -> Option<T>;

    /// Error-state reset for feedback compensation: returns the estimate with only the chosen
    /// states kept (the correction to apply to the nominal system) and zeroes them in the filter.
    /// The covariance is unchanged: it describes the error of the (corrected) estimate.
    fn reset(&mut self, states: &[usize]) -> Result<SVector<T, N>, FilterError>;

    /// Numerical health of the current covariance representation.
    fn health(&self) -> Health<T>;
}

/// A validated prior: the state, the symmetrised covariance and its `U D U^T` factors.
pub(crate) struct Prior<T: Scalar, const N: usize> {
    pub x: SVector<T, N>,
    pub p: SMatrix<T, N, N>,
    pub factor: Udu<T, N>,
}

/// Validates a prior `(x, P)` once, for every form alike: `x` finite and `P` through
/// [`factor_psd`] (finite, symmetric to rounding, PSD by its pivots). Every form then starts
/// from the same symmetrised `P` (or its factors), so they give one verdict on any prior.
pub(crate) fn validate_prior<T: Scalar, const N: usize>(
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
) -> Result<Prior<T, N>, FilterError> {
    if !all_finite(x) {
        return Err(FilterError::NonFinite {
            what: "prior state",
        });
    }
    let (p, factor) = factor_psd(p, "prior covariance")?;
    Ok(Prior { x: *x, p, factor })
}

/// Shared reset logic: checks the indices first (so an error changes nothing), then moves the
/// chosen states out of `x`.
pub(crate) fn reset_states<T: Scalar, const N: usize>(
    x: &mut SVector<T, N>,
    states: &[usize],
) -> Result<SVector<T, N>, FilterError> {
    if let Some(&index) = states.iter().find(|&&i| i >= N) {
        return Err(FilterError::StateIndexOutOfRange {
            index,
            dimension: N,
        });
    }
    let mut correction = SVector::<T, N>::zeros();
    for &i in states {
        correction[i] = x[i];
        x[i] = T::zero();
    }
    Ok(correction)
}

/// A measurement linearised at the estimate and validated, the start of every update.
pub(crate) struct Measurement<T: Scalar, const N: usize, const M: usize> {
    /// `H(op)`.
    pub h: SMatrix<T, M, N>,
    /// `R(op)`, symmetrised.
    pub r: SMatrix<T, M, M>,
    /// `ν = residual(z, ẑ(x̂; op))`.
    pub residual: SVector<T, M>,
    /// `None` for a diagonal `R` (its scalars are used as they are); otherwise the upper
    /// triangular `L = U_R D_R^{1/2}` with `R = L L^T`, for whitening.
    pub whitening: Option<SMatrix<T, M, M>>,
}

/// Linearises `model` at the estimate and validates what every form and mode needs, in this
/// order (the first failure is the one reported): `M > 0`; the residual, `H` and `R` finite;
/// `R` symmetric to rounding and positive definite by its `U D U^T` pivots
/// ([`factor_psd`], every pivot `> 0`). One place, one verdict: every form in every mode
/// accepts or refuses the same measurement.
#[inline(always)]
pub(crate) fn measurement<T: Scalar, Mm, const N: usize, const M: usize>(
    model: &Mm,
    op: &Mm::Op,
    x: &SVector<T, N>,
    z: &SVector<T, M>,
) -> Result<Measurement<T, N, M>, FilterError>
where
    Mm: MeasurementModel<T, N, M> + ?Sized,
{
    if M == 0 {
        return Err(FilterError::EmptyMeasurement);
    }
    let (h, r, residual) = (
        model.h(op),
        model.r(op),
        model.residual(z, &model.predict(x, op)),
    );
    if !all_finite(&residual) {
        return Err(FilterError::NonFinite { what: "innovation" });
    }
    if !all_finite(&h) {
        return Err(FilterError::NonFinite { what: "H" });
    }
    if !all_finite(&r) {
        return Err(FilterError::NonFinite { what: "R" });
    }
    if M == 1 || is_diagonal(&r) {
        if (0..M).any(|i| r[(i, i)] <= T::zero()) {
            return Err(FilterError::NotPositiveDefiniteR);
        }
        return Ok(Measurement {
            h,
            r,
            residual,
            whitening: None,
        });
    }
    let (r, l) = whiten(&r)?;
    Ok(Measurement {
        h,
        r,
        residual,
        whitening: Some(l),
    })
}

/// A full `R` validated and factorised for whitening: the symmetrised `R` and the upper
/// triangular `L` with `R = L L^T` (out of line: the scalar and diagonal cases never need it).
#[allow(clippy::type_complexity)]
#[inline(never)]
fn whiten<T: Scalar, const M: usize>(
    r: &SMatrix<T, M, M>,
) -> Result<(SMatrix<T, M, M>, SMatrix<T, M, M>), FilterError> {
    let (r, f) = factor_psd(r, "R").map_err(|e| match e {
        CoreError::NegativePivot { .. } => FilterError::NotPositiveDefiniteR,
        other => FilterError::Core(other),
    })?;
    if f.d.iter().any(|d| *d <= T::zero()) {
        return Err(FilterError::NotPositiveDefiniteR);
    }
    Ok((r, f.sqrt()))
}

/// The batch pre-update analysis: `S = H P H^T + R`, its conditioning, NIS and gain.
///
/// `pht = P⁻ H^T` is computed by the form from its own representation. Returns the
/// byproducts and whether the gate passes. Refuses a numerically singular `S` and a NIS that
/// is not finite.
#[inline]
pub(crate) fn batch_analysis<T: Scalar, const N: usize, const M: usize>(
    m: &Measurement<T, N, M>,
    pht: &SMatrix<T, N, M>,
    gate: Option<Gate<T>>,
) -> Result<(Innovation<T, N, M>, bool), FilterError> {
    let s = m.h * pht + m.r;
    let (solver, nis, rcond) = analyse(&m.residual, &s)?;
    // K = P H^T S^{-1} = (S^{-1} H P)^T: solve, don't invert.
    let gain = solver.solve(&pht.transpose()).transpose();
    Ok((
        Innovation {
            residual: m.residual,
            s,
            gain,
            nis,
            rcond,
            variance_margin: None,
        },
        passes(gate, nis),
    ))
}

/// Whether the NIS passes the gate.
#[inline]
pub(crate) fn passes<T: Scalar>(gate: Option<Gate<T>>, nis: T) -> bool {
    gate.is_none_or(|g| nis <= g.threshold)
}

/// The test every scalar update makes of its innovation variance: the computed
/// `s = h^T P h + r` carries an absolute rounding error of at most `bound` (each form derives
/// it from its own factors); if `s <= bound`, not one significant digit of `s` is left and the
/// update would divide by rounding noise. Returns the margin `s / bound` (`10^digits`).
#[inline]
pub(crate) fn check_variance<T: Scalar>(s: T, bound: T) -> Result<T, FilterError> {
    let max = <T as Float>::max_value();
    if s > bound && s <= max {
        Ok(s / bound)
    } else if s.is_finite() && s > T::zero() {
        Err(FilterError::InnovationVarianceLost {
            variance: to_f64(s),
            bound: to_f64(bound),
        })
    } else {
        Err(FilterError::NotPositiveDefiniteInnovation {
            min_eigenvalue: to_f64(s),
        })
    }
}

/// The rounding bound of `Σ_j w_j f̂_j²` given `|f̂_j - f_j| <= γ g_j`, `γ = (N + 1) ε`:
/// `Σ_j w_j (2 γ |f̂_j| g_j + 3 γ² g_j² + γ f̂_j²)` (the UD form's Bierman update weighs by `D`,
/// the square-root form's Potter update uses unit weights).
#[inline]
pub(crate) fn variance_bound<T: Scalar, const N: usize>(
    w: &SVector<T, N>,
    f: &SVector<T, N>,
    g: &SVector<T, N>,
) -> T {
    let gamma = c::<T>((N + 1) as f64) * eps::<T>();
    let three = c::<T>(3.0);
    (0..N).fold(T::zero(), |acc, j| {
        let (fj, gj) = (Float::abs(f[j]), g[j]);
        acc + w[j] * gamma * (fj * (gj + gj) + three * gamma * gj * gj + fj * fj)
    })
}

/// What a sequential pass produces besides the updated copies.
pub(crate) struct SequentialResult<T: Scalar, const N: usize, const M: usize> {
    /// The effective gain `K` with `x⁺ = x⁻ + K ν` (equals `P H^T S^{-1}` in exact arithmetic).
    pub gain: SMatrix<T, N, M>,
    /// `Σ_i ν̃_i² / s_i` over the whitened scalars (equals `ν^T S^{-1} ν` in exact arithmetic).
    pub nis: T,
    /// The innovation variance `s` of the last scalar (for `M = 1` with its `R`: exactly
    /// `S = h^T P h + r`, so that `P h = K s` needs no further product).
    pub last_s: T,
    /// The smallest margin `s / bound` of any scalar ([`check_variance`]).
    pub margin: T,
}

/// Sequential processing of a vector measurement as `M` scalar updates, on the caller's copies.
///
/// A non-diagonal `R` is whitened first (`R = L L^T`, `L` from [`measurement`];
/// `H ← L^{-1} H`, `ν ← L^{-1} ν`, `r_i = 1`). For a linear(ised) model the `i`-th scalar
/// residual is corrected for the state change the previous scalars made:
/// `ν̃_i = ν_i - h_i^T (x - x⁻)`; the result equals the batch update in exact arithmetic, but
/// never needs the `M x M` `S` to be well conditioned: each scalar has
/// `s_i = h_i^T P h_i + r_i >= r_i > 0`.
///
/// `scalar(h_i, r_i)` updates the form's factor copy and returns `(k_i, s_i, margin_i)`,
/// having checked `s_i` ([`check_variance`]).
///
/// The effective gain: `δ_i = (I - k_i h_i^T) δ_{i-1} + k_i ν̃_i`, so `δ_M = G ν_w` with
/// `G ← (I - k_i h_i^T) G`, column `i` of `G` set to `k_i`; `K = G L^{-1}`.
#[inline]
pub(crate) fn sequential<T: Scalar, const N: usize, const M: usize, F>(
    x: &mut SVector<T, N>,
    m: &Measurement<T, N, M>,
    mut scalar: F,
) -> Result<SequentialResult<T, N, M>, FilterError>
where
    F: FnMut(&SVector<T, N>, T) -> Result<(SVector<T, N>, T, T), FilterError>,
{
    let (hw, nuw, rw) = match &m.whitening {
        None => (
            m.h,
            m.residual,
            SVector::<T, M>::from_fn(|i, _| m.r[(i, i)]),
        ),
        Some(l) => (
            l.solve_upper_triangular(&m.h)
                .ok_or(FilterError::NotPositiveDefiniteR)?,
            l.solve_upper_triangular(&m.residual)
                .ok_or(FilterError::NotPositiveDefiniteR)?,
            SVector::<T, M>::repeat(T::one()),
        ),
    };
    let x0 = *x;
    let mut g = SMatrix::<T, N, M>::zeros();
    let mut nis = T::zero();
    let mut last_s = T::zero();
    let mut margin = <T as Float>::infinity();
    for i in 0..M {
        let hi: SVector<T, N> = hw.row(i).transpose();
        // For the first scalar `x = x⁻` and `G = 0`: the correction and the `G` update are
        // exactly zero and skipped (for `M = 1`, the only case, at compile time).
        let nu_i = if i == 0 {
            nuw[i]
        } else {
            nuw[i] - hi.dot(&(*x - x0))
        };
        let (k, s, d) = scalar(&hi, rw[i])?;
        margin = Float::min(margin, d);
        nis += nu_i * nu_i / s;
        last_s = s;
        *x += k * nu_i;
        if i > 0 {
            let hg = hi.transpose() * g;
            g -= k * hg;
        }
        g.set_column(i, &k);
    }
    if !nis.is_finite() {
        return Err(FilterError::NonFinite { what: "NIS" });
    }
    if !all_finite(x) {
        return Err(FilterError::NonFinite {
            what: "updated state",
        });
    }
    let gain = match &m.whitening {
        None => g,
        // K = G L^{-1}  <=>  L^T K^T = G^T.
        Some(l) => l
            .transpose()
            .solve_lower_triangular(&g.transpose())
            .ok_or(FilterError::NotPositiveDefiniteR)?
            .transpose(),
    };
    Ok(SequentialResult {
        gain,
        nis,
        last_s,
        margin,
    })
}

/// Builds the byproducts of a sequential update. `pht = P⁻ H^T` from the form's factors;
/// `None` for a scalar measurement, where it is `K s` from the scalar pass itself.
#[inline]
pub(crate) fn sequential_innovation<T: Scalar, const N: usize, const M: usize>(
    m: &Measurement<T, N, M>,
    pht: Option<&SMatrix<T, N, M>>,
    seq: SequentialResult<T, N, M>,
) -> Innovation<T, N, M> {
    let s = match pht {
        Some(pht) => m.h * pht + m.r,
        None => SMatrix::<T, M, M>::from_element(seq.last_s),
    };
    Innovation {
        residual: m.residual,
        s,
        gain: seq.gain,
        nis: seq.nis,
        rcond: rcond_symmetric(&s),
        variance_margin: Some(seq.margin),
    }
}

/// Health of a stored covariance matrix.
pub(crate) fn covariance_health<T: Scalar, const N: usize>(
    p: &SMatrix<T, N, N>,
    last: Option<(T, Option<T>)>,
) -> Health<T> {
    Health {
        min_eigenvalue: min_eigenvalue(p),
        min_ud_diagonal: None,
        asymmetry: asymmetry(p),
        innovation_rcond: last.map(|l| l.0),
        innovation_digits: last.and_then(|l| l.1).map(Float::log10),
    }
}
