//! Aiding sensors as plug-ins: one trait says what a sensor measures, everything else — its
//! truth simulator, the error states it adds to a filter, its measurement row — follows from it
//! and from one shared scalar error model.
//!
//! A sensor measures a scalar quantity `q(t, h, v)` of the true kinematics (height, vertical
//! speed, height above the terrain …). Its reading is
//!
//! ```text
//!   y = q + b + s q + v + f(t),     v ~ N(0, σ²) white per sample,
//! ```
//!
//! with a bias `b` (none, a random constant, a first-order Gauss–Markov process `ḃ = -b/τ + w`
//! or a random walk `ḃ = w`, `E[w w] = σ_w² δ`), a random-constant scale-factor error `s`, and
//! an injected fault `f` (spikes and steps, zero by default). It delivers a reading at its rate
//! when the truth is inside its validity region and it is not in an outage. This is the
//! barometer of the paper's eq. 2, and GPS altitude is the case with no bias and no scale
//! factor (Brown & Hwang, *Introduction to Random Signals and Applied Kalman Filtering*, 4th
//! ed., §8 for the error-state treatment of aiding sensors).
//!
//! **The error states a sensor adds** (its [`Block`]) are `b` (unless the bias model is none)
//! and `s` (if the sensor declares a scale factor), with
//!
//! ```text
//!   ḃ = f_b b + w,  f_b = -1/τ (Gauss–Markov) or 0,   ṡ = 0,   P0 = diag(σ_b0², σ_s²).
//! ```
//!
//! **Its measurement** ([`row`]) for a filter navigating `(ĥ, v̂)` is `m = q(t, ĥ, v̂) - y`. With
//! `δh = ĥ - h`, `δv = v̂ - v` and `q` linearised at the navigation solution,
//!
//! ```text
//!   m ≈ (∂q/∂h) δh + (∂q/∂v) δv - b - q s - v,     H = [∂q/∂h, ∂q/∂v | -1, -q],   R = σ²
//! ```
//!
//! (the core part of `H` on the navigator's `δh`, `δv`; the rest on the sensor's own block).
//! For the paper's barometer `q = h`, which is eq. 4: `H = [1 0 -1 -h]`.
//!
//! A new kind is a type with a [`SensorCommon`] and the [`AidingSensor`] methods `quantity`
//! and `jacobian` (and `valid`, if it has a validity region); see [`radar`] for a worked one
//! and `docs/extending.md` for the steps.

use kestrel_core::noise::{GaussMarkov, RandomWalk, ScalarProcess, white};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::InsError;
use crate::sensors::check_sigma;

pub mod baro;
pub mod gps;
pub mod radar;
pub mod velocity;

/// The kinematics a sensor measures: time, height and vertical speed (true, or the
/// navigation solution's when the filter predicts the measurement).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Time, s.
    pub t: f64,
    /// Height, m.
    pub h: f64,
    /// Vertical speed, up positive, m/s.
    pub v: f64,
}

/// A bias model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Bias {
    /// No bias (no state).
    #[default]
    None,
    /// A random constant drawn from `N(0, initial_sigma²)`.
    Constant {
        /// 1σ of the constant.
        initial_sigma: f64,
    },
    /// A first-order Gauss–Markov process `ḃ = -b/τ + w`, `E[w w] = driving_sigma² δ`.
    GaussMarkov {
        /// Correlation time τ, s.
        tau: f64,
        /// Driving noise σ (spectral density σ²).
        driving_sigma: f64,
        /// 1σ of `b(0)`.
        initial_sigma: f64,
    },
    /// A random walk `ḃ = w`, `E[w w] = driving_sigma² δ`.
    RandomWalk {
        /// Driving noise σ (spectral density σ²).
        driving_sigma: f64,
        /// 1σ of `b(0)`.
        initial_sigma: f64,
    },
}

/// A bias model's process, for its exact discrete steps.
#[derive(Debug, Clone, Copy, PartialEq)]
enum BiasProcess {
    None,
    Constant,
    GaussMarkov(GaussMarkov),
    RandomWalk(RandomWalk),
}

