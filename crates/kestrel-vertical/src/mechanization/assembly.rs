//! A variant's error-state model, assembled at run time from the navigator's error states and
//! each sensor's block.
//!
//! Conventional (free-inertial channel, eq. 3), then every measured sensor's block:
//!
//! ```text
//!   x = [δh, δv | blocks],   F = [0 1; 2ω_s² 0] ⊕ diag(f_b …),   G w = [0; δA_z | w_b …]
//! ```
//!
//! Proposed (the loop's error dynamics, eq. 7), the input barometer's `[B, S]`, then every
//! measured sensor's block:
//!
//! ```text
//!   x = [δh, δv, δa | B, S | blocks]
//!   rows δh, δv, δa:  F = [-K1 1 0; 2ω_s²-K2 0 -1; K3 0 0],  columns B, S: (K1, K2, -K3)·[1, h]
//!   G: the held baro noise v_B (spectral density σ_B² Δt_B) enters as (K1, K2, -K3), δA_z on δv
//! ```
//!
//! With the paper's sensors (`baro` and `gps`) these are exactly the 4- and 5-state models of
//! [`kestrel_ins::conventional`] and [`kestrel_ins::proposed`] (a test checks that the
//! discretised steps agree to the last bit). `F(h) = F0 + h F1` with `F1` only in the input's
//! scale column, so `Φ(h) = Φ0 + h Φ1` exactly ([`AffineStep::discretise`], Van Loan at
//! `h = 0` and `h = 1`).
//!
//! Each block's driven states have their own noise input, so the noise inputs number at most
//! the states: `G` is stored `N × N` (unused columns zero, `Q_c` zero there).
//!
//! ## The loop as simulated: its sampled-data model (`loop.model = "sampled"`)
//!
//! Eq. 7 lets the loop compare its height with the barometer continuously. The loop that
//! [`kestrel_ins::channel::DampingLoop`] simulates takes a baro sample at each filter epoch
//! `t_k` and holds a signal `z_k` for one interval: the error `z_k = δh_k - B_k - S_k h - v_B,k`
//! (`baro_hold = "error"`, the loop's input is `e = z_k`), or the baro error itself
//! `z_k = B_k + S_k h + v_B,k` (`"measurement"`, `e = δh(t) - z_k`). Over the interval `z` is
//! a constant state: with `F_a` the loop's dynamics without the baro comparison (eq. 7 less
//! its `B` and `S` columns, and less its `δh` column's gains for the held error) and `b` the
//! gains' column of `e`,
//!
//! ```text
//!   d/dt [x; z] = [F_a  b; 0  0] [x; z] + [G_a w; 0]        (Van Loan over Δt)
//!   ⇒  [x_{k+1}; ·] = [Φ_a  φ_z; 0  1] [x_k; z_k] + [w_k; 0],   z_k = c(h)^T x_k ∓ v_B,k
//!   Φ(h) = Φ_a + φ_z c(h)^T,   Q_d = Q_a + σ_B² φ_z φ_z^T
//! ```
//!
//! exact for the held loop, with the baro noise a discrete white sample of variance `σ_B²`
//! (not a density). `c(h) = c0 + h c1` (`c1` only on `S`), so `Φ(h) = Φ0 + h Φ1` still,
//! `Φ1 = φ_z c1^T`. Eq. 7 is the limit `Δt → 0`; at the paper's 10 Hz and `T = 5 s` the two
//! differ by `O((K1 Δt)²)` per step, which a 1 m radar altimeter sees (its NIS and lag-1
//! autocorrelation leave their bands with eq. 7: `docs/extending.md`). The model needs a
//! new baro sample at every filter epoch; through a baro outage the loop holds its last
//! signal over several intervals, which neither model follows. The analyses
//! (`kestrel_analysis`) use eq. 7's `F`.

use kestrel_core::{
    ContinuousModel, CoreError, DiscreteStep, Discretiser, SpectralDensity, VanLoan,
};
use kestrel_ins::aiding::{self, AidingSensor, Row};
use kestrel_ins::channel::BaroHold;
use kestrel_ins::constants::SCHULER_W2;
use kestrel_ins::gains::LoopGains;
use kestrel_ins::proposed::AffineStep;
use nalgebra::{DMatrix, DVector, SMatrix, SVector};

