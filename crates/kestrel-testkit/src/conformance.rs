//! A conformance suite for your own models, in a few lines of your own tests: what kestrel's
//! property tests check of its built-in models, as functions that return a typed verdict.
//!
//! - [`check_jacobian`]: a measurement model's `H` against central differences of its own
//!   `predict`, with the truncation error estimated by Richardson extrapolation (so the
//!   tolerance is derived from the function itself, not guessed).
//! - [`check_forms`]: every numerical form (the [`ALL_VARIANTS`]) through
//!   the same predict/update sequence of your model: the same verdict on every step (all accept
//!   or all refuse), the represented `P` symmetric and positive semi-definite, and every form
//!   within the propagated rounding bound ([`RoundingBound`]) of the square-root form.
//! - [`check_consistency`]: a Monte Carlo NEES/NIS test of the filter against the discrete model
//!   it assumes, with bounds that hold whatever the correlation between epochs.
//! - [`RoundingBound`]: the first-order rounding-error propagation that kestrel's own property
//!   tests use (`tests/forms/properties.rs`).

use kestrel_core::linalg::{is_psd_exact, min_eigenvalue, psd_sqrt};
use kestrel_core::scalar::{c, eps, to_f64};
use kestrel_core::{ContinuousModel, DiscreteStep, Discretiser, MeasurementModel, Scalar};
use kestrel_filter::{AnyFilter, FilterError, FormKind, KalmanFilter, UpdateMode, UpdateOutcome};
use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

use crate::forms::ALL_VARIANTS;

/// A conformance check that did not hold, with what was measured.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Mismatch {
    /// `H` differs from the finite differences of `predict` beyond the derived tolerance.
    #[error(
        "H[{row}, {column}] = {analytic:e} but the finite difference of predict is {numeric:e} (tolerance {tolerance:e})"
    )]
    Jacobian {
        /// Measurement row.
        row: usize,
        /// State column.
        column: usize,
        /// The model's `H` entry.
        analytic: f64,
        /// The extrapolated central difference.
        numeric: f64,
        /// The tolerance derived for it.
        tolerance: f64,
    },
    /// Forms disagreed on whether a step is possible.
    #[error("step {step}: {accepted} accepted it, {refused} refused it ({error})")]
    Verdict {
        /// Step index.
        step: usize,
        /// A form that accepted.
        accepted: String,
        /// A form that refused.
        refused: String,
        /// Its error.
        error: String,
    },
    /// A form's covariance left its bound (asymmetric, indefinite, or away from the others).
    #[error("step {step}: {form}: {what} {value:e} beyond the rounding bound {bound:e}")]
    Covariance {
        /// Step index.
        step: usize,
        /// The form.
        form: String,
        /// What was measured.
        what: &'static str,
        /// Its value.
        value: f64,
        /// The bound.
        bound: f64,
    },
    /// A filter step failed in the Monte Carlo run.
    #[error("run {run}, epoch {epoch}: {error}")]
    Filter {
        /// Run index.
        run: usize,
        /// Epoch.
        epoch: usize,
        /// The error.
        error: FilterError,
    },
    /// The Monte Carlo mean NEES or NIS is outside its bound.
    #[error("mean {what} {mean} outside [{low}, {high}] ({runs} runs)")]
    Inconsistent {
        /// `NEES` or `NIS`.
        what: &'static str,
        /// The mean over runs and epochs.
        mean: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
        /// Runs.
        runs: usize,
    },
    /// A sample statistic of a simulator is outside the band its model implies.
    #[error("{what} {value:e} outside [{low:e}, {high:e}] ({samples} samples)")]
    Statistic {
        /// What was measured (`<state> variance`, `noise mean` …).
        what: String,
        /// Its value.
        value: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
        /// Sample size.
        samples: usize,
    },
    /// An input the check cannot use (a scale that is not positive, too few runs, a model that
    /// does not discretise).
    #[error("invalid input: {0}")]
    Input(String),
}

