//! Observability: which states and directions a filter can estimate, how well, and how that
//! changes along a trajectory. Works for unstable systems (nothing here assumes stability:
//! every sum is finite and every transition a finite product).
//!
//! ## Rank analysis of a stacked matrix (LTI or along a trajectory)
//!
//! For `O` (the LTI observability matrix `[H; H A; …; H A^{n-1}]`, `A = F` or `Φ`, or the
//! stacked `[H_0; H_1 Φ_0; H_2 Φ_1 Φ_0; …]` of a time-varying system) the states are first
//! scaled, `O_s = O D` with `D = diag(scales)` (the states' initial sigmas, or user scales),
//! so that "small" means small *relative to what we need to know*. Then the SVD
//! `O_s = U Σ V^T` gives: the singular values; the numerical rank `#{σ_j > tol}` with
//! `tol = max(m, n) ε σ_max` (the LAPACK/MATLAB convention: what rounding in `O_s` cannot
//! distinguish from zero); the condition number `σ_max / σ_min`; the unobservable subspace
//! `span{D v_j : σ_j <= tol}` in physical coordinates; and per state `i` the fraction of its
//! scaled unit vector lying in the unobservable (`σ <= tol`) and the weakly observable
//! (`σ <= ratio σ_max`) subspaces, `Σ_j V_ij²` over those `j`.
//!
//! ## Finite-horizon Gramian
//!
//! `W = Σ_k Ψ_k^T H_k^T R_k^{-1} H_k Ψ_k`, `Ψ_k = Φ_{k-1} ⋯ Φ_0` — the Fisher information
//! about `x_0` from the window's measurements. Its eigen-analysis in scaled coordinates
//! (`D W D`) gives rank and conditioning per window; `(P_0^{-1} + W)^{-1}` is the posterior
//! covariance of `x_0`, whose correlation coefficients say how separable two states are.
//!
//! ## Stripped observability matrix (Goshen-Meskin & Bar-Itzhack 1992)
//!
//! For a piecewise-constant system with segments `(F_j, H_j)`, the total observability matrix
//! `[Q_1; Q_2 Φ_1; Q_3 Φ_2 Φ_1; …]` (`Q_j` the segment's LTI observability matrix) has the same
//! rank as the stripped `[Q_1; Q_2; …; Q_r]` whenever `null(Q_j) ⊆ null(F_j)` for every segment;
//! [`stripped`] returns the SOM and whether that condition holds.
//!
//! ## Covariance-based degree of observability (Ham & Brown 1983)
//!
//! From a covariance analysis, `P' = P_0^{-1/2} P P_0^{-1/2}`: eigenvalues near 0 are directions
//! the measurements have resolved, near 1 directions they have not; per state, `P_ii / P0_ii`.
//!
//! References: Goshen-Meskin & Bar-Itzhack, "Observability analysis of piece-wise constant
//! systems", IEEE TAES 28(4), 1992; Ham & Brown, "Observability, eigenvalues, and Kalman
//! filtering", IEEE TAES 19(2), 1983; Golub & Van Loan §5.4 (numerical rank).

use faer::linalg::solvers::{DenseSolveCore, Solve};
use faer::{Mat, Side};
use serde::Serialize;

use crate::convert::check_finite;
use crate::error::AnalysisError;

/// Per-state observability measures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StateMeasure {
    /// Fraction of the state's scaled unit vector in the numerically unobservable subspace.
    pub unobservable_fraction: f64,
    /// Fraction in the weakly observable subspace (`σ <= ratio σ_max`).
    pub weak_fraction: f64,
}

/// The result of a rank analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RankReport {
    /// Singular values of the scaled matrix, descending, padded with zeros to `n`.
    pub singular_values: Vec<f64>,
    /// Rank tolerance `max(m, n) ε σ_max`.
    pub tolerance: f64,
    /// Numerical rank.
    pub rank: usize,
    /// `σ_max / σ_min` (infinite if rank deficient).
    pub condition: f64,
    /// A basis of the unobservable subspace in physical coordinates (unit vectors).
    pub unobservable_basis: Vec<Vec<f64>>,
    /// The weakest direction (smallest singular value) in physical coordinates.
    pub weakest_direction: Vec<f64>,
    /// Per-state measures.
    pub per_state: Vec<StateMeasure>,
    /// The weak-subspace threshold ratio used.
    pub weak_ratio: f64,
}

