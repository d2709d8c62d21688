//! `kestrel forms`: the forms lab on the built-in catalogue.

use std::path::{Path, PathBuf};
use std::time::Instant;

use kestrel_lab::report::CSV_HEADER;
use kestrel_lab::{CaseReport, Config, Precision, Score, Size, catalogue};
use kestrel_vertical::Scenario;

use crate::{Failure, emit, note, output_failure, preflight, replace_policy};

/// Options of `kestrel forms`.
#[derive(clap::Args)]
pub struct FormsOptions {
    /// The case to run (`--list` shows them); every case if omitted.
    case: Option<String>,
    /// List the built-in cases, one line each.
    #[arg(long)]
    list: bool,
    /// Precisions to test, comma-separated (f32, f64).
    #[arg(long, value_delimiter = ',', default_value = "f32,f64")]
    precisions: Vec<Precision>,
    /// Shorten the long cases 50× (what CI runs).
    #[arg(long)]
    reduced: bool,
    /// Run this scenario's feedforward filters (the paper's as `paper-conventional` and
    /// `paper-proposed`, any other under its variant's name) over its trajectories instead of
    /// the catalogue (run 0 of its seed).
    #[arg(long, conflicts_with_all = ["case", "list"])]
    scenario: Option<PathBuf>,
    /// Also write forms.md, forms.json, forms.csv and figures into this directory (the same
    /// rules as `reproduce --out`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace the --out directory even if kestrel did not write it.
    #[arg(long)]
    force: bool,
}

/// The cases built from the paper's filters, on the embedded scenario unless `--scenario`
/// names another.
const PAPER_CASES: [(&str, &str); 2] = kestrel_vertical::forms::CASES;

/// The Markdown of a set of case reports with the health score and the command that made it.
pub fn markdown(cases: &[CaseReport], command: &str, seconds: f64) -> String {
    let score = Score::of(cases);
    let mut s = format!(
        "# Forms lab\n\nMade by `{command}` ({seconds:.1} s). e_P: relative Frobenius error of the \
         represented P against the double-double reference on the same rounded inputs; e_x: \
         state error in reference standard deviations; flags: the health verdict's first \
         degraded/failing epoch.\n\n"
    );
    s += &format!(
        "Health score: {} of {} failing configurations (e_P above 1e-3, an indefinite P, or a \
         refusal) flagged in time; {} of {} configurations within 1e-6 throughout (in e_P and \
         in the worst direction) flagged failing; {} of {} configurations more than 1e-3 wrong \
         in their worst direction flagged in time.\n\n",
        score.flagged_in_time,
        score.failing,
        score.false_alarms,
        score.accurate,
        score.direction_flagged_in_time,
        score.direction_failing
    );
    for c in cases {
        s += &c.markdown();
    }
    s
}

