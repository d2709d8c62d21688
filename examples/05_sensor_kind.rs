//! A new aiding-sensor kind in your own crate, used from a scenario file: a static-pressure
//! port read through the ISA troposphere instead of a barometric altimeter's height.
//!
//! The kind is the `StaticPressure` type, its `AidingSensor` impl and its builder (the lines
//! between the two `---` markers); registering it is one `Kinds::with` call. kestrel derives
//! its error states (bias, scale factor), its measurement row and its simulator, runs it in
//! the conventional filter of the paper's Monte Carlo, and `kestrel_testkit::sensor` checks it.
//!
//! Run: `cargo run --release --example 05_sensor_kind`

use kestrel::ins::aiding::{AidingSensor, Kinematics, SensorCommon};
use kestrel::vertical::Scenario;
use kestrel::vertical::reproduce::simulate;
use kestrel::vertical::sensors::{Kinds, Table};

// --- the sensor kind
/// Static pressure `p(h) = p0 (1 - L h / T0)^(g M / R L)` (ISA troposphere), Pa.
#[derive(Debug, Clone)]
struct StaticPressure {
    common: SensorCommon,
    p0: f64,
}

const T0: f64 = 288.15; // K
const L: f64 = 0.0065; // K/m
const EXPONENT: f64 = 5.255_88; // g M / (R L)

impl AidingSensor for StaticPressure {
    fn common(&self) -> &SensorCommon {
        &self.common
    }
    fn kind(&self) -> &'static str {
        "static-pressure"
    }
    fn quantity(&self, at: &Kinematics) -> f64 {
        self.p0 * (1.0 - L * at.h / T0).powf(EXPONENT)
    }
    fn jacobian(&self, at: &Kinematics) -> [f64; 2] {
        let dp_dh = -self.p0 * EXPONENT * L / T0 * (1.0 - L * at.h / T0).powf(EXPONENT - 1.0);
        [dp_dh, 0.0]
    }
    fn noiseless(&self) -> Box<dyn AidingSensor> {
        Box::new(Self {
            common: self.common.noiseless(),
            ..self.clone()
        })
    }
}

/// Its own scenario key: `sea_level_pressure`, Pa (default 101 325).
fn build(common: SensorCommon, mut keys: Table) -> Result<Box<dyn AidingSensor>, (String, String)> {
    let p0 = match keys.remove("sea_level_pressure") {
        Some(v) => v
            .as_float()
            .ok_or(("sea_level_pressure".into(), "a number, Pa".into()))?,
        None => 101_325.0,
    };
    match keys.keys().next() {
        Some(k) => Err((k.clone(), "unknown key".into())),
        None => Ok(Box::new(StaticPressure { common, p0 })),
    }
}
// ---

const SCENARIO: &str = r#"
[run]
runs = 50
variants = ["conventional-feedback", "conventional-pressure"]

# The paper's barometer and GPS (a scenario that declares sensors declares all it uses).
[[sensor]]
name = "baro"
kind = "baro"
rate_hz = 10.0
noise_sigma = 3.0
bias = { model = "gauss-markov", tau = 100.0, driving_sigma = 0.01, initial_sigma = 10.0 }
scale_sigma = 0.01

[[sensor]]
name = "gps"
kind = "gps"
rate_hz = 1.0
noise_sigma = 15.0

[[sensor]]
name = "pressure"
kind = "static-pressure"
rate_hz = 10.0
noise_sigma = 30.0                # Pa (about 2.6 m at 1000 m)
bias = { model = "gauss-markov", tau = 100.0, driving_sigma = 0.1, initial_sigma = 100.0 }
sea_level_pressure = 101325.0

[[variant]]
name = "conventional-pressure"
mechanization = "conventional"
compensation = "feedback"
sensors = ["pressure", "gps"]
"#;

fn main() {
    let kinds = Kinds::default().with("static-pressure", build);
    let resolved = Scenario::from_toml(SCENARIO)
        .and_then(|s| s.resolve_with(&kinds))
        .unwrap_or_else(|e| panic!("scenario: {e}"));
    // What your CI would check of the kind (kestrel_testkit::sensor).
    let sensor = &*resolved.sensors[2];
    let at = Kinematics {
        t: 0.0,
        h: 1000.0,
        v: 0.0,
    };
    kestrel_testkit::sensor::check_sensor_jacobian(sensor, &[at]).expect("row");
    kestrel_testkit::sensor::check_sensor_statistics(sensor, at, 0.1, 1000, 4000, 1)
        .expect("simulator");
    let core = kestrel_testkit::sensor::Core::paper();
    let steps: Vec<_> = (0..300)
        .map(|k| kestrel_testkit::conformance::Step {
            dt: 0.1,
            z: Some(nalgebra::Vector1::new(((k % 7) as f64 - 3.0) * 10.0)),
        })
        .collect();
    kestrel_testkit::sensor::check_sensor_forms::<f32>(sensor, &at, core, &steps).expect("f32");
    kestrel_testkit::sensor::check_sensor_forms::<f64>(sensor, &at, core, &steps).expect("f64");
    let form = kestrel::filter::FormKind::Joseph;
    kestrel_testkit::sensor::check_sensor_consistency(sensor, &at, core, 0.1, form, 300, 60, 2)
        .expect("consistency");
    let results = simulate(&resolved, 0, |_, _, _| {}).expect("study");
    println!(
        "| trajectory | variant | altitude RMS 0-90 s [m] | 300-600 s [m] |\n|---|---|---|---|"
    );
    for r in &results {
        for v in &resolved.variants {
            let w = |i| {
                r.summary
                    .window(v.id(), "altitude", i)
                    .map_or(f64::NAN, |w| w.rms)
            };
            println!("| {} | {} | {:.2} | {:.2} |", r.name, v.id(), w(0), w(1));
        }
    }
}
