//! The square-root information form (SRIF): the information `Y = P^{-1} = R^T R` kept as an
//! upper-triangular `R`, with a data vector `z`, never squared in predict or update (Bierman
//! 1977, ch. V–VI; Dyer & McReynolds 1969).
//!
//! The form carries a *data equation* for the error `δ = x_true - x̂` of the driver's state:
//! `R δ = z - v`, `v ~ N(0, I)`. While `R` is non-singular the estimate absorbs it at once
//! (`x̂ += R^{-1} z`, `z = 0`); a **diffuse prior** (states with no prior information, rows of
//! zeros in `R`) keeps `z` pending until the measurements determine every state. That is what no
//! covariance form can represent: the usual substitute, a large prior variance, costs the
//! digits the next update cancels.
//!
//! Measurement update (Bierman 1977 §V.2, data equation form), for whitened rows `W = L^{-1} H`,
//! `η = L^{-1} ν` (`R_meas = L L^T`): one Householder reflection per column `j` triangularises
//!
//! ```text
//! T [ R  z ]   [ R⁺  z⁺ ]
//!   [ W  η ] = [ 0   e  ],    x̂⁺ = x̂ + (R⁺)^{-1} z⁺,   NIS = ||e||²
//! ```
//!
//! Time update (Bierman 1977 §VI.2), for `δ⁺ = Φ δ + G w`, `w ~ N(0, I)`, `G G^T = Q_d`
//! (`G = U_q D_q^{1/2}`, singular `Q_d` allowed): substituting `δ = Φ^{-1}(δ⁺ - G w)`,
//!
//! ```text
//! T [ I            0        0 ]   [ R_w  R_wx  z_w ]
//!   [ -R Φ^{-1} G   R Φ^{-1}  z ] = [ 0    R⁻    z⁻  ]
//! ```
//!
//! The first `N` reflections each act on one row of the top block and on the bottom block; as
//! the top block starts as `[I 0 0]`, reflection `j` is `I - β b b^T` on the bottom rows with
//! `b` the bottom of column `j`, `σ² = 1 + ||b||²`, `β = 1 / (σ (σ + 1))`. A final Householder
//! QR ([`triangularise`]) makes the bottom block upper triangular. Every reflection, here and
//! in the measurement update, is formed from its vector scaled by its largest entry
//! ([`Reflector`]), so that information from `1e-154` to `1e154` and beyond neither
//! overflows nor underflows in `σ²` or `β`. The time update needs
//! `Φ^{-1}`: a transition singular to working precision is refused
//! ([`FilterError::SingularTransition`]).
//!
//! What it cannot represent: a zero prior variance (infinite information,
//! [`FilterError::InfiniteInformation`]). What it reports while a state is not yet determined:
//! [`SrifForm::determined`] false, a covariance of `+∞`, no NEES. References: Bierman,
//! *Factorization Methods for Discrete Sequential Estimation* (1977); Golub & Van Loan §5.1;
//! Verhaegen & Van Dooren, IEEE TAC 31(10), 1986.

use kestrel_core::linalg::all_finite;
use kestrel_core::scalar::{c, eps, to_f64};
use kestrel_core::{DiscreteStep, Scalar};
use nalgebra::{SMatrix, SVector};
use num_traits::Float;

use crate::error::FilterError;
use crate::form::{FactorHealth, Form, InformationUpdate, Prior, ScalarUpdate};
use crate::pipeline::Filter;
use crate::traits::{FormKind, UpdateMode};

/// The square-root information form's factors: upper-triangular `R` with `P^{-1} = R^T R`, and
/// the pending data `z` of the data equation `R δ = z - v` (zero once every state is
/// determined).
#[derive(Debug, Clone, PartialEq)]
pub struct SrifForm<T: Scalar, const N: usize> {
    r: SMatrix<T, N, N>,
    z: SVector<T, N>,
    /// The last time update's cancellation of the prior information
    /// ([`SrifForm::cancellation`], [`FilterError::InformationCancelled`]).
    cancellation: T,
}

/// A Kalman filter in square-root information form.
pub type SrifFilter<T, const N: usize> = Filter<T, N, SrifForm<T, N>>;

