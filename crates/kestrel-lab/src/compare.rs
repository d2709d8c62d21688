//! Running every configuration against the reference.
//!
//! For each precision `p` in the configuration, the inputs are rounded to `p` once per epoch;
//! the reference (the square-root form, sequential updates, in [`Dd`]) runs on those rounded
//! values converted exactly, so each `p` has its own reference and the error measured is the
//! algorithm's. Per epoch and configuration:
//!
//! ```text
//!   e_P(k) = ||P_k - P_k^ref||_F / ||P_k^ref||_F           (P_k the represented covariance,
//!                                                           formed from the factors in Dd)
//!   e_x(k) = max_i |x_k,i - x_k,i^ref| / sqrt(P_k,ii^ref)    (state error in reference σ)
//! ```
//!
//! the worst directional ratio `max(μ_max, 1/μ_min)`, `μ` the eigenvalues of
//! `L^{-1} P_k L^{-T}` with `P_k^ref = L L^T` (how many times too unsure or too confident the
//! filter is in its worst direction, which `e_P` cannot see when that direction's variance is
//! small; evaluated at the series' epochs; a state whose row and column of `P_k^ref` are
//! exactly zero is compared exactly, ratio 1 if `P_k` is zero there too and infinite
//! otherwise), and whether the represented `P_k` is positive
//! semi-definite: a covariance form's stored `P`
//! by an `L D L^T` factorisation in `Dd` (a pivot below `-4 N ε_Dd ||P||_F` is indefinite), a UD
//! form's `D >= 0`; the square-root form's `S S^T` always is. (The covariance forms' test is
//! `kestrel_core::linalg::is_psd_exact`, the one their health verdict uses.)

use std::time::Instant;

use kestrel_core::linalg::is_psd_exact;
use kestrel_core::scalar::{c, eps, to_f64};
use kestrel_core::{Dd, DiscreteStep, LinearSensor, Scalar};
use kestrel_filter::{
    AnyFilter, FilterError, FormKind, Health, KalmanFilter, SrifFilter, UpdateMode, Verdict,
};
use nalgebra::{SMatrix, SVector};

use crate::problem::{Epoch, Problem};
use crate::report::{Failure, Flag, Report, Row};

/// A working precision the lab can test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// IEEE single.
    F32,
    /// IEEE double.
    F64,
}

impl Precision {
    /// Both, in the order the reports list them.
    pub const ALL: [Precision; 2] = [Precision::F32, Precision::F64];

    /// `"f32"` or `"f64"`.
    pub fn id(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

impl std::str::FromStr for Precision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "f32" => Ok(Precision::F32),
            "f64" => Ok(Precision::F64),
            _ => Err(format!("unknown precision {s:?} (known: f32, f64)")),
        }
    }
}

/// Which forms, update modes and precisions to run, and how much to record.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// The forms.
    pub forms: Vec<FormKind>,
    /// The update modes (the factored forms are sequential in either, so they run once).
    pub modes: Vec<UpdateMode>,
    /// The precisions.
    pub precisions: Vec<Precision>,
    /// At most this many points of each error series are kept (the maximum over each stride
    /// of epochs, so that no spike is lost).
    pub series_points: usize,
    /// Epochs in the timing pass (the inputs are rounded beforehand so only the filter is
    /// timed; the pass repeats until it has run for 20 ms).
    pub timing_epochs: usize,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            forms: FormKind::ALL.to_vec(),
            modes: vec![UpdateMode::Batch, UpdateMode::Sequential],
            precisions: Precision::ALL.to_vec(),
            series_points: 400,
            timing_epochs: 2000,
        }
    }
}

/// The exact value of a `T` (`f32`/`f64`) as a double-double.
fn dd<T: Scalar>(v: T) -> Dd {
    Dd::from_f64(to_f64(v))
}

