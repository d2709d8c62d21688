//! The vertical-channel Monte Carlo experiment for one trajectory.
//!
//! One run: draw the initial errors and the sensor noise once (streams per noise source, see
//! [`kestrel_sim::seed`]), then fly every variant through the *same* sensor data. Each output
//! epoch (the baro epochs, `t_j = j Δt_B`) records per variant the altitude and vertical-velocity
//! errors of its navigation output, the filter's predicted variances of them, and the NEES of
//! the filter's full error state against the simulation's truth.
//!
//! Every filtered variant flies the same loop over its navigator and its assembled model (the
//! order of operations is in [`crate::mechanization`]): for the paper's conventional filter,
//! predict, the baro update, the GPS update at GPS epochs, the INS reset (feedback); for the
//! proposed filter, predict (`Φ` at the loop height of `t_{j-1}`), the GPS update, the loop and
//! baro-correction reset (feedback), then the baro sample into the loop; then recording.
//!
//! A run flies its variants together, epoch by epoch, and integrates all their navigators at
//! once over each interval ([`Lockstep`]): each navigator's INS is a serial chain through a
//! division, and the chains of six navigators overlap. Every record is the same to the bit
//! as the variant's flown alone (a unit test compares them).

use kestrel_core::noise::white;
use kestrel_core::{DiscreteStep, MeasurementModel};
use kestrel_filter::{AnyFilter, FilterError, KalmanFilter, UpdateMode, UpdateOutcome};
use kestrel_ins::aiding::{self, Kinematics, Track};
use kestrel_ins::channel::{DampingLoop, VerticalChannel};
use kestrel_ins::proposed::AffineStep;
use kestrel_ins::sensors::Accelerometer;
use kestrel_ins::trajectory::{Trajectory, TruthSamples};
use kestrel_sim::{ChannelId, Experiment, Layout, RunRecord, SeedBank, StatId, VariantId};
use nalgebra::{Matrix1, SMatrix, SVector, Vector1};

use crate::mechanization::{
    Assembled, BlockAt, FreeInertial, Lockstep, LoopNavigator, LoopSlot, Navigator, with_states,
};
use crate::scenario::{Initial, Resolved};
use crate::variant::{Compensation, Mechanization, ResolvedVariant};

/// Noise-source stream identifiers (see [`kestrel_sim::seed`]).
pub mod stream {
    use kestrel_sim::Stream;

    /// Initial INS/loop errors and the sensors' initial biases and scale factors.
    pub const INITIAL: Stream = Stream::new(1);
    /// The first sensor's bias driving noise and reading noise (the paper's barometer).
    pub const BARO: Stream = Stream::new(2);
    /// The second sensor's (the paper's GPS).
    pub const GPS: Stream = Stream::new(3);
    /// Accelerometer noise and bias.
    pub const ACCEL: Stream = Stream::new(4);

    /// The stream of sensor `index` of [`crate::scenario::Resolved::sensors`] (its bias
    /// driving noise and reading noise): the first two sensors take [`BARO`] and [`GPS`] (the
    /// paper's, in `scenarios/paper.toml`'s order), the others 5, 6, … in order. Their initial
    /// bias and scale factor come from [`INITIAL`], after the INS/loop initial errors, in the
    /// sensors' order.
    pub const fn sensor(index: usize) -> Stream {
        match index {
            0 => BARO,
            1 => GPS,
            k => Stream::new(k as u64 + 3),
        }
    }
}

/// The per-run statistics recorded for each measured sensor `s`, named `<s>_<statistic>`,
/// computed from the variant's innovations of that sensor: mean NIS (1 for a consistent
/// filter), the Ljung-Box whiteness test over 10 lags at 5% (1 if the run's innovations are
/// rejected as non-white, so its mean is the rejection rate, 5% for a white sequence), the
/// normalised lag-1 autocorrelation (see `kestrel_analysis::consistency`), the number of
/// updates applied, and the number of readings the variant's gate rejected (gated variants
/// only).
pub const SENSOR_STATS: [&str; 5] = [
    "nis_mean",
    "ljung_box_reject",
    "lag1_autocorrelation",
    "updates",
    "rejected",
];