impl<T: Scalar, const N: usize> SrifForm<T, N> {
    /// The information square root `R` (upper triangular, `P^{-1} = R^T R`).
    pub fn r(&self) -> &SMatrix<T, N, N> {
        &self.r
    }

    /// The pending data `z` (zero when [`SrifForm::determined`]).
    pub fn z(&self) -> &SVector<T, N> {
        &self.z
    }

    /// The last time update's cancellation of the prior information: the bound
    /// `2 u ||R Φ^{-1}|| (1 + ||G||) (||Φ||² ||R^{-1}||² + ||G||²)^{1/2}` (`u = 32 N ε`,
    /// Frobenius norms) on the relative rounding error of the predicted `P⁻` (0 before any
    /// time update, and while a state of the prior is not determined). From 0.1 the health
    /// verdict is failing, from `1e-3` degraded. A time update whose kept column is rounding
    /// by its own bound is refused ([`FilterError::InformationCancelled`]).
    pub fn cancellation(&self) -> T {
        self.cancellation
    }

    /// Whether the information determines every state: each diagonal `|R_jj|` above the
    /// rounding its column can leave there, `N ε ||R_{:,j}||` (the reflections that form `R_jj`
    /// mix entries of at most the column's norm; a diagonal below that may be rounding of a
    /// direction with no information). A diagonal `R` is determined whatever its range, and
    /// the column's norm is formed scaled by its largest entry `m`, `m ||R_{:,j} / m||`, so
    /// that information beyond `1e154` (whose square overflows) is compared like any other.
    pub fn determined(&self) -> bool {
        let tol = c::<T>(N as f64) * eps::<T>();
        (0..N).all(|j| Float::abs(self.r[(j, j)]) > tol * scaled_norm(self.r.column(j).iter()))
    }

    /// `R^{-1} b` by back substitution (`R` determined).
    fn solve(&self, b: &SVector<T, N>) -> SVector<T, N> {
        let mut y = *b;
        for i in (0..N).rev() {
            for k in i + 1..N {
                let yk = y[k];
                y[i] -= self.r[(i, k)] * yk;
            }
            y[i] /= self.r[(i, i)];
        }
        y
    }

    /// `||R^{-1}||_F` (`R` determined, so `||P||_F^{1/2} <= ||R^{-1}||_F`), by back
    /// substitution with the diagonal's reciprocals (a bound needs no more than that).
    fn inverse_norm(&self) -> T {
        let mut recip = [T::zero(); N];
        for (i, r) in recip.iter_mut().enumerate() {
            *r = T::one() / self.r[(i, i)];
        }
        let mut inv = SMatrix::<T, N, N>::zeros();
        for j in 0..N {
            inv[(j, j)] = recip[j];
            for i in (0..j).rev() {
                let mut s = T::zero();
                for k in i + 1..=j {
                    s += self.r[(i, k)] * inv[(k, j)];
                }
                inv[(i, j)] = -s * recip[i];
            }
        }
        scaled_norm(inv.iter())
    }

    /// `R^{-1}` (`R` determined), column by column.
    fn inverse(&self) -> SMatrix<T, N, N> {
        let mut inv = SMatrix::<T, N, N>::identity();
        for j in 0..N {
            let col = self.solve(&inv.column(j).into_owned());
            inv.set_column(j, &col);
        }
        inv
    }
}

impl<T: Scalar, const N: usize> Filter<T, N, SrifForm<T, N>> {
    /// A filter with prior `(x, P)`; `R = D^{-1/2} U^{-1}` from `P = U D U^T` (so
    /// `R^T R = P^{-1}`).
    ///
    /// # Errors
    ///
    /// As every form ([`Prior::new`]), and [`FilterError::InfiniteInformation`] for a `P` with
    /// a zero variance along some direction (a `D_j = 0`).
    pub fn new(x: SVector<T, N>, p: SMatrix<T, N, N>) -> Result<Self, FilterError> {
        Self::with_form(x, p, (), UpdateMode::Sequential)
    }