/// The represented covariance formed in `Dd` from the form's own factors, and whether it is
/// positive semi-definite.
fn represented<T: Scalar, const N: usize>(f: &AnyFilter<T, N>) -> (SMatrix<Dd, N, N>, bool) {
    match f {
        AnyFilter::Covariance(k) => (k.factors().p().map(dd), is_psd_exact(k.factors().p())),
        AnyFilter::Ud(k) => {
            let u = k.factors().u().map(dd);
            let d = k.factors().d().map(dd);
            let ud = SMatrix::<Dd, N, N>::from_fn(|i, j| u[(i, j)] * d[j]);
            (ud * u.transpose(), d.iter().all(|&v| v >= Dd::ZERO))
        }
        AnyFilter::SquareRoot(k) => {
            let s = k.factors().s().map(dd);
            (s * s.transpose(), true)
        }
        // `(R^T R)^{-1} = R^{-1} R^{-T}`: positive definite by construction; infinite while a
        // state is not determined.
        AnyFilter::Srif(k) => match k
            .factors()
            .determined()
            .then(|| {
                k.factors()
                    .r()
                    .map(dd)
                    .solve_upper_triangular(&SMatrix::<Dd, N, N>::identity())
            })
            .flatten()
        {
            Some(inv) => (inv * inv.transpose(), true),
            None => (SMatrix::repeat(Dd::from_f64(f64::INFINITY)), true),
        },
    }
}

/// The worst directional ratio between `P` and `P_ref`: with `P_ref = L L^T`, the eigenvalues
/// `μ_i` of `L^{-1} P L^{-T}` are the ratios `v^T P v / v^T P_ref v` at their extremes, and
/// `max(μ_max, 1/μ_min)` says how many times too unsure or too confident the filter is in its
/// worst direction (1 for `P = P_ref`; infinite if `P` is singular where `P_ref` is not).
///
/// A state the reference knows exactly (its row and column of `P_ref` exactly zero: a zero
/// prior variance that no noise reaches) is compared exactly: a `P` that is zero there too
/// has ratio 1 along it (both are set to the identity there), any other `P` is infinitely too
/// unsure. `None` if `P_ref` is otherwise not positive definite.
fn direction_ratio<const N: usize>(
    p: &SMatrix<Dd, N, N>,
    p_ref: &SMatrix<Dd, N, N>,
) -> Option<f64> {
    let (mut p, mut p_ref) = (*p, *p_ref);
    for i in 0..N {
        let exact =
            |m: &SMatrix<Dd, N, N>| (0..N).all(|j| m[(i, j)] == Dd::ZERO && m[(j, i)] == Dd::ZERO);
        if exact(&p_ref) {
            if !exact(&p) {
                return Some(f64::INFINITY);
            }
            p[(i, i)] = Dd::ONE;
            p_ref[(i, i)] = Dd::ONE;
        }
    }
    let l = nalgebra::Cholesky::new(p_ref)?;
    let l = l.l();
    let a = l.solve_lower_triangular(&p)?;
    let b = l.solve_lower_triangular(&a.transpose())?;
    let sym = (b + b.transpose()).map(|v| v.ldexp(-1));
    let mu = kestrel_core::linalg::symmetric_eigenvalues(&sym);
    let (lo, hi) = mu.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
        (lo.min(v.hi()), hi.max(v.hi()))
    });
    Some(if lo > 0.0 {
        hi.max(1.0 / lo)
    } else {
        f64::INFINITY
    })
}

/// The state whose variance is relatively farthest from the reference's, and that error.
fn worst_variance<const N: usize>(
    p: &SMatrix<Dd, N, N>,
    p_ref: &SMatrix<Dd, N, N>,
    names: &[String],
) -> Option<(String, f64)> {
    (0..N)
        .filter(|&i| p_ref[(i, i)] > Dd::ZERO)
        .map(|i| {
            let e = to_f64((p[(i, i)] - p_ref[(i, i)]).abs() / p_ref[(i, i)]);
            (i, if e.is_finite() { e } else { f64::INFINITY })
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, e)| (names.get(i).cloned().unwrap_or_else(|| format!("x{i}")), e))
}

/// One epoch's inputs rounded to `T`.
struct Rounded<T: Scalar, const N: usize, const M: usize> {
    step: Option<DiscreteStep<T, N>>,
    updates: Vec<(LinearSensor<T, N, M>, SVector<T, M>)>,
}

/// Rounds an epoch to `T`; the time update is validated as every filter will (a `Q_d` that is
/// not PSD once rounded is refused here, for every form alike).
fn round<T: Scalar, const N: usize, const M: usize>(
    e: &Epoch<N, M>,
) -> Result<Rounded<T, N, M>, String> {
    let step = match &e.step {
        Some((phi, qd)) => Some(
            DiscreteStep::new(phi.map(c::<T>), qd.map(c::<T>))
                .map_err(|err| format!("inputs refused: {err}"))?,
        ),
        None => None,
    };
    Ok(Rounded {
        step,
        updates: e.updates.iter().map(|u| u.rounded::<T>()).collect(),
    })
}