impl Bias {
    fn process(&self) -> Result<BiasProcess, InsError> {
        let bad = |reason| InsError::InvalidParameter {
            name: "bias",
            reason,
        };
        Ok(match *self {
            Bias::None => BiasProcess::None,
            Bias::Constant { .. } => BiasProcess::Constant,
            Bias::GaussMarkov {
                tau, driving_sigma, ..
            } => BiasProcess::GaussMarkov(
                GaussMarkov::new(tau, driving_sigma * driving_sigma).map_err(|_| {
                    bad("a Gauss-Markov bias needs tau > 0 and a finite driving_sigma")
                })?,
            ),
            Bias::RandomWalk { driving_sigma, .. } => BiasProcess::RandomWalk(
                RandomWalk::new(driving_sigma * driving_sigma)
                    .map_err(|_| bad("a random-walk bias needs a finite driving_sigma"))?,
            ),
        })
    }

    /// Whether the model adds a state.
    #[inline]
    pub fn has_state(&self) -> bool {
        !matches!(self, Bias::None)
    }

    fn initial_sigma(&self) -> f64 {
        match *self {
            Bias::None => 0.0,
            Bias::Constant { initial_sigma }
            | Bias::GaussMarkov { initial_sigma, .. }
            | Bias::RandomWalk { initial_sigma, .. } => initial_sigma,
        }
    }

    /// `(f_b, q_w)` of `ḃ = f_b b + w`, `E[w w] = q_w δ` (zeros without a bias).
    fn continuous(&self) -> (f64, f64) {
        match *self {
            Bias::None | Bias::Constant { .. } => (0.0, 0.0),
            Bias::GaussMarkov {
                tau, driving_sigma, ..
            } => (-1.0 / tau, driving_sigma * driving_sigma),
            Bias::RandomWalk { driving_sigma, .. } => (0.0, driving_sigma * driving_sigma),
        }
    }

    fn zeroed(self) -> Self {
        match self {
            Bias::None => Bias::None,
            Bias::Constant { .. } => Bias::Constant { initial_sigma: 0.0 },
            Bias::GaussMarkov { tau, .. } => Bias::GaussMarkov {
                tau,
                driving_sigma: 0.0,
                initial_sigma: 0.0,
            },
            Bias::RandomWalk { .. } => Bias::RandomWalk {
                driving_sigma: 0.0,
                initial_sigma: 0.0,
            },
        }
    }
}

/// An injected measurement fault, added to the reading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Fault {
    /// `size` added to the first reading delivered at or after `at`.
    Spike {
        /// Time, s.
        at: f64,
        /// Size, in the sensor's unit.
        size: f64,
    },
    /// `size` added to every reading in `[start, end)`.
    Step {
        /// Start, s.
        start: f64,
        /// End, s.
        end: f64,
        /// Size, in the sensor's unit.
        size: f64,
    },
}

/// What every sensor kind shares: its name, rate, error model, outages and faults.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorCommon {
    /// Name (unique in a study; it prefixes the sensor's state names).
    pub name: String,
    /// Rate, Hz.
    pub rate_hz: f64,
    /// Time of the first reading, s.
    pub first: f64,
    /// White noise, 1σ per reading.
    pub noise_sigma: f64,
    /// Bias model.
    pub bias: Bias,
    /// Scale-factor error 1σ (`None`: no scale-factor state).
    pub scale_sigma: Option<f64>,
    /// Intervals `[start, end)` without readings, s.
    pub outages: Vec<[f64; 2]>,
    /// Injected faults.
    pub faults: Vec<Fault>,
}

impl SensorCommon {
    /// A sensor with white noise only, at `rate_hz` from `t = 0`.
    pub fn white(name: impl Into<String>, rate_hz: f64, noise_sigma: f64) -> Self {
        Self {
            name: name.into(),
            rate_hz,
            first: 0.0,
            noise_sigma,
            bias: Bias::None,
            scale_sigma: None,
            outages: vec![],
            faults: vec![],
        }
    }