    /// A filter with a **diffuse** prior: the states listed in `diffuse` have no prior
    /// information at all (their rows and columns of `p` are ignored); the others have prior
    /// covariance `p` restricted to them, uncorrelated with the diffuse ones. `x` of a diffuse
    /// state is only a reference: the estimate exists once the measurements determine every
    /// state ([`SrifForm::determined`]).
    ///
    /// ```
    /// use kestrel_core::LinearSensor;
    /// use kestrel_filter::{KalmanFilter, SrifFilter};
    /// use nalgebra::{Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};
    ///
    /// // Height unknown (diffuse), vertical speed known to 0.1 m/s.
    /// let p = Matrix2::<f64>::new(0.0, 0.0, 0.0, 0.01);
    /// let mut kf = SrifFilter::diffuse(Vector2::zeros(), p, &[0])?;
    /// assert!(!kf.factors().determined());
    /// let baro = LinearSensor { h: Matrix1x2::new(1.0, 0.0), r: Matrix1::new(4.0) };
    /// kf.update(&baro, &(), &Vector1::new(120.0), None)?;
    /// // One barometer reading fixes the height: estimate 120 m, variance exactly R.
    /// assert!(kf.factors().determined());
    /// assert!((kf.state()[0] - 120.0).abs() < 1e-12);
    /// assert!((kf.covariance()[(0, 0)] - 4.0).abs() < 1e-12);
    /// # Ok::<(), kestrel_filter::FilterError>(())
    /// ```
    ///
    /// # Errors
    ///
    /// [`FilterError::StateIndexOutOfRange`] for an index `>= N`; as [`SrifFilter::new`] for
    /// the informative block.
    pub fn diffuse(
        x: SVector<T, N>,
        p: SMatrix<T, N, N>,
        diffuse: &[usize],
    ) -> Result<Self, FilterError> {
        if let Some(&index) = diffuse.iter().find(|&&i| i >= N) {
            return Err(FilterError::StateIndexOutOfRange {
                index,
                dimension: N,
            });
        }
        // Decouple the diffuse states (unit variance, no correlation), factor, then remove
        // their information: with row and column `j` of `P'` equal to `e_j`, row and column
        // `j` of `R'` are `e_j` too, so zeroing row `j` leaves `R^T R = P'^{-1} - e_j e_j^T`.
        let is_diffuse = |i: usize| diffuse.contains(&i);
        let p = SMatrix::<T, N, N>::from_fn(|i, j| {
            if is_diffuse(i) || is_diffuse(j) {
                if i == j { T::one() } else { T::zero() }
            } else {
                p[(i, j)]
            }
        });
        let prior = Prior::new(&x, &p)?;
        let mut form = SrifForm::from_prior(&prior, ())?;
        for &j in diffuse {
            form.r.row_mut(j).fill(T::zero());
        }
        Ok(Self::from_factors(x, form, UpdateMode::Sequential))
    }

    /// A filter from an information square root the caller already has: any finite upper
    /// triangular `R` (rows of zeros for states without information) with `P^{-1} = R^T R`.
    ///
    /// # Errors
    ///
    /// [`FilterError::NonFinite`] for a non-finite state or factor;
    /// [`FilterError::NotUpperTriangular`] for an entry below the diagonal.
    pub fn from_information(x: SVector<T, N>, r: SMatrix<T, N, N>) -> Result<Self, FilterError> {
        if !all_finite(&x) {
            return Err(FilterError::NonFinite {
                what: "prior state",
            });
        }
        if let Some((row, column)) = (0..N)
            .flat_map(|i| (0..i).map(move |j| (i, j)))
            .find(|&(i, j)| r[(i, j)] != T::zero())
        {
            return Err(FilterError::NotUpperTriangular { row, column });
        }
        let form = SrifForm {
            r,
            z: SVector::zeros(),
            cancellation: T::zero(),
        };
        form.check()?;
        Ok(Self::from_factors(x, form, UpdateMode::Sequential))
    }
}