/// `Rounded<T>` converted exactly to `Dd`.
fn to_reference<T: Scalar, const N: usize, const M: usize>(
    r: &Rounded<T, N, M>,
) -> Result<Rounded<Dd, N, M>, String> {
    let step = match &r.step {
        Some(s) => Some(
            DiscreteStep::new(s.phi().map(dd), s.qd().map(dd))
                .map_err(|err| format!("reference inputs refused: {err}"))?,
        ),
        None => None,
    };
    Ok(Rounded {
        step,
        updates: r
            .updates
            .iter()
            .map(|(s, z)| {
                (
                    LinearSensor {
                        h: s.h.map(dd),
                        r: s.r.map(dd),
                    },
                    z.map(dd),
                )
            })
            .collect(),
    })
}

/// Applies one epoch; the sum of the NIS (per degree of freedom) and their count.
fn apply<T: Scalar, const N: usize, const M: usize>(
    f: &mut AnyFilter<T, N>,
    r: &Rounded<T, N, M>,
) -> Result<(f64, usize), String> {
    if let Some(step) = &r.step {
        f.predict(step).map_err(|e| e.to_string())?;
    }
    let mut nis = 0.0;
    for (sensor, z) in &r.updates {
        let o = f.update(sensor, &(), z, None).map_err(|e| e.to_string())?;
        nis += to_f64(o.innovation().nis) / M as f64;
    }
    Ok((nis, r.updates.len()))
}

/// One configuration's running record.
struct Track<T: Scalar, const N: usize> {
    form: FormKind,
    mode: UpdateMode,
    filter: Option<AnyFilter<T, N>>,
    row: Row,
    nis_sum: f64,
    nis_count: usize,
    stride_max: f64,
}

/// The configurations of `cfg` (one row per form × mode, the factored forms once).
fn configurations(cfg: &Config) -> Vec<(FormKind, UpdateMode)> {
    let mut out = Vec::new();
    for &form in &cfg.forms {
        let factored = !form.has_modes();
        for &mode in &cfg.modes {
            if factored && out.iter().any(|&(f, _)| f == form) {
                continue;
            }
            out.push((
                form,
                if factored {
                    UpdateMode::Sequential
                } else {
                    mode
                },
            ));
        }
    }
    out
}

/// Runs every configuration of `cfg` on `problem` against the reference.
pub fn compare<const N: usize, const M: usize>(problem: &Problem<N, M>, cfg: &Config) -> Report {
    let mut rows = Vec::new();
    let mut reference_failure = None;
    for &p in &cfg.precisions {
        let (r, fail) = match p {
            Precision::F32 => run_precision::<f32, N, M>(problem, cfg, p),
            Precision::F64 => run_precision::<f64, N, M>(problem, cfg, p),
        };
        rows.extend(r);
        if reference_failure.is_none() {
            reference_failure = fail;
        }
    }
    Report {
        epochs: problem.epochs,
        n: N,
        m: M,
        reference: if problem.diffuse.is_some() {
            "square-root information form with the diffuse prior, double-double (Dd)"
        } else {
            "sqrt form, sequential updates, double-double (Dd)"
        }
        .to_string(),
        reference_failure,
        rows,
    }
}

/// The filter of `form` for `problem`'s prior in `T`: a diffuse prior exactly in the
/// square-root information form, through its substitute variance in the others.
fn build<T: Scalar, const N: usize, const M: usize>(
    problem: &Problem<N, M>,
    form: FormKind,
    mode: UpdateMode,
) -> Result<AnyFilter<T, N>, FilterError> {
    let x0 = problem.x0.map(c::<T>);
    match &problem.diffuse {
        Some(d) if form == FormKind::Srif => Ok(AnyFilter::Srif(SrifFilter::diffuse(
            x0,
            problem.p0.map(c::<T>),
            &d.states,
        )?)),
        _ => AnyFilter::new(form, x0, problem.substituted_p0().map(c::<T>), mode),
    }
}

