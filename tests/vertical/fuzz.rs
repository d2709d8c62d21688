//! The scenario fuzz suite: the embedded default scenario, mutated — extreme magnitudes,
//! NaN and infinities, negatives, zeros, deleted and duplicated keys, wrong types, raw byte
//! damage — then parsed, validated and, when valid and small enough, simulated (2 runs,
//! at most 20 s). Whatever the input: no panic, and either a typed error that names a field
//! (a parse error names a key or a line), or a simulation whose every summary figure is
//! finite or listed by `report::non_finite` (which flags it in summary.md and makes the
//! CLI exit 1). Case counts come from `PROPTEST_CASES`; the README's soak command runs more.

use kestrel::vertical::Scenario;
use kestrel::vertical::report::non_finite;
use kestrel::vertical::reproduce::{ReproduceError, simulate};
use kestrel::vertical::scenario::{PAPER_TOML, ScenarioError};
use proptest::prelude::*;

/// Every numeric key of the default scenario, as (table, key); array tables are addressed by
/// index (`sensor[0]`, the baro, and `sensor[1]`, the GPS) and a table inside one by a dot.
const KEYS: &[(&str, &str)] = &[
    ("run", "runs"),
    ("run", "seed"),
    ("run", "duration"),
    ("rates", "ins_hz"),
    ("rates", "filter_hz"),
    ("loop", "time_constant"),
    ("sensor[0]", "noise_sigma"),
    ("sensor[0]", "rate_hz"),
    ("sensor[0].bias", "tau"),
    ("sensor[0].bias", "driving_sigma"),
    ("sensor[0].bias", "initial_sigma"),
    ("sensor[0]", "scale_sigma"),
    ("sensor[1]", "noise_sigma"),
    ("sensor[1]", "rate_hz"),
    ("sensor[1]", "first"),
    ("accel", "noise_sigma"),
    ("accel", "bias_sigma"),
    ("initial", "height_sigma"),
    ("initial", "velocity_sigma"),
    ("initial", "compensator_sigma"),
];

/// Values a hostile user types.
fn hostile_value() -> impl Strategy<Value = toml::Value> {
    let floats = prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-0.0),
        Just(-1.0),
        Just(1e-300),
        Just(1e300),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        Just(5e-324),
        Just(1e15),
        (-30.0f64..30.0).prop_map(|e| 10f64.powf(e)),
        (-30.0f64..30.0).prop_map(|e| -(10f64.powf(e))),
    ]
    .prop_map(toml::Value::Float);
    prop_oneof![
        12 => floats,
        1 => prop_oneof![Just(0i64), Just(-1), Just(1), Just(i64::MAX), Just(i64::MIN), Just(7)].prop_map(toml::Value::Integer),
        1 => Just(toml::Value::String("three".into())),
        1 => Just(toml::Value::Boolean(true)),
        1 => Just(toml::Value::Array(vec![toml::Value::Float(1.0)])),
    ]
}

/// One mutation of the scenario document.
#[derive(Debug, Clone)]
enum Mutation {
    Set(usize, toml::Value),
    Delete(usize),
    /// A trajectory with hostile segments.
    Segments(f64, f64, f64),
    /// A loop given by gains.
    Gains(f64, f64, f64),
    /// A key written twice (a TOML error).
    Duplicate(usize),
    /// A byte of the text overwritten.
    Byte(usize, u8),
    /// Windows.
    Windows(f64, f64),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let key = 0..KEYS.len();
    let num = prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(-1.0),
        Just(0.0),
        Just(1e300),
        Just(1e-300),
        (-3.0f64..3.0).prop_map(|e| 10f64.powf(e)),
    ];
    prop_oneof![
        8 => (key.clone(), hostile_value()).prop_map(|(k, v)| Mutation::Set(k, v)),
        1 => key.clone().prop_map(Mutation::Delete),
        2 => (num.clone(), num.clone(), num.clone()).prop_map(|(a, b, c)| Mutation::Segments(a, b, c)),
        1 => (num.clone(), num.clone(), num.clone()).prop_map(|(a, b, c)| Mutation::Gains(a, b, c)),
        1 => key.prop_map(Mutation::Duplicate),
        2 => (0usize..PAPER_TOML.len(), any::<u8>()).prop_map(|(i, b)| Mutation::Byte(i, b)),
        1 => (num.clone(), num).prop_map(|(a, b)| Mutation::Windows(a, b)),
    ]
}