/// `Φ^T X = B` and `Φ^{-T}` by Gaussian elimination with partial pivoting (Golub & Van Loan
/// §3.4); `None` for a zero pivot (an exactly singular `Φ`).
#[allow(clippy::type_complexity)]
fn solve_transposed<T: Scalar, const N: usize>(
    phi: &SMatrix<T, N, N>,
    b: &SMatrix<T, N, N>,
) -> Option<(SMatrix<T, N, N>, SMatrix<T, N, N>)> {
    let mut a = phi.transpose();
    let mut x = *b;
    let mut y = SMatrix::<T, N, N>::identity();
    for k in 0..N {
        let p = (k..N).fold(k, |p, i| {
            if Float::abs(a[(i, k)]) > Float::abs(a[(p, k)]) {
                i
            } else {
                p
            }
        });
        if a[(p, k)] == T::zero() {
            return None;
        }
        a.swap_rows(k, p);
        x.swap_rows(k, p);
        y.swap_rows(k, p);
        for i in k + 1..N {
            let l = a[(i, k)] / a[(k, k)];
            for j in k..N {
                let v = a[(k, j)];
                a[(i, j)] -= l * v;
            }
            for j in 0..N {
                let (xv, yv) = (x[(k, j)], y[(k, j)]);
                x[(i, j)] -= l * xv;
                y[(i, j)] -= l * yv;
            }
        }
    }
    for k in (0..N).rev() {
        for j in 0..N {
            let (mut xv, mut yv) = (x[(k, j)], y[(k, j)]);
            for i in k + 1..N {
                xv -= a[(k, i)] * x[(i, j)];
                yv -= a[(k, i)] * y[(i, j)];
            }
            x[(k, j)] = xv / a[(k, k)];
            y[(k, j)] = yv / a[(k, k)];
        }
    }
    Some((x, y))
}

/// `||x||₂` formed as `m ||x / m||₂` with `m = |x|_∞`, so that it neither overflows nor
/// underflows where the norm itself does not.
fn scaled_norm<'a, T: Scalar>(x: impl Iterator<Item = &'a T> + Clone) -> T {
    // The plain sum of squares where it is safely inside the range (the common case).
    let plain = x.clone().fold(T::zero(), |s, v| s + *v * *v);
    if plain.is_finite() && plain > <T as Float>::min_positive_value() / eps::<T>() {
        return Float::sqrt(plain);
    }
    let m = x
        .clone()
        .fold(T::zero(), |m, v| Float::max(m, Float::abs(*v)));
    if m == T::zero() || !m.is_finite() {
        return m;
    }
    let inv = T::one() / m;
    m * Float::sqrt(x.fold(T::zero(), |s, v| s + (*v * inv) * (*v * inv)))
}

/// A Householder reflection `H = I - β v v^T` with `H (x0, w) = (α, 0, …, 0)` (Golub & Van
/// Loan §5.1.3), held for the vector scaled by `s = m = max(|x0|, |w|_∞)`:
/// `v = (x0 - α, w) / s` and `β = 2 / (v^T v) = 1 / (ν (ν + |x0| / s))` with
/// `ν = ||(x0, w)|| / s`, in `[1, sqrt(n)]`.
/// Neither the squares nor `β` can over- or underflow, whatever the size of the vector: `β`
/// formed from the unscaled norm, `1 / (||x|| (||x|| + |x0|))`, is infinite for a vector
/// below about `1e-154` (a column that rounding left nearly reduced) and zero above about
/// `1e154`, and the reflection is then NaN or silently not applied. `α = -sign(x0) ν s`, so
/// `x0 - α` does not cancel (LAPACK's `dlarfg` makes the same choices).
struct Reflector<T> {
    /// `(x0 - α) / s`.
    v0: T,
    /// `2 / (v^T v)` of the scaled `v`.
    beta: T,
    /// The reflected vector's first entry.
    alpha: T,
}

impl<T: Scalar> Reflector<T> {
    /// The reflection of `(x0, w)`, with `w` scaled in place to the rest of `v`, `w / s`;
    /// `None` (nothing done) if `w` is zero, so that there is nothing to annihilate, or if
    /// the vector is not finite (the caller's finiteness check reports it).
    fn new(x0: T, w: &mut [T]) -> Option<Self> {
        let m = w
            .iter()
            .fold(Float::abs(x0), |m, v| Float::max(m, Float::abs(*v)));
        if w.iter().all(|v| *v == T::zero()) || !m.is_finite() {
            return None;
        }
        // Scaled by `s = m` (the reflector is formed from the scaled vector and its own norm,
        // so the roundings of the scaling move only its direction, within `γ`); by `1 / m`
        // unless that overflows (an `m` below the normal range).
        let s = m;
        let inv = T::one() / s;
        let scale = |v: T| if inv.is_finite() { v * inv } else { v / s };
        let x0 = scale(x0);
        let mut sum = x0 * x0;
        for v in w.iter_mut() {
            *v = scale(*v);
            sum += *v * *v;
        }
        let nu = Float::sqrt(sum);
        let alpha = if x0 >= T::zero() { -nu } else { nu };
        Some(Self {
            v0: x0 - alpha,
            beta: T::one() / (nu * (nu + Float::abs(x0))),
            alpha: alpha * s,
        })
    }

