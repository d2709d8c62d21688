//! Scenario files: everything a vertical-channel Monte Carlo study needs, in TOML.
//!
//! Every table and key is optional and defaults to the paper's setting (our documented
//! assumptions where the paper is silent); unknown keys are errors. The embedded default is
//! `scenarios/paper.toml`, compiled in as [`PAPER_TOML`], so `Scenario::paper()` and that file
//! cannot drift apart.
//!
//! Validation names the offending field (`sensor[1].rate_hz: ...`) and never panics.

use kestrel_filter::FormKind;
use kestrel_ins::channel::BaroHold;
use kestrel_ins::constants::EARTH_RADIUS;
use kestrel_ins::gains::{LoopGains, LoopOrder};
use kestrel_ins::sensors::check_sigma;
use kestrel_ins::sensors::{Accelerometer, Barometer, Gps};
use kestrel_ins::trajectory::{Segment, Trajectory};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

use crate::mechanization::{Assembled, CorePrior};
use crate::sensors::{self, FaultSpec, Kinds, OutageSpec, SensorRef, SensorSpec};
use crate::variant::{Mechanization, ResolvedVariant, Variant, VariantSpec};
use kestrel_ins::aiding::{AidingSensor, Bias, SensorCommon};

/// The default scenario, as shipped in `scenarios/paper.toml`.
pub const PAPER_TOML: &str = include_str!("../../../scenarios/paper.toml");

/// A scenario error, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file is not valid TOML for a scenario (unknown key, wrong type, syntax).
    #[error("{0}")]
    Parse(String),
    /// A field has an invalid value.
    #[error("{field}: {message}")]
    Invalid {
        /// The field, as a dotted path.
        field: String,
        /// What is wrong.
        message: String,
    },
}

fn invalid(field: impl Into<String>, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

/// Monte Carlo settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSpec {
    /// Number of runs per trajectory.
    pub runs: usize,
    /// Master seed.
    pub seed: u64,
    /// Duration of each run, s.
    pub duration: f64,
    /// Statistics windows `[start, end]`, s.
    pub windows: Vec<[f64; 2]>,
    /// Variants to run.
    pub variants: Vec<String>,
    /// Numerical form of every filter (`conventional`, `joseph`, `ud`, `sqrt`).
    pub form: String,
    /// How the loop uses the slow baro (`error`: hold the error; `measurement`: naive).
    pub baro_hold: BaroHold,
    /// Whether the trajectories share their random numbers (`common`) or each draws its own
    /// (`independent`). The variants of one trajectory always share theirs (paired
    /// comparisons).
    pub trajectory_streams: TrajectoryStreams,
}

/// How the trajectories of a study draw their random numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrajectoryStreams {
    /// Every trajectory sees the same draws (seeded by master seed, run and noise source): the
    /// trajectories are then not independent samples.
    Common,
    /// Trajectory `i > 0` seeds its streams from `mix(master ^ mix(i))`
    /// ([`kestrel_sim::seed::mix`]); the first keeps the master seed.
    Independent,
}

impl TrajectoryStreams {
    /// The master seed of trajectory `index`.
    pub fn seed(self, master: u64, index: usize) -> u64 {
        match self {
            TrajectoryStreams::Independent if index > 0 => {
                kestrel_sim::seed::mix(master ^ kestrel_sim::seed::mix(index as u64))
            }
            _ => master,
        }
    }
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            runs: 100,
            seed: 2004,
            duration: 600.0,
            windows: vec![[0.0, 90.0], [300.0, 600.0]],
            variants: Variant::ALL.iter().map(|v| v.id().to_string()).collect(),
            form: "joseph".into(),
            baro_hold: BaroHold::Error,
            trajectory_streams: TrajectoryStreams::Independent,
        }
    }
}

/// Integration and filter rates (each sensor's rate is its own `rate_hz`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rates {
    /// INS and loop integration rate, Hz.
    pub ins_hz: f64,
    /// The filters' propagation and output rate, Hz (the paper's filters step at the baro
    /// rate); every sensor's rate divides it.
    pub filter_hz: f64,
}

impl Default for Rates {
    fn default() -> Self {
        Self {
            ins_hz: 100.0,
            filter_hz: 10.0,
        }
    }
}

/// Damping-loop gains: a time constant (triple root) or the gains themselves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopSpec {
    /// Time constant `T`, s (used when `gains` is absent).
    pub time_constant: f64,
    /// `[K1, K2, K3]`, overriding `time_constant`.
    pub gains: Option<[f64; 3]>,
    /// The proposed filter's model of the loop.
    pub model: LoopModel,
}