    /// Validates the parameters; the error names the field (without the sensor's name).
    ///
    /// # Errors
    ///
    /// [`InsError::InvalidParameter`] for a negative or non-finite sigma (a filter that
    /// measures the sensor also needs a positive noise, which its variant checks), a bad bias model, a rate that is not positive, or
    /// an outage or fault with non-finite or reversed times.
    pub fn validate(&self) -> Result<(), InsError> {
        check_sigma("noise_sigma", self.noise_sigma)?;
        kestrel_core::check::positive(self.rate_hz).map_err(|reason| {
            InsError::InvalidParameter {
                name: "rate_hz",
                reason,
            }
        })?;
        kestrel_core::check::non_negative(self.first).map_err(|reason| {
            InsError::InvalidParameter {
                name: "first",
                reason,
            }
        })?;
        check_sigma("bias.initial_sigma", self.bias.initial_sigma())?;
        self.bias.process()?;
        if let Some(s) = self.scale_sigma {
            check_sigma("scale_sigma", s)?;
        }
        let ordered = |a: f64, b: f64| a.is_finite() && b.is_finite() && a < b;
        if !self.outages.iter().all(|o| ordered(o[0], o[1])) {
            return Err(InsError::InvalidParameter {
                name: "outages",
                reason: "each outage is [start, end) with finite start < end",
            });
        }
        for f in &self.faults {
            let ok = match *f {
                Fault::Spike { at, size } => at.is_finite() && size.is_finite(),
                Fault::Step { start, end, size } => ordered(start, end) && size.is_finite(),
            };
            if !ok {
                return Err(InsError::InvalidParameter {
                    name: "faults",
                    reason: "a spike needs a finite time and size, a step a finite start < end and a finite size",
                });
            }
        }
        Ok(())
    }

    /// The same sensor with every noise and initial-error sigma zero (its states kept), for
    /// noiseless checks.
    pub fn noiseless(&self) -> Self {
        Self {
            noise_sigma: 0.0,
            bias: self.bias.zeroed(),
            scale_sigma: self.scale_sigma.map(|_| 0.0),
            faults: vec![],
            ..self.clone()
        }
    }

    /// Whether `t` is in an outage.
    pub fn in_outage(&self, t: f64) -> bool {
        self.outages.iter().any(|o| o[0] <= t && t < o[1])
    }

    /// Number of error states the sensor adds.
    pub fn states(&self) -> usize {
        usize::from(self.bias.has_state()) + usize::from(self.scale_sigma.is_some())
    }
}

/// An aiding sensor: what it measures, and its shared error model.
///
/// Implement `common`, `kind`, `quantity` and `jacobian` (and `valid` for a validity region):
/// the block, the measurement row and the simulator are derived ([`block`], [`row`],
/// [`simulate`]). `jacobian` must be the derivative of `quantity` in `(h, v)`;
/// `kestrel_testkit::conformance::check_jacobian` checks it against finite differences.
pub trait AidingSensor: std::fmt::Debug + Send + Sync {
    /// The shared parameters.
    fn common(&self) -> &SensorCommon;
    /// The kind's identifier (as in scenario files).
    fn kind(&self) -> &'static str;
    /// The quantity measured, `q(t, h, v)`.
    fn quantity(&self, at: &Kinematics) -> f64;
    /// `[∂q/∂h, ∂q/∂v]` at `at`.
    fn jacobian(&self, at: &Kinematics) -> [f64; 2];
    /// Whether the sensor delivers a reading at the true kinematics `at` (its validity
    /// region; everywhere by default).
    fn valid(&self, _at: &Kinematics) -> bool {
        true
    }
    /// A copy with every noise and initial-error sigma zero ([`SensorCommon::noiseless`]).
    fn noiseless(&self) -> Box<dyn AidingSensor>;
    /// The sensor's name.
    fn name(&self) -> &str {
        &self.common().name
    }
}

/// The error states one sensor adds to a filter (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// State names, `<sensor>.bias` and `<sensor>.scale`.
    pub names: Vec<String>,
    /// Diagonal of its `F` (the block has no cross terms).
    pub f: Vec<f64>,
    /// Spectral density of each state's own driving noise (0: none).
    pub q: Vec<f64>,
    /// Prior variances.
    pub p0: Vec<f64>,
}

impl Block {
    /// Number of states.
    pub fn len(&self) -> usize {
        self.names.len()
    }
    /// Whether the block adds no state.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }
}

/// The sensor's block.
pub fn block(s: &dyn AidingSensor) -> Block {
    let c = s.common();
    let mut b = Block {
        names: vec![],
        f: vec![],
        q: vec![],
        p0: vec![],
    };
    if c.bias.has_state() {
        let (f, q) = c.bias.continuous();
        b.names.push(format!("{}.bias", c.name));
        b.f.push(f);
        b.q.push(q);
        b.p0.push(c.bias.initial_sigma().powi(2));
    }
    if let Some(sigma) = c.scale_sigma {
        b.names.push(format!("{}.scale", c.name));
        b.f.push(0.0);
        b.q.push(0.0);
        b.p0.push(sigma * sigma);
    }
    b
}