/// The innovations of one sensor in one run: normalised residuals, NIS and rejections.
#[derive(Debug, Default)]
struct Innovations {
    residuals: Vec<f64>,
    nis: Vec<f64>,
    rejected: usize,
}

impl Innovations {
    /// Records the statistics of [`SENSOR_STATS`] into `ids`, this sensor's handles of them.
    fn record(&self, v: VariantId, ids: &[StatId; 5], gated: bool, out: &mut RunRecord) {
        use kestrel_analysis::consistency::{autocorrelation_test, ljung_box};
        let [nis_mean, ljung_box_reject, lag1, updates, rejected] = *ids;
        out.set_run_stat(v, updates, self.nis.len() as f64);
        if gated {
            out.set_run_stat(v, rejected, self.rejected as f64);
        }
        if self.nis.is_empty() {
            return;
        }
        out.set_run_stat(
            v,
            nis_mean,
            self.nis.iter().sum::<f64>() / self.nis.len() as f64,
        );
        if let Ok(t) = ljung_box(&self.residuals, 10, 0.05) {
            out.set_run_stat(v, ljung_box_reject, if t.pass { 0.0 } else { 1.0 });
        }
        if let Ok(t) = autocorrelation_test(&self.residuals, 1, 0.05) {
            out.set_run_stat(v, lag1, t.statistic);
        }
    }
}

/// A scalar measurement `m = H x + v`, `E[v²] = r`, built per update from a sensor's row.
#[derive(Debug, Clone, Copy)]
struct ScalarMeasurement<const N: usize> {
    h: SMatrix<f64, 1, N>,
    r: f64,
}

impl<const N: usize> MeasurementModel<f64, N, 1> for ScalarMeasurement<N> {
    type Op = ();
    #[inline]
    fn h(&self, _: &()) -> SMatrix<f64, 1, N> {
        self.h
    }
    #[inline]
    fn r(&self, _: &()) -> SMatrix<f64, 1, 1> {
        Matrix1::new(self.r)
    }
}

/// What a filter sees in flight ([`VerticalExperiment::fly`]), epoch by epoch: its time update and every
/// scalar update it is given (before the gate decides). The Monte Carlo passes [`NoTap`]
/// (compiled away); the forms lab records the inputs with it ([`crate::forms`]).
/// Matrices are column-major slices of the filter's dimension.
pub(crate) trait Tap {
    /// Whether the flight runs its filter. A tap that only records the inputs of a variant
    /// whose inputs do not depend on its filter (feedforward, linearised at the navigator)
    /// flies without one, so that no form's failure stops the recording.
    const FILTERS: bool = true;
    /// The time update into epoch `j > 0`: `Φ`, `Q_d`.
    fn step(&mut self, phi: &[f64], qd: &[f64]);
    /// A scalar update `z = H x + v`, `E[v²] = r`.
    fn update(&mut self, h: &[f64], r: f64, z: f64);
    /// The end of an epoch.
    fn end_epoch(&mut self);
}

impl<T: Tap + ?Sized> Tap for &mut T {
    const FILTERS: bool = T::FILTERS;
    #[inline(always)]
    fn step(&mut self, phi: &[f64], qd: &[f64]) {
        (**self).step(phi, qd);
    }
    #[inline(always)]
    fn update(&mut self, h: &[f64], r: f64, z: f64) {
        (**self).update(h, r, z);
    }
    #[inline(always)]
    fn end_epoch(&mut self) {
        (**self).end_epoch();
    }
}

/// The tap that records nothing.
pub(crate) struct NoTap;

impl Tap for NoTap {
    #[inline(always)]
    fn step(&mut self, _: &[f64], _: &[f64]) {}
    #[inline(always)]
    fn update(&mut self, _: &[f64], _: f64, _: f64) {}
    #[inline(always)]
    fn end_epoch(&mut self) {}
}