/// The propagated first-order rounding bound of a covariance run: each step adds a rounding
/// error of at most `c N ε` times the size of the terms it forms and carries the error already
/// present forward with its own amplification,
///
/// - predict: `e ← ||Φ||² e + c N ε (||Φ||² ||P|| + ||Q_d||)`;
/// - update: with `A = I - K H`, `e ← a e + c N ε a ||P⁻||`, `a = (1 + ||K|| ||H||)²` (the
///   Joseph products `A P A^T` and the conventional `K (H P)` both have that size),
///
/// with `c = 32` (a product and a sum per entry, with margin); Frobenius norms throughout.
/// Two forms that each meet it differ by at most twice it.
///
/// The square-root information form rounds in the information domain: each of its steps
/// triangularises an array `A` by Householder reflections, backward stable, so its `R` errs by
/// `||δR|| <= c N ε ||A||`, and with `P = R^{-1} R^{-T}`,
/// `δP = -R^{-1} δR P - (R^{-1} δR P)^T`, `||δP|| <= 2 ||δR|| ||P||^{3/2}`. The arrays are
/// `[R Φ^{-1} G, R Φ^{-1}]` in the time update (`||A|| <= ||R|| ||Φ^{-1}|| (1 + ||G||)`,
/// `||R||² = tr P^{-1} <= N / λ_min(P)`, `||G||² = tr Q_d`) and `[R; L^{-1} H]` in the
/// update (`R_meas = L L^T`). When a state's prior information is much larger than what is
/// left of it after a step (process noise far above its prior variance), that term exceeds
/// the covariance forms' by the ratio: [`RoundingBound::information`] carries it, amplified
/// like `e` ([`RoundingBound::information_predict`] and [`RoundingBound::information_update`]
/// bound the arrays' norms), and the form's bound is `e + info` ([`RoundingBound::srif`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoundingBound {
    unit: f64,
    /// The current bound on `||P̂ - P||_F`.
    pub e: f64,
    /// The square-root information form's additional bound.
    pub info: f64,
}

impl RoundingBound {
    /// The bound of a prior `P` of norm `p_norm` in an `n`-state filter with unit roundoff
    /// `eps`.
    pub fn new(n: usize, eps: f64, p_norm: f64) -> Self {
        let unit = 32.0 * n as f64 * eps;
        RoundingBound {
            unit,
            e: unit * p_norm,
            info: 0.0,
        }
    }

    /// After a step of the square-root information form that triangularised an array of
    /// norm `array`, giving a `P` of norm `p_norm`.
    pub fn information(&mut self, array: f64, p_norm: f64) {
        self.info += 2.0 * self.unit * array * p_norm.powf(1.5);
    }

    /// After a time update of the square-root information form with `Φ`, `Q_d`, from a `P`
    /// whose smallest eigenvalue is `lambda_min`, giving a `P` of norm `p_norm`: the array
    /// `[R Φ^{-1} G, R Φ^{-1}]` has norm at most `||R|| ||Φ^{-1}|| (1 + ||G||)`, with
    /// `||R|| <= sqrt(N / λ_min)` and `||G|| = sqrt(tr Q_d)`. A singular `Φ` makes it infinite.
    pub fn information_predict<const N: usize>(
        &mut self,
        lambda_min: f64,
        phi: &SMatrix<f64, N, N>,
        qd: &SMatrix<f64, N, N>,
        p_norm: f64,
    ) {
        let phi_inv = phi.try_inverse().map_or(f64::INFINITY, |m| m.norm());
        let g = qd.trace().max(0.0).sqrt();
        self.information(info_norm(N, lambda_min) * phi_inv * (1.0 + g), p_norm);
    }

    /// After a measurement update of the square-root information form with `H`, `R_meas`, from
    /// a `P` whose smallest eigenvalue is `lambda_min`, giving a `P` of norm `p_norm`: the array
    /// `[R; L^{-1} H]` (`R_meas = L L^T`) has norm at most
    /// `sqrt(||R||² + ||H||² / λ_min(R_meas))`.
    pub fn information_update<const N: usize, const M: usize>(
        &mut self,
        lambda_min: f64,
        h: &SMatrix<f64, M, N>,
        r_meas: &SMatrix<f64, M, M>,
        p_norm: f64,
    ) {
        let w = h.norm() / min_eigenvalue(r_meas).max(f64::MIN_POSITIVE).sqrt();
        self.information(info_norm(N, lambda_min).hypot(w), p_norm);
    }

    /// The bound of the square-root information form.
    pub fn srif(&self) -> f64 {
        self.e + self.info
    }