/// The table at `path` of `doc` (`run`, `sensor[0]`, `sensor[0].bias`), if there is one.
fn table_mut<'a>(doc: &'a mut toml::Table, path: &str) -> Option<&'a mut toml::Table> {
    let mut t = doc;
    for part in path.split('.') {
        let v = match part.split_once('[') {
            Some((name, index)) => {
                let i: usize = index.trim_end_matches(']').parse().ok()?;
                t.get_mut(name)?.as_array_mut()?.get_mut(i)?
            }
            None => t.get_mut(part)?,
        };
        t = v.as_table_mut()?;
    }
    Some(t)
}

/// The mutated scenario as bytes (the raw mutations may make it invalid UTF-8 or TOML).
fn apply(mutations: &[Mutation]) -> Vec<u8> {
    let mut doc: toml::Table = PAPER_TOML.parse().expect("the default scenario parses");
    let mut raw: Vec<(usize, u8)> = Vec::new();
    let mut dup = None;
    for m in mutations {
        match m {
            Mutation::Set(k, v) => {
                let (t, key) = KEYS[*k];
                if let Some(table) = table_mut(&mut doc, t) {
                    table.insert(key.into(), v.clone());
                }
            }
            Mutation::Delete(k) => {
                let (t, key) = KEYS[*k];
                if let Some(table) = table_mut(&mut doc, t) {
                    table.remove(key);
                }
            }
            Mutation::Segments(h0, d, a) => {
                let seg = toml::Table::from_iter([
                    ("duration".to_string(), toml::Value::Float(*d)),
                    ("accel".to_string(), toml::Value::Float(*a)),
                ]);
                let traj = toml::Table::from_iter([
                    ("name".to_string(), toml::Value::String("fuzz".into())),
                    ("h0".to_string(), toml::Value::Float(*h0)),
                    (
                        "segments".to_string(),
                        toml::Value::Array(vec![toml::Value::Table(seg)]),
                    ),
                ]);
                doc.insert(
                    "trajectory".into(),
                    toml::Value::Array(vec![toml::Value::Table(traj)]),
                );
            }
            Mutation::Gains(a, b, c) => {
                if let Some(t) = doc.get_mut("loop").and_then(|t| t.as_table_mut()) {
                    t.insert(
                        "gains".into(),
                        toml::Value::Array(vec![
                            toml::Value::Float(*a),
                            toml::Value::Float(*b),
                            toml::Value::Float(*c),
                        ]),
                    );
                }
            }
            Mutation::Windows(a, b) => {
                if let Some(t) = doc.get_mut("run").and_then(|t| t.as_table_mut()) {
                    t.insert(
                        "windows".into(),
                        toml::Value::Array(vec![toml::Value::Array(vec![
                            toml::Value::Float(*a),
                            toml::Value::Float(*b),
                        ])]),
                    );
                }
            }
            Mutation::Duplicate(k) => dup = Some(*k),
            Mutation::Byte(i, b) => raw.push((*i, *b)),
        }
    }
    let mut text = toml::to_string(&doc).expect("a table serialises");
    if let Some(k) = dup {
        let (t, key) = KEYS[k];
        text.push_str(&format!("\n[{t}]\n{key} = 1.0\n"));
    }
    let mut bytes = text.into_bytes();
    for (i, b) in raw {
        if !bytes.is_empty() {
            let n = bytes.len();
            bytes[i % n] = b;
        }
    }
    bytes
}

/// Whether an error message names a field: a dotted scenario path, a key, or a position.
fn names_something(message: &str) -> bool {
    KEYS.iter()
        .any(|(t, k)| message.contains(t) || message.contains(k))
        || [
            "trajectory",
            "windows",
            "variants",
            "form",
            "loop",
            "line",
            "column",
            "key",
        ]
        .iter()
        .any(|w| message.contains(w))
}

/// Whether a message shows its numbers readably: no run of more than 20 digits (`f64`'s
/// `Display` writes `1e-160` as 161 zeros and a one, and `f64::MAX` with 309 digits; 17
/// significant digits round-trip any `f64`).
fn readable(message: &str) -> bool {
    let mut run = 0;
    for c in message.chars() {
        run = if c.is_ascii_digit() { run + 1 } else { 0 };
        if run > 20 {
            return false;
        }
    }
    true
}

/// How far an input got.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    NotUtf8,
    ParseError,
    Invalid,
    /// Valid, but too large to simulate in the suite's budget.
    Skipped,
    Simulated,
    RunError,
}