impl std::fmt::Display for RankReport {
    /// `rank r of n (condition c, tolerance t); singular values [...]`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let sv: Vec<String> = self
            .singular_values
            .iter()
            .map(|v| format!("{v:.3e}"))
            .collect();
        write!(
            f,
            "rank {} of {} (condition {:.3e}, tolerance {:.3e}); singular values [{}]",
            self.rank,
            self.singular_values.len(),
            self.condition,
            self.tolerance,
            sv.join(", ")
        )
    }
}

fn check_scales(scales: &[f64], n: usize) -> Result<(), AnalysisError> {
    if scales.len() != n {
        return Err(AnalysisError::DimensionMismatch {
            what: "scales vs states",
            expected: n,
            got: scales.len(),
        });
    }
    if !scales.iter().all(|s| s.is_finite() && *s > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "scales",
            reason: "must be finite and > 0",
        });
    }
    Ok(())
}

fn physical(v: &[f64], scales: &[f64]) -> Vec<f64> {
    let x: Vec<f64> = v.iter().zip(scales).map(|(a, s)| a * s).collect();
    let n = x.iter().map(|a| a * a).sum::<f64>().sqrt();
    // Fix the sign so that the largest component is positive (a canonical representative).
    let big = x
        .iter()
        .copied()
        .fold(0.0f64, |m, a| if a.abs() > m.abs() { a } else { m });
    let sgn = if big < 0.0 { -1.0 } else { 1.0 };
    x.iter().map(|a| sgn * a / n).collect()
}

/// Rank analysis of a stacked matrix `o` (`m x n`) with state scales and a weak-subspace
/// threshold ratio (e.g. `1e-3`).
///
/// # Errors
///
/// [`AnalysisError`] for an empty or non-finite matrix, scales that do not match its columns
/// or are not positive, a weak ratio outside `(0, 1)`, or an SVD that does not converge.
///
/// ```
/// use faer::Mat;
/// use kestrel_analysis::observability::rank_report;
///
/// // Position measured, velocity and a bias that enters like the position: rank 2 of 3.
/// let o = Mat::from_fn(3, 3, |i, j| [[1.0, 0.0, 1.0], [1.0, 1.0, 1.0], [1.0, 2.0, 1.0]][i][j]);
/// let r = rank_report(&o, &[1.0, 1.0, 1.0], 1e-3)?;
/// assert_eq!(r.rank, 2);
/// # Ok::<(), kestrel_analysis::AnalysisError>(())
/// ```
pub fn rank_report(
    o: &Mat<f64>,
    scales: &[f64],
    weak_ratio: f64,
) -> Result<RankReport, AnalysisError> {
    let (m, n) = (o.nrows(), o.ncols());
    if m == 0 || n == 0 {
        return Err(AnalysisError::Empty {
            what: "observability matrix",
            need: 1,
            got: 0,
        });
    }
    check_finite(o, "observability matrix")?;
    check_scales(scales, n)?;
    if !(weak_ratio.is_finite() && weak_ratio > 0.0 && weak_ratio < 1.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "weak_ratio",
            reason: "must lie in (0, 1)",
        });
    }
    let os = Mat::from_fn(m, n, |i, j| o[(i, j)] * scales[j]);
    let svd = os.svd().map_err(|_| AnalysisError::NoConvergence("SVD"))?;
    let s = svd.S().column_vector();
    let v = svd.V();
    let mut sv: Vec<f64> = (0..m.min(n)).map(|i| s[i]).collect();
    sv.resize(n, 0.0);
    let smax = sv[0];
    let tolerance = m.max(n) as f64 * f64::EPSILON * smax;
    let rank = sv.iter().filter(|&&x| x > tolerance).count();
    let smin = sv[n - 1];
    let condition = if smin > tolerance {
        smax / smin
    } else {
        f64::INFINITY
    };
    let col = |j: usize| (0..n).map(|i| v[(i, j)]).collect::<Vec<f64>>();
    let unobservable_basis = (0..n)
        .filter(|&j| sv[j] <= tolerance)
        .map(|j| physical(&col(j), scales))
        .collect();
    let per_state = (0..n)
        .map(|i| StateMeasure {
            unobservable_fraction: (0..n)
                .filter(|&j| sv[j] <= tolerance)
                .map(|j| v[(i, j)].powi(2))
                .sum(),
            weak_fraction: (0..n)
                .filter(|&j| sv[j] <= weak_ratio * smax)
                .map(|j| v[(i, j)].powi(2))
                .sum(),
        })
        .collect();
    Ok(RankReport {
        singular_values: sv,
        tolerance,
        rank,
        condition,
        unobservable_basis,
        weakest_direction: physical(&col(n - 1), scales),
        per_state,
        weak_ratio,
    })
}