/// Where a sensor's block sits in the assembled state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BlockAt {
    /// The sensor's index in the study's sensors.
    pub sensor: usize,
    /// Index of its first state.
    pub offset: usize,
    /// Index of its bias state, if it has one.
    pub bias: Option<usize>,
    /// Index of its scale-factor state, if it has one.
    pub scale: Option<usize>,
    /// Number of states.
    pub len: usize,
}

/// A variant's assembled, discretised error-state model.
#[derive(Debug, Clone, PartialEq)]
pub struct Assembled {
    /// State names, in order.
    pub names: Vec<String>,
    /// The navigator's own error states (`[δh, δv]` or `[δh, δv, δa]`).
    pub core: usize,
    /// The loop's input barometer's block (proposed).
    pub input: Option<BlockAt>,
    /// The measured sensors' blocks, in update order (empty blocks included).
    pub measured: Vec<BlockAt>,
    /// `F0` (`F = F0 + h F1`).
    pub f0: DMatrix<f64>,
    /// `F1` (zero for the conventional mechanization).
    pub f1: DMatrix<f64>,
    /// `G`, `N × N`.
    pub g: DMatrix<f64>,
    /// Diagonal `Q_c`.
    pub q: DVector<f64>,
    /// Prior covariance diagonal.
    pub p0: DVector<f64>,
    phi0: DMatrix<f64>,
    phi1: DMatrix<f64>,
    qd: DMatrix<f64>,
    sampled: Option<Sampled>,
}

/// What the sampled-data discretisation of the loop needs (module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sampled {
    hold: BaroHold,
    gains: LoopGains,
    /// The baro noise variance `σ_B²`.
    variance: f64,
}

/// The baro noise's `G` column in the proposed model (its first noise input, density
/// `σ_B² Δt` in eq. 7).
const BARO_NOISE: usize = 0;

/// A model beyond the compiled filter sizes.
fn too_many_states(what: &'static str) -> CoreError {
    CoreError::InvalidParameter {
        name: "states",
        reason: what,
    }
}

/// The assembled model is beyond the compiled filter sizes.
const TOO_MANY: &str = "the assembled model has more states than the filter sizes compiled (kestrel_vertical::mechanization::MAX_STATES)";

/// The prior variances and noise of the navigator's own error states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorePrior {
    /// Height error variance, m².
    pub height: f64,
    /// Velocity error variance, m²/s².
    pub velocity: f64,
    /// Loop compensator error variance, m²/s⁴ (proposed; includes the accelerometer bias).
    pub compensator: f64,
    /// Accelerometer noise spectral density `q_a`.
    pub q_accel: f64,
}

struct Builder {
    names: Vec<String>,
    f0: Vec<(usize, usize, f64)>,
    f1: Vec<(usize, usize, f64)>,
    g: Vec<(usize, usize, f64)>,
    q: Vec<f64>,
    p0: Vec<f64>,
}