impl Default for LoopSpec {
    fn default() -> Self {
        Self {
            time_constant: 5.0,
            gains: None,
            model: LoopModel::Continuous,
        }
    }
}

/// How the proposed filter models the loop between baro epochs
/// ([`crate::mechanization::Assembled::proposed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoopModel {
    /// Eq. 7 (the paper's filter): a loop that compares continuously, the held baro noise as
    /// white noise of density `σ_B² Δt_B`.
    Continuous,
    /// The loop as simulated: it holds its baro signal (`run.baro_hold`) over each filter
    /// interval; exact, and needs the input barometer at `rates.filter_hz`.
    Sampled,
}

/// Initial-error sigmas of the INS/loop (table 1, "filter initial values").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Initial {
    /// Height, m.
    pub height_sigma: f64,
    /// Vertical velocity, m/s.
    pub velocity_sigma: f64,
    /// Loop compensator output `a`, m/s².
    pub compensator_sigma: f64,
}

impl Default for Initial {
    fn default() -> Self {
        Self {
            height_sigma: 25.0,
            velocity_sigma: 1.0,
            compensator_sigma: 0.5,
        }
    }
}

/// A trajectory: a preset (`paper-1`, `paper-2`, `paper-3`) or explicit segments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct TrajectorySpec {
    /// A preset name.
    pub preset: Option<String>,
    /// Name (required without a preset).
    pub name: Option<String>,
    /// Initial height, m.
    pub h0: Option<f64>,
    /// Initial velocity, m/s.
    pub v0: Option<f64>,
    /// Segments of constant acceleration.
    pub segments: Option<Vec<Segment>>,
}

/// A complete scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Monte Carlo settings.
    pub run: RunSpec,
    /// Rates.
    pub rates: Rates,
    /// Loop gains.
    #[serde(rename = "loop")]
    pub loop_: LoopSpec,
    /// Accelerometer.
    pub accel: Accelerometer,
    /// Initial errors.
    pub initial: Initial,
    /// Trajectories.
    pub trajectory: Vec<TrajectorySpec>,
    /// The aiding sensors (see [`crate::sensors`]); the paper's barometer and GPS if none is
    /// given.
    pub sensor: Vec<SensorSpec>,
    /// Declared variants (run when listed in `run.variants`); the paper's six if none is
    /// given. The paper's are known by name without a table, and a table of the same name
    /// replaces one.
    pub variant: Vec<VariantSpec>,
    /// Sensor outages.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub outage: Vec<OutageSpec>,
    /// Injected measurement faults.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub fault: Vec<FaultSpec>,
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            run: RunSpec::default(),
            rates: Rates::default(),
            loop_: LoopSpec::default(),
            accel: Accelerometer::paper(),
            initial: Initial::default(),
            trajectory: ["paper-1", "paper-2", "paper-3"]
                .iter()
                .map(|p| TrajectorySpec {
                    preset: Some(p.to_string()),
                    ..Default::default()
                })
                .collect(),
            sensor: SensorSpec::paper(),
            variant: Variant::ALL.iter().map(|v| v.spec()).collect(),
            outage: vec![],
            fault: vec![],
        }
    }
}

/// A validated scenario, ready to run.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// The scenario as given (for the record).
    pub scenario: Scenario,
    /// Loop gains.
    pub gains: LoopGains,
    /// Variants, in order.
    pub variants: Vec<ResolvedVariant>,
    /// The aiding sensors, in the order of the `[[sensor]]` tables.
    pub sensors: Vec<SensorRef>,
    /// The sensor whose NIS the filters measuring it record per epoch: the first of kind
    /// `gps`, if any.
    pub nis_sensor: Option<usize>,
    /// The paper's sensors as its hand-written models take them, when the scenario has them:
    /// a sensor `baro` of kind `baro` with a Gauss-Markov bias and a scale factor, and a
    /// sensor `gps` of kind `gps` with neither.
    pub paper: Option<PaperSensors>,
    /// Numerical form.
    pub form: FormKind,
    /// Trajectories.
    pub trajectories: Vec<Trajectory>,
    /// INS steps per filter interval.
    pub ins_per_baro: usize,
    /// Filter epochs in a run (the output epochs are `0..=baro_epochs`).
    pub baro_epochs: usize,
}