fn check_square(a: &Mat<f64>, what: &'static str) -> Result<usize, AnalysisError> {
    if a.nrows() != a.ncols() {
        return Err(AnalysisError::DimensionMismatch {
            what,
            expected: a.nrows(),
            got: a.ncols(),
        });
    }
    check_finite(a, what)?;
    Ok(a.nrows())
}

/// [`check_square`], and of size `n` (else a mismatch named `size`).
fn check_square_of(
    a: &Mat<f64>,
    what: &'static str,
    n: usize,
    size: &'static str,
) -> Result<(), AnalysisError> {
    if check_square(a, what)? != n {
        return Err(AnalysisError::DimensionMismatch {
            what: size,
            expected: n,
            got: a.nrows(),
        });
    }
    Ok(())
}

/// The LTI observability matrix `[C; C A; …; C A^{n-1}]` (`A` is `F` or `Φ`).
///
/// # Errors
///
/// [`AnalysisError::DimensionMismatch`] for a non-square `a` or a `c` with another column
/// count; [`AnalysisError::NonFinite`] for a non-finite entry.
pub fn observability_matrix(a: &Mat<f64>, c: &Mat<f64>) -> Result<Mat<f64>, AnalysisError> {
    let n = check_square(a, "system matrix")?;
    if c.ncols() != n {
        return Err(AnalysisError::DimensionMismatch {
            what: "measurement matrix columns",
            expected: n,
            got: c.ncols(),
        });
    }
    check_finite(c, "measurement matrix")?;
    let p = c.nrows();
    let mut o = Mat::<f64>::zeros(n * p, n);
    let mut block = c.to_owned();
    for k in 0..n {
        for i in 0..p {
            for j in 0..n {
                o[(k * p + i, j)] = block[(i, j)];
            }
        }
        block = &block * a;
    }
    Ok(o)
}

/// One step of a time-varying system: `x_{k+1} = Φ_k x_k`, `z_k = H_k x_k + v_k`, `E[v v^T] = R_k`.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// `Φ_k` (`n x n`).
    pub phi: Mat<f64>,
    /// `H_k` (`p x n`).
    pub h: Mat<f64>,
    /// `R_k` (`p x p`, symmetric positive definite).
    pub r: Mat<f64>,
}

fn check_steps(steps: &[Step]) -> Result<usize, AnalysisError> {
    let first = steps.first().ok_or(AnalysisError::Empty {
        what: "window",
        need: 1,
        got: 0,
    })?;
    let n = check_square(&first.phi, "Φ")?;
    for s in steps {
        check_square_of(&s.phi, "Φ", n, "Φ size")?;
        if s.h.ncols() != n {
            return Err(AnalysisError::DimensionMismatch {
                what: "H columns",
                expected: n,
                got: s.h.ncols(),
            });
        }
        check_finite(&s.h, "H")?;
        if s.r.nrows() != s.h.nrows() || s.r.ncols() != s.h.nrows() {
            return Err(AnalysisError::DimensionMismatch {
                what: "R size vs H rows",
                expected: s.h.nrows(),
                got: s.r.nrows(),
            });
        }
        check_finite(&s.r, "R")?;
    }
    Ok(n)
}