/// Errors of a run. Each names what failed and the scenario fields that feed it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// A filter step failed (a typed numerical failure; the run is reported, not hidden).
    #[error("{variant}: filter failed at t = {time} s: {source} (fed by {fields})")]
    Filter {
        /// Variant id.
        variant: Box<str>,
        /// Time, s.
        time: f64,
        /// The filter error.
        source: FilterError,
        /// The scenario fields that feed the filter.
        fields: Box<str>,
    },
    /// A filter could not be built from its prior.
    #[error("{variant}: prior covariance refused: {source} (fed by {fields})")]
    Prior {
        /// Variant id.
        variant: Box<str>,
        /// The filter error.
        source: FilterError,
        /// The scenario fields that feed the prior.
        fields: Box<str>,
    },
    /// The truth of a trajectory could not be sampled.
    #[error("trajectory {trajectory}: {source}")]
    Trajectory {
        /// Trajectory name.
        trajectory: String,
        /// The error.
        source: kestrel_ins::InsError,
    },
    /// A sensor model is invalid.
    #[error(transparent)]
    Sensor(#[from] kestrel_ins::InsError),
    /// A trajectory index beyond the scenario's trajectories.
    #[error("trajectory index {index} is out of range: the scenario has {count} trajectories")]
    NoSuchTrajectory {
        /// The index asked for.
        index: usize,
        /// The number of trajectories.
        count: usize,
    },
}

impl RunError {
    /// Wraps a filter error of `variant` at time `time`.
    pub(crate) fn at(
        variant: &ResolvedVariant,
        time: f64,
    ) -> impl FnOnce(FilterError) -> RunError + '_ {
        move |source| RunError::Filter {
            variant: variant.id().into(),
            time,
            source,
            fields: variant.fields.as_str().into(),
        }
    }
}

/// The sensor data of one run, shared by every variant.
#[derive(Debug, Clone)]
pub struct SensorData {
    /// Measured specific force per INS step.
    pub f: Vec<f64>,
    /// Each sensor's run (readings and true error states at the baro epochs `0..=J`), in the
    /// order of [`Resolved::sensors`].
    pub tracks: Vec<Track>,
    /// Accelerometer bias.
    pub accel_bias: f64,
    /// Initial errors `(δh, δV, δa)`.
    pub initial: [f64; 3],
}

/// The experiment's handles into its own layout, made once with it.
#[derive(Debug, Clone)]
pub(crate) struct Handles {
    /// The variants, in the resolved scenario's order.
    pub variants: Vec<VariantId>,
    /// The altitude channel.
    pub altitude: ChannelId,
    /// The vertical-velocity channel.
    pub velocity: ChannelId,
    /// Per sensor, the handles of its [`SENSOR_STATS`] (none if no variant measures it).
    pub stats: Vec<Option<[StatId; 5]>>,
}

/// The experiment for one trajectory.
#[derive(Debug, Clone)]
pub struct VerticalExperiment {
    /// The resolved scenario.
    pub resolved: Resolved,
    /// The trajectory.
    pub trajectory: Trajectory,
    /// The truth on the INS grid.
    pub truth: TruthSamples,
    /// When false, every noise and initial error is zero (for the noiseless check).
    pub noisy: bool,
    /// The layout ([`Experiment::layout`]) and the handles into it.
    layout: Layout,
    pub(crate) handles: Handles,
}