/// The paper's barometer and GPS (table 1) as the hand-written models of
/// [`kestrel_ins::conventional`] and [`kestrel_ins::proposed`] take them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperSensors {
    /// The barometer (eq. 2).
    pub baro: Barometer,
    /// The GPS.
    pub gps: Gps,
    /// Index of `baro` in [`Resolved::sensors`].
    pub baro_index: usize,
    /// Index of `gps` in [`Resolved::sensors`].
    pub gps_index: usize,
    /// The filter epoch of the first GPS fix and the epochs between fixes.
    pub gps_schedule: (usize, usize),
}

/// What a scenario will cost, estimated before it runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// INS steps per run (`run.duration × rates.ins_hz`).
    pub samples: f64,
    /// Output epochs per run (`run.duration × rates.filter_hz + 1`).
    pub epochs: f64,
    /// INS steps over the whole study (samples × variants × runs × trajectories).
    pub work: f64,
    /// Peak memory, bytes: the truth of one trajectory, the records of the runs in flight (two
    /// chunks of the engine), each worker's sensor data, and the accumulators.
    pub bytes: f64,
}

impl Footprint {
    /// The most INS steps a study may take (of the order of a CPU-day).
    pub const MAX_WORK: f64 = 1e13;
}

impl Resolved {
    /// INS step, s.
    pub fn ins_dt(&self) -> f64 {
        1.0 / self.scenario.rates.ins_hz
    }
    /// Filter step, s.
    pub fn baro_dt(&self) -> f64 {
        1.0 / self.scenario.rates.filter_hz
    }

    /// The work and peak memory of the study on `threads` workers.
    pub fn footprint(&self, threads: usize) -> Footprint {
        let sc = &self.scenario;
        let samples = (self.baro_epochs * self.ins_per_baro) as f64;
        let epochs = self.baro_epochs as f64 + 1.0;
        let variants = self.variants.len() as f64;
        let work = samples * variants * sc.run.runs as f64 * self.trajectories.len() as f64;
        // Per run: errors and variances of two channels and a NEES per variant and epoch.
        let record = 8.0 * epochs * variants * 5.0;
        // Per worker: the specific force per INS step, baro, bias and GPS per epoch.
        let sensors = 8.0 * (samples + 3.0 * epochs);
        let truth = 8.0 * 3.0 * (samples + 1.0);
        let in_flight = (2 * kestrel_sim::CHUNK) as f64;
        let bytes = truth + in_flight * record + threads.max(1) as f64 * sensors + 8.0 * record;
        Footprint {
            samples,
            epochs,
            work,
            bytes,
        }
    }
}

/// A sensor model's validation error as a scenario error naming the same field.
fn ins_error(e: kestrel_ins::InsError) -> ScenarioError {
    match e {
        kestrel_ins::InsError::InvalidParameter { name, reason } => invalid(name, reason),
        other => invalid("sensor", other.to_string()),
    }
}

fn whole_ratio(field: &str, num: f64, den: f64) -> Result<usize, ScenarioError> {
    let r = num / den;
    if !(r.is_finite() && r >= 1.0 && (r - r.round()).abs() <= 1e-9 * r) {
        return Err(invalid(
            field,
            format!("rates must divide: {num:?} / {den:?} = {r:?} is not a whole number >= 1"),
        ));
    }
    Ok(r.round() as usize)
}

/// The longest line of a TOML error excerpt, characters.
pub const MAX_EXCERPT: usize = 160;
/// The most INS steps per run (counts stay exact integers in `f64` and `usize` far below it).
const MAX_SAMPLES: f64 = 1e12;
/// The longest trajectory name (it names output files).
const MAX_NAME: usize = 64;
/// The highest height the vertical-channel model is used at, m (a quarter of the way to the
/// Moon; the gravity and baro models mean nothing far below it already).
const MAX_HEIGHT: f64 = 1e8;
/// The highest vertical speed, m/s.
const MAX_SPEED: f64 = 1e6;

fn positive(field: &str, v: f64) -> Result<(), ScenarioError> {
    kestrel_core::check::positive(v)
        .map(|_| ())
        .map_err(|reason| invalid(field, format!("{reason}, got {v:?}")))
}

impl Scenario {
    /// The paper's scenario (the embedded default).
    pub fn paper() -> Self {
        // PAPER_TOML is part of the build and tested to parse; the fallback is never taken.
        Self::from_toml(PAPER_TOML).unwrap_or_default()
    }