    /// After a predict with `||Φ||_F = phi`, `||Q_d||_F = qd` from a `P` of norm `p_norm`.
    pub fn predict(&mut self, phi: f64, qd: f64, p_norm: f64) {
        let g = phi * phi;
        self.e = g * self.e + self.unit * (g * p_norm + qd);
        self.info *= g;
    }

    /// After an update with gain norm `k`, `||H||_F = h`, from a `P⁻` of norm `p_norm`.
    pub fn update(&mut self, k: f64, h: f64, p_norm: f64) {
        let a = (1.0 + k * h).powi(2);
        self.e = a * self.e + self.unit * a * p_norm;
        self.info *= a;
    }
}

/// `||R||_F = sqrt(tr P^{-1})` of the information square root of a `P` of size `n` whose
/// smallest eigenvalue is `lambda_min`, at most `sqrt(n / λ_min)` (infinite for a singular `P`).
fn info_norm(n: usize, lambda_min: f64) -> f64 {
    (n as f64 / lambda_min.max(f64::MIN_POSITIVE)).sqrt()
}

/// Checks `model.h(op)` against central differences of `model.predict(·, op)` around `x`,
/// with steps `δ_j = scales_j ε^{1/3}` (the step that balances truncation and rounding for a
/// central difference). The tolerance of each entry is derived, not chosen: the truncation
/// error of `D(δ)` is estimated by `|D(δ) - D(δ/2)|` (Richardson: `D(δ) - f' = c δ² + O(δ⁴)`, so
/// `D(δ/2)` errs by a quarter of the difference's `4/3`), doubled for safety, plus the rounding
/// of the differences: `predict` rounds by at most `(N + 1) ε` times the size of its terms,
/// taken as `m_i = max(|z_i|, Σ_j |H_ij x_j|)`, so `D(δ/2)` errs by `(N + 1) ε m_i / (δ/2)`;
/// the extrapolation amplifies that by at most `3/2`, and `4 (N + 1) ε m_i / (δ/2)` covers it.
///
/// ```
/// use kestrel_core::MeasurementModel;
/// use kestrel_testkit::conformance::check_jacobian;
/// use nalgebra::{Matrix1, Matrix1x2, Vector1, Vector2};
///
/// /// A range to a point at height 100 m, 50 m away horizontally: nonlinear in the height.
/// struct Range;
/// impl MeasurementModel<f64, 2, 1> for Range {
///     type Op = ();
///     fn h(&self, _: &()) -> Matrix1x2<f64> {
///         let d = (50f64.powi(2) + 100f64.powi(2)).sqrt();
///         Matrix1x2::new(100.0 / d, 0.0) // at x = 0: d range / d height
///     }
///     fn r(&self, _: &()) -> Matrix1<f64> { Matrix1::new(1.0) }
///     fn predict(&self, x: &Vector2<f64>, _: &()) -> Vector1<f64> {
///         Vector1::new((50f64.powi(2) + (100.0 + x[0]).powi(2)).sqrt())
///     }
/// }
/// check_jacobian(&Range, &(), &Vector2::zeros(), &Vector2::new(10.0, 1.0)).unwrap();
/// ```
///
/// # Errors
///
/// [`Mismatch::Jacobian`] for the first entry beyond its tolerance; [`Mismatch::Input`] for a
/// scale that is not positive and finite, or a non-finite `predict`.
pub fn check_jacobian<Mm, const N: usize, const M: usize>(
    model: &Mm,
    op: &Mm::Op,
    x: &SVector<f64, N>,
    scales: &SVector<f64, N>,
) -> Result<(), Mismatch>
where
    Mm: MeasurementModel<f64, N, M> + ?Sized,
{
    check_jacobian_with(model, op, x, scales, &SVector::zeros())
}