    /// Reflects the vector `(top, rest)`: `f = β (v0 top + u·rest)`, `top -= f v0`,
    /// `rest -= f u`, with `u` the scaled `w` of [`Reflector::new`].
    #[inline]
    fn apply(&self, u: &[T], top: &mut T, rest: &mut [T]) {
        let mut dot = self.v0 * *top;
        for (ui, ri) in u.iter().zip(rest.iter()) {
            dot += *ui * *ri;
        }
        let f = self.beta * dot;
        *top -= f * self.v0;
        for (ui, ri) in u.iter().zip(rest.iter_mut()) {
            *ri -= f * *ui;
        }
    }
}

/// Householder QR from the left of `[A z]`: returns `(R, Q^T z)` with `R = Q^T A` upper
/// triangular with non-negative diagonal. Each reflection is formed from its column scaled by
/// its largest entry ([`Reflector`]: no overflow or underflow at any size); a column with nothing
/// below the diagonal but its own entry is left alone. Golub & Van Loan §5.2.
fn triangularise<T: Scalar, const N: usize>(
    mut a: SMatrix<T, N, N>,
    mut z: SVector<T, N>,
) -> (SMatrix<T, N, N>, SVector<T, N>) {
    for j in 0..N {
        let mut u = [T::zero(); N];
        let u = &mut u[..N - j - 1];
        for (i, ui) in u.iter_mut().enumerate() {
            *ui = a[(j + 1 + i, j)];
        }
        let Some(h) = Reflector::new(a[(j, j)], u) else {
            continue;
        };
        // Column j itself becomes (α, 0, …) below; the reflection acts on the columns after it.
        for k in j + 1..N {
            let col = &mut a.as_mut_slice()[k * N + j..(k + 1) * N];
            let (top, rest) = col.split_at_mut(1);
            h.apply(u, &mut top[0], rest);
        }
        let (top, rest) = z.as_mut_slice()[j..].split_at_mut(1);
        h.apply(u, &mut top[0], rest);
        a[(j, j)] = h.alpha;
        for i in j + 1..N {
            a[(i, j)] = T::zero();
        }
    }
    // Non-negative diagonal: negating a row of `[R z]` is orthogonal.
    for j in 0..N {
        if a[(j, j)] < T::zero() {
            for k in j..N {
                a[(j, k)] = -a[(j, k)];
            }
            z[j] = -z[j];
        }
    }
    (a, z)
}

impl<T: Scalar, const N: usize> Form<T, N> for SrifForm<T, N> {
    type Options = ();
    const INFORMATION: bool = true;

    fn from_prior(prior: &Prior<T, N>, (): ()) -> Result<Self, FilterError> {
        let f = prior.factor();
        if let Some(index) = (0..N).find(|&j| f.d[j] <= T::zero()) {
            return Err(FilterError::InfiniteInformation { index });
        }
        // R = D^{-1/2} U^{-1}: `U^{-1}` unit upper triangular by back substitution.
        let mut r = SMatrix::<T, N, N>::identity();
        for j in 0..N {
            for i in (0..j).rev() {
                let mut s = -f.u[(i, j)];
                for k in i + 1..j {
                    s -= f.u[(i, k)] * r[(k, j)];
                }
                r[(i, j)] = s;
            }
        }
        for i in 0..N {
            let w = T::one() / Float::sqrt(f.d[i]);
            for j in i..N {
                r[(i, j)] *= w;
            }
        }
        let form = Self {
            r,
            z: SVector::zeros(),
            cancellation: T::zero(),
        };
        // A `D_j` so small that its information overflows.
        form.check()?;
        Ok(form)
    }