/// The layout of `r`'s experiments and the handles into it: per variant, the altitude and
/// velocity errors, the NEES of its filter's state and the NIS of its updates of
/// [`Resolved::nis_sensor`]; per measured sensor, the statistics of [`SENSOR_STATS`].
fn layout_of(r: &Resolved) -> (Layout, Handles) {
    let times = (0..=r.baro_epochs)
        .map(|j| j as f64 * r.baro_dt())
        .collect();
    let mut layout = Layout::new(times);
    let altitude = layout.add_channel("altitude", "m");
    let velocity = layout.add_channel("velocity", "m/s");
    let variants = r
        .variants
        .iter()
        .map(|v| {
            let nis = v.model.is_some() && r.nis_sensor.is_some_and(|k| v.measures(k));
            layout.add_variant(v.id(), v.nees_dof(), usize::from(nis))
        })
        .collect();
    let stats =
        r.sensors
            .iter()
            .enumerate()
            .map(|(k, s)| {
                r.variants.iter().any(|v| v.measures(k)).then(|| {
                    SENSOR_STATS.map(|st| layout.add_run_stat(format!("{}_{st}", s.name())))
                })
            })
            .collect();
    let handles = Handles {
        variants,
        altitude,
        velocity,
        stats,
    };
    (layout, handles)
}

impl VerticalExperiment {
    /// Builds the experiment for trajectory `index` of the scenario.
    ///
    /// # Errors
    ///
    /// [`RunError::NoSuchTrajectory`] for an `index` beyond the scenario's trajectories;
    /// [`RunError::Trajectory`] if its truth cannot be sampled on the INS grid;
    /// [`RunError::Prior`] if a filter's prior is refused.
    pub fn new(resolved: &Resolved, index: usize) -> Result<Self, RunError> {
        let trajectory = resolved
            .trajectories
            .get(index)
            .ok_or(RunError::NoSuchTrajectory {
                index,
                count: resolved.trajectories.len(),
            })?
            .clone();
        let steps = resolved.baro_epochs * resolved.ins_per_baro;
        let truth = trajectory
            .sample(resolved.ins_dt(), steps)
            .map_err(|source| RunError::Trajectory {
                trajectory: trajectory.name.clone(),
                source,
            })?;
        let (layout, handles) = layout_of(resolved);
        Ok(Self {
            resolved: resolved.clone(),
            trajectory,
            truth,
            noisy: true,
            layout,
            handles,
        })
    }

    /// Output epoch times, s.
    pub fn times(&self) -> Vec<f64> {
        self.layout.times.clone()
    }

    /// True height at the output epochs.
    pub fn true_heights(&self) -> Vec<f64> {
        (0..=self.resolved.baro_epochs)
            .map(|j| self.truth.h[j * self.resolved.ins_per_baro])
            .collect()
    }

    /// Simulates the sensors of one run.
    ///
    /// # Errors
    ///
    /// [`RunError::Sensor`] for a sensor model the resolved scenario should have refused (its
    /// parameters are validated again here).
    pub fn sensors(&self, seeds: SeedBank) -> Result<SensorData, RunError> {
        let r = &self.resolved;
        let sc = &r.scenario;
        // The noiseless check flies the same code with every sigma zero (the streams are
        // drawn all the same, so they stay aligned).
        let (accel_m, init) = if self.noisy {
            (sc.accel, sc.initial)
        } else {
            (
                Accelerometer {
                    noise_sigma: 0.0,
                    bias_sigma: 0.0,
                },
                Initial {
                    height_sigma: 0.0,
                    velocity_sigma: 0.0,
                    compensator_sigma: 0.0,
                },
            )
        };
        let mut init_rng = seeds.rng(stream::INITIAL);
        let initial = [
            white(init.height_sigma, &mut init_rng),
            white(init.velocity_sigma, &mut init_rng),
            white(init.compensator_sigma, &mut init_rng),
        ];
        let bdt = r.baro_dt();
        let ipb = r.ins_per_baro;
        let truth = |j: usize| Kinematics {
            t: j as f64 * bdt,
            h: self.truth.h[j * ipb],
            v: self.truth.v[j * ipb],
        };
        let mut tracks = Vec::with_capacity(r.sensors.len());
        for (k, s) in r.sensors.iter().enumerate() {
            let mut rng = seeds.rng(stream::sensor(k));
            let track = if self.noisy {
                aiding::simulate(&**s, bdt, r.baro_epochs, truth, &mut init_rng, &mut rng)
            } else {
                aiding::simulate(
                    &*s.noiseless(),
                    bdt,
                    r.baro_epochs,
                    truth,
                    &mut init_rng,
                    &mut rng,
                )
            };
            tracks.push(track?);
        }

        let mut rng = seeds.rng(stream::ACCEL);
        let accel_bias = white(accel_m.bias_sigma, &mut rng);
        let s_acc = accel_m.sample_sigma(r.ins_dt());
        let f = self
            .truth
            .f
            .iter()
            .map(|f| f + accel_bias + white(s_acc, &mut rng))
            .collect();
        Ok(SensorData {
            f,
            tracks,
            accel_bias,
            initial,
        })
    }