/// [`check_jacobian`] for a `predict` that forms its value as a difference of terms of size
/// up to `magnitude` (per measurement row): the rounding of each evaluation is then
/// `ε · magnitude`, not `ε` times the value, and the tolerance's rounding term uses the
/// larger. (A sensor's `q(nav) - q(truth)` is such a difference: of two heights of 1000 m
/// for an error of a few metres.)
///
/// # Errors
///
/// As [`check_jacobian`].
pub fn check_jacobian_with<Mm, const N: usize, const M: usize>(
    model: &Mm,
    op: &Mm::Op,
    x: &SVector<f64, N>,
    scales: &SVector<f64, N>,
    magnitude: &SVector<f64, M>,
) -> Result<(), Mismatch>
where
    Mm: MeasurementModel<f64, N, M> + ?Sized,
{
    let h = model.h(op);
    let z0 = model.predict(x, op);
    let size = |i: usize| -> f64 {
        let terms: f64 = (0..N).map(|j| (h[(i, j)] * x[j]).abs()).sum();
        z0[i]
            .abs()
            .max(terms)
            .max(magnitude[i].abs())
            .max(f64::MIN_POSITIVE)
    };
    let diff = |j: usize, d: f64| -> Result<SVector<f64, M>, Mismatch> {
        let mut xp = *x;
        let mut xm = *x;
        xp[j] += d;
        xm[j] -= d;
        let dz = (model.predict(&xp, op) - model.predict(&xm, op)) / (2.0 * d);
        if dz.iter().all(|v| v.is_finite()) {
            Ok(dz)
        } else {
            Err(Mismatch::Input(format!(
                "predict is not finite near x (state {j})"
            )))
        }
    };
    for j in 0..N {
        let s = scales[j];
        if !(s > 0.0 && s.is_finite()) {
            return Err(Mismatch::Input(format!(
                "scale {j} = {s} is not positive and finite"
            )));
        }
        let d = s * f64::EPSILON.cbrt();
        let (d1, d2) = (diff(j, d)?, diff(j, d / 2.0)?);
        for i in 0..M {
            let rounding = 4.0 * (N + 1) as f64 * f64::EPSILON * size(i) / (d / 2.0);
            let tolerance = 2.0 * (d1[i] - d2[i]).abs() + rounding;
            // The extrapolated estimate, `(4 D(δ/2) - D(δ)) / 3`, cancels the `δ²` term.
            let numeric = (4.0 * d2[i] - d1[i]) / 3.0;
            if (h[(i, j)] - numeric).abs() > tolerance {
                return Err(Mismatch::Jacobian {
                    row: i,
                    column: j,
                    analytic: h[(i, j)],
                    numeric,
                    tolerance,
                });
            }
        }
    }
    Ok(())
}

/// One epoch of [`check_forms`]: a time step of `dt` (none for `0`), then the measurement `z`
/// (none for `None`).
#[derive(Debug, Clone, PartialEq)]
pub struct Step<const M: usize> {
    /// The time step, s (`0` for none).
    pub dt: f64,
    /// The measurement value, if any.
    pub z: Option<SVector<f64, M>>,
}