/// The reference filter: the square-root form in `Dd` on `T`'s rounding of the prior, the
/// square-root information form for a diffuse prior.
fn reference<T: Scalar, const N: usize, const M: usize>(
    problem: &Problem<N, M>,
) -> Result<AnyFilter<Dd, N>, FilterError> {
    let x0 = problem.x0.map(|v| dd(c::<T>(v)));
    let p0 = problem.p0.map(|v| dd(c::<T>(v)));
    match &problem.diffuse {
        Some(d) => Ok(AnyFilter::Srif(SrifFilter::diffuse(x0, p0, &d.states)?)),
        None => AnyFilter::new(FormKind::SquareRoot, x0, p0, UpdateMode::Sequential),
    }
}

fn run_precision<T: Scalar, const N: usize, const M: usize>(
    problem: &Problem<N, M>,
    cfg: &Config,
    precision: Precision,
) -> (Vec<Row>, Option<Failure>) {
    let stride = problem.epochs.div_ceil(cfg.series_points.max(1)).max(1);
    let mut tracks: Vec<Track<T, N>> = configurations(cfg)
        .into_iter()
        .map(|(form, mode)| {
            let mut row = Row::new(form.id(), mode_id(mode), precision.id());
            let filter = match build::<T, N, M>(problem, form, mode) {
                Ok(f) => Some(f),
                Err(e) => {
                    row.failure = Some(Failure {
                        epoch: 0,
                        error: format!("prior refused: {e}"),
                    });
                    // A refusal, like one at any later epoch: a failing configuration,
                    // flagged in time by the refusal itself.
                    row.exceeded = Some(0);
                    None
                }
            };
            Track {
                form,
                mode,
                filter,
                row,
                nis_sum: 0.0,
                nis_count: 0,
                stride_max: 0.0,
            }
        })
        .collect();
    let mut reference = match reference::<T, N, M>(problem) {
        Ok(r) => r,
        Err(e) => {
            return (
                finish(tracks, cfg, problem),
                Some(Failure {
                    epoch: 0,
                    error: format!("reference prior refused: {e}"),
                }),
            );
        }
    };
    // The prior's own verdict counts as epoch 0's: it is known before any result.
    for t in tracks.iter_mut() {
        if let Some(f) = &t.filter {
            note_verdict(&mut t.row, 0, &f.health());
        }
    }
    let mut epoch = Epoch::default();
    let mut reference_failure = None;
    let mut next = problem.pass();
    for k in 0..problem.epochs {
        next(k, &mut epoch);
        let rounded = round::<T, N, M>(&epoch).and_then(|r| to_reference(&r).map(|d| (r, d)));
        let (rounded, exact) = match rounded {
            Ok(v) => v,
            Err(error) => {
                for t in tracks.iter_mut().filter(|t| t.filter.is_some()) {
                    t.filter = None;
                    t.row.failure = Some(Failure {
                        epoch: k,
                        error: error.clone(),
                    });
                }
                break;
            }
        };
        if let Err(error) = apply(&mut reference, &exact) {
            reference_failure = Some(Failure { epoch: k, error });
            break;
        }
        let (p_ref, _) = represented(&reference);
        let x_ref = *reference.state();
        let p_ref_norm = p_ref.norm();
        // While a diffuse prior leaves the reference undetermined there is nothing to compare.
        let determined = p_ref_norm.is_finite();
        for t in tracks.iter_mut() {
            let Some(f) = t.filter.as_mut() else { continue };
            match apply(f, &rounded) {
                Err(error) => {
                    t.row.failure = Some(Failure { epoch: k, error });
                    t.row.exceeded.get_or_insert(k);
                    t.filter = None;
                    continue;
                }
                Ok((nis, n)) => {
                    t.nis_sum += nis;
                    t.nis_count += n;
                }
            }
            if !determined {
                t.row.epochs_run = k + 1;
                continue;
            }
            let (p, psd) = represented(f);
            let e_p = to_f64((p - p_ref).norm() / p_ref_norm);
            let e_p = if e_p.is_finite() { e_p } else { f64::INFINITY };
            let x = f.state().map(dd);
            let (e_x_state, e_x) = (0..N)
                .filter(|&i| p_ref[(i, i)] > Dd::ZERO)
                .map(|i| (i, to_f64((x[i] - x_ref[i]).abs() / p_ref[(i, i)].sqrt())))
                .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
            let row = &mut t.row;
            if e_x > row.max_x_sigma {
                row.max_x_state = problem.state_names.get(e_x_state).cloned();
            }
            row.max_rel_p = row.max_rel_p.max(e_p);
            row.final_rel_p = e_p;
            row.max_x_sigma = row.max_x_sigma.max(e_x);
            row.final_x_sigma = e_x;
            row.epochs_run = k + 1;
            if !psd {
                row.not_psd_epochs += 1;
                // An indefinite P is a wrong result, however small its e_P.
                row.exceeded.get_or_insert(k);
            }
            if e_p > 1e-3 {
                row.exceeded.get_or_insert(k);
            }
            let h = f.health();
            row.max_asymmetry = row.max_asymmetry.max(to_f64(h.asymmetry));
            note_verdict(row, k, &h);
            t.stride_max = t.stride_max.max(e_p);
            if (k + 1) % stride == 0 || k + 1 == problem.epochs {
                row.series.push((k, t.stride_max));
                t.stride_max = 0.0;
                row.worst_variance = worst_variance(&p, &p_ref, &problem.state_names);
                // The directional ratio at the series' epochs (an eigenproblem in Dd each).
                if let Some(r) = direction_ratio(&p, &p_ref) {
                    row.max_direction_ratio = if row.max_direction_ratio.is_nan() {
                        r
                    } else {
                        row.max_direction_ratio.max(r)
                    };
                    row.final_direction_ratio = r;
                    // Wrong by more than 1e-3 in some direction, however small its variance.
                    if r > 1.0 + 1e-3 {
                        row.exceeded_direction.get_or_insert(k);
                    }
                }
            }
        }
    }
    for t in &mut tracks {
        if t.nis_count > 0 {
            t.row.mean_nis = Some(t.nis_sum / t.nis_count as f64);
        }
    }
    (finish(tracks, cfg, problem), reference_failure)
}