    /// Flies `flights` (variants of one run on its sensor data `s`) epoch by epoch, their
    /// navigators integrated together over each interval ([`Lockstep`]). Each flight performs
    /// the operations it would alone, in the same order, so every record is the same to the
    /// bit as a variant flown alone.
    fn fly(
        &self,
        flights: &mut [Box<dyn Flight + '_>],
        s: &SensorData,
        out: &mut RunRecord,
    ) -> Result<(), RunError> {
        let r = &self.resolved;
        let (dt, ipb) = (r.ins_dt(), r.ins_per_baro);
        let mut ls = Lockstep::default();
        for j in 0..=r.baro_epochs {
            if j > 0 {
                ls.clear();
                for f in flights.iter_mut() {
                    f.begin_interval(&mut ls);
                }
                ls.integrate(&s.f[(j - 1) * ipb..j * ipb], dt);
            }
            for f in flights.iter_mut() {
                f.epoch(j, &ls, out)?;
            }
        }
        for f in flights.iter_mut() {
            f.finish(out);
        }
        Ok(())
    }

    /// The flight of variant `v` (handle `vi`) on the run's sensor data, showing `tap` what
    /// its filter sees; `stats`: whether to record the per-run innovation statistics. `None`
    /// for a variant with nothing to fly.
    pub(crate) fn flight<'a, Tp: Tap + 'a>(
        &'a self,
        vi: VariantId,
        v: &'a ResolvedVariant,
        s: &'a SensorData,
        stats: bool,
        tap: Tp,
    ) -> Result<Option<Box<dyn Flight + 'a>>, RunError> {
        let r = &self.resolved;
        let c = Context {
            x: self,
            vi,
            v,
            s,
            stats,
        };
        let (h0, v0) = (
            self.truth.h[0] + s.initial[0],
            self.truth.v[0] + s.initial[1],
        );
        match (v.spec.mechanization, v.input) {
            (Mechanization::Conventional, _) => {
                let nav = FreeInertial {
                    ins: VerticalChannel { h: h0, v: v0 },
                };
                filtered(c, nav, tap)
            }
            (Mechanization::Proposed | Mechanization::Loop, Some(input)) => {
                let lp = DampingLoop::new(
                    r.gains,
                    h0,
                    v0,
                    // A second-order loop (K3 = 0) has no compensator: a stays 0, and the
                    // filter's δa is then the negated accelerometer bias.
                    if r.gains.k3 == 0.0 {
                        0.0
                    } else {
                        s.accel_bias + s.initial[2]
                    },
                    r.scenario.run.baro_hold,
                );
                let block = v.model.as_ref().and_then(|m| m.input).unwrap_or(BlockAt {
                    sensor: input,
                    offset: 3,
                    bias: None,
                    scale: None,
                    len: 0,
                });
                let decay = aiding::bias_decay(r.sensors[input].common(), r.baro_dt());
                let nav = LoopNavigator::new(
                    lp,
                    &s.tracks[input],
                    block,
                    decay,
                    s.accel_bias,
                    v.spec.linearise,
                );
                if v.model.is_none() {
                    return Ok(Some(Box::new(Unfiltered {
                        c,
                        nav,
                        slot: LoopSlot::default(),
                    })));
                }
                filtered(c, nav, tap)
            }
            _ => Ok(None),
        }
    }