/// Runs every form through `steps` of your model — `model` discretised by `discretiser` at
/// `op`, then `measurement` at `mop` — from the prior `(x0, p0)` in the scalar type `T` (`f32`
/// or `f64`; the measured values are rounded to it once), and checks that every form gives the
/// same verdict on every step, that each represented `P` is symmetric within the
/// [`RoundingBound`] of `T`'s unit roundoff and positive semi-definite (decided in
/// double-double), and that each is within twice the bound of the square-root form's.
///
/// One disagreement is not a mismatch: a scalar update that some forms refuse because its
/// innovation variance has no significant digit left (`FilterError::InnovationVarianceLost`,
/// `ŝ_r <= b_r`) while the others accept it with an `ŝ_a` that rounding explains. Each form's
/// computed `ŝ` is within its own bound `b` of the exact `h^T P h + r` of its own `P`, and the
/// exact variances of two forms' `P` differ by at most `d = |h|^T |P_a - P_r| |h|` (measured
/// on the forms' `P` before the update): an accepting form with `ŝ_a <= ŝ_r + b_r + b_a + d`
/// may hold the same exact variance as the refusing one, and the verdict is a threshold on a
/// number with no digit left. Such an update is counted as refused by every form (each is put
/// back to its state before it, so the forms stay comparable) and listed in
/// [`FormsCheck::borderline`]: in `f32` a well-posed model can reach it (a height and a baro
/// bias of 1 m each whose sum is known to a millimetre). Any other disagreement is
/// [`Mismatch::Verdict`].
///
/// # Errors
///
/// The first [`Mismatch`]; [`Mismatch::Input`] for a prior the forms refuse or a model that
/// does not discretise.
#[allow(clippy::too_many_arguments)]
pub fn check_forms<T, Mo, D, Mm, const N: usize, const W: usize, const M: usize>(
    model: &Mo,
    op: &Mo::Op,
    discretiser: &D,
    measurement: &Mm,
    mop: &Mm::Op,
    x0: SVector<T, N>,
    p0: SMatrix<T, N, N>,
    steps: &[Step<M>],
) -> Result<FormsCheck, Mismatch>
where
    T: Scalar,
    Mo: ContinuousModel<T, N, W> + ?Sized,
    D: Discretiser<T>,
    Mm: MeasurementModel<T, N, M> + ?Sized,
{
    let norm = |m: &SMatrix<T, N, N>| to_f64(m.norm());
    let mut filters: Vec<(String, AnyFilter<T, N>)> = ALL_VARIANTS
        .iter()
        .map(|v| {
            AnyFilter::new(v.form, x0, p0, v.mode)
                .map(|f| (v.name(), f))
                .map_err(|e| Mismatch::Input(format!("prior refused: {e}")))
        })
        .collect::<Result<_, _>>()?;
    let mut bound = RoundingBound::new(N, to_f64(eps::<T>()), norm(&p0));
    let mut report = FormsCheck::default();
    // The smallest eigenvalue of the square-root form's `P`, for the information form's `||R||`
    // (see `RoundingBound`).
    let lambda_min = |filters: &[(String, AnyFilter<T, N>)]| min_eigenvalue(&reference_p(filters));
    for (k, st) in steps.iter().enumerate() {
        let p_norm = norm(&filters[0].1.covariance());
        if st.dt > 0.0 {
            let d = discretiser
                .discretise_model(model, op, c(st.dt))
                .map_err(|e| Mismatch::Input(format!("step {k}: {e}")))?;
            let lambda = lambda_min(&filters);
            verdict(k, &mut filters, |f| f.predict(&d.step))?;
            bound.predict(norm(d.step.phi()), norm(d.step.qd()), p_norm);
            let (phi, qd) = (d.step.phi().map(to_f64), d.step.qd().map(to_f64));
            bound.information_predict(lambda, &phi, &qd, reference_p(&filters).norm());
        }
        if let Some(z) = &st.z {
            let lambda = lambda_min(&filters);
            let z: SVector<T, M> = z.map(c);
            let before: Vec<AnyFilter<T, N>> = filters.iter().map(|(_, f)| f.clone()).collect();
            let h = measurement.h(mop).map(to_f64);
            let results: Vec<(String, Result<Scalar1, FilterError>)> = filters
                .iter_mut()
                .map(|(n, f)| {
                    // A covariance or factored form's scalar update reports its margin `ŝ / b`,
                    // hence its bound. The information form forms no `s` of its own and
                    // reports none: the `ŝ = h^T (P h) + r` it reports, from its `P` before
                    // the update, rounds by at most `(2N + 2) ε |h|^T |P| |h|` (Higham §3.1).
                    let formed = || {
                        let p = f.covariance().map(|v| to_f64(v).abs());
                        let ha = h.map(f64::abs);
                        (2 * N + 2) as f64 * to_f64(eps::<T>()) * (ha * p * ha.transpose())[(0, 0)]
                    };
                    let formed = (M == 1).then(formed);
                    let r = f.update(measurement, mop, &z, None).map(|o| match o {
                        UpdateOutcome::Accepted(i) | UpdateOutcome::Rejected(i) => {
                            let variance = to_f64(i.s[(0, 0)]);
                            Scalar1 {
                                gain: to_f64(i.gain.norm()),
                                variance: (M == 1).then_some(variance),
                                bound: i.variance_margin.map(|m| variance / to_f64(m)).or(formed),
                            }
                        }
                    });
                    (n.clone(), r)
                })
                .collect();
            let before_p: Vec<SMatrix<f64, N, N>> =
                before.iter().map(|f| f.covariance().map(to_f64)).collect();
            let ha = h.map(f64::abs);
            // `|h|^T |P_a - P_r| |h|`: how far apart the exact variances of two forms' `P` are.
            let apart = |a: usize, r: usize| {
                (ha * (before_p[a] - before_p[r]).map(f64::abs) * ha.transpose())[(0, 0)]
            };
            let gains = match update_verdict(k, results, apart)? {
                UpdateVerdict::Agreed(gains) => gains,
                UpdateVerdict::Borderline(b) => {
                    for ((_, f), b) in filters.iter_mut().zip(before) {
                        *f = b;
                    }
                    report.borderline.push(b);
                    continue;
                }
            };
            let k_max = gains.into_iter().fold(0.0f64, f64::max);
            bound.update(k_max, h.norm(), p_norm);
            let r_meas = measurement.r(mop).map(to_f64);
            bound.information_update(lambda, &h, &r_meas, reference_p(&filters).norm());
        }
        let reference = filters
            .iter()
            .find(|(_, f)| f.form() == FormKind::SquareRoot)
            .map(|(_, f)| f.covariance())
            .unwrap_or_else(SMatrix::zeros);
        for (name, f) in &filters {
            // Every value of `T` is exact in `f64`: the checks measure the form, not a
            // conversion.
            let p = f.covariance().map(to_f64);
            let reference = reference.map(to_f64);
            let own = if f.form() == FormKind::Srif {
                bound.srif()
            } else {
                bound.e
            };
            let checks = [
                ("asymmetry", (p - p.transpose()).norm(), own),
                (
                    "distance to the square-root form",
                    (p - reference).norm(),
                    bound.e + own,
                ),
                ("negative eigenvalue", (-min_eigenvalue(&p)).max(0.0), own),
            ];
            for (what, value, b) in checks {
                // A NaN value fails too.
                if value.partial_cmp(&b) != Some(std::cmp::Ordering::Less)
                    && value.partial_cmp(&b) != Some(std::cmp::Ordering::Equal)
                {
                    return Err(Mismatch::Covariance {
                        step: k,
                        form: name.clone(),
                        what,
                        value,
                        bound: b,
                    });
                }
            }
            if matches!(f.form(), FormKind::Conventional | FormKind::Joseph) && !is_psd_exact(&p) {
                return Err(Mismatch::Covariance {
                    step: k,
                    form: name.clone(),
                    what: "indefinite (decided in Dd)",
                    value: min_eigenvalue(&p),
                    bound: 0.0,
                });
            }
        }
    }
    Ok(report)
}

