//! `kestrel sweep`: one Monte Carlo study per point of a grid over scenario keys, with common
//! random numbers ([`kestrel_vertical::sweep`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use kestrel_sim::plot::Estimates;
use kestrel_vertical::reproduce::{self, ReproduceError, TrajectoryResult};
use kestrel_vertical::sweep::{self, Axis, Point, Row};

use crate::{Failure, emit, note, output_failure, preflight, read_scenario, replace_policy};

/// Options of `kestrel sweep`.
#[derive(clap::Args)]
pub struct SweepOptions {
    /// The scenario swept (TOML; see `kestrel scenario` for every key).
    scenario: PathBuf,
    /// An axis of the grid, `key=v1,v2,…` (repeat for more axes; the grid is their product):
    /// a dotted key such as `loop.time_constant`, `sensor.baro.noise_sigma`,
    /// `variant.proposed-feedback.gate` or `trajectory.0.h0`.
    #[arg(long = "set", value_name = "KEY=V1,V2,…")]
    set: Vec<String>,
    /// A list of points instead of a grid: CSV with a header of keys and a line of values per
    /// point.
    #[arg(long, conflicts_with = "set")]
    points: Option<PathBuf>,
    /// Monte Carlo runs per trajectory and point (overrides the scenario).
    #[arg(long)]
    runs: Option<usize>,
    /// Master seed of every point (overrides the scenario; the points share it).
    #[arg(long)]
    seed: Option<u64>,
    /// Output directory (the same rules as `reproduce --out`). The points' own directories
    /// never have figures; `--no-plots` skips the sweep's.
    #[arg(long, default_value = "sweep")]
    out: PathBuf,
    #[command(flatten)]
    write: crate::Writing,
}

/// Runs `kestrel sweep`.
pub fn sweep(o: &SweepOptions) -> Result<(), Failure> {
    let usage = |e: sweep::SweepError| Failure::Usage(e.to_string());
    let mut base = read_scenario(&o.scenario)?;
    if let Some(r) = o.runs {
        base.run.runs = r;
    }
    if let Some(s) = o.seed {
        base.run.seed = s;
    }
    let (keys, assignments) = match &o.points {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| Failure::Usage(format!("{}: {e}", path.display())))?;
            let a = sweep::list(&text)
                .map_err(|e| Failure::Usage(format!("{}: {e}", path.display())))?;
            (a[0].iter().map(|(k, _)| k.clone()).collect(), a)
        }
        None => {
            let axes: Vec<Axis> = o
                .set
                .iter()
                .map(|a| Axis::parse(a))
                .collect::<Result<_, _>>()
                .map_err(usage)?;
            let keys: Vec<String> = axes.iter().map(|a| a.key.clone()).collect();
            (keys, sweep::grid(&axes).map_err(usage)?)
        }
    };
    // Every point is checked before any runs, and the output path before any work.
    let points = sweep::points(&base, assignments).map_err(usage)?;
    let threads = usize::from(o.write.threads);
    for (i, p) in points.iter().enumerate() {
        reproduce::check_footprint(&p.resolved, threads)
            .map_err(|e| Failure::Usage(format!("point {i} ({}): {e}", p.label())))?;
    }
    preflight(&o.out, o.write.force)?;
    let rt = |e: kestrel_sim::output::OutputError| Failure::Runtime(e.to_string());
    let staging = kestrel_sim::output::Staging::begin(&o.out, replace_policy(o.write.force))
        .map_err(output_failure)?;
    let start = Instant::now();
    let mut results: Vec<Vec<TrajectoryResult>> = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        let r = &p.resolved;
        let t = Instant::now();
        let res = reproduce::simulate(r, threads, |_, _, _| {})
            .map_err(|e| Failure::Runtime(format!("point {i} ({}): {e}", p.label())))?;
        let dir = staging.path().join("points").join(format!("point-{i}"));
        std::fs::create_dir_all(staging.path().join("points"))
            .map_err(|e| Failure::Runtime(format!("{}: {e}", staging.path().display())))?;
        reproduce::write(r, &res, &dir, replace_policy(false), false, threads, &[]).map_err(
            |e| match e {
                ReproduceError::Output(e) => Failure::Runtime(e.to_string()),
                other => Failure::Runtime(other.to_string()),
            },
        )?;
        note(&format!(
            "point {i} of {} ({}): {:.1} s",
            points.len(),
            p.label(),
            t.elapsed().as_secs_f64()
        ));
        results.push(res);
    }
    let rows = sweep::rows(&points, &results);
    let mut command = format!("kestrel sweep {}", o.scenario.display());
    match &o.points {
        Some(p) => command += &format!(" --points {}", p.display()),
        None => {
            for s in &o.set {
                command += &format!(" --set {s}");
            }
        }
    }
    if let Some(r) = o.runs {
        command += &format!(" --runs {r}");
    }
    if let Some(s) = o.seed {
        command += &format!(" --seed {s}");
    }
    let md = sweep::markdown(&keys, &rows, &command);
    staging.write("sweep.md", md.as_bytes()).map_err(rt)?;
    staging
        .write("sweep.csv", sweep::csv(&keys, &rows).as_bytes())
        .map_err(rt)?;
    let json = serde_json::json!({
        "command": command,
        "keys": keys,
        "points": points.iter().map(|p| p.label()).collect::<Vec<_>>(),
        "rows": rows,
    });
    let json = serde_json::to_string_pretty(&json).map_err(|e| Failure::Runtime(e.to_string()))?;
    staging.write("sweep.json", json.as_bytes()).map_err(rt)?;
    if !o.write.no_plots {
        figures(staging.path(), &keys, &points, &rows).map_err(rt)?;
    }
    let out = staging.commit().map_err(output_failure)?;
    emit(&md)?;
    note(&format!(
        "{} points in {:.1} s; results in {}",
        points.len(),
        start.elapsed().as_secs_f64(),
        out.display()
    ));
    Ok(())
}