    /// Runs variant `v` (handle `vi`) alone on the run's sensor data, showing `tap` what its
    /// filter sees (`stats` as for [`VerticalExperiment::flight`]).
    pub(crate) fn run_variant(
        &self,
        vi: VariantId,
        v: &ResolvedVariant,
        s: &SensorData,
        stats: bool,
        out: &mut RunRecord,
        tap: &mut impl Tap,
    ) -> Result<(), RunError> {
        match self.flight(vi, v, s, stats, tap)? {
            Some(f) => self.fly(&mut [f], s, out),
            None => Ok(()),
        }
    }
}

/// What a flight reads: the experiment, the variant and its handle in the layout, the run's
/// sensor data, and whether to record the per-run innovation statistics.
#[derive(Clone, Copy)]
struct Context<'a> {
    x: &'a VerticalExperiment,
    vi: VariantId,
    v: &'a ResolvedVariant,
    s: &'a SensorData,
    stats: bool,
}

/// The flight of the variant's filter over `nav` (`None` if it has no filter or more states
/// than the sizes compiled, which the resolved scenario refuses).
fn filtered<'a, Nv: Navigator + 'a, Tp: Tap + 'a>(
    c: Context<'a>,
    nav: Nv,
    tap: Tp,
) -> Result<Option<Box<dyn Flight + 'a>>, RunError> {
    let Some(model) = c.v.model.as_ref() else {
        return Ok(None);
    };
    with_states!(
        model.len(),
        |N| Ok(Some(Box::new(Filtered::<N, _, _>::new(
            c, model, nav, tap
        )?))),
        Ok(None)
    )
}

/// One variant in flight through a run ([`VerticalExperiment::fly`] drives it).
pub(crate) trait Flight {
    /// Before the interval into the next epoch: loads the navigator's INS into `ls`.
    fn begin_interval(&mut self, ls: &mut Lockstep);
    /// Epoch `j`, its interval integrated in `ls` (for `j > 0`): takes the INS back, then
    /// the filter's steps and the records.
    fn epoch(&mut self, j: usize, ls: &Lockstep, out: &mut RunRecord) -> Result<(), RunError>;
    /// After the last epoch: the per-run statistics.
    fn finish(&mut self, out: &mut RunRecord);
}

/// A filtered variant in flight with a filter of the compiled size `N`: the loop of the
/// module documentation, one epoch per [`Flight::epoch`].
struct Filtered<'a, const N: usize, Nv: Navigator, Tp> {
    c: Context<'a>,
    model: &'a Assembled,
    nav: Nv,
    tap: Tp,
    steps: AffineStep<f64, N>,
    /// Whether `Φ` depends on the height ([`Assembled::is_affine`]).
    affine: bool,
    step: DiscreteStep<f64, N>,
    kf: AnyFilter<f64, N>,
    inn: Vec<Innovations>,
    truth_x: SVector<f64, N>,
    /// The operating point of the next interval's `Φ(h)`.
    h_op: f64,
    slot: Nv::Slot,
}

impl<'a, const N: usize, Nv: Navigator, Tp: Tap> Filtered<'a, N, Nv, Tp> {
    /// Builds the filter from the model's prior.
    fn new(c: Context<'a>, model: &'a Assembled, nav: Nv, tap: Tp) -> Result<Self, RunError> {
        let (r, v) = (&c.x.resolved, c.v);
        let steps = model
            .steps::<N>()
            .map_err(|e| RunError::at(v, 0.0)(e.into()))?;
        let kf = AnyFilter::new(
            r.form,
            SVector::<f64, N>::zeros(),
            model.prior::<N>(),
            UpdateMode::Sequential,
        )
        .map_err(|source| RunError::Prior {
            variant: v.id().into(),
            source,
            fields: v.fields.as_str().into(),
        })?;
        let inn = (0..model.measured.len())
            .map(|_| Innovations {
                residuals: Vec::with_capacity(r.baro_epochs + 1),
                nis: Vec::with_capacity(r.baro_epochs + 1),
                rejected: 0,
            })
            .collect();
        Ok(Self {
            c,
            model,
            nav,
            tap,
            step: *steps.base(),
            steps,
            affine: model.is_affine(),
            kf,
            inn,
            truth_x: SVector::zeros(),
            h_op: 0.0,
            slot: Nv::Slot::default(),
        })
    }
}