    fn kind(&self) -> FormKind {
        FormKind::Srif
    }

    /// The array time update. `R Φ^{-1}` is solved, not inverted (`Φ^T X^T = R^T` by LU with
    /// partial pivoting); a `Φ` whose 1-norm condition estimate reaches `1 / (N ε)` leaves no
    /// digit in it and is refused.
    fn predict(&self, step: &DiscreteStep<T, N>) -> Result<Self, FilterError> {
        let (xt, inv_t) = solve_transposed(step.phi(), &self.r.transpose())
            .ok_or(FilterError::SingularTransition { rcond: 0.0 })?;
        // κ_1(Φ) = ||Φ||_1 ||Φ^{-1}||_1, with ||Φ^{-1}||_1 = ||Φ^{-T}||_∞.
        let norm1 = |m: &SMatrix<T, N, N>| {
            (0..N)
                .map(|j| {
                    m.column(j)
                        .iter()
                        .fold(T::zero(), |s, v| s + Float::abs(*v))
                })
                .fold(T::zero(), Float::max)
        };
        let kappa = norm1(step.phi()) * norm1(&inv_t.transpose());
        // A NaN condition (a non-finite Φ) is refused too.
        let lost = kappa * c::<T>(N as f64) * eps::<T>();
        if lost.partial_cmp(&T::one()) != Some(std::cmp::Ordering::Less) {
            return Err(FilterError::SingularTransition {
                rcond: to_f64(T::one() / kappa),
            });
        }
        let a0 = xt.transpose();
        let g = step.qd_factor().sqrt();
        let mut b = -(a0 * g);
        let mut a = a0;
        let mut z = self.z;
        let pending = z.iter().any(|v| *v != T::zero());
        for j in 0..N {
            // Reflection j maps `(1, b_j)` (row j of the top block, still `e_j`, over the
            // bottom rows) onto `(α, 0)`; the top row's other entries are zero, and what
            // the reflection writes there (`R_w`, `R_wx`) is not kept.
            let mut u: SVector<T, N> = b.column(j).into_owned();
            let Some(h) = Reflector::new(T::one(), u.as_mut_slice()) else {
                continue;
            };
            for k in j + 1..N {
                h.apply(u.as_slice(), &mut T::zero(), b.column_mut(k).as_mut_slice());
            }
            for k in 0..N {
                h.apply(u.as_slice(), &mut T::zero(), a.column_mut(k).as_mut_slice());
            }
            if pending {
                h.apply(u.as_slice(), &mut T::zero(), z.as_mut_slice());
            }
        }
        let (r, z) = triangularise(a, z);
        // A state whose information fell below `1 / sqrt(MAX)` has a variance beyond the
        // largest finite number (`P_jj >= 1 / R_jj²`): the covariance the other forms compute
        // overflows, and so would this one's. (A state with no information at all, `R_jj = 0`,
        // is a diffuse state, reported as such.)
        let floor = T::one() / Float::sqrt(<T as Float>::max_value());
        if (0..N).any(|j| {
            let d = Float::abs(r[(j, j)]);
            d > T::zero() && d < floor
        }) {
            return Err(FilterError::NonFinite { what: "covariance" });
        }
        // The reflections moved the prior information `R Φ^{-1}` into the rows that are not
        // kept; what is left was formed by cancellation. They are backward stable column by
        // column (Higham, *Accuracy and Stability*, Thm 19.4), `γ ||x_k||` for column k with
        // `γ = 4 (N + 1) ε`: what is left of column k of `R Φ^{-1}` carries a rounding of
        // `γ ||(R Φ^{-1})_{:,k}||₂ <= γ sqrt(N) |(R Φ^{-1})_{:,k}|_∞` against its
        // `||a_{:,k}||₂ >= |a_{:,k}|_∞` (which the final triangularisation keeps, being
        // orthogonal). Where that rounding reaches what is left, the column is rounding and
        // the time update is refused; so is one that leaves undetermined a state the prior
        // determined (a time update only spreads information).
        let gamma = c::<T>(4.0 * (N + 1) as f64 * (N as f64).sqrt()) * eps::<T>();
        let largest = |m: &SMatrix<T, N, N>, k: usize| {
            m.column(k)
                .iter()
                .fold(T::zero(), |s, v| Float::max(s, Float::abs(*v)))
        };
        let determined = self.determined();
        let refuse = |k: usize| FilterError::InformationCancelled {
            column: k,
            transported: to_f64(largest(&a0, k)),
            left: to_f64(largest(&a, k)),
        };
        for k in 0..N {
            let transported = largest(&a0, k);
            if transported > T::zero() && gamma * transported >= largest(&a, k) {
                return Err(refuse(k));
            }
        }
        let mut next = Self {
            r,
            z,
            cancellation: T::zero(),
        };
        if determined {
            if let Some(k) = (0..N).find(|&k| {
                let col = next.r.column(k);
                Float::abs(next.r[(k, k)])
                    <= c::<T>(N as f64) * eps::<T>() * scaled_norm(col.iter())
            }) {
                return Err(refuse(k));
            }
            // The health's bound on the whole of `P⁻` (the information term of
            // `kestrel_testkit::conformance::RoundingBound`, `u = 32 N ε`): the reflections
            // perturb the array `[-R Φ^{-1} G, R Φ^{-1}]` by `u ||R Φ^{-1}|| (1 + ||G||)`,
            // which moves `P⁻ = (R⁻^T R⁻)^{-1}` by twice that times `||P⁻||^{3/2}`: relative
            // to `||P⁻||`, `2 u ||R Φ^{-1}|| (1 + ||G||) ||P⁻||^{1/2}`, with `||P⁻||^{1/2}`
            // bounded from the inputs, `(||Φ||² ||R^{-1}||² + ||G||²)^{1/2}` (Frobenius norms,
            // each at least the 2-norm). It sees a direction the columns do not single out.
            let unit = c::<T>(32.0 * N as f64) * eps::<T>();
            let g_norm = scaled_norm(g.iter());
            let array = scaled_norm(a0.iter()) * (T::one() + g_norm);
            let spread = Float::hypot(scaled_norm(step.phi().iter()) * self.inverse_norm(), g_norm);
            next.cancellation = c::<T>(2.0) * unit * array * spread;
        }
        Ok(next)
    }