/// A figure: trajectory, channel, window, the window's index and the values of the keys after
/// the first.
type Group<'a> = (&'a str, &'a str, (f64, f64), usize, &'a [String]);

/// One variant's line: its RMS against the first key, with intervals.
#[derive(Default)]
struct Series {
    label: String,
    x: Vec<f64>,
    y: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

/// Per trajectory, channel, window and combination of the values of the keys after the
/// first: the window RMS against the first key (on a log axis if its values are positive and
/// span a decade or more; the values named at their ticks if they are not all numbers), one
/// line with 95% error bars per variant; and beside it the paired differences from point 0
/// with their intervals (`…-difference`).
fn figures(
    dir: &Path,
    keys: &[String],
    points: &[Point],
    rows: &[Row],
) -> Result<(), kestrel_sim::output::OutputError> {
    let figures = dir.join("figures");
    std::fs::create_dir_all(&figures).map_err(|source| kestrel_sim::output::OutputError::Io {
        path: figures.clone(),
        source,
    })?;
    let numeric: Option<Vec<f64>> = points
        .iter()
        .map(|p| sweep::number(&p.values[0].1))
        .collect();
    let log_x = numeric.as_ref().is_some_and(|v| {
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(*x), b.max(*x)));
        lo > 0.0 && hi >= 10.0 * lo
    });
    // A key that is not a number is a categorical axis: its distinct values, in the order
    // of first appearance, at 0, 1, 2, … and named at their ticks.
    let mut names: Vec<String> = Vec::new();
    if numeric.is_none() {
        for p in points {
            let v = sweep::show(&p.values[0].1);
            if !names.contains(&v) {
                names.push(v);
            }
        }
    }
    let x_of = |i: usize| match &numeric {
        Some(v) => v[i],
        None => {
            let v = sweep::show(&points[i].values[0].1);
            names.iter().position(|n| *n == v).unwrap_or(0) as f64
        }
    };
    let x_desc = keys[0].clone();
    let (axes, difference_axes) = if log_x {
        (
            kestrel_sim::plot::Axes::LogLog,
            kestrel_sim::plot::Axes::LogX,
        )
    } else {
        (
            kestrel_sim::plot::Axes::LogY,
            kestrel_sim::plot::Axes::Linear,
        )
    };
    // The first point's values, as typed (the differences are from it).
    let first: Vec<String> = rows
        .iter()
        .find(|r| r.point == 0)
        .map_or_else(Vec::new, |r| {
            keys.iter()
                .zip(&r.values)
                .map(|(k, v)| format!("{k}={v}"))
                .collect()
        });
    // The figures: (trajectory, channel, window, its index, the other keys' values).
    let mut groups: Vec<Group> = Vec::new();
    for r in rows {
        let key = (r.trajectory.as_str(), r.channel.as_str(), r.window);
        let rest = &r.values[1..];
        if !groups.iter().any(|g| (g.0, g.1, g.2) == key && g.4 == rest) {
            let mut windows: Vec<(f64, f64)> = rows
                .iter()
                .filter(|q| (q.trajectory.as_str(), q.channel.as_str()) == (key.0, key.1))
                .map(|q| q.window)
                .collect();
            windows.dedup();
            let k = windows.iter().position(|w| *w == r.window).unwrap_or(0);
            groups.push((key.0, key.1, key.2, k, rest));
        }
    }
    let mut combos: Vec<&[String]> = Vec::new();
    for g in &groups {
        if !combos.contains(&g.4) {
            combos.push(g.4);
        }
    }
    for (traj, channel, window, k, rest) in groups {
        // Each variant's window RMS and its paired difference from the first point.
        let (mut series, mut differences): (Vec<Series>, Vec<Series>) = (Vec::new(), Vec::new());
        for r in rows.iter().filter(|r| {
            r.trajectory == traj
                && r.channel == channel
                && r.window == window
                && r.values[1..] == *rest
        }) {
            if r.rms.is_finite() {
                add(&mut series, &r.variant, x_of(r.point), r.rms, r.interval);
            }
            if let Some((d, interval)) = r.difference.filter(|(d, _)| d.is_finite()) {
                add(&mut differences, &r.variant, x_of(r.point), d, interval);
            }
        }
        if series.is_empty() {
            continue;
        }
        let refs = estimates(&series);
        let unit = if channel == "velocity" { "m/s" } else { "m" };
        let at: Vec<String> = keys[1..]
            .iter()
            .zip(rest)
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        let (stem, suffix) = if keys.len() > 1 {
            let c = combos.iter().position(|c| *c == rest).unwrap_or(0);
            (format!("-at-{c}"), format!(" at {}", at.join(", ")))
        } else {
            (String::new(), String::new())
        };
        kestrel_sim::plot::intervals(
            &figures,
            &format!("sweep-{traj}-{channel}-window-{k}{stem}"),
            &format!(
                "{traj}: {channel} RMS, {:.0}-{:.0} s{suffix}",
                window.0, window.1
            ),
            &x_desc,
            &format!("RMS [{unit}], 95% intervals"),
            &refs,
            axes,
            &names,
        )?;
        if differences.is_empty() {
            continue;
        }
        kestrel_sim::plot::intervals(
            &figures,
            &format!("sweep-{traj}-{channel}-window-{k}{stem}-difference"),
            &format!(
                "{traj}: {channel} RMS minus point 0's, {:.0}-{:.0} s{suffix}",
                window.0, window.1
            ),
            &x_desc,
            &format!(
                "Δ RMS [{unit}] from point 0 ({}), paired 95%",
                first.join(", ")
            ),
            &estimates(&differences),
            difference_axes,
            &names,
        )?;
    }
    Ok(())
}

/// Appends `(x, y, interval)` to `label`'s series (created on first use).
fn add(series: &mut Vec<Series>, label: &str, x: f64, y: f64, interval: (f64, f64)) {
    let at = match series.iter().position(|s| s.label == label) {
        Some(at) => at,
        None => {
            series.push(Series {
                label: label.to_string(),
                ..Series::default()
            });
            series.len() - 1
        }
    };
    let s = &mut series[at];
    s.x.push(x);
    s.y.push(y);
    s.lo.push(interval.0);
    s.hi.push(interval.1);
}

/// The series as the plot module takes them.
fn estimates(series: &[Series]) -> Vec<Estimates<'_>> {
    series
        .iter()
        .map(|s| Estimates {
            label: &s.label,
            x: &s.x,
            y: &s.y,
            lo: &s.lo,
            hi: &s.hi,
        })
        .collect()
}