impl<const N: usize, Nv: Navigator, Tp: Tap> Flight for Filtered<'_, N, Nv, Tp> {
    fn begin_interval(&mut self, ls: &mut Lockstep) {
        self.h_op = self.nav.operating_point(self.kf.state()[0]);
        self.slot = self.nav.begin_interval(ls);
    }

    fn epoch(&mut self, j: usize, ls: &Lockstep, out: &mut RunRecord) -> Result<(), RunError> {
        let Context { x, vi, v, s, .. } = self.c;
        let r = &x.resolved;
        let t = j as f64 * r.baro_dt();
        if j > 0 {
            self.nav.end_interval(ls, self.slot);
            if self.affine {
                // Φ(h) set in place: Q_d and its factors are not copied per epoch.
                self.steps
                    .set_at(self.h_op, &mut self.step)
                    .map_err(|e| RunError::at(v, t)(e.into()))?;
            }
            self.tap
                .step(self.step.phi().as_slice(), self.step.qd().as_slice());
            if Tp::FILTERS {
                self.kf.predict(&self.step).map_err(RunError::at(v, t))?;
            }
        }
        let mut applied = false;
        for (m, b) in self.model.measured.iter().enumerate() {
            let Some(y) = s.tracks[b.sensor].readings[j] else {
                continue;
            };
            let sensor = &*r.sensors[b.sensor];
            let at = self.nav.kinematics(t);
            let row = aiding::row(sensor, &at);
            let mut h = SMatrix::<f64, 1, N>::zeros();
            b.fill(&row, h.as_mut_slice());
            let z = row.q - y;
            self.tap.update(h.as_slice(), row.r, z);
            if !Tp::FILTERS {
                continue;
            }
            let o = self
                .kf
                .update(
                    &ScalarMeasurement { h, r: row.r },
                    &(),
                    &Vector1::new(z),
                    v.gate,
                )
                .map_err(RunError::at(v, t))?;
            let i = o.innovation();
            let inn = &mut self.inn[m];
            match o {
                UpdateOutcome::Accepted(_) => {
                    applied = true;
                    inn.residuals.push(i.residual[0] / i.s[(0, 0)].sqrt());
                    inn.nis.push(i.nis);
                }
                UpdateOutcome::Rejected(_) => inn.rejected += 1,
            }
            if Some(b.sensor) == r.nis_sensor {
                out.set_nis(vi, j, i.nis);
            }
        }
        if v.spec.compensation == Compensation::Feedback && applied {
            let c = self
                .kf
                .reset(self.nav.resets())
                .map_err(RunError::at(v, t))?;
            self.nav.feedback(c.as_slice());
        }
        self.nav.end_epoch(j);
        self.tap.end_epoch();
        if !Tp::FILTERS {
            return Ok(());
        }
        let xh = self.kf.state();
        let p = self.kf.covariance();
        let k = j * r.ins_per_baro;
        let truth = Kinematics {
            t,
            h: x.truth.h[k],
            v: x.truth.v[k],
        };
        let at = self.nav.kinematics(t);
        let hd = &x.handles;
        out.set(vi, hd.altitude, j, at.h - xh[0] - truth.h, p[(0, 0)]);
        out.set(vi, hd.velocity, j, at.v - xh[1] - truth.v, p[(1, 1)]);
        let tx = self.truth_x.as_mut_slice();
        self.nav.true_errors(j, &truth, tx);
        for b in &self.model.measured {
            let st = s.tracks[b.sensor].states_at(j);
            tx[b.offset..b.offset + b.len].copy_from_slice(st);
        }
        out.set_nees(
            vi,
            j,
            self.kf.nees(&(self.truth_x - xh)).unwrap_or(f64::NAN),
        );
        Ok(())
    }

    fn finish(&mut self, out: &mut RunRecord) {
        let Context {
            x, vi, v, stats, ..
        } = self.c;
        if !stats {
            return;
        }
        for (m, b) in self.model.measured.iter().enumerate() {
            if let Some(ids) = x.handles.stats[b.sensor].as_ref() {
                self.inn[m].record(vi, ids, v.gate.is_some(), out);
            }
        }
    }
}