    /// `P H^T = R^{-1} (R^{-T} H^T)`; `+∞` while some state is not determined.
    fn cross_covariance<const M: usize>(&self, h: &SMatrix<T, M, N>) -> SMatrix<T, N, M> {
        if !self.determined() {
            return SMatrix::repeat(<T as Float>::infinity());
        }
        let inv = self.inverse();
        inv * (inv.transpose() * h.transpose())
    }

    /// A scalar update through the data-equation update with one row (the driver itself uses
    /// [`Form::information_update`], which also carries the residual). It needs no pending
    /// data: with some, the correction would depend on a residual this signature does not have.
    ///
    /// # Errors
    ///
    /// [`FilterError::Undetermined`] while data is pending (a state not yet determined).
    fn scalar_update(
        &mut self,
        h: &SVector<T, N>,
        r: T,
    ) -> Result<ScalarUpdate<T, N>, FilterError> {
        if self.z.iter().any(|v| *v != T::zero()) {
            return Err(FilterError::Undetermined);
        }
        let w = T::one() / Float::sqrt(r);
        let s = h.dot(&self.cross_covariance(&h.transpose()).column(0)) + r;
        let upd = self.data_update(&(h.transpose() * w), &SVector::<T, 1>::zeros())?;
        Ok(ScalarUpdate {
            gain: upd.gain.column(0) * w,
            variance: s,
            variance_bound: T::zero(),
        })
    }

    fn information_update<const M: usize>(
        &mut self,
        h: &SMatrix<T, M, N>,
        residual: &SVector<T, M>,
    ) -> Option<Result<InformationUpdate<T, N, M>, FilterError>> {
        Some(self.data_update(h, residual))
    }

    fn check(&self) -> Result<(), FilterError> {
        if !all_finite(&self.r) {
            Err(FilterError::NonFinite { what: "R" })
        } else if !all_finite(&self.z) {
            Err(FilterError::NonFinite { what: "z" })
        } else {
            Ok(())
        }
    }