/// The stacked observability matrix `[H_0; H_1 Φ_0; H_2 Φ_1 Φ_0; …]` of a window.
///
/// # Errors
///
/// [`AnalysisError::Empty`] for no steps; [`AnalysisError::DimensionMismatch`] for steps of
/// different state dimensions or inconsistent shapes; [`AnalysisError::NonFinite`] for a
/// non-finite entry.
pub fn stacked(steps: &[Step]) -> Result<Mat<f64>, AnalysisError> {
    let n = check_steps(steps)?;
    let rows: usize = steps.iter().map(|s| s.h.nrows()).sum();
    let mut o = Mat::<f64>::zeros(rows, n);
    let mut psi = Mat::<f64>::identity(n, n);
    let mut r0 = 0;
    for s in steps {
        let b = &s.h * &psi;
        for i in 0..b.nrows() {
            for j in 0..n {
                o[(r0 + i, j)] = b[(i, j)];
            }
        }
        r0 += b.nrows();
        psi = &s.phi * &psi;
    }
    Ok(o)
}

/// The finite-horizon observability Gramian (information about `x_0`)
/// `W = Σ_k Ψ_k^T H_k^T R_k^{-1} H_k Ψ_k`.
///
/// # Errors
///
/// As [`stacked`]; [`AnalysisError::InvalidParameter`] for an `R_k` that is not positive
/// definite.
pub fn gramian(steps: &[Step]) -> Result<Mat<f64>, AnalysisError> {
    let n = check_steps(steps)?;
    let mut w = Mat::<f64>::zeros(n, n);
    let mut psi = Mat::<f64>::identity(n, n);
    for s in steps {
        let llt =
            s.r.llt(Side::Lower)
                .map_err(|_| AnalysisError::InvalidParameter {
                    name: "R",
                    reason: "must be symmetric positive definite",
                })?;
        let hp = &s.h * &psi;
        let rinv_hp = llt.solve(&hp);
        w = &w + hp.transpose() * &rinv_hp;
        psi = &s.phi * &psi;
    }
    check_finite(&w, "Gramian (overflow: shorten the window)")?;
    Ok(w)
}

/// Eigen-analysis of a Gramian in scaled coordinates `D W D`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GramianReport {
    /// Eigenvalues of `D W D`, descending (information per direction, in prior units).
    pub eigenvalues: Vec<f64>,
    /// Rank with tolerance `n ε λ_max`.
    pub rank: usize,
    /// `λ_max / λ_min` (infinite if rank deficient).
    pub condition: f64,
    /// The least informed direction in physical coordinates.
    pub weakest_direction: Vec<f64>,
}

/// Eigen-analysis of `D W D`.
///
/// # Errors
///
/// [`AnalysisError::DimensionMismatch`] for a non-square `w` or `scales` of another length;
/// [`AnalysisError::InvalidParameter`] for a scale that is not positive and finite;
/// [`AnalysisError::NoConvergence`] if the eigen-decomposition fails.
pub fn gramian_report(w: &Mat<f64>, scales: &[f64]) -> Result<GramianReport, AnalysisError> {
    let n = check_square(w, "Gramian")?;
    check_scales(scales, n)?;
    let ws = Mat::from_fn(n, n, |i, j| {
        0.5 * (w[(i, j)] + w[(j, i)]) * scales[i] * scales[j]
    });
    let evd = ws
        .self_adjoint_eigen(Side::Lower)
        .map_err(|_| AnalysisError::NoConvergence("eigen-decomposition"))?;
    let s = evd.S().column_vector();
    let u = evd.U();
    // faer sorts ascending.
    let mut eigenvalues: Vec<f64> = (0..n).map(|i| s[i]).collect();
    eigenvalues.reverse();
    let lmax = eigenvalues[0].max(0.0);
    let tol = n as f64 * f64::EPSILON * lmax;
    let rank = eigenvalues.iter().filter(|&&l| l > tol).count();
    let lmin = eigenvalues[n - 1];
    let condition = if lmin > tol {
        lmax / lmin
    } else {
        f64::INFINITY
    };
    let weakest: Vec<f64> = (0..n).map(|i| u[(i, 0)]).collect();
    Ok(GramianReport {
        eigenvalues,
        rank,
        condition,
        weakest_direction: physical(&weakest, scales),
    })
}