/// The loop alone in flight (no filter): its errors, no variance.
struct Unfiltered<'a> {
    c: Context<'a>,
    nav: LoopNavigator<'a>,
    slot: LoopSlot,
}

impl Flight for Unfiltered<'_> {
    fn begin_interval(&mut self, ls: &mut Lockstep) {
        self.slot = self.nav.begin_interval(ls);
    }

    fn epoch(&mut self, j: usize, ls: &Lockstep, out: &mut RunRecord) -> Result<(), RunError> {
        let Context { x, vi, .. } = self.c;
        let r = &x.resolved;
        if j > 0 {
            self.nav.end_interval(ls, self.slot);
        }
        self.nav.end_epoch(j);
        let k = j * r.ins_per_baro;
        let at = self.nav.kinematics(j as f64 * r.baro_dt());
        let hd = &x.handles;
        out.set(vi, hd.altitude, j, at.h - x.truth.h[k], f64::NAN);
        out.set(vi, hd.velocity, j, at.v - x.truth.v[k], f64::NAN);
        Ok(())
    }

    fn finish(&mut self, _: &mut RunRecord) {}
}

impl Experiment for VerticalExperiment {
    type Error = RunError;

    fn layout(&self) -> Layout {
        self.layout.clone()
    }

    fn run(&self, seeds: SeedBank, out: &mut RunRecord) -> Result<(), RunError> {
        let s = self.sensors(seeds)?;
        let mut flights = Vec::with_capacity(self.resolved.variants.len());
        for (&vi, v) in self.handles.variants.iter().zip(&self.resolved.variants) {
            flights.extend(self.flight(vi, v, &s, true, NoTap)?);
        }
        self.fly(&mut flights, &s, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    /// A run flies its variants together ([`VerticalExperiment::fly`]): every record must be
    /// the same, to the bit, as each variant flown alone (the serial loop), for the paper's
    /// six variants and for declared, gated ones measuring a third sensor.
    #[test]
    fn variants_flown_together_record_what_each_records_alone() {
        let radar = Scenario::from_toml(include_str!("../../../scenarios/radar.toml"))
            .expect("radar scenario");
        for sc in [Scenario::paper(), radar] {
            let resolved = sc.resolve().expect("resolves");
            let x = VerticalExperiment::new(&resolved, 1).expect("trajectory II");
            let layout = x.layout();
            for run in [0, 7] {
                let seeds = SeedBank { master: 3, run };
                let mut together = RunRecord::new(&layout);
                x.run(seeds, &mut together).expect("run");
                let s = x.sensors(seeds).expect("sensors");
                let mut alone = RunRecord::new(&layout);
                for (&vi, v) in x.handles.variants.iter().zip(&resolved.variants) {
                    x.run_variant(vi, v, &s, true, &mut alone, &mut NoTap)
                        .expect("variant");
                }
                let bits = |r: &RunRecord| {
                    [&r.error, &r.variance, &r.nees, &r.nis, &r.run_stat]
                        .map(|v| v.iter().map(|e| e.to_bits()).collect::<Vec<_>>())
                };
                assert_eq!(bits(&together), bits(&alone));
                assert!(together.nees.iter().any(|e| e.is_finite()));
            }
        }
    }
}