impl Builder {
    fn new(core: &[&str], p0: &[f64]) -> Self {
        Self {
            names: core.iter().map(|s| s.to_string()).collect(),
            f0: vec![],
            f1: vec![],
            g: vec![],
            q: vec![],
            p0: p0.to_vec(),
        }
    }
    /// A noise input on `rows` with spectral density `q`; returns its column.
    fn input(&mut self, rows: &[(usize, f64)], q: f64) {
        let col = self.q.len();
        for &(r, v) in rows {
            self.g.push((r, col, v));
        }
        self.q.push(q);
    }
    fn block(&mut self, sensor: usize, s: &dyn AidingSensor) -> BlockAt {
        let b = aiding::block(s);
        let offset = self.names.len();
        let c = s.common();
        let bias = c.bias.has_state().then_some(offset);
        let scale = c
            .scale_sigma
            .is_some()
            .then_some(offset + usize::from(bias.is_some()));
        for k in 0..b.len() {
            let i = offset + k;
            self.names.push(b.names[k].clone());
            self.f0.push((i, i, b.f[k]));
            self.p0.push(b.p0[k]);
            // Only a driven state gets a noise input (so that `F1 G = 0` holds for the
            // undriven scale factor).
            if b.q[k] != 0.0 {
                self.input(&[(i, 1.0)], b.q[k]);
            }
        }
        BlockAt {
            sensor,
            offset,
            bias,
            scale,
            len: b.len(),
        }
    }
    fn finish(
        self,
        core: usize,
        input: Option<BlockAt>,
        measured: Vec<BlockAt>,
        dt: f64,
        sampled: Option<Sampled>,
    ) -> Result<Assembled, CoreError> {
        let n = self.names.len();
        let dense = |e: &[(usize, usize, f64)]| {
            let mut m = DMatrix::zeros(n, n);
            for &(i, j, v) in e {
                m[(i, j)] = v;
            }
            m
        };
        let mut q = DVector::zeros(n);
        q.rows_mut(0, self.q.len()).copy_from_slice(&self.q);
        let mut a = Assembled {
            names: self.names,
            core,
            input,
            measured,
            f0: dense(&self.f0),
            f1: dense(&self.f1),
            g: dense(&self.g),
            q,
            p0: DVector::from_vec(self.p0),
            phi0: DMatrix::zeros(0, 0),
            phi1: DMatrix::zeros(0, 0),
            qd: DMatrix::zeros(0, 0),
            sampled,
        };
        match sampled {
            None => a.discretise(dt)?,
            Some(s) => a.discretise_sampled(dt, &s)?,
        }
        Ok(a)
    }
}

fn fixed<const N: usize>(m: &DMatrix<f64>) -> SMatrix<f64, N, N> {
    SMatrix::<f64, N, N>::from_fn(|i, j| m[(i, j)])
}

impl Assembled {
    /// The conventional mechanization measuring `sensors` (index and sensor, in update order).
    ///
    /// # Errors
    ///
    /// [`CoreError`] if the model cannot be discretised over `dt`, or
    /// [`CoreError::InvalidParameter`] naming `states` for more states than [`super::MAX_STATES`].
    pub fn conventional(
        prior: &CorePrior,
        sensors: &[(usize, &dyn AidingSensor)],
        dt: f64,
    ) -> Result<Self, CoreError> {
        let mut b = Builder::new(&["δh", "δv"], &[prior.height, prior.velocity]);
        b.f0.push((0, 1, 1.0));
        b.f0.push((1, 0, 2.0 * SCHULER_W2));
        b.input(&[(1, 1.0)], prior.q_accel);
        let measured = sensors.iter().map(|&(i, s)| b.block(i, s)).collect();
        b.finish(2, None, measured, dt, None)
    }

    /// The proposed mechanization: the loop with `gains` fed by `input` (index and sensor),
    /// measuring `sensors`, discretised as eq. 7 (`sampled = None`: the held baro noise has
    /// spectral density `σ_B² dt`) or as the loop holding its baro signal `hold` over each
    /// interval (`Some(hold)`: the module documentation's sampled-data model; the input
    /// barometer must give a sample at every filter epoch).
    ///
    /// # Errors
    ///
    /// As [`Assembled::conventional`], and [`CoreError::InvalidParameter`] naming `F1` if the
    /// affine discretisation does not apply, or `states` if the sampled-data model's
    /// augmented state (one more) exceeds [`super::MAX_STATES`].
    pub fn proposed(
        prior: &CorePrior,
        gains: LoopGains,
        input: (usize, &dyn AidingSensor),
        sensors: &[(usize, &dyn AidingSensor)],
        dt: f64,
        sampled: Option<BaroHold>,
    ) -> Result<Self, CoreError> {
        let (k1, k2, k3) = (gains.k1, gains.k2, gains.k3);
        let mut b = Builder::new(
            &["δh", "δv", "δa"],
            &[prior.height, prior.velocity, prior.compensator],
        );
        b.f0.extend([
            (0, 0, -k1),
            (0, 1, 1.0),
            (1, 0, 2.0 * SCHULER_W2 - k2),
            (1, 2, -1.0),
            (2, 0, k3),
        ]);
        let sigma = input.1.common().noise_sigma;
        // The first noise input: column `BARO_NOISE`.
        b.input(&[(0, k1), (1, k2), (2, -k3)], sigma * sigma * dt);
        b.input(&[(1, 1.0)], prior.q_accel);
        let inp = b.block(input.0, input.1);
        if let Some(i) = inp.bias {
            b.f0.extend([(0, i, k1), (1, i, k2), (2, i, -k3)]);
        }
        if let Some(i) = inp.scale {
            b.f1.extend([(0, i, k1), (1, i, k2), (2, i, -k3)]);
        }
        let measured = sensors.iter().map(|&(i, s)| b.block(i, s)).collect();
        let sampled = sampled.map(|hold| Sampled {
            hold,
            gains,
            variance: sigma * sigma,
        });
        b.finish(3, Some(inp), measured, dt, sampled)
    }

