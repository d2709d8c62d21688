//! The one trait every numerical form implements, and the helpers the forms share.

use kestrel_core::linalg::{all_finite, is_diagonal};
use kestrel_core::linalg::{asymmetry, min_eigenvalue};
use kestrel_core::{DiscreteStep, MeasurementModel, Scalar};
use nalgebra::{SMatrix, SVector};

use crate::error::FilterError;
use crate::innovation::{Gate, Innovation, UpdateOutcome, analyse, whitening};
use kestrel_core::linalg::rcond_symmetric;

/// Which numerical form carries the covariance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FormKind {
    /// Covariance form with the conventional update `P⁺ = (I - K H) P⁻`.
    Conventional,
    /// Covariance form with Joseph's stabilised update.
    Joseph,
    /// Bierman-Thornton `U D U^T` factorisation.
    Ud,
    /// Square-root covariance `P = S S^T` (Householder time update, Potter update).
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

/// How a vector measurement is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UpdateMode {
    /// All components at once with the `M x M` innovation covariance.
    #[default]
    Batch,
    /// One scalar at a time after whitening `R` (exact for linear(ised) models).
    Sequential,
}

/// A per-step numerical-health report.
#[derive(Debug, Clone, Copy, PartialEq)]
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

    /// Error-state reset for feedback compensation: returns the estimate with only the chosen
    /// states kept (the correction to apply to the nominal system) and zeroes them in the filter.
    /// The covariance is unchanged: it describes the error of the (corrected) estimate.
    fn reset(&mut self, states: &[usize]) -> Result<SVector<T, N>, FilterError>;

    /// Numerical health of the current covariance representation.
    fn health(&self) -> Health<T>;
}