/// One linearised scalar measurement `m = q(nav) - y ≈ core·[δh, δv] + own·x_block + v`.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The predicted quantity `q(nav)` (the measurement of a reading `y` is `q - y`).
    pub q: f64,
    /// Coefficients on the navigator's `δh`, `δv`.
    pub core: [f64; 2],
    /// Coefficients on the sensor's own block, in [`block`]'s order.
    pub own: [f64; 2],
    /// Noise variance `σ²`.
    pub r: f64,
}

/// The measurement row of `s` at the navigation solution `nav`.
#[inline]
pub fn row(s: &dyn AidingSensor, nav: &Kinematics) -> Row {
    let c = s.common();
    let q = s.quantity(nav);
    let mut own = [0.0; 2];
    let mut k = 0;
    if c.bias.has_state() {
        own[k] = -1.0;
        k += 1;
    }
    if c.scale_sigma.is_some() {
        own[k] = -q;
    }
    Row {
        q,
        core: s.jacobian(nav),
        own,
        r: c.noise_sigma * c.noise_sigma,
    }
}

/// A sensor's simulated run on the filter epochs `t_j = j Δt`, `j = 0..=J`.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// The reading at each epoch (`None`: no sample, an outage or outside the validity
    /// region).
    pub readings: Vec<Option<f64>>,
    /// The true error states at each epoch, `[j * len + i]` in [`block`]'s order.
    pub states: Vec<f64>,
    /// Number of states per epoch.
    pub len: usize,
}

impl Track {
    /// The true error states at epoch `j`.
    #[inline]
    pub fn states_at(&self, j: usize) -> &[f64] {
        &self.states[j * self.len..(j + 1) * self.len]
    }
}

/// The epochs of a sensor on a grid of step `dt`: every `every`-th epoch from `first`.
///
/// # Errors
///
/// [`InsError::InvalidParameter`] naming `rate_hz` if the rate does not divide the grid's rate
/// or exceeds it, and `first` if the first reading is not on the grid.
pub fn schedule(c: &SensorCommon, dt: f64) -> Result<(usize, usize), InsError> {
    let every = 1.0 / (c.rate_hz * dt);
    if !(every.is_finite() && every >= 1.0 - 1e-9 && (every - every.round()).abs() <= 1e-9 * every)
    {
        return Err(InsError::InvalidParameter {
            name: "rate_hz",
            reason: "must divide the filter rate (rates.filter_hz) by a whole number",
        });
    }
    let first = c.first / dt;
    if !(first.is_finite() && (first - first.round()).abs() <= 1e-9 * first.max(1.0)) {
        return Err(InsError::InvalidParameter {
            name: "first",
            reason: "must be a whole number of filter intervals (1 / rates.filter_hz)",
        });
    }
    Ok((first.round() as usize, every.round() as usize))
}