    /// Number of states.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether the model has no state (never: the navigator has at least two).
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Whether `F` depends on the height.
    pub fn is_affine(&self) -> bool {
        self.f1.iter().any(|v| *v != 0.0)
    }

    fn discretise(&mut self, dt: f64) -> Result<(), CoreError> {
        let n = self.len();
        super::with_states!(
            n,
            |N| {
                let s = self.affine_step::<N>(dt)?;
                self.phi0 = DMatrix::from_fn(n, n, |i, j| s.phi0()[(i, j)]);
                self.phi1 = DMatrix::from_fn(n, n, |i, j| s.phi1()[(i, j)]);
                self.qd = DMatrix::from_fn(n, n, |i, j| s.qd()[(i, j)]);
                Ok(())
            },
            Err(too_many_states(TOO_MANY))
        )
    }

    /// The sampled-data discretisation of the module documentation: Van Loan on the state
    /// augmented by the held signal `z`, then `z_k = c(h)^T x_k ∓ v_B,k` eliminated.
    fn discretise_sampled(&mut self, dt: f64, s: &Sampled) -> Result<(), CoreError> {
        let n = self.len();
        let (k1, k2, k3) = (s.gains.k1, s.gains.k2, s.gains.k3);
        let (bias, scale) = self.input.map_or((None, None), |b| (b.bias, b.scale));
        // F_a: eq. 7 without the baro comparison's B and S columns (S is only in F1) ...
        let mut fa = self.f0.clone();
        if let Some(b) = bias {
            fa[(0, b)] -= k1;
            fa[(1, b)] -= k2;
            fa[(2, b)] += k3;
        }
        // ... and the held error also replaces the continuous `δh` comparison; `e = z` then,
        // `e = δh - z` for the held measurement.
        let (mut c0, mut c1) = (DVector::<f64>::zeros(n), DVector::<f64>::zeros(n));
        let column = [-k1, -k2, k3];
        let column = match s.hold {
            BaroHold::Error => {
                fa[(0, 0)] += k1;
                fa[(1, 0)] += k2;
                fa[(2, 0)] -= k3;
                c0[0] = 1.0;
                if let Some(b) = bias {
                    c0[b] = -1.0;
                }
                if let Some(i) = scale {
                    c1[i] = -1.0;
                }
                column
            }
            BaroHold::Measurement => {
                if let Some(b) = bias {
                    c0[b] = 1.0;
                }
                if let Some(i) = scale {
                    c1[i] = 1.0;
                }
                column.map(|v| -v)
            }
        };
        let (phi_a, phi_z, q_a) = super::with_states!(
            n + 1,
            |M| {
                let f = SMatrix::<f64, M, M>::from_fn(|i, j| match (i < n, j < n) {
                    (true, true) => fa[(i, j)],
                    (true, false) if i < 3 => column[i],
                    _ => 0.0,
                });
                // The baro noise no longer enters continuously: its column is dropped.
                let g = SMatrix::<f64, M, M>::from_fn(|i, j| {
                    if i < n && j < n && j != BARO_NOISE {
                        self.g[(i, j)]
                    } else {
                        0.0
                    }
                });
                let q = SVector::<f64, M>::from_fn(|i, _| if i < n { self.q[i] } else { 0.0 });
                let d = VanLoan.discretise(&f, &g, &SpectralDensity::Diagonal(q), dt)?;
                let (phi, qd) = (d.step.phi(), d.step.qd());
                Ok::<_, CoreError>((
                    DMatrix::from_fn(n, n, |i, j| phi[(i, j)]),
                    DVector::from_fn(n, |i, _| phi[(i, n)]),
                    DMatrix::from_fn(n, n, |i, j| qd[(i, j)]),
                ))
            },
            Err(too_many_states(
                "the sampled-data loop model augments the state by one, beyond the filter sizes compiled (kestrel_vertical::mechanization::MAX_STATES)"
            ))
        )?;
        let phi0 = &phi_a + &phi_z * c0.transpose();
        let phi1 = &phi_z * c1.transpose();
        let qd = q_a + &phi_z * phi_z.transpose() * s.variance;
        // Validated as every step is (finite, `Q_d` symmetric and positive semi-definite).
        super::with_states!(
            n,
            |N| {
                let step = DiscreteStep::new(fixed::<N>(&phi0), fixed::<N>(&qd))?;
                AffineStep::from_parts(step, fixed::<N>(&phi1))?;
                Ok::<(), CoreError>(())
            },
            Err(too_many_states(TOO_MANY))
        )?;
        self.phi0 = phi0;
        self.phi1 = phi1;
        self.qd = qd;
        Ok(())
    }