    /// Parses TOML (unknown keys and wrong types are errors naming the key). The message's
    /// excerpt of the offending line is cut to [`MAX_EXCERPT`] characters a line.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Parse`] with the parser's message.
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        toml::from_str(text).map_err(|e| {
            let message: Vec<String> = e
                .to_string()
                .lines()
                .map(|l| {
                    if l.chars().count() > MAX_EXCERPT {
                        let cut: String = l.chars().take(MAX_EXCERPT).collect();
                        format!("{cut}… (line cut)")
                    } else {
                        l.to_string()
                    }
                })
                .collect();
            ScenarioError::Parse(message.join("\n"))
        })
    }

    /// Validates every field and resolves presets, gains and rates.
    ///
    /// # Errors
    ///
    /// [`ScenarioError`] naming the first invalid field and why (counts, windows, rates, noise
    /// parameters, trajectories, the prior and the discretised filter steps).
    pub fn resolve(&self) -> Result<Resolved, ScenarioError> {
        self.resolve_with(&Kinds::default())
    }

    /// [`Scenario::resolve`] with the sensor kinds `kinds` (the built-in ones and a user's).
    ///
    /// # Errors
    ///
    /// As [`Scenario::resolve`].
    pub fn resolve_with(&self, kinds: &Kinds) -> Result<Resolved, ScenarioError> {
        let r = &self.run;
        if r.runs == 0 {
            return Err(invalid("run.runs", "must be at least 1"));
        }
        positive("run.duration", r.duration)?;
        for (i, w) in r.windows.iter().enumerate() {
            if !(w[0].is_finite()
                && w[1].is_finite()
                && 0.0 <= w[0]
                && w[0] < w[1]
                && w[1] <= r.duration)
            {
                return Err(invalid(
                    format!("run.windows[{i}]"),
                    format!("need 0 <= start < end <= duration, got {w:?}"),
                ));
            }
        }
        if r.variants.is_empty() {
            return Err(invalid("run.variants", "name at least one variant"));
        }
        let form: FormKind = r
            .form
            .parse()
            .map_err(|e: kestrel_filter::UnknownName| invalid("run.form", e.to_string()))?;

        let rt = &self.rates;
        positive("rates.ins_hz", rt.ins_hz)?;
        positive("rates.filter_hz", rt.filter_hz)?;
        let ins_per_baro = whole_ratio("rates.filter_hz", rt.ins_hz, rt.filter_hz)?;
        let baro_epochs_f = r.duration * rt.filter_hz;
        // Counts are converted to integers below: refuse what no integer arithmetic holds.
        let samples = baro_epochs_f * ins_per_baro as f64;
        if samples.is_nan() || samples > MAX_SAMPLES {
            return Err(invalid(
                "run.duration",
                format!(
                    "run.duration × rates.ins_hz = {:e} INS steps per run; at most {MAX_SAMPLES:e}",
                    r.duration * rt.ins_hz
                ),
            ));
        }
        if (baro_epochs_f - baro_epochs_f.round()).abs() > 1e-9 * baro_epochs_f {
            return Err(invalid(
                "run.duration",
                format!(
                    "must be a whole number of filter intervals (1/{:?} s)",
                    rt.filter_hz
                ),
            ));
        }
        let baro_epochs = baro_epochs_f.round() as usize;

        let gains = match self.loop_.gains {
            Some([k1, k2, k3]) => {
                LoopGains::new(k1, k2, k3).map_err(|e| invalid("loop.gains", e.to_string()))?
            }
            None => {
                positive("loop.time_constant", self.loop_.time_constant)?;
                LoopGains::from_time_constant(LoopOrder::Third, self.loop_.time_constant)
                    .map_err(|e| invalid("loop.time_constant", e.to_string()))?
            }
        };
        // The sensor models validate their own parameters (one place), naming the field.
        self.accel.validate().map_err(ins_error)?;
        for (name, v) in [
            ("initial.height_sigma", self.initial.height_sigma),
            ("initial.velocity_sigma", self.initial.velocity_sigma),
            ("initial.compensator_sigma", self.initial.compensator_sigma),
        ] {
            check_sigma(name, v).map_err(ins_error)?;
        }
        let bdt = 1.0 / rt.filter_hz;

        if self.trajectory.is_empty() {
            return Err(invalid("trajectory", "give at least one [[trajectory]]"));
        }
        let dt = 1.0 / rt.ins_hz;
        let mut trajectories = Vec::new();
        for (i, t) in self.trajectory.iter().enumerate() {
            let field = |k: &str| format!("trajectory[{i}].{k}");
            let mut traj = match t.preset.as_deref() {
                Some("paper-1") => Trajectory::paper_i(),
                Some("paper-2") => Trajectory::paper_ii(),
                Some("paper-3") => Trajectory::paper_iii(),
                Some(other) => {
                    return Err(invalid(
                        field("preset"),
                        format!("unknown preset {other:?}; known: paper-1, paper-2, paper-3"),
                    ));
                }
                None => Trajectory {
                    name: t
                        .name
                        .clone()
                        .ok_or_else(|| invalid(field("name"), "required without a preset"))?,
                    h0: t
                        .h0
                        .ok_or_else(|| invalid(field("h0"), "required without a preset"))?,
                    v0: 0.0,
                    segments: vec![],
                },
            };
            if let Some(n) = &t.name {
                traj.name = n.clone();
            }
            if let Some(h0) = t.h0 {
                traj.h0 = h0;
            }
            if let Some(v0) = t.v0 {
                traj.v0 = v0;
            }
            if let Some(s) = &t.segments {
                traj.segments = s.clone();
            }
            if traj.name.is_empty()
                || traj.name.len() > MAX_NAME
                || !traj
                    .name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
            {
                return Err(invalid(
                    field("name"),
                    format!(
                        "use 1 to {MAX_NAME} letters, digits, '-' and '_' (it names output files)"
                    ),
                ));
            }
            traj.validate(dt).map_err(|e| match e {
                kestrel_ins::InsError::InvalidParameter { name, reason } => {
                    invalid(field(name), reason)
                }
                other => invalid(field("segments"), other.to_string()),
            })?;
            let (lo, hi, vmax) = traj.envelope(r.duration);
            if lo.is_nan() || lo <= -EARTH_RADIUS {
                return Err(invalid(
                    field("segments"),
                    format!("the trajectory descends to {lo:e} m, below the Earth's centre"),
                ));
            }
            if hi.is_nan() || vmax.is_nan() || hi > MAX_HEIGHT || vmax > MAX_SPEED {
                return Err(invalid(
                    field("segments"),
                    format!(
                        "the trajectory reaches {hi:e} m at up to {vmax:e} m/s; the vertical-channel model covers heights up to {MAX_HEIGHT:e} m and speeds up to {MAX_SPEED:e} m/s"
                    ),
                ));
            }
            trajectories.push(traj);
        }
        let mut names: Vec<&str> = trajectories.iter().map(|t| t.name.as_str()).collect();
        names.sort_unstable();
        if names.windows(2).any(|w| w[0] == w[1]) {
            return Err(invalid("trajectory", "trajectory names must be unique"));
        }
        let sensors = self.sensors(kinds, bdt, r.duration)?;
        let variants = self.variants(&sensors, gains, bdt, baro_epochs)?;
        let nis_sensor = sensors.iter().position(|s| s.kind() == "gps");
        let paper = PaperSensors::find(&sensors, bdt);
        Ok(Resolved {
            scenario: self.clone(),
            sensors,
            nis_sensor,
            paper,
            gains,
            variants,
            form,
            trajectories,
            ins_per_baro,
            baro_epochs,
        })
    }
}