/// Simulates `s` on the grid `t_j = j dt`, `j = 0..=epochs`, against the true kinematics
/// `truth(j)`.
///
/// Random numbers: the initial bias and scale factor are drawn from `init` (shared by the
/// study's initial errors, in the sensors' order), the bias driving noise and the reading
/// noise from `rng` (the sensor's own stream). Every draw is made whether or not a reading is
/// delivered (outages, validity), so that two scenarios that differ only there see the same
/// noise. At each epoch the bias is first propagated (`j > 0`), then the reading is taken.
///
/// # Errors
///
/// As [`schedule`] and the bias model's validation.
pub fn simulate<R: Rng + ?Sized, Q: Rng + ?Sized>(
    s: &dyn AidingSensor,
    dt: f64,
    epochs: usize,
    truth: impl Fn(usize) -> Kinematics,
    init: &mut R,
    rng: &mut Q,
) -> Result<Track, InsError> {
    let c = s.common();
    let (first, every) = schedule(c, dt)?;
    let process = c.bias.process()?;
    let mut bias = if c.bias.has_state() {
        white(c.bias.initial_sigma(), init)
    } else {
        0.0
    };
    let scale = c.scale_sigma.map(|sigma| white(sigma, init));
    let len = c.states();
    let mut track = Track {
        readings: Vec::with_capacity(epochs + 1),
        states: Vec::with_capacity((epochs + 1) * len),
        len,
    };
    let mut spiked = vec![false; c.faults.len()];
    // The exact step `b ← φ b + √q_d n` of `ScalarProcess::step`, its constants computed once.
    let step = match &process {
        BiasProcess::GaussMarkov(p) => Some((p.phi(dt), p.qd(dt).sqrt())),
        BiasProcess::RandomWalk(p) => Some((p.phi(dt), p.qd(dt).sqrt())),
        BiasProcess::None | BiasProcess::Constant => None,
    };
    for j in 0..=epochs {
        if let Some((phi, sq)) = step.filter(|_| j > 0) {
            // `white(1, ·)` is one standard normal draw, exactly.
            bias = phi * bias + sq * white(1.0, rng);
        }
        if c.bias.has_state() {
            track.states.push(bias);
        }
        if let Some(s) = scale {
            track.states.push(s);
        }
        let sampled = j >= first && (j - first).is_multiple_of(every);
        let reading = if sampled {
            let k = truth(j);
            let q = s.quantity(&k);
            let mut y = q + bias + scale.unwrap_or(0.0) * q + white(c.noise_sigma, rng);
            let delivered = !c.in_outage(k.t) && s.valid(&k);
            for (f, done) in c.faults.iter().zip(spiked.iter_mut()) {
                match *f {
                    Fault::Spike { at, size } if delivered && !*done && k.t >= at => {
                        y += size;
                        *done = true;
                    }
                    Fault::Step { start, end, size } if start <= k.t && k.t < end => y += size,
                    _ => {}
                }
            }
            delivered.then_some(y)
        } else {
            None
        };
        track.readings.push(reading);
    }
    Ok(track)
}

/// The bias's mean transition over `dt`, `E[b(t + dt) | b(t)] / b(t)`: `e^{-dt/τ}` for a
/// Gauss–Markov bias, 1 otherwise.
pub fn bias_decay(c: &SensorCommon, dt: f64) -> f64 {
    match c.bias {
        Bias::GaussMarkov { tau, .. } => (-dt / tau).exp(),
        _ => 1.0,
    }
}

/// A sensor's measurement as a [`kestrel_core::MeasurementModel`] on the error state
/// `x = [δh, δv, b, s]` at the navigation solution `nav` (for checks: `b` and `s` enter only
/// if the sensor has them). `predict` is the nonlinear measurement the truth simulator
/// implies, `m(x) = q(nav) - (1 + s) q(nav - δ) - b`, and `h` is [`row`]'s linearisation, so
/// that finite differences of `predict` check `jacobian` and the block's signs.
#[derive(Debug, Clone, Copy)]
pub struct Linearised<'a> {
    /// The sensor.
    pub sensor: &'a dyn AidingSensor,
    /// The navigation solution.
    pub nav: Kinematics,
}

impl kestrel_core::MeasurementModel<f64, 4, 1> for Linearised<'_> {
    type Op = ();
    fn h(&self, _: &()) -> nalgebra::SMatrix<f64, 1, 4> {
        let r = row(self.sensor, &self.nav);
        let c = self.sensor.common();
        let mut own = r.own.iter();
        let b = if c.bias.has_state() {
            own.next().copied().unwrap_or(0.0)
        } else {
            0.0
        };
        let s = if c.scale_sigma.is_some() {
            own.next().copied().unwrap_or(0.0)
        } else {
            0.0
        };
        nalgebra::SMatrix::<f64, 1, 4>::new(r.core[0], r.core[1], b, s)
    }
    fn r(&self, _: &()) -> nalgebra::SMatrix<f64, 1, 1> {
        nalgebra::SMatrix::<f64, 1, 1>::new(row(self.sensor, &self.nav).r)
    }
    fn predict(&self, x: &nalgebra::SVector<f64, 4>, _: &()) -> nalgebra::SVector<f64, 1> {
        let c = self.sensor.common();
        let truth = Kinematics {
            h: self.nav.h - x[0],
            v: self.nav.v - x[1],
            ..self.nav
        };
        let q = self.sensor.quantity(&truth);
        let b = if c.bias.has_state() { x[2] } else { 0.0 };
        let s = if c.scale_sigma.is_some() { x[3] } else { 0.0 };
        nalgebra::SVector::<f64, 1>::new(self.sensor.quantity(&self.nav) - (q + b + s * q))
    }
}