/// The whole pipeline on one input; `Err` describes a broken promise.
fn check(bytes: &[u8]) -> Result<Outcome, String> {
    let Ok(text) = std::str::from_utf8(bytes) else {
        // The CLI reports the byte position; the library takes text.
        return Ok(Outcome::NotUtf8);
    };
    let sc = match Scenario::from_toml(text) {
        Ok(sc) => sc,
        Err(ScenarioError::Parse(m)) if names_something(&m) && m.len() < 4000 => {
            return Ok(Outcome::ParseError);
        }
        Err(e) => return Err(format!("parse error names nothing or is huge: {e}")),
    };
    let resolved = match sc.resolve() {
        Ok(r) => r,
        Err(e @ ScenarioError::Invalid { .. }) if !readable(&e.to_string()) => {
            return Err(format!("unreadable number in: {e}"));
        }
        Err(ScenarioError::Invalid { field, .. }) if !field.is_empty() => {
            return Ok(Outcome::Invalid);
        }
        Err(e) => return Err(format!("validation error names no field: {e:?}")),
    };
    // Bound the simulation: two runs of at most 20 s, skipped if still large.
    let mut small = resolved.scenario.clone();
    small.run.runs = 2;
    if small.run.duration > 20.0 {
        small.run.duration = 20.0;
        small.run.windows = vec![[0.0, 20.0]];
    }
    let Ok(small) = small.resolve() else {
        return Ok(Outcome::Skipped);
    };
    if small.footprint(1).work > 2e6 {
        return Ok(Outcome::Skipped);
    }
    match simulate(&small, 1, |_, _, _| {}) {
        Ok(results) => {
            let flagged = non_finite(&results);
            for r in &results {
                for w in &r.summary.window_stats {
                    let finite = w.rms.is_finite() && w.mean.is_finite();
                    let listed = flagged.iter().any(|f| f.contains(&w.variant));
                    if !finite && !listed {
                        return Err(format!("unflagged non-finite figure: {w:?}"));
                    }
                }
            }
            Ok(Outcome::Simulated)
        }
        Err(ReproduceError::TooLarge { fields, .. }) if !fields.is_empty() => Ok(Outcome::Skipped),
        Err(e) => {
            let m = e.to_string();
            if !readable(&m) {
                Err(format!("unreadable number in: {m}"))
            } else if names_something(&m) {
                Ok(Outcome::RunError)
            } else {
                Err(format!("run error names nothing: {m}"))
            }
        }
    }
}

proptest! {
    #[test]
    fn hostile_scenarios_never_panic_and_fail_by_name(mutations in proptest::collection::vec(mutation(), 1..4)) {
        let bytes = apply(&mutations);
        check(&bytes).map(|_| ()).map_err(|e| TestCaseError::fail(format!("{e}\n{}", String::from_utf8_lossy(&bytes))))?;
    }
}

/// The harness is not vacuous: benign mutations of every key reach the simulation.
#[test]
fn benign_mutations_reach_the_simulation() {
    for (k, &(t, key)) in KEYS.iter().enumerate() {
        let v = match (t, key) {
            ("run", "runs") | ("run", "seed") => toml::Value::Integer(3),
            ("run", "duration") => toml::Value::Float(1200.0),
            ("rates", _) => continue,
            _ => toml::Value::Float(0.5),
        };
        let got = check(&apply(&[Mutation::Set(k, v)])).unwrap();
        assert_eq!(got, Outcome::Simulated, "{t}.{key}");
    }
}

/// The cases the issue found, each as a regression.
#[test]
fn the_reported_hostile_scenarios_fail_by_name() {
    let tiny_gps = super::sensors_with("gps", "noise_sigma", "1e-300");
    for text in [
        "[run]\nduration = 1e300\nwindows = [[0.0, 1.0]]\n",
        "[rates]\nins_hz = 1e30\n",
        "[run]\nduration = 1e12\nwindows = [[0.0, 1.0]]\n",
        tiny_gps.as_str(),
        "[loop]\ngains = [1e100, 1e100, 1e100]\n",
        "[[trajectory]]\nname = \"x\"\nh0 = 0.0\nsegments = [{ duration = 10.0, accel = 1e300 }]\n",
        "[[trajectory]]\nname = \"x\"\nh0 = nan\n",
    ] {
        let bytes = text.as_bytes();
        assert_eq!(check(bytes).unwrap(), Outcome::Invalid, "{text}");
        // And each is refused at validation, not later.
        let sc = Scenario::from_toml(text).unwrap();
        assert!(sc.resolve().is_err(), "{text}");
    }
}