/// Where sensor `index` is declared, for error messages: `sensor[index]`.
pub fn sensor_field(index: usize) -> String {
    format!("sensor[{index}]")
}

impl PaperSensors {
    /// The paper's sensors among `sensors`, if they are there (see [`Resolved::paper`]);
    /// `dt` is the filter step.
    fn find(sensors: &[SensorRef], dt: f64) -> Option<Self> {
        let named = |name: &str, kind: &str| {
            sensors
                .iter()
                .position(|s| s.name() == name && s.kind() == kind)
        };
        let (baro_index, gps_index) = (named("baro", "baro")?, named("gps", "gps")?);
        let (b, g) = (sensors[baro_index].common(), sensors[gps_index].common());
        let Bias::GaussMarkov {
            tau,
            driving_sigma,
            initial_sigma,
        } = b.bias
        else {
            return None;
        };
        let baro = Barometer {
            noise_sigma: b.noise_sigma,
            bias_tau: tau,
            bias_driving_sigma: driving_sigma,
            bias_initial_sigma: initial_sigma,
            scale_sigma: b.scale_sigma?,
        };
        // The paper's baro reads at every filter step from the start; its GPS has no error
        // state.
        let every_step = kestrel_ins::aiding::schedule(b, dt).ok()? == (0, 1);
        (every_step && g.bias == Bias::None && g.scale_sigma.is_none()).then_some(())?;
        Some(Self {
            baro,
            gps: Gps {
                noise_sigma: g.noise_sigma,
            },
            baro_index,
            gps_index,
            gps_schedule: kestrel_ins::aiding::schedule(g, dt).ok()?,
        })
    }