/// What [`check_forms`] passed with: the updates it counted as refused by every form.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FormsCheck {
    /// The updates whose verdicts differed only within rounding (see [`check_forms`]), in
    /// step order.
    pub borderline: Vec<Borderline>,
}

/// A scalar update some forms refused for no significant digit and the others accepted
/// within rounding of the same variance ([`check_forms`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Borderline {
    /// Step index.
    pub step: usize,
    /// The refusing form of the pair with the least room below the limit.
    pub refused: String,
    /// Its innovation variance `ŝ_r`.
    pub variance: f64,
    /// `b_r`.
    pub bound: f64,
    /// The accepting form of that pair.
    pub accepted: String,
    /// Its variance `ŝ_a`.
    pub accepted_variance: f64,
    /// The largest `ŝ_a` that rounding explains, `ŝ_r + b_r + b_a + |h|^T |P_a - P_r| |h|`.
    pub limit: f64,
}

/// What one form's update gave the check: its gain's norm, and for a scalar update its
/// innovation variance and that variance's rounding bound.
struct Scalar1 {
    gain: f64,
    variance: Option<f64>,
    bound: Option<f64>,
}

enum UpdateVerdict {
    /// Every form accepted (their gains' norms) or every form refused (none).
    Agreed(Vec<f64>),
    /// A disagreement within rounding.
    Borderline(Borderline),
}

