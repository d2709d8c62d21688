//! Parameter sweeps: one Monte Carlo study per point of a grid over scenario keys
//! (`kestrel sweep SCENARIO --set key=v1,v2 --set key=…`) or of a list of points.
//!
//! A key is a dotted path into the scenario as `kestrel scenario` prints it: `loop.time_constant`,
//! `run.form`; an array of tables is entered by a table's `name` (`sensor.baro.noise_sigma`,
//! `variant.proposed-feedback.gate`) or by its index (`trajectory.0.h0`). A value is TOML
//! (`3`, `1e-3`, `"joseph"`, `[0.6, 0.12, 0.008]`); a word that is not TOML is a string
//! (`run.form=joseph,ud`). Each point is validated as a whole scenario before any point runs, and
//! an error names the point and the key.
//!
//! **Common random numbers.** Every point keeps the scenario's seed (unless the sweep sets
//! `run.seed`), so run `r` of every point draws the same initial errors and sensor noise from
//! the same streams ([`crate::experiment::stream`]), and every draw is made whether or not a
//! reading is delivered: the differences between points are paired, their Monte Carlo noise far
//! below that of either point's figure. The grid is the Cartesian product of the axes, the last
//! axis varying fastest.

use serde::Serialize;

use crate::reproduce::TrajectoryResult;
use crate::scenario::{Scenario, ScenarioError};

/// A sweep error, naming the axis, point or key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    /// An axis is not `key=v1,v2,…`.
    #[error("--set {arg:?}: {message}")]
    Axis {
        /// The argument as given.
        arg: String,
        /// What is wrong.
        message: String,
    },
    /// A key does not address a value of the scenario.
    #[error("{key}: {message}")]
    Key {
        /// The key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A point is not a valid scenario.
    #[error("point {index} ({label}): {source}")]
    Point {
        /// Its index in the grid.
        index: usize,
        /// Its values, `key=value` joined.
        label: String,
        /// The scenario error.
        source: ScenarioError,
    },
    /// A list of points is malformed.
    #[error("points file, line {line}: {message}")]
    List {
        /// The line (1-based).
        line: usize,
        /// What is wrong.
        message: String,
    },
}

/// One axis of a grid: a key and its values.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Axis {
    /// The dotted key.
    pub key: String,
    /// Its values.
    pub values: Vec<toml::Value>,
}

/// The most points a sweep may have.
pub const MAX_POINTS: usize = 10_000;