/// Posterior covariance `(P_0^{-1} + W)^{-1}` of `x_0` given a prior and a Gramian.
///
/// # Errors
///
/// [`AnalysisError::DimensionMismatch`] for non-square or mismatched matrices;
/// [`AnalysisError::InvalidParameter`] for a `P_0` or `P_0^{-1} + W` that is not positive
/// definite.
pub fn posterior(p0: &Mat<f64>, w: &Mat<f64>) -> Result<Mat<f64>, AnalysisError> {
    let n = check_square(p0, "P0")?;
    check_square_of(w, "Gramian", n, "Gramian vs P0")?;
    let p0inv = p0
        .llt(Side::Lower)
        .map_err(|_| AnalysisError::InvalidParameter {
            name: "P0",
            reason: "must be symmetric positive definite",
        })?
        .inverse();
    let info = &p0inv + w;
    let llt = info
        .llt(Side::Lower)
        .map_err(|_| AnalysisError::InvalidParameter {
            name: "P0^-1 + W",
            reason: "not positive definite",
        })?;
    Ok(llt.inverse())
}

/// Correlation coefficient `C_ij / sqrt(C_ii C_jj)` (|ρ| → 1: the two states are inseparable).
///
/// # Errors
///
/// [`AnalysisError::DimensionMismatch`] for a non-square `c` or an index out of range;
/// [`AnalysisError::InvalidParameter`] for a non-positive variance `C_ii` or `C_jj`.
pub fn correlation(c: &Mat<f64>, i: usize, j: usize) -> Result<f64, AnalysisError> {
    let n = check_square(c, "covariance")?;
    if i >= n || j >= n {
        return Err(AnalysisError::DimensionMismatch {
            what: "state index",
            expected: n,
            got: i.max(j),
        });
    }
    let (cii, cjj) = (c[(i, i)], c[(j, j)]);
    if !(cii > 0.0 && cjj > 0.0 && cii.is_finite() && cjj.is_finite() && c[(i, j)].is_finite()) {
        return Err(AnalysisError::InvalidParameter {
            name: "covariance",
            reason: "the two variances must be positive and finite, the covariance finite",
        });
    }
    Ok(c[(i, j)] / (cii * cjj).sqrt())
}

/// One segment of a piecewise-constant system.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// System matrix of the segment (`F` or `Φ`, as used for its observability matrix).
    pub a: Mat<f64>,
    /// Measurement matrix.
    pub h: Mat<f64>,
}