    /// Whether a GPS fix is taken at filter epoch `j`.
    pub fn gps_fix(&self, j: usize) -> bool {
        let (first, every) = self.gps_schedule;
        j >= first && (j - first).is_multiple_of(every)
    }
}

fn check_name(field: &str, name: &str) -> Result<(), ScenarioError> {
    if name.is_empty()
        || name.len() > MAX_NAME
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(invalid(
            field,
            format!(
                "use 1 to {MAX_NAME} letters, digits, '-' and '_' (it names outputs), got {name:?}"
            ),
        ));
    }
    Ok(())
}

impl Scenario {
    /// The study's sensors: `baro`, `gps`, then the `[[sensor]]` tables, each with its
    /// outages and faults.
    fn sensors(
        &self,
        kinds: &Kinds,
        dt: f64,
        duration: f64,
    ) -> Result<Vec<SensorRef>, ScenarioError> {
        if self.sensor.is_empty() {
            return Err(invalid(
                "sensor",
                "declare at least one [[sensor]] (without any, the scenario has the paper's baro and gps)",
            ));
        }
        let mut names: Vec<String> = Vec::new();
        for (i, t) in self.sensor.iter().enumerate() {
            let field = format!("sensor[{i}].name");
            check_name(&field, &t.name)?;
            if names.contains(&t.name) {
                return Err(invalid(
                    &field,
                    format!("{:?} is declared twice; names are unique", t.name),
                ));
            }
            names.push(t.name.clone());
        }
        let index = |field: String, name: &str| {
            names.iter().position(|n| n == name).ok_or_else(|| {
                invalid(
                    field,
                    format!("no sensor {name:?}; the sensors are {}", names.join(", ")),
                )
            })
        };
        let mut outages = vec![Vec::new(); names.len()];
        for (i, o) in self.outage.iter().enumerate() {
            let k = index(format!("outage[{i}].sensor"), &o.sensor)?;
            if !(o.start.is_finite() && o.end.is_finite() && o.start < o.end) {
                return Err(invalid(
                    format!("outage[{i}]"),
                    format!("need finite start < end, got [{:?}, {:?})", o.start, o.end),
                ));
            }
            outages[k].push([o.start, o.end]);
        }
        let mut faults = vec![Vec::new(); names.len()];
        for (i, f) in self.fault.iter().enumerate() {
            let k = index(format!("fault[{i}].sensor"), &f.sensor)?;
            let fault = f
                .fault()
                .map_err(|(key, m)| invalid(format!("fault[{i}].{key}"), m))?;
            faults[k].push(fault);
        }
        let mut out: Vec<SensorRef> = Vec::with_capacity(self.sensor.len());
        for (k, t) in self.sensor.iter().enumerate() {
            let s = sensors::build(
                kinds,
                t,
                std::mem::take(&mut outages[k]),
                std::mem::take(&mut faults[k]),
            )
            .map_err(|(key, m)| {
                let field = if key.is_empty() {
                    format!("sensor[{k}]")
                } else {
                    format!("sensor[{k}].{key}")
                };
                invalid(field, format!("({}) {m}", names[k]))
            })?;
            out.push(Arc::from(s));
        }
        for (k, s) in out.iter().enumerate() {
            let c: &SensorCommon = s.common();
            let named = |name: &str| format!("{}.{name}", sensor_field(k));
            c.validate().map_err(|e| match e {
                kestrel_ins::InsError::InvalidParameter { name, reason } => {
                    invalid(named(name), reason)
                }
                other => invalid(sensor_field(k), other.to_string()),
            })?;
            kestrel_ins::aiding::schedule(c, dt).map_err(|e| match e {
                kestrel_ins::InsError::InvalidParameter { name, reason } => {
                    invalid(named(name), reason)
                }
                other => invalid(sensor_field(k), other.to_string()),
            })?;
            if !(c.first >= 0.0 && c.first <= duration) {
                return Err(invalid(
                    named("first"),
                    format!("must be in [0, run.duration], got {:?}", c.first),
                ));
            }
        }
        Ok(out)
    }