    fn affine_step<const N: usize>(&self, dt: f64) -> Result<AffineStep<f64, N>, CoreError> {
        let q = SVector::<f64, N>::from_fn(|i, _| self.q[i]);
        AffineStep::discretise(
            &fixed::<N>(&self.f0),
            &fixed::<N>(&self.f1),
            &fixed::<N>(&self.g),
            &SpectralDensity::Diagonal(q),
            dt,
        )
    }

    /// The discretised steps in the compiled size `N` (`N` must be [`Assembled::len`]).
    ///
    /// # Errors
    ///
    /// As [`kestrel_core::DiscreteStep::new`] (the stored `Q_d` was validated when assembled,
    /// so this does not fail for a model built here).
    pub fn steps<const N: usize>(&self) -> Result<AffineStep<f64, N>, CoreError> {
        debug_assert_eq!(N, self.len());
        let base = kestrel_core::DiscreteStep::new(fixed::<N>(&self.phi0), fixed::<N>(&self.qd))?;
        AffineStep::from_parts(base, fixed::<N>(&self.phi1))
    }

    /// The prior covariance in the compiled size `N`.
    pub fn prior<const N: usize>(&self) -> SMatrix<f64, N, N> {
        SMatrix::<f64, N, N>::from_diagonal(&SVector::<f64, N>::from_fn(|i, _| self.p0[i]))
    }
}

impl BlockAt {
    /// Writes the measurement row `row` of this block's sensor into `h` (the assembled
    /// state's row): the core part on `δh`, `δv`, the sensor's own part on its block.
    #[inline]
    pub fn fill(&self, row: &Row, h: &mut [f64]) {
        h[0] = row.core[0];
        h[1] = row.core[1];
        // Entry by entry: at most two, which `copy_from_slice` made a call to `memcpy`.
        for (k, c) in row.own.iter().take(self.len).enumerate() {
            h[self.offset + k] = *c;
        }
    }
}

/// An [`Assembled`] model in the compiled size `N`, as a [`ContinuousModel`] of the height
/// (`F(h) = F0 + h F1`), for the analyses that take one (`kestrel_analysis::system`).
#[derive(Debug, Clone, Copy)]
pub struct Fixed<'a, const N: usize>(pub &'a Assembled);

impl<const N: usize> ContinuousModel<f64, N, N> for Fixed<'_, N> {
    type Op = f64;
    fn f(&self, h: &f64) -> SMatrix<f64, N, N> {
        fixed::<N>(&self.0.f0) + fixed::<N>(&self.0.f1) * *h
    }
    fn g(&self, _: &f64) -> SMatrix<f64, N, N> {
        fixed::<N>(&self.0.g)
    }
    fn qc(&self, _: &f64) -> SpectralDensity<f64, N> {
        SpectralDensity::Diagonal(SVector::<f64, N>::from_fn(|i, _| self.0.q[i]))
    }
}