/// Splits `s` at the commas outside brackets, braces and quotes.
fn split_top(s: &str) -> Vec<&str> {
    let (mut depth, mut quoted, mut start) = (0i32, false, 0);
    let mut out = Vec::new();
    for (i, ch) in s.char_indices() {
        match ch {
            '"' => quoted = !quoted,
            '[' | '{' if !quoted => depth += 1,
            ']' | '}' if !quoted => depth -= 1,
            ',' if !quoted && depth == 0 => {
                out.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&s[start..]);
    out
}

/// A value as TOML, or the word as a string.
fn value(text: &str) -> toml::Value {
    let t = text.trim();
    toml::from_str::<toml::Table>(&format!("v = {t}"))
        .ok()
        .and_then(|mut d| d.remove("v"))
        .unwrap_or_else(|| toml::Value::String(t.to_string()))
}

impl Axis {
    /// Parses `key=v1,v2,…`.
    ///
    /// # Errors
    ///
    /// [`SweepError::Axis`] without `=`, with an empty key or without a value.
    pub fn parse(arg: &str) -> Result<Self, SweepError> {
        let bad = |m: &str| SweepError::Axis {
            arg: arg.to_string(),
            message: m.to_string(),
        };
        let (key, values) = arg.split_once('=').ok_or_else(|| bad("need key=v1,v2,…"))?;
        let key = key.trim();
        if key.is_empty() || key.split('.').any(str::is_empty) {
            return Err(bad("the key is empty or has an empty part"));
        }
        let values: Vec<toml::Value> = split_top(values)
            .into_iter()
            .filter(|v| !v.trim().is_empty())
            .map(value)
            .collect();
        if values.is_empty() {
            return Err(bad("give at least one value"));
        }
        Ok(Self {
            key: key.to_string(),
            values,
        })
    }
}

/// Sets `key` (a dotted path, see the module documentation) of the TOML document `doc` to `v`.
///
/// # Errors
///
/// [`SweepError::Key`] if a part of the path addresses nothing (a missing table, an array
/// without a table of that name or index, a value where a table is needed).
pub fn set_key(doc: &mut toml::Table, key: &str, v: toml::Value) -> Result<(), SweepError> {
    let bad = |m: String| SweepError::Key {
        key: key.to_string(),
        message: m,
    };
    let parts: Vec<&str> = key.split('.').collect();
    let (last, path) = parts.split_last().ok_or_else(|| bad("empty key".into()))?;
    let mut table = doc;
    for (i, part) in path.iter().enumerate() {
        let at = parts[..=i].join(".");
        if !table.contains_key(*part) {
            return Err(bad(missing(table, &parts[..i], part, &parts[i + 1..])));
        }
        let entry = table
            .get_mut(*part)
            .ok_or_else(|| bad(format!("no table {at}")))?;
        table = match entry {
            toml::Value::Table(t) => t,
            // The next part names the element: an index or a table's `name`.
            toml::Value::Array(items) => return set_in_array(items, &parts[i + 1..], v, key, &at),
            _ => return Err(bad(format!("{at} is a value, not a table"))),
        };
    }
    table.insert((*last).to_string(), v);
    Ok(())
}

/// The message for a key whose part `part` (after `before`, followed by `after`) names nothing
/// in `table`: what the table has, and the key meant if `part` names an element of one of its
/// arrays of tables (`baro.noise_sigma` for `sensor.baro.noise_sigma`).
fn missing(table: &toml::Table, before: &[&str], part: &str, after: &[&str]) -> String {
    let at = before
        .iter()
        .chain([&part])
        .copied()
        .collect::<Vec<_>>()
        .join(".");
    let meant = table.iter().find_map(|(array, v)| {
        let items = v.as_array()?;
        items
            .iter()
            .any(|t| t.get("name").and_then(|n| n.as_str()) == Some(part))
            .then(|| {
                let key: Vec<&str> = before
                    .iter()
                    .copied()
                    .chain([array.as_str(), part])
                    .chain(after.iter().copied())
                    .collect();
                key.join(".")
            })
    });
    let here: Vec<&str> = table
        .iter()
        .filter(|(_, v)| v.is_table() || v.is_array())
        .map(|(k, _)| k.as_str())
        .collect();
    match meant {
        Some(key) => format!("no table {at}; did you mean {key}?"),
        None if here.is_empty() => format!("no table {at}"),
        None => format!("no table {at}; the tables here are {}", here.join(", ")),
    }
}

/// Sets the rest of a key (`rest[0]` the element, then a path in it) in an array of tables.
fn set_in_array(
    items: &mut [toml::Value],
    rest: &[&str],
    v: toml::Value,
    key: &str,
    at: &str,
) -> Result<(), SweepError> {
    let bad = |m: String| SweepError::Key {
        key: key.to_string(),
        message: m,
    };
    let Some((element, inner)) = rest.split_first() else {
        return Err(bad(format!(
            "{at} is an array of tables: name an element (an index or a name)"
        )));
    };
    if inner.is_empty() {
        return Err(bad(format!(
            "{at}.{element}: name a key inside the element"
        )));
    }
    let names: Vec<String> = items
        .iter()
        .filter_map(|t| t.get("name").and_then(|n| n.as_str()).map(str::to_string))
        .collect();
    let index = match element.parse::<usize>() {
        Ok(i) if i < items.len() => i,
        Ok(i) => {
            return Err(bad(format!(
                "{at} has {} elements; no index {i}",
                items.len()
            )));
        }
        Err(_) => items
            .iter()
            .position(|t| t.get("name").and_then(|n| n.as_str()) == Some(element))
            .ok_or_else(|| {
                bad(format!(
                    "{at} has no element named {element:?}; the names are {}",
                    if names.is_empty() {
                        "none (use an index)".to_string()
                    } else {
                        names.join(", ")
                    }
                ))
            })?,
    };
    let toml::Value::Table(t) = &mut items[index] else {
        return Err(bad(format!("{at}.{element} is not a table")));
    };
    set_key(t, &inner.join("."), v).map_err(|e| match e {
        SweepError::Key { message, .. } => bad(format!("in {at}.{element}: {message}")),
        other => other,
    })
}

/// One point of a sweep: its values, its scenario and the scenario resolved.
#[derive(Debug, Clone)]
pub struct Point {
    /// `(key, value)` per axis.
    pub values: Vec<(String, toml::Value)>,
    /// The scenario at this point.
    pub scenario: Scenario,
    /// It resolved, ready to run.
    pub resolved: crate::scenario::Resolved,
}

impl Point {
    /// `key=value` joined by spaces.
    pub fn label(&self) -> String {
        self.values
            .iter()
            .map(|(k, v)| format!("{k}={}", show(v)))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// A value as a number, if it is one.
pub fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// A value as a user typed it: a string without quotes, a float in its shortest form that
/// reads back to the same bits (`1e308`, not 309 digits), an array element by element.
pub fn show(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        // Rust's `Debug` for `f64` is the shortest round-trip form, in scientific notation
        // outside [1e-5, 1e16); TOML writes every digit. Non-finite values keep TOML's `inf`/`nan`.
        toml::Value::Float(x) if x.is_finite() => format!("{x:?}"),
        toml::Value::Array(items) => {
            let items: Vec<String> = items.iter().map(show).collect();
            format!("[{}]", items.join(", "))
        }
        other => other.to_string(),
    }
}

/// The points of `assignments` (each a list of `(key, value)`) applied to `base`, each
/// resolved once to check it.
///
/// # Errors
///
/// [`SweepError::Key`] for a key that addresses nothing; [`SweepError::Point`] for a point
/// that is not a valid scenario (naming the field, as [`Scenario::resolve`] does).
pub fn points(
    base: &Scenario,
    assignments: Vec<Vec<(String, toml::Value)>>,
) -> Result<Vec<Point>, SweepError> {
    let doc = toml::Table::try_from(base).map_err(|e| SweepError::Key {
        key: String::new(),
        message: format!("the scenario does not serialise: {e}"),
    })?;
    let mut out = Vec::with_capacity(assignments.len());
    for (index, values) in assignments.into_iter().enumerate() {
        let mut d = doc.clone();
        for (k, v) in &values {
            set_key(&mut d, k, v.clone())?;
        }
        let point = |source| SweepError::Point {
            index,
            label: values
                .iter()
                .map(|(k, v)| format!("{k}={}", show(v)))
                .collect::<Vec<_>>()
                .join(" "),
            source,
        };
        let text = toml::to_string(&d).map_err(|e| point(ScenarioError::Parse(e.to_string())))?;
        let scenario = Scenario::from_toml(&text).map_err(point)?;
        let resolved = scenario.resolve().map_err(point)?;
        out.push(Point {
            values,
            scenario,
            resolved,
        });
    }
    Ok(out)
}

/// The Cartesian product of `axes` (the last varying fastest).
///
/// # Errors
///
/// [`SweepError::Axis`] for no axis, a key given twice or more than [`MAX_POINTS`] points.
pub fn grid(axes: &[Axis]) -> Result<Vec<Vec<(String, toml::Value)>>, SweepError> {
    let bad = |arg: &str, m: String| SweepError::Axis {
        arg: arg.to_string(),
        message: m,
    };
    if axes.is_empty() {
        return Err(bad("", "give at least one --set key=v1,v2,…".into()));
    }
    for (i, a) in axes.iter().enumerate() {
        if axes[..i].iter().any(|b| b.key == a.key) {
            return Err(bad(&a.key, "the key is swept twice".into()));
        }
    }
    let n = axes
        .iter()
        .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
        .filter(|&n| n <= MAX_POINTS)
        .ok_or_else(|| bad("", format!("more than {MAX_POINTS} points")))?;
    Ok((0..n)
        .map(|mut i| {
            let mut values: Vec<(String, toml::Value)> = axes
                .iter()
                .rev()
                .map(|a| {
                    let v = a.values[i % a.values.len()].clone();
                    i /= a.values.len();
                    (a.key.clone(), v)
                })
                .collect();
            values.reverse();
            values
        })
        .collect())
}

/// A list of points from CSV text: a header of keys, then one point per line of values (TOML
/// or words; a field with a comma in brackets or quotes is one field). Blank lines and lines
/// starting with `#` are skipped.
///
/// # Errors
///
/// [`SweepError::List`] for no header, an empty key, a line with another number of fields
/// than the header, no point, or more than [`MAX_POINTS`].
pub fn list(text: &str) -> Result<Vec<Vec<(String, toml::Value)>>, SweepError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (h, header) = lines.next().ok_or(SweepError::List {
        line: 1,
        message: "no header of keys".into(),
    })?;
    let keys: Vec<String> = split_top(header)
        .into_iter()
        .map(|k| k.trim().to_string())
        .collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(SweepError::List {
            line: h + 1,
            message: "an empty key in the header".into(),
        });
    }
    let mut out = Vec::new();
    for (i, l) in lines {
        let fields = split_top(l);
        if fields.len() != keys.len() {
            return Err(SweepError::List {
                line: i + 1,
                message: format!("{} fields for {} keys", fields.len(), keys.len()),
            });
        }
        out.push(
            keys.iter()
                .cloned()
                .zip(fields.into_iter().map(value))
                .collect(),
        );
        if out.len() > MAX_POINTS {
            return Err(SweepError::List {
                line: i + 1,
                message: format!("more than {MAX_POINTS} points"),
            });
        }
    }
    if out.is_empty() {
        return Err(SweepError::List {
            line: h + 1,
            message: "no point after the header".into(),
        });
    }
    Ok(out)
}

/// One window statistic of one point, for the combined table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// The point's index.
    pub point: usize,
    /// Its values, as typed.
    pub values: Vec<String>,
    /// Trajectory.
    pub trajectory: String,
    /// Variant.
    pub variant: String,
    /// Channel.
    pub channel: String,
    /// Window `[start, end]`, s.
    pub window: (f64, f64),
    /// Window RMS error.
    pub rms: f64,
    /// Its 95% bootstrap interval.
    pub interval: (f64, f64),
    /// The filter's predicted sigma over the window.
    pub predicted_sigma: f64,
    /// The paired difference from the first point, `RMS - RMS_first`, and its 95% bootstrap
    /// interval (the same runs resampled for both points: they share their random numbers);
    /// `None` for the first point.
    pub difference: Option<(f64, (f64, f64))>,
}