/// Runs `kestrel forms`.
pub fn forms(o: &FormsOptions) -> Result<(), Failure> {
    let all = catalogue();
    if o.list {
        let mut s = String::new();
        for c in &all {
            s += &format!("{:<20} {}\n", c.id, c.title);
        }
        for (id, title) in PAPER_CASES {
            s += &format!("{id:<20} {title}\n");
        }
        return emit(&s);
    }
    let (cases, paper): (Vec<_>, Option<Scenario>) = match (&o.case, &o.scenario) {
        (_, Some(path)) => (Vec::new(), Some(crate::read_scenario(path)?)),
        (Some(id), None) if PAPER_CASES.iter().any(|(p, _)| p == id) => {
            (Vec::new(), Some(Scenario::paper()))
        }
        (Some(id), None) => (
            vec![all.iter().find(|c| c.id == id).copied().ok_or_else(|| {
                let known: Vec<&str> = all
                    .iter()
                    .map(|c| c.id)
                    .chain(PAPER_CASES.iter().map(|(p, _)| *p))
                    .collect();
                Failure::Usage(format!(
                    "unknown case {id:?} (known: {}; see `kestrel forms --list`)",
                    known.join(", ")
                ))
            })?],
            None,
        ),
        (None, None) => (all.clone(), Some(Scenario::paper())),
    };
    let paper = match paper {
        Some(sc) => Some(
            sc.resolve()
                .map_err(|e| Failure::Usage(format!("invalid scenario: {e}")))?,
        ),
        None => None,
    };
    if o.precisions.is_empty() {
        return Err(Failure::Usage("--precisions names no precision".into()));
    }
    if let Some(dir) = &o.out {
        preflight(dir, o.force)?;
    }
    let cfg = Config {
        precisions: o.precisions.clone(),
        ..Config::default()
    };
    let size = if o.reduced { Size::Reduced } else { Size::Full };
    let start = Instant::now();
    let mut reports = Vec::new();
    for c in &cases {
        let t = Instant::now();
        reports.push(c.run(&cfg, size));
        note(&format!("{}: {:.1} s", c.id, t.elapsed().as_secs_f64()));
    }
    if let Some(resolved) = &paper {
        let t = Instant::now();
        let wanted = |id: &str| o.case.as_deref().is_none_or(|c| c == id);
        let paper_reports = kestrel_vertical::forms::cases(resolved, &cfg, wanted)
            .map_err(|e| Failure::Runtime(e.to_string()))?;
        if paper_reports.is_empty() && o.scenario.is_some() {
            return Err(Failure::Usage(
                "the scenario has no variant the lab can replay: it takes filters with \
                 feedforward compensation and linearise = \"navigation\" (feedback and the EKF \
                 linearisation feed each form's own estimate back, so the forms would not see \
                 the same inputs)"
                    .into(),
            ));
        }
        note(&format!(
            "paper filters: {:.1} s",
            t.elapsed().as_secs_f64()
        ));
        reports.extend(paper_reports);
    }
    let seconds = start.elapsed().as_secs_f64();
    let mut command = "kestrel forms".to_string();
    if let Some(c) = &o.case {
        command += &format!(" {c}");
    }
    if let Some(p) = &o.scenario {
        command += &format!(" --scenario {}", p.display());
    }
    if o.reduced {
        command += " --reduced";
    }
    let ids: Vec<&str> = o.precisions.iter().map(|p| p.id()).collect();
    if ids != ["f32", "f64"] {
        command += &format!(" --precisions {}", ids.join(","));
    }
    let md = markdown(&reports, &command, seconds);
    emit(&md)?;
    if let Some(dir) = &o.out {
        write_out(dir, o.force, &reports, &md)?;
    }
    Ok(())
}

fn write_out(dir: &Path, force: bool, reports: &[CaseReport], md: &str) -> Result<(), Failure> {
    let rt = |e: kestrel_sim::output::OutputError| Failure::Runtime(e.to_string());
    let staging =
        kestrel_sim::output::Staging::begin(dir, replace_policy(force)).map_err(output_failure)?;
    staging.write("forms.md", md.as_bytes()).map_err(rt)?;
    let json = serde_json::json!({
        "score": Score::of(reports),
        "cases": reports,
    });
    let json = serde_json::to_string_pretty(&json).map_err(|e| Failure::Runtime(e.to_string()))?;
    staging.write("forms.json", json.as_bytes()).map_err(rt)?;
    let mut csv = CSV_HEADER.to_string();
    for r in reports {
        r.csv_rows(&mut csv);
    }
    staging.write("forms.csv", csv.as_bytes()).map_err(rt)?;
    for r in reports {
        figures(staging.path(), r).map_err(rt)?;
    }
    let p = staging.commit().map_err(output_failure)?;
    note(&format!("forms lab results in {}", p.display()));
    Ok(())
}

/// Owned `(label, x, y)` series as the borrowed form the plots take.
fn as_refs(series: &[(String, Vec<f64>, Vec<f64>)]) -> Vec<(&str, &[f64], &[f64])> {
    series
        .iter()
        .map(|(l, x, y)| (l.as_str(), x.as_slice(), y.as_slice()))
        .collect()
}

