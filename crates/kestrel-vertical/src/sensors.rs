//! The study's aiding sensors: the `[[sensor]]` tables of any registered kind, and the
//! `[[outage]]` and `[[fault]]` events that apply to any of them by name. A scenario without
//! `[[sensor]]` tables has the paper's two ([`SensorSpec::paper`]): the barometer `baro` and
//! the GPS `gps`; a scenario with any declares all of its sensors.
//!
//! A `[[sensor]]` table ([`SensorSpec`]) has the keys every sensor shares — `name`, `kind`,
//! `rate_hz`, `first`, `noise_sigma`, `bias`, `scale_sigma`
//! ([`kestrel_ins::aiding::SensorCommon`]) — and its kind's own keys, which the kind's
//! builder reads (unknown keys are errors either way). A user's crate adds a kind with [`Kinds::with`] and resolves its scenarios with
//! [`crate::Scenario::resolve_with`]; no fork.

use std::collections::BTreeMap;
use std::sync::Arc;

use kestrel_ins::aiding::baro::BaroSensor;
use kestrel_ins::aiding::gps::GpsSensor;
use kestrel_ins::aiding::radar::{RadarAltimeter, Terrain};
use kestrel_ins::aiding::velocity::VelocitySensor;
use kestrel_ins::aiding::{AidingSensor, Bias, Fault, SensorCommon};
use kestrel_ins::sensors::{Barometer, Gps};
use serde::{Deserialize, Serialize};

/// A kind's builder: the shared parameters and the table's remaining (kind-specific) keys.
/// An error is `(key, message)`.
pub type Build = fn(SensorCommon, toml::Table) -> Result<Box<dyn AidingSensor>, (String, String)>;

/// The sensor kinds a scenario may name.
#[derive(Clone)]
pub struct Kinds {
    kinds: BTreeMap<&'static str, Build>,
}

impl std::fmt::Debug for Kinds {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.kinds.keys()).finish()
    }
}

/// Deserialises a kind's own keys into `T` (a struct with `deny_unknown_fields`), naming the
/// key at fault.
///
/// # Errors
///
/// `(key, message)` from the TOML deserialiser.
pub fn kind_keys<T: serde::de::DeserializeOwned>(
    extra: toml::Table,
) -> Result<T, (String, String)> {
    T::deserialize(toml::Value::Table(extra)).map_err(|e| {
        let m = e.message().to_string();
        ("".to_string(), m)
    })
}

fn no_keys(extra: &toml::Table) -> Result<(), (String, String)> {
    match extra.keys().next() {
        Some(k) => Err((k.clone(), "unknown key for this kind".into())),
        None => Ok(()),
    }
}

/// The radar altimeter's own keys.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RadarKeys {
    /// `(t, elevation)` points of the terrain under the flight path.
    terrain: Vec<[f64; 2]>,
    /// The highest height above ground it reads at, m.
    max_height: f64,
}

impl Default for Kinds {
    /// The built-in kinds: `baro`, `gps`, `radar-altimeter`, `vertical-velocity`.
    fn default() -> Self {
        let mut k = Self {
            kinds: BTreeMap::new(),
        };
        k.kinds.insert("baro", |common, extra| {
            no_keys(&extra)?;
            Ok(Box::new(BaroSensor { common }))
        });
        k.kinds.insert("gps", |common, extra| {
            no_keys(&extra)?;
            Ok(Box::new(GpsSensor { common }))
        });
        k.kinds.insert("vertical-velocity", |common, extra| {
            no_keys(&extra)?;
            Ok(Box::new(VelocitySensor { common }))
        });
        k.kinds.insert("radar-altimeter", |common, extra| {
            let keys: RadarKeys = kind_keys(extra)?;
            let terrain =
                Terrain::new(keys.terrain).map_err(|e| ("terrain".into(), e.to_string()))?;
            if !(keys.max_height.is_finite() && keys.max_height > 0.0) {
                return Err(("max_height".into(), "must be positive and finite".into()));
            }
            Ok(Box::new(RadarAltimeter {
                common,
                terrain,
                max_height: keys.max_height,
            }))
        });
        k
    }
}

impl Kinds {
    /// These kinds and `kind`, built by `build` (replacing a kind of that name).
    pub fn with(mut self, kind: &'static str, build: Build) -> Self {
        self.kinds.insert(kind, build);
        self
    }

    /// The kinds' names.
    pub fn names(&self) -> Vec<&'static str> {
        self.kinds.keys().copied().collect()
    }

    pub(crate) fn get(&self, kind: &str) -> Option<Build> {
        self.kinds.get(kind).copied()
    }
}