/// The window statistics of every point, in point, trajectory, variant, channel and window
/// order, each with its paired difference from the first point
/// ([`kestrel_sim::bootstrap::rms_difference`]).
pub fn rows(points: &[Point], results: &[Vec<TrajectoryResult>]) -> Vec<Row> {
    let mut out = Vec::new();
    for (i, (p, rs)) in points.iter().zip(results).enumerate() {
        let values: Vec<String> = p.values.iter().map(|(_, v)| show(v)).collect();
        for (t, r) in rs.iter().enumerate() {
            // The window's index among the (variant, channel)'s windows.
            let mut seen: Vec<(&str, &str)> = Vec::new();
            for w in &r.summary.window_stats {
                let k = (w.variant.as_str(), w.channel.as_str());
                let wi = seen.iter().filter(|s| **s == k).count();
                seen.push(k);
                let difference = (i > 0)
                    .then(|| {
                        let first = results.first()?.get(t)?;
                        let ms = |s: &kestrel_sim::Summary| s.run_window_ms(k.0, k.1, wi);
                        // The same resamples at every point (the seed does not depend on
                        // the point), so points with the same runs get the same interval.
                        let seed =
                            kestrel_sim::seed::mix(r.summary.seed ^ ((t as u64) << 16) ^ 0x5EE9);
                        let (_, interval) = kestrel_sim::bootstrap::rms_difference(
                            &ms(&r.summary)?,
                            &ms(&first.summary)?,
                            seed,
                        );
                        // The difference of the two table entries themselves (the bootstrap's
                        // own sums run in another order than the engine's block fold).
                        Some((w.rms - first.summary.window(k.0, k.1, wi)?.rms, interval))
                    })
                    .flatten();
                out.push(Row {
                    difference,
                    point: i,
                    values: values.clone(),
                    trajectory: r.name.clone(),
                    variant: w.variant.clone(),
                    channel: w.channel.clone(),
                    window: (w.start, w.end),
                    rms: w.rms,
                    interval: w.rms_interval,
                    predicted_sigma: w.predicted_sigma,
                });
            }
        }
    }
    out
}