/// Per point and precision: `e_P` against the epoch for every configuration (log scale);
/// for a sweep, per precision: the largest `e_P` against the swept parameter (log-log).
fn figures(dir: &Path, r: &CaseReport) -> Result<(), kestrel_sim::output::OutputError> {
    let precisions: Vec<String> = {
        let mut v: Vec<String> = Vec::new();
        for row in r.points.iter().flat_map(|p| &p.report.rows) {
            if !v.contains(&row.precision) {
                v.push(row.precision.clone());
            }
        }
        v
    };
    // An error of exactly zero (or below the reference's own resolution) is drawn at 1e-34.
    let floor = |v: f64| {
        if v.is_finite() {
            v.max(1e-34)
        } else {
            f64::NAN
        }
    };
    for prec in &precisions {
        if r.parameter.is_some() && r.points.len() > 1 {
            let labels: Vec<String> = r.points[0]
                .report
                .rows
                .iter()
                .filter(|row| &row.precision == prec)
                .map(|row| format!("{}/{}", row.form, row.mode))
                .collect();
            let mut series = Vec::new();
            for label in &labels {
                let (mut xs, mut ys) = (Vec::new(), Vec::new());
                for p in &r.points {
                    let Some(v) = p.value else { continue };
                    if let Some(row) = p.report.rows.iter().find(|row| {
                        &row.precision == prec && &format!("{}/{}", row.form, row.mode) == label
                    }) {
                        // A refusal is drawn as a gap: it is no error size.
                        xs.push(v);
                        ys.push(if row.failure.is_some() {
                            f64::NAN
                        } else {
                            floor(row.max_rel_p)
                        });
                    }
                }
                // Ascending abscissae: the axis runs from the first to the last.
                let mut pts: Vec<(f64, f64)> = xs.into_iter().zip(ys).collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let (xs, ys): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
                series.push((label.clone(), xs, ys));
            }
            let refs = as_refs(&series);
            let name = r.parameter.as_deref().unwrap_or("parameter");
            kestrel_sim::plot::curves(
                dir,
                &format!("forms-{}-sweep-{prec}", r.id),
                &format!(
                    "{} ({prec}): largest relative error of P against {name} (refusals omitted)",
                    r.id
                ),
                name,
                "max ||P - P_ref||_F / ||P_ref||_F",
                &refs,
                kestrel_sim::plot::Axes::LogLog,
            )?;
        }
        for p in &r.points {
            let rows: Vec<_> = p
                .report
                .rows
                .iter()
                .filter(|row| &row.precision == prec)
                .collect();
            if p.report.epochs < 2 {
                continue;
            }
            let series: Vec<(String, Vec<f64>, Vec<f64>)> = rows
                .iter()
                .map(|row| {
                    let xs = row.series.iter().map(|&(k, _)| k as f64).collect();
                    let ys = row.series.iter().map(|&(_, e)| floor(e)).collect();
                    // A configuration refused early has (almost) no line: its legend says so.
                    let label = match &row.failure {
                        Some(f) => format!("{}/{} (refused @ {})", row.form, row.mode, f.epoch),
                        None => format!("{}/{}", row.form, row.mode),
                    };
                    (label, xs, ys)
                })
                .collect();
            let refs = as_refs(&series);
            let suffix = match (&p.label, p.value) {
                (Some(l), _) => format!("-{l}"),
                (None, Some(v)) => format!("-{v:e}"),
                (None, None) => String::new(),
            };
            kestrel_sim::plot::curves(
                dir,
                &format!("forms-{}{suffix}-{prec}", r.id),
                &format!(
                    "{}{} ({prec}): relative error of P against the double-double reference",
                    r.id,
                    p.label.as_ref().map_or(String::new(), |l| format!(", {l}"))
                ),
                "epoch",
                "||P - P_ref||_F / ||P_ref||_F (max per stride)",
                &refs,
                kestrel_sim::plot::Axes::LogY,
            )?;
        }
    }
    Ok(())
}