    /// The variants of `run.variants`, presets or declared, with their assembled models (`dt`
    /// the filter interval, `epochs` its count per run).
    fn variants(
        &self,
        sensors: &[SensorRef],
        gains: LoopGains,
        dt: f64,
        epochs: usize,
    ) -> Result<Vec<ResolvedVariant>, ScenarioError> {
        let r = &self.run;
        if r.variants.is_empty() {
            return Err(invalid("run.variants", "name at least one variant"));
        }
        for (k, v) in self.variant.iter().enumerate() {
            let field = format!("variant[{k}].name");
            check_name(&field, &v.name)?;
            if self.variant[..k].iter().any(|w| w.name == v.name) {
                return Err(invalid(field, format!("{:?} is declared twice", v.name)));
            }
        }
        let i = &self.initial;
        let mut out = Vec::new();
        for (n, id) in r.variants.iter().enumerate() {
            if r.variants[..n].contains(id) {
                return Err(invalid(
                    format!("run.variants[{n}]"),
                    format!("{id:?} is listed twice"),
                ));
            }
            // A declared variant first (it may replace a preset of its name), then a preset.
            // Either is the paper's variant only if its specification is the preset's.
            let (spec, at) = match self.variant.iter().position(|v| &v.name == id) {
                Some(k) => (self.variant[k].clone(), format!("variant[{k}]")),
                None => match Variant::from_id(id) {
                    Some(p) => (p.spec(), format!("run.variants[{n}]")),
                    None => {
                        let declared: Vec<&str> =
                            self.variant.iter().map(|v| v.name.as_str()).collect();
                        let known: Vec<&str> = declared
                            .iter()
                            .copied()
                            .chain(
                                Variant::ALL
                                    .iter()
                                    .map(|v| v.id())
                                    .filter(|p| !declared.contains(p)),
                            )
                            .collect();
                        return Err(invalid(
                            format!("run.variants[{n}]"),
                            format!("unknown variant {id:?}; known: {}", known.join(", ")),
                        ));
                    }
                },
            };
            let preset = Variant::from_id(id).filter(|p| p.spec() == spec);
            let declared = at.starts_with("variant[");
            let find = |field: String, name: &str| {
                sensors
                    .iter()
                    .position(|s| s.name() == name)
                    .ok_or_else(|| {
                        let names: Vec<&str> = sensors.iter().map(|s| s.name()).collect();
                        invalid(
                            field,
                            format!("no sensor {name:?}; the sensors are {}", names.join(", ")),
                        )
                    })
            };
            let mut measured = Vec::new();
            for (m, name) in spec.sensors.iter().enumerate() {
                let field = if declared {
                    format!("{at}.sensors[{m}]")
                } else {
                    at.clone()
                };
                let k = find(field.clone(), name)?;
                if measured.contains(&k) {
                    return Err(invalid(field, format!("{name:?} is listed twice")));
                }
                let noise = sensors[k].common().noise_sigma;
                kestrel_core::check::positive_sigma(noise).map_err(|_| {
                    invalid(
                        format!("{}.noise_sigma", sensor_field(k)),
                        format!("{id} measures {name}: a filter's update needs a noise sigma > 0 whose square does not underflow, got {noise:?}"),
                    )
                })?;
                measured.push(k);
            }
            let input = match spec.mechanization {
                Mechanization::Conventional => None,
                Mechanization::Proposed | Mechanization::Loop => {
                    let field = if declared {
                        format!("{at}.input")
                    } else {
                        at.clone()
                    };
                    let k = find(field.clone(), &spec.input)?;
                    if sensors[k].kind() != "baro" {
                        return Err(invalid(
                            field,
                            format!(
                                "the loop's input must be a barometer (kind baro); {} is {}",
                                spec.input,
                                sensors[k].kind()
                            ),
                        ));
                    }
                    if measured.contains(&k) {
                        return Err(invalid(
                            field,
                            format!(
                                "{} feeds the loop; measuring it too would use its readings twice",
                                spec.input
                            ),
                        ));
                    }
                    // The proposed filter's loop models (eq. 7, or the sampled loop) take a fresh
                    // baro comparison every epoch from the start. Through an outage of its input
                    // the loop holds its last baro error (`mechanization::damping`), driving its
                    // compensator with a stale one, and before the first reading it runs open; the
                    // estimate and covariance would be wrong there without a sign. The loop alone
                    // may fly either.
                    if spec.mechanization == Mechanization::Proposed {
                        let first = sensors[k].common().first;
                        // Only an outage that removes a reading at an epoch of the run
                        // (`t_j = j Δt`, the times the sensors are simulated at) matters.
                        let drops = |o: &OutageSpec| {
                            (0..=epochs)
                                .map(|j| j as f64 * dt)
                                .any(|t| o.start <= t && t < o.end)
                        };
                        let gap = match self
                            .outage
                            .iter()
                            .position(|o| o.sensor == spec.input && drops(o))
                        {
                            Some(i) => Some((
                                format!("outage[{i}]"),
                                "holds its last baro error through the outage".to_string(),
                            )),
                            None => (first > 0.0).then(|| {
                                (
                                    format!("{}.first", sensor_field(k)),
                                    format!("runs open (no baro error) until its first reading at {first:?} s"),
                                )
                            }),
                        };
                        if let Some((field, what)) = gap {
                            return Err(invalid(
                                field,
                                format!(
                                    "{} feeds the loop of {id}, which {what}; the proposed filter models a loop that compares at every epoch from the start, so its estimate would be wrong there (the loop alone, mechanization \"loop\", may fly it)",
                                    spec.input
                                ),
                            ));
                        }
                    }
                    let rate = sensors[k].common().rate_hz;
                    if self.loop_.model == LoopModel::Sampled
                        && (rate - self.rates.filter_hz).abs() > 1e-9 * self.rates.filter_hz
                    {
                        return Err(invalid(
                            "loop.model",
                            format!(
                                "the sampled loop model needs a baro sample at every filter epoch: {} reads at {rate:?} Hz, rates.filter_hz is {:?} Hz",
                                spec.input, self.rates.filter_hz
                            ),
                        ));
                    }
                    Some(k)
                }
            };
            if spec.mechanization == Mechanization::Loop && !measured.is_empty() {
                return Err(invalid(
                    format!("{at}.sensors"),
                    "the loop alone has no filter to measure sensors",
                ));
            }
            if spec.mechanization != Mechanization::Loop && measured.is_empty() {
                return Err(invalid(
                    format!("{at}.sensors"),
                    "a filter needs at least one measured sensor",
                ));
            }
            let gate = spec
                .gate
                .map(|p| {
                    kestrel_filter::Gate::chi_square(1, p).map_err(|e| {
                        invalid(
                            format!("{at}.gate"),
                            format!("an acceptance probability in (0, 1): {e}"),
                        )
                    })
                })
                .transpose()?;
            let with: Vec<(usize, &dyn AidingSensor)> =
                measured.iter().map(|&k| (k, &*sensors[k])).collect();
            let mut fields = match spec.mechanization {
                Mechanization::Conventional => {
                    vec!["accel.noise_sigma, initial.*, rates.filter_hz".to_string()]
                }
                _ => vec![
                    "loop.time_constant or loop.gains, accel.*, initial.*, rates.filter_hz"
                        .to_string(),
                ],
            };
            fields.extend(
                input
                    .iter()
                    .chain(&measured)
                    .map(|&k| format!("{}.*", sensor_field(k))),
            );
            let fields = fields.join(", ");
            let model = match spec.mechanization {
                Mechanization::Loop => None,
                Mechanization::Conventional => Some(Assembled::conventional(
                    &CorePrior {
                        height: i.height_sigma.powi(2),
                        velocity: i.velocity_sigma.powi(2),
                        compensator: 0.0,
                        q_accel: self.accel.q(),
                    },
                    &with,
                    dt,
                )),
                Mechanization::Proposed => input.map(|k| {
                    Assembled::proposed(
                        &CorePrior {
                            height: i.height_sigma.powi(2),
                            velocity: i.velocity_sigma.powi(2),
                            compensator: if gains.k3 == 0.0 {
                                0.0
                            } else {
                                i.compensator_sigma.powi(2)
                            } + self.accel.bias_sigma.powi(2),
                            q_accel: self.accel.q(),
                        },
                        gains,
                        (k, &*sensors[k]),
                        &with,
                        dt,
                        (self.loop_.model == LoopModel::Sampled).then_some(self.run.baro_hold),
                    )
                }),
            }
            .transpose()
            .map_err(|e| {
                invalid(
                    at.clone(),
                    format!("{id}: the filter's model cannot be built: {e} (fed by {fields})"),
                )
            })?;
            out.push(ResolvedVariant {
                spec,
                preset,
                sensors: measured,
                input,
                model,
                gate,
                fields,
            });
        }
        Ok(out)
    }
}