/// Validates a prior `(x, P)`.
pub(crate) fn validate_prior<T: Scalar, const N: usize>(
    x: &SVector<T, N>,
    p: &SMatrix<T, N, N>,
) -> Result<(), FilterError> {
    if !all_finite(x) {
        return Err(FilterError::NonFinite {
            what: "prior state",
        });
    }
    kestrel_core::linalg::check_psd(p, "prior covariance")?;
    Ok(())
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

/// The model linearised at the estimate: `(H(op), R(op), ν = residual(z, ẑ(x̂; op)))`.
#[inline]
#[allow(clippy::type_complexity)]
pub(crate) fn linearise<T: Scalar, Mm, const N: usize, const M: usize>(
    model: &Mm,
    op: &Mm::Op,
    x: &SVector<T, N>,
    z: &SVector<T, M>,
) -> (SMatrix<T, M, N>, SMatrix<T, M, M>, SVector<T, M>)
where
    Mm: MeasurementModel<T, N, M> + ?Sized,
{
    (
        model.h(op),
        model.r(op),
        model.residual(z, &model.predict(x, op)),
    )
}

/// Checks the inputs every update shares.
#[inline]
pub(crate) fn check_inputs<T: Scalar, const N: usize, const M: usize>(
    residual: &SVector<T, M>,
    h: &SMatrix<T, M, N>,
    r: &SMatrix<T, M, M>,
) -> Result<(), FilterError> {
    if !all_finite(residual) {
        return Err(FilterError::NonFinite { what: "innovation" });
    }
    if !all_finite(h) {
        return Err(FilterError::NonFinite { what: "H" });
    }
    if !all_finite(r) {
        return Err(FilterError::NonFinite { what: "R" });
    }
    Ok(())
}

/// The error a failed update reports: the first failing input check if there is one (inputs
/// are reported before what they caused), else `err`.
#[cold]
pub(crate) fn inputs_or<T: Scalar, const N: usize, const M: usize>(
    residual: &SVector<T, M>,
    h: &SMatrix<T, M, N>,
    r: &SMatrix<T, M, M>,
    err: FilterError,
) -> FilterError {
    check_inputs(residual, h, r).err().unwrap_or(err)
}

/// The batch pre-update analysis: `S = H P H^T + R`, its conditioning, NIS and gain.
///
/// `pht = P⁻ H^T` is computed by the form from its own representation. Returns the
/// byproducts and whether the gate passes. Refuses a numerically singular `S`.
///
/// The input checks ([`check_inputs`]) are *deferred*, not skipped: they run only on a path
/// that is about to report a failure or a rejection ([`inputs_or`]), so that a bad input is
/// still reported as itself, first. No bad input can reach a commit unreported, because in
/// IEEE arithmetic a non-finite value poisons every sum it enters (`±∞ · 0 = NaN`,
/// `∞ - ∞ = NaN`) and every entry of `H` and `R` enters `S`: each `H_mj` enters
/// `(P H^T)_im = Σ_j P_ij H_mj` for every `i`, and `S = H (P H^T) + R` takes every entry of
/// `P H^T` and of `R`. A finite `S` therefore proves `H` and `R` finite. The residual enters
/// every entry of `x⁺ = x⁻ + K ν`, so the form's check that `x⁺` is finite proves `ν` finite.
/// A non-finite `ν` makes the NIS NaN or `+∞`: a gate that rejects it checks the inputs before
/// the rejection is returned, and one that passes it (a threshold of `+∞`) leaves it to the
/// `x⁺` check.
#[inline]
pub(crate) fn batch_analysis<T: Scalar, const N: usize, const M: usize>(
    residual: SVector<T, M>,
    h: &SMatrix<T, M, N>,
    r: &SMatrix<T, M, M>,
    pht: &SMatrix<T, N, M>,
    gate: Option<Gate<T>>,
) -> Result<(Innovation<T, N, M>, bool), FilterError> {
    let s = h * pht + r;
    let (solver, nis, rcond) = analyse(&residual, &s).map_err(|e| inputs_or(&residual, h, r, e))?;
    // K = P H^T S^{-1} = (S^{-1} H P)^T: solve, don't invert.
    let gain = solver.solve(&pht.transpose()).transpose();
    Ok((
        Innovation {
            residual,
            s,
            gain,
            nis,
            rcond,
        },
        passes(gate, nis),
    ))
}

/// Whether the NIS passes the gate.
#[inline]
pub(crate) fn passes<T: Scalar>(gate: Option<Gate<T>>, nis: T) -> bool {
    gate.is_none_or(|g| nis <= g.threshold)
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
}

/// Sequential processing of a vector measurement as `M` scalar updates, on the caller's copies.
///
/// `R` is whitened first (`R = L L^T`; `H ← L^{-1} H`, `ν ← L^{-1} ν`, `r_i = 1`) unless it is
/// already diagonal. For a linear(ised) model the `i`-th scalar residual is corrected for the
/// state change the previous scalars made: `ν̃_i = ν_i - h_i^T (x - x⁻)`; the result equals the
/// batch update in exact arithmetic, but never needs the `M x M` `S` to be well conditioned:
/// each scalar has `s_i = h_i^T P h_i + r_i >= r_i > 0`.
///
/// `scalar(h_i, r_i)` updates the form's factor copy and returns `(k_i, s_i)`.
///
/// The effective gain: `δ_i = (I - k_i h_i^T) δ_{i-1} + k_i ν̃_i`, so `δ_M = G ν_w` with
/// `G ← (I - k_i h_i^T) G`, column `i` of `G` set to `k_i`; `K = G L^{-1}`.
#[inline]
pub(crate) fn sequential<T: Scalar, const N: usize, const M: usize, F>(
    x: &mut SVector<T, N>,
    h: &SMatrix<T, M, N>,
    r: &SMatrix<T, M, M>,
    residual: &SVector<T, M>,
    mut scalar: F,
) -> Result<SequentialResult<T, N, M>, FilterError>
where
    F: FnMut(&SVector<T, N>, T) -> Result<(SVector<T, N>, T), FilterError>,
{
    check_inputs(residual, h, r)?;
    let diagonal = is_diagonal(r);
    let (hw, nuw, rw, l) = if diagonal {
        for i in 0..M {
            if r[(i, i)] <= T::zero() {
                return Err(FilterError::NotPositiveDefiniteR);
            }
        }
        (
            *h,
            *residual,
            SVector::<T, M>::from_fn(|i, _| r[(i, i)]),
            None,
        )
    } else {
        let l = whitening(r)?;
        let hw = l
            .solve_lower_triangular(h)
            .ok_or(FilterError::NotPositiveDefiniteR)?;
        let nuw = l
            .solve_lower_triangular(residual)
            .ok_or(FilterError::NotPositiveDefiniteR)?;
        (hw, nuw, SVector::<T, M>::repeat(T::one()), Some(l))
    };
    let x0 = *x;
    let mut g = SMatrix::<T, N, M>::zeros();
    let mut nis = T::zero();
    let mut last_s = T::zero();
    for i in 0..M {
        let hi: SVector<T, N> = hw.row(i).transpose();
        // For the first scalar `x = x⁻` and `G = 0`: the correction and the `G` update are
        // exactly zero and skipped (for `M = 1`, the only case, at compile time).
        let nu_i = if i == 0 {
            nuw[i]
        } else {
            nuw[i] - hi.dot(&(*x - x0))
        };
        let (k, s) = scalar(&hi, rw[i])?;
        nis += nu_i * nu_i / s;
        last_s = s;
        *x += k * nu_i;
        if i > 0 {
            let hg = hi.transpose() * g;
            g -= k * hg;
        }
        g.set_column(i, &k);
    }
    if !all_finite(x) {
        return Err(FilterError::NonFinite {
            what: "updated state",
        });
    }
    let gain = match l {
        None => g,
        // K = G L^{-1}  <=>  L^T K^T = G^T.
        Some(l) => l
            .transpose()
            .solve_upper_triangular(&g.transpose())
            .ok_or(FilterError::NotPositiveDefiniteR)?
            .transpose(),
    };
    Ok(SequentialResult { gain, nis, last_s })
}

/// Builds the byproducts of a sequential update. `pht = P⁻ H^T` from the form's factors;
/// `None` for a scalar measurement, where it is `K s` from the scalar pass itself.
#[inline]
pub(crate) fn sequential_innovation<T: Scalar, const N: usize, const M: usize>(
    residual: SVector<T, M>,
    h: &SMatrix<T, M, N>,
    r: &SMatrix<T, M, M>,
    pht: Option<&SMatrix<T, N, M>>,
    seq: SequentialResult<T, N, M>,
) -> Innovation<T, N, M> {
    let s = match pht {
        Some(pht) => h * pht + r,
        None => SMatrix::<T, M, M>::from_element(seq.last_s),
    };
    Innovation {
        residual,
        s,
        gain: seq.gain,
        nis: seq.nis,
        rcond: rcond_symmetric(&s),
    }
}

/// Health of a stored covariance matrix.
pub(crate) fn covariance_health<T: Scalar, const N: usize>(
    p: &SMatrix<T, N, N>,
    rcond: Option<T>,
) -> Health<T> {
    Health {
        min_eigenvalue: min_eigenvalue(p),
        min_ud_diagonal: None,
        asymmetry: asymmetry(p),
        innovation_rcond: rcond,
    }
}