/// The verdict of one update over every form: agreement, a borderline disagreement (see
/// [`check_forms`]; `apart(a, r)` is `|h|^T |P_a - P_r| |h|` for the forms at indices `a`
/// and `r`), or [`Mismatch::Verdict`].
fn update_verdict(
    step: usize,
    results: Vec<(String, Result<Scalar1, FilterError>)>,
    apart: impl Fn(usize, usize) -> f64,
) -> Result<UpdateVerdict, Mismatch> {
    let Some((first_refused, error)) = results
        .iter()
        .find_map(|(n, r)| r.as_ref().err().map(|e| (n.clone(), e.clone())))
    else {
        return Ok(UpdateVerdict::Agreed(
            results
                .into_iter()
                .filter_map(|(_, r)| r.ok().map(|s| s.gain))
                .collect(),
        ));
    };
    let Some(first_accepted) = results
        .iter()
        .find_map(|(n, r)| r.as_ref().ok().map(|_| n.clone()))
    else {
        return Ok(UpdateVerdict::Agreed(Vec::new()));
    };
    let mismatch = || Mismatch::Verdict {
        step,
        accepted: first_accepted.clone(),
        refused: first_refused.clone(),
        error: error.to_string(),
    };
    // Every accepting form must be within rounding of every refusing one, and every refusal
    // must be a lost innovation variance.
    let mut borderline: Option<Borderline> = None;
    for (a, (accepted, ra)) in results.iter().enumerate() {
        let Ok(sa) = ra else { continue };
        let (Some(variance_a), Some(bound_a)) = (sa.variance, sa.bound) else {
            return Err(mismatch());
        };
        for (r, (refused, rr)) in results.iter().enumerate() {
            let (variance, bound) = match rr {
                Ok(_) => continue,
                Err(FilterError::InnovationVarianceLost { variance, bound }) => (*variance, *bound),
                Err(_) => return Err(mismatch()),
            };
            let limit = variance + bound + bound_a + apart(a, r);
            // A NaN fails too.
            if variance_a.partial_cmp(&limit) == Some(std::cmp::Ordering::Greater) || limit.is_nan()
            {
                return Err(mismatch());
            }
            // Reported: the pair with the least room.
            if borderline
                .as_ref()
                .is_none_or(|b| limit - variance_a < b.limit - b.accepted_variance)
            {
                borderline = Some(Borderline {
                    step,
                    refused: refused.clone(),
                    variance,
                    bound,
                    accepted: accepted.clone(),
                    accepted_variance: variance_a,
                    limit,
                });
            }
        }
    }
    borderline
        .map(UpdateVerdict::Borderline)
        .ok_or_else(mismatch)
}

/// The square-root form's covariance in `f64` (zeros if it is not among `filters`).
fn reference_p<T: Scalar, const N: usize>(
    filters: &[(String, AnyFilter<T, N>)],
) -> SMatrix<f64, N, N> {
    filters
        .iter()
        .find(|(_, f)| f.form() == FormKind::SquareRoot)
        .map_or_else(SMatrix::zeros, |(_, f)| f.covariance().map(to_f64))
}

/// Applies `op` to every filter; all must succeed or all fail.
fn verdict<T: Scalar, const N: usize, R>(
    step: usize,
    filters: &mut [(String, AnyFilter<T, N>)],
    mut op: impl FnMut(&mut AnyFilter<T, N>) -> Result<R, FilterError>,
) -> Result<Vec<R>, Mismatch> {
    let results: Vec<(String, Result<R, FilterError>)> = filters
        .iter_mut()
        .map(|(n, f)| (n.clone(), op(f)))
        .collect();
    let ok = results
        .iter()
        .find(|(_, r)| r.is_ok())
        .map(|(n, _)| n.clone());
    let bad = results
        .iter()
        .find_map(|(n, r)| r.as_ref().err().map(|e| (n.clone(), e.to_string())));
    match (ok, bad) {
        (Some(accepted), Some((refused, error))) => Err(Mismatch::Verdict {
            step,
            accepted,
            refused,
            error,
        }),
        _ => Ok(results.into_iter().filter_map(|(_, r)| r.ok()).collect()),
    }
}

/// What [`check_consistency`] measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Consistency {
    /// Mean NEES over runs and epochs (`N` if consistent).
    pub mean_nees: f64,
    /// Its bounds.
    pub nees_bounds: (f64, f64),
    /// Mean NIS over runs and measured epochs (`M` if consistent).
    pub mean_nis: f64,
    /// Its bounds.
    pub nis_bounds: (f64, f64),
}