/// A table entry: `0` for exactly zero, three decimals where they show the value, and two
/// significant digits in scientific notation below that (`+3.1e-13`), so that a difference
/// of rounding size (two numerical forms of one filter) is not shown as `+0.000` or `-0.000`,
/// and an exact zero (a filter the swept key does not touch) is told apart from it. `sign`:
/// whether to show a `+` on positive values.
pub fn entry(x: f64, sign: bool) -> String {
    // |x| >= 0.0005 rounds to a non-zero third decimal (NaN and infinities print as such).
    let decimals = x.abs() >= 5e-4 || x.is_nan();
    if x == 0.0 {
        "0".into()
    } else if decimals && sign {
        format!("{x:+.3}")
    } else if decimals {
        format!("{x:.3}")
    } else if sign {
        format!("{x:+.1e}")
    } else {
        format!("{x:.1e}")
    }
}

/// The combined table as Markdown: per trajectory, channel and window, a row per point and a
/// column per variant, `RMS [lo, hi]` (the 95% bootstrap interval), and after the first point
/// `Δ d [lo, hi]`, the paired difference from the first point with its interval (each
/// number as [`entry`] shows it).
pub fn markdown(keys: &[String], rows: &[Row], command: &str) -> String {
    let mut s = format!(
        "# Sweep\n\nMade by `{command}`. Window RMS error per point, with its 95% bootstrap \
         interval over runs. Every point draws the same random numbers (common random \
         numbers), so the differences between points are paired: `Δ` is a point's RMS minus \
         the first point's, with the 95% interval of that difference from resampling the same \
         runs for both (narrower than the two RMS intervals suggest when the points move \
         together). `0` is exactly zero; a number below 0.0005 in magnitude is shown with two \
         significant digits (`+3.1e-13`: two forms of one filter differ by rounding).\n"
    );
    let mut groups: Vec<(&str, &str, (f64, f64))> = Vec::new();
    for r in rows {
        let g = (r.trajectory.as_str(), r.channel.as_str(), r.window);
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    let mut variants: Vec<&str> = Vec::new();
    for r in rows {
        if !variants.contains(&r.variant.as_str()) {
            variants.push(&r.variant);
        }
    }
    for (traj, channel, w) in groups {
        s += &format!(
            "\n## {traj}: {channel}, {:.0}–{:.0} s\n\n| {} | {} |\n|{}|\n",
            w.0,
            w.1,
            keys.join(" | "),
            variants.join(" | "),
            vec!["---"; keys.len() + variants.len()].join("|")
        );
        let mut point = usize::MAX;
        for r in rows
            .iter()
            .filter(|r| r.trajectory == traj && r.channel == channel && r.window == w)
        {
            if r.point != point {
                if point != usize::MAX {
                    s += " |\n";
                }
                point = r.point;
                s += &format!("| {}", r.values.join(" | "));
            }
            let (rms, (lo, hi)) = (r.rms, r.interval);
            s += &format!(
                " | {} [{}, {}]",
                entry(rms, false),
                entry(lo, false),
                entry(hi, false)
            );
            if let Some((d, (lo, hi))) = r.difference {
                s += &format!(
                    "; Δ {} [{}, {}]",
                    entry(d, true),
                    entry(lo, true),
                    entry(hi, true)
                );
            }
        }
        s += " |\n";
    }
    s
}

/// The combined table as CSV, one row per point, trajectory, variant, channel and window.
pub fn csv(keys: &[String], rows: &[Row]) -> String {
    let quote = |v: &str| {
        if v.contains([',', '"']) {
            format!("\"{}\"", v.replace('"', "\"\""))
        } else {
            v.to_string()
        }
    };
    let mut s = format!(
        "point,{},trajectory,variant,channel,start,end,rms,rms_lo,rms_hi,predicted_sigma,\
         difference_from_first,difference_lo,difference_hi\n",
        keys.iter().map(|k| quote(k)).collect::<Vec<_>>().join(",")
    );
    for r in rows {
        let (d, (lo, hi)) = r.difference.unwrap_or((f64::NAN, (f64::NAN, f64::NAN)));
        let blank = |x: f64| {
            if x.is_nan() {
                String::new()
            } else {
                x.to_string()
            }
        };
        s += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.point,
            r.values
                .iter()
                .map(|v| quote(v))
                .collect::<Vec<_>>()
                .join(","),
            r.trajectory,
            r.variant,
            r.channel,
            r.window.0,
            r.window.1,
            r.rms,
            r.interval.0,
            r.interval.1,
            r.predicted_sigma,
            blank(d),
            blank(lo),
            blank(hi)
        );
    }
    s
}