/// The stripped observability matrix `[Q_1; …; Q_r]` and whether the rank-equivalence
/// condition `null(Q_j) ⊆ null(A_j)` holds for every segment (tested with the SVD tolerance).
///
/// # Errors
///
/// [`AnalysisError::Empty`] for no segments; [`AnalysisError::DimensionMismatch`] for segments
/// of different dimensions; [`AnalysisError::NonFinite`] for a non-finite entry.
pub fn stripped(segments: &[Segment]) -> Result<(Mat<f64>, bool), AnalysisError> {
    let first = segments.first().ok_or(AnalysisError::Empty {
        what: "segments",
        need: 1,
        got: 0,
    })?;
    let n = check_square(&first.a, "segment system matrix")?;
    let mut blocks = Vec::new();
    let mut condition = true;
    for s in segments {
        check_square_of(&s.a, "segment system matrix", n, "segment size")?;
        let q = observability_matrix(&s.a, &s.h)?;
        let rep = rank_report(&q, &vec![1.0; n], 0.5)?;
        let anorm = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| s.a[(i, j)].powi(2))
            .sum::<f64>()
            .sqrt();
        for v in &rep.unobservable_basis {
            let av: f64 = (0..n)
                .map(|i| (0..n).map(|j| s.a[(i, j)] * v[j]).sum::<f64>().powi(2))
                .sum::<f64>()
                .sqrt();
            // A computed null vector is accurate to about ε κ; √ε ||A|| separates "A v = 0 to
            // working accuracy" from a genuinely non-zero image (Golub & Van Loan §5.5).
            condition &= av <= f64::EPSILON.sqrt() * anorm.max(f64::MIN_POSITIVE);
        }
        blocks.push(q);
    }
    let rows: usize = blocks.iter().map(|b| b.nrows()).sum();
    let mut som = Mat::<f64>::zeros(rows, n);
    let mut r0 = 0;
    for b in &blocks {
        for i in 0..b.nrows() {
            for j in 0..n {
                som[(r0 + i, j)] = b[(i, j)];
            }
        }
        r0 += b.nrows();
    }
    Ok((som, condition))
}

/// Ham & Brown's covariance-based degree of observability.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DegreeReport {
    /// Eigenvalues of `P_0^{-1/2} P P_0^{-1/2}`, ascending (0: fully resolved, 1: untouched).
    pub eigenvalues: Vec<f64>,
    /// The corresponding directions in physical coordinates (`P_0^{1/2} v`, normalised).
    pub directions: Vec<Vec<f64>>,
    /// Per state `P_ii / P0_ii`.
    pub per_state_ratio: Vec<f64>,
}

/// The normalised posterior/prior covariance eigen-analysis.
///
/// # Errors
///
/// [`AnalysisError::DimensionMismatch`] for non-square or mismatched matrices;
/// [`AnalysisError::InvalidParameter`] for a `P_0` that is not positive definite;
/// [`AnalysisError::NoConvergence`] if an eigen-decomposition fails.
pub fn degree_of_observability(p0: &Mat<f64>, p: &Mat<f64>) -> Result<DegreeReport, AnalysisError> {
    let n = check_square(p0, "P0")?;
    check_square_of(p, "P", n, "P vs P0")?;
    let e0 = p0
        .self_adjoint_eigen(Side::Lower)
        .map_err(|_| AnalysisError::NoConvergence("eigen-decomposition of P0"))?;
    let (s0, u0) = (e0.S().column_vector(), e0.U());
    if (0..n).any(|i| s0[i] <= 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "P0",
            reason: "must be positive definite",
        });
    }
    let half = Mat::from_fn(n, n, |i, j| {
        (0..n)
            .map(|k| u0[(i, k)] * s0[k].sqrt() * u0[(j, k)])
            .sum::<f64>()
    });
    let inv_half = Mat::from_fn(n, n, |i, j| {
        (0..n)
            .map(|k| u0[(i, k)] / s0[k].sqrt() * u0[(j, k)])
            .sum::<f64>()
    });
    let pn = &inv_half * p * &inv_half;
    let pn = Mat::from_fn(n, n, |i, j| 0.5 * (pn[(i, j)] + pn[(j, i)]));
    let e = pn
        .self_adjoint_eigen(Side::Lower)
        .map_err(|_| AnalysisError::NoConvergence("eigen-decomposition"))?;
    let (s, u) = (e.S().column_vector(), e.U());
    let eigenvalues = (0..n).map(|i| s[i]).collect();
    let directions = (0..n)
        .map(|k| {
            let x: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| half[(i, j)] * u[(j, k)]).sum())
                .collect();
            physical(&x, &vec![1.0; n])
        })
        .collect();
    let per_state_ratio = (0..n).map(|i| p[(i, i)] / p0[(i, i)]).collect();
    Ok(DegreeReport {
        eigenvalues,
        directions,
        per_state_ratio,
    })
}