/// A Monte Carlo consistency test of `form` on the discrete model it assumes: `runs` truths
/// `x_0 ~ N(x0, P0)`, `x_{k+1} = Φ x_k + w_k` (`Φ`, `Q_d` from `discretiser` over `dt` at
/// `op`), `z_k = H x_k + v_k` at every epoch (`H`, `R` of `measurement` at `mop`; for a linear
/// measurement), ChaCha8 from `seed`; the filter runs `epochs` predict/update steps per truth.
///
/// Bounds, whatever the correlation between epochs of one run: each run's mean NEES over its
/// epochs has mean `N` and variance at most `2N` (the variance of each epoch's `χ²(N)`; an
/// average of correlated variables has at most their variance), and the `runs` are
/// independent, so by the central limit theorem over the runs the overall mean lies within
/// `N ± 4.89 sqrt(2N / runs)` (4.89: the two-sided `1e-6` normal quantile) but for about one
/// false failure in a million; likewise the NIS with `M`. The normal approximation needs
/// enough runs: at least 30 are required.
///
/// # Errors
///
/// [`Mismatch::Inconsistent`] for a mean outside its bounds; [`Mismatch::Filter`] for a failed
/// step; [`Mismatch::Input`] for fewer than 30 runs, a model that does not discretise or a
/// covariance with no square root.
#[allow(clippy::too_many_arguments)]
pub fn check_consistency<Mo, D, Mm, const N: usize, const W: usize, const M: usize>(
    model: &Mo,
    op: &Mo::Op,
    discretiser: &D,
    dt: f64,
    measurement: &Mm,
    mop: &Mm::Op,
    form: FormKind,
    x0: SVector<f64, N>,
    p0: SMatrix<f64, N, N>,
    epochs: usize,
    runs: usize,
    seed: u64,
) -> Result<Consistency, Mismatch>
where
    Mo: ContinuousModel<f64, N, W> + ?Sized,
    D: Discretiser<f64>,
    Mm: MeasurementModel<f64, N, M> + ?Sized,
{
    if runs < 30 || epochs == 0 {
        return Err(Mismatch::Input(
            "need at least 30 runs and one epoch".into(),
        ));
    }
    let d = discretiser
        .discretise_model(model, op, dt)
        .map_err(|e| Mismatch::Input(e.to_string()))?;
    let step: DiscreteStep<f64, N> = d.step;
    let (h, r) = (measurement.h(mop), measurement.r(mop));
    let roots = |m: &SMatrix<f64, N, N>| psd_sqrt(m).map_err(|e| Mismatch::Input(e.to_string()));
    let (sp, sq) = (roots(&p0)?, roots(step.qd())?);
    let sr = psd_sqrt(&r).map_err(|e| Mismatch::Input(e.to_string()))?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let (mut nees, mut nis) = (0.0, 0.0);
    for run in 0..runs {
        let mut x = x0 + sp * SVector::<f64, N>::from_fn(|_, _| normal());
        let mut f =
            AnyFilter::new(form, x0, p0, UpdateMode::Batch).map_err(|error| Mismatch::Filter {
                run,
                epoch: 0,
                error,
            })?;
        for k in 0..epochs {
            x = step.phi() * x + sq * SVector::<f64, N>::from_fn(|_, _| normal());
            let z = h * x + sr * SVector::<f64, M>::from_fn(|_, _| normal());
            let fail = |error| Mismatch::Filter {
                run,
                epoch: k,
                error,
            };
            f.predict(&step).map_err(fail)?;
            let out = f.update(measurement, mop, &z, None).map_err(fail)?;
            nis += out.innovation().nis;
            nees += f.nees(&(x - f.state())).unwrap_or(f64::INFINITY);
        }
    }
    let total = (runs * epochs) as f64;
    let bounds = |k: usize| -> (f64, f64) {
        let kf = k as f64;
        let half = 4.89 * (2.0 * kf / runs as f64).sqrt();
        ((kf - half).max(0.0), kf + half)
    };
    let report = Consistency {
        mean_nees: nees / total,
        nees_bounds: bounds(N),
        mean_nis: nis / total,
        nis_bounds: bounds(M),
    };
    for (what, mean, (low, high)) in [
        ("NEES", report.mean_nees, report.nees_bounds),
        ("NIS", report.mean_nis, report.nis_bounds),
    ] {
        if !(low..=high).contains(&mean) {
            return Err(Mismatch::Inconsistent {
                what,
                mean,
                low,
                high,
                runs,
            });
        }
    }
    Ok(report)
}