    /// `R^{-1} R^{-T}`; `+∞` in every entry while some state is not determined.
    fn covariance(&self) -> SMatrix<T, N, N> {
        if !self.determined() {
            return SMatrix::repeat(<T as Float>::infinity());
        }
        let inv = self.inverse();
        inv * inv.transpose()
    }

    /// `||R e||²`: no solve at all.
    fn nees(&self, e: &SVector<T, N>) -> Option<T> {
        self.determined().then(|| (self.r * e).norm_squared())
    }

    fn health(&self) -> FactorHealth<T> {
        // κ(P) = κ(R)²; `max |R_jj| / min |R_jj|` never exceeds κ(R).
        let (lo, hi) = (0..N).fold((<T as Float>::infinity(), T::zero()), |(lo, hi), j| {
            let v = Float::abs(self.r[(j, j)]);
            (Float::min(lo, v), Float::max(hi, v))
        });
        let condition = if !self.determined() {
            <T as Float>::infinity()
        } else if hi == T::zero() {
            T::one()
        } else {
            (hi / lo) * (hi / lo)
        };
        let min_eigenvalue = if self.determined() {
            kestrel_core::linalg::min_eigenvalue(&self.covariance())
        } else {
            T::zero()
        };
        FactorHealth {
            min_eigenvalue,
            min_ud_diagonal: None,
            asymmetry: T::zero(),
            condition: Some(condition),
            cancellation: self.cancellation,
        }
    }
}

impl<T: Scalar, const N: usize> SrifForm<T, N> {
    /// The data-equation update with whitened rows `h` and residual `ν` (module docs): one
    /// Householder reflection per column over row `j` of `[R z]` and the `M` measurement rows,
    /// carrying the unit data block `[0; I_M]` along for the gain. Absorbs `z⁺` into the
    /// returned correction when the result is determined.
    fn data_update<const M: usize>(
        &mut self,
        h: &SMatrix<T, M, N>,
        residual: &SVector<T, M>,
    ) -> Result<InformationUpdate<T, N, M>, FilterError> {
        let was_determined = self.determined();
        let mut w = *h;
        let mut eta = *residual;
        // The unit data block: top `N x M` (with `z`), bottom `M x M` (with `η`).
        let mut top = SMatrix::<T, N, M>::zeros();
        let mut bottom = SMatrix::<T, M, M>::identity();
        for j in 0..N {
            // Reflect (x0, w_j) onto (α, 0) with α = -sign(x0) ||(x0, w_j)|| (no cancellation
            // in x0 - α), and flip the row after if α < 0.
            let mut vj: SVector<T, M> = w.column(j).into_owned();
            let Some(refl) = Reflector::new(self.r[(j, j)], vj.as_mut_slice()) else {
                continue;
            };
            let u = vj.as_slice();
            for k in j + 1..N {
                refl.apply(u, &mut self.r[(j, k)], w.column_mut(k).as_mut_slice());
            }
            refl.apply(u, &mut self.z[j], eta.as_mut_slice());
            for col in 0..M {
                refl.apply(u, &mut top[(j, col)], bottom.column_mut(col).as_mut_slice());
            }
            let alpha = refl.alpha;
            self.r[(j, j)] = alpha;
            w.column_mut(j).fill(T::zero());
            if alpha < T::zero() {
                for k in j..N {
                    self.r[(j, k)] = -self.r[(j, k)];
                }
                self.z[j] = -self.z[j];
                for col in 0..M {
                    top[(j, col)] = -top[(j, col)];
                }
            }
        }
        let nis = eta.norm_squared();
        let determined = self.determined();
        if was_determined && !determined {
            // Information only adds up: a state it determined before and not after was lost to
            // the rounding of much larger information (nearly noise-free rows along a
            // direction already known).
            return Err(FilterError::InformationLost);
        }
        let (correction, gain) = if determined {
            let correction = self.solve(&self.z);
            let mut gain = top;
            for col in 0..M {
                let k = self.solve(&top.column(col).into_owned());
                gain.set_column(col, &k);
            }
            self.z = SVector::zeros();
            (correction, gain)
        } else {
            (SVector::zeros(), SMatrix::zeros())
        };
        Ok(InformationUpdate {
            correction,
            gain,
            nis,
        })
    }
}