/// Records the first epoch of each verdict worse than ok.
fn note_verdict<T: Scalar>(row: &mut Row, epoch: usize, h: &Health<T>) {
    if h.verdict == Verdict::Ok {
        return;
    }
    let flag = || Flag {
        epoch,
        verdict: h.verdict.to_string(),
        error_bound: to_f64(h.error_bound),
        factor_bound: to_f64(h.factor_bound),
    };
    if row.flag.is_none() {
        row.flag = Some(flag());
    }
    if h.verdict == Verdict::Failing && row.failing_flag.is_none() {
        row.failing_flag = Some(flag());
    }
}

/// Times each configuration on pre-rounded inputs and returns the rows.
fn finish<T: Scalar, const N: usize, const M: usize>(
    tracks: Vec<Track<T, N>>,
    cfg: &Config,
    problem: &Problem<N, M>,
) -> Vec<Row> {
    let n = cfg.timing_epochs.min(problem.epochs);
    let mut epoch = Epoch::default();
    let mut inputs = Vec::with_capacity(n);
    let mut next = problem.pass();
    for k in 0..n {
        next(k, &mut epoch);
        match round::<T, N, M>(&epoch) {
            Ok(r) => inputs.push(r),
            Err(_) => break,
        }
    }
    tracks
        .into_iter()
        .map(|t| {
            let mut row = t.row;
            if let Ok(f0) = build::<T, N, M>(problem, t.form, t.mode) {
                row.ns_per_epoch = time(&f0, &inputs);
            }
            row
        })
        .collect()
}

/// Nanoseconds per epoch over `inputs` (up to the first failure), repeated for 20 ms.
fn time<T: Scalar, const N: usize, const M: usize>(
    f0: &AnyFilter<T, N>,
    inputs: &[Rounded<T, N, M>],
) -> Option<f64> {
    let start = Instant::now();
    let mut epochs = 0usize;
    while start.elapsed().as_millis() < 20 {
        let mut f = f0.clone();
        for r in inputs {
            if apply(&mut f, r).is_err() {
                break;
            }
            epochs += 1;
        }
        std::hint::black_box(f.state());
        if epochs == 0 {
            return None;
        }
    }
    Some(start.elapsed().as_nanos() as f64 / epochs as f64)
}

fn mode_id(m: UpdateMode) -> &'static str {
    match m {
        UpdateMode::Batch => "batch",
        UpdateMode::Sequential => "sequential",
    }
}

/// The ε of `T` as `f64` (for the reports).
pub fn epsilon_of(p: Precision) -> f64 {
    match p {
        Precision::F32 => to_f64(eps::<f32>()),
        Precision::F64 => to_f64(eps::<f64>()),
    }
}