/// A `[[sensor]]` table: the keys every sensor shares ([`SensorCommon`]) and its kind's own
/// keys (`extra`, read by the kind's builder, which refuses any it does not know).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorSpec {
    /// Unique name (it names the sensor's states, statistics and outputs).
    pub name: String,
    /// Kind, one of [`Kinds::names`].
    pub kind: String,
    /// Reading rate, Hz (it divides `rates.filter_hz`).
    pub rate_hz: f64,
    /// Time of the first reading, s (a whole number of filter intervals).
    #[serde(default)]
    pub first: f64,
    /// White noise, 1σ per reading, in the sensor's unit.
    pub noise_sigma: f64,
    /// Bias model.
    #[serde(default)]
    pub bias: Bias,
    /// Scale-factor error, 1σ (none: no scale-factor state).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale_sigma: Option<f64>,
    /// The kind's own keys.
    #[serde(flatten)]
    pub extra: Table,
}

impl SensorSpec {
    /// The table of a sensor with the shared parameters `c` of kind `kind` and no keys of
    /// its own (outages and faults are `[[outage]]` and `[[fault]]` tables, not kept here).
    pub fn of(kind: &str, c: &SensorCommon) -> Self {
        Self {
            name: c.name.clone(),
            kind: kind.into(),
            rate_hz: c.rate_hz,
            first: c.first,
            noise_sigma: c.noise_sigma,
            bias: c.bias,
            scale_sigma: c.scale_sigma,
            extra: Table::new(),
        }
    }

    /// The paper's two sensors (table 1): the barometer `baro` at 10 Hz with its first-order
    /// Gauss-Markov bias and scale factor (eq. 2), and the GPS `gps` at 1 Hz from `t = 0`.
    pub fn paper() -> Vec<Self> {
        vec![
            Self::of(
                "baro",
                &BaroSensor::from_paper("baro", &Barometer::paper(), 10.0).common,
            ),
            Self::of(
                "gps",
                &GpsSensor::from_paper("gps", &Gps::paper(), 1.0, 0.0).common,
            ),
        ]
    }
}

/// An `[[outage]]`: the sensor delivers nothing in `[start, end)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutageSpec {
    /// The sensor's name.
    pub sensor: String,
    /// Start, s.
    pub start: f64,
    /// End, s.
    pub end: f64,
}

/// A `[[fault]]`: a spike (`at`, `size`) or a step (`start`, `end`, `size`) added to a
/// sensor's readings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// The sensor's name.
    pub sensor: String,
    /// `spike` or `step`.
    pub kind: String,
    /// A spike's time, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at: Option<f64>,
    /// A step's start, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
    /// A step's end, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end: Option<f64>,
    /// Size, in the sensor's unit.
    pub size: f64,
}

impl FaultSpec {
    /// The fault, or what is missing.
    pub(crate) fn fault(&self) -> Result<Fault, (&'static str, String)> {
        match (self.kind.as_str(), self.at, self.start, self.end) {
            ("spike", Some(at), None, None) => Ok(Fault::Spike {
                at,
                size: self.size,
            }),
            ("step", None, Some(start), Some(end)) => Ok(Fault::Step {
                start,
                end,
                size: self.size,
            }),
            ("spike", ..) => Err(("at", "a spike takes `at` and `size` only".into())),
            ("step", ..) => Err(("start", "a step takes `start`, `end` and `size`".into())),
            (other, ..) => Err((
                "kind",
                format!("unknown fault kind {other:?}; known: spike, step"),
            )),
        }
    }
}

/// Builds the sensor of one `[[sensor]]` table with `kinds`; errors are `(key, message)`.
pub(crate) fn build(
    kinds: &Kinds,
    spec: &SensorSpec,
    outages: Vec<[f64; 2]>,
    faults: Vec<Fault>,
) -> Result<Box<dyn AidingSensor>, (String, String)> {
    let build = kinds.get(&spec.kind).ok_or_else(|| {
        (
            "kind".to_string(),
            format!(
                "unknown sensor kind {:?}; known: {}",
                spec.kind,
                kinds.names().join(", ")
            ),
        )
    })?;
    build(
        SensorCommon {
            name: spec.name.clone(),
            rate_hz: spec.rate_hz,
            first: spec.first,
            noise_sigma: spec.noise_sigma,
            bias: spec.bias,
            scale_sigma: spec.scale_sigma,
            outages,
            faults,
        },
        spec.extra.clone(),
    )
}

/// The TOML table a kind's builder reads (the `toml` kestrel is built with).
pub use toml::Table;

/// The shared handle of a sensor.
pub type SensorRef = Arc<dyn AidingSensor>;
