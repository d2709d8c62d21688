//! The lab's typed results and their Markdown, CSV and JSON forms.
//!
//! The health score (issue target: every failing configuration flagged in time, none that
//! stays within `1e-6` flagged as failing):
//!
//! - a configuration **fails** if its represented `P` is ever more than `1e-3` from the
//!   reference, relative in the Frobenius norm (`e_P`), or not positive semi-definite (decided
//!   in `Dd`), or it refuses an epoch with a typed error; it fails **in its worst direction**
//!   if the directional ratio exceeds `1 + 1e-3` (at the series' epochs: every epoch for
//!   problems of at most `series_points` epochs), which is scored separately;
//! - it is **flagged in time** if its health verdict was `degraded` or `failing` at or before
//!   the first such epoch (the verdict comes with each epoch's result; the prior's verdict
//!   counts as epoch 0's), or the failure is the typed refusal itself (a refusal is no silent
//!   wrong number);
//! - a **false alarm** is a `failing` verdict on a configuration whose error never exceeds
//!   `1e-6` in either measure, whose `P` stays positive semi-definite, and that never refuses.
//!
//! The directional measure matters: a conventional update from a very accurate measurement
//! can leave the posterior variance along `h` tens of percent wrong while `e_P`, dominated by
//! the large variances, stays below `1e-6`.

use serde::Serialize;

/// A configuration's first refusal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Failure {
    /// The epoch (0-based).
    pub epoch: usize,
    /// The typed error, as displayed.
    pub error: String,
}

/// The first epoch the health verdict turned.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Flag {
    /// The epoch (0-based).
    pub epoch: usize,
    /// `degraded` or `failing`.
    pub verdict: String,
    /// The health report's `error_bound` then.
    pub error_bound: f64,
    /// Its `factor_bound` (`4 N κ ε`) then.
    pub factor_bound: f64,
}

/// One form × mode × precision against the reference.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Form id.
    pub form: String,
    /// `batch` or `sequential`.
    pub mode: String,
    /// `f32` or `f64`.
    pub precision: String,
    /// Epochs completed.
    pub epochs_run: usize,
    /// Largest `e_P` (relative Frobenius error of the represented `P`).
    pub max_rel_p: f64,
    /// `e_P` at the last epoch completed.
    pub final_rel_p: f64,
    /// Largest state error in reference standard deviations.
    pub max_x_sigma: f64,
    /// The state it was in.
    pub max_x_state: Option<String>,
    /// State error at the last epoch completed.
    pub final_x_sigma: f64,
    /// Largest directional ratio `max(μ_max, 1/μ_min)` of `P` to `P_ref` (1: exact), over the
    /// series' epochs.
    pub max_direction_ratio: f64,
    /// The directional ratio at the last series epoch.
    pub final_direction_ratio: f64,
    /// The state whose variance `P_ii` is relatively farthest from the reference's, with that
    /// error, at the last series epoch completed.
    pub worst_variance: Option<(String, f64)>,
    /// The first refusal, if any.
    pub failure: Option<Failure>,
    /// Epochs whose represented `P` was not positive semi-definite (checked in `Dd`).
    pub not_psd_epochs: usize,
    /// Largest relative asymmetry of a stored `P`.
    pub max_asymmetry: f64,
    /// Mean NIS per degree of freedom (1 for a consistent filter on simulated data).
    pub mean_nis: Option<f64>,
    /// The first epoch the verdict was not `ok`.
    pub flag: Option<Flag>,
    /// The first epoch the verdict was `failing`.
    pub failing_flag: Option<Flag>,
    /// The first epoch with `e_P > 1e-3`, a represented `P` that is not positive
    /// semi-definite, or a refusal.
    pub exceeded: Option<usize>,
    /// The first series epoch with a directional ratio beyond `1 + 1e-3`.
    pub exceeded_direction: Option<usize>,
    /// Nanoseconds per epoch (`None` if the first epoch already fails).
    pub ns_per_epoch: Option<f64>,
    /// `(epoch, max e_P over the stride ending there)`, for the figures.
    #[serde(skip)]
    pub series: Vec<(usize, f64)>,
}

impl Row {
    pub(crate) fn new(form: &str, mode: &str, precision: &str) -> Row {
        Row {
            form: form.to_string(),
            mode: mode.to_string(),
            precision: precision.to_string(),
            epochs_run: 0,
            max_rel_p: 0.0,
            final_rel_p: f64::NAN,
            max_x_sigma: 0.0,
            max_x_state: None,
            final_x_sigma: f64::NAN,
            max_direction_ratio: f64::NAN,
            final_direction_ratio: f64::NAN,
            worst_variance: None,
            failure: None,
            not_psd_epochs: 0,
            max_asymmetry: 0.0,
            mean_nis: None,
            flag: None,
            failing_flag: None,
            exceeded: None,
            exceeded_direction: None,
            ns_per_epoch: None,
            series: Vec::new(),
        }
    }

    /// `form/mode/precision`.
    pub fn label(&self) -> String {
        format!("{}/{}/{}", self.form, self.mode, self.precision)
    }

    /// Whether any result was recorded (a configuration refused at its first epoch has none).
    pub fn has_results(&self) -> bool {
        self.epochs_run > 0
    }

    /// Whether a failure was flagged in time (`None` if it did not fail).
    pub fn flagged_in_time(&self) -> Option<bool> {
        let ex = self.exceeded?;
        let refused_there = self.failure.as_ref().is_some_and(|f| f.epoch == ex);
        Some(refused_there || self.flag.as_ref().is_some_and(|f| f.epoch <= ex))
    }

    /// Whether a failure in the worst direction was flagged in time (`None` if there was none).
    pub fn direction_flagged_in_time(&self) -> Option<bool> {
        let ex = self.exceeded_direction?;
        let refused_by = self.failure.as_ref().is_some_and(|f| f.epoch <= ex);
        Some(refused_by || self.flag.as_ref().is_some_and(|f| f.epoch <= ex))
    }

    /// Whether the verdict said `failing` on a configuration that stayed within `1e-6`.
    pub fn false_alarm(&self) -> bool {
        self.accurate() && self.failing_flag.is_some()
    }

    /// Within `1e-6` of the reference throughout (in `e_P` and in the worst direction),
    /// positive semi-definite, never refused.
    pub fn accurate(&self) -> bool {
        self.failure.is_none()
            && self.not_psd_epochs == 0
            && self.max_rel_p <= 1e-6
            && self.max_direction_ratio <= 1.0 + 1e-6
    }
}

/// One problem's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Epochs in the problem.
    pub epochs: usize,
    /// State dimension.
    pub n: usize,
    /// Measurement dimension.
    pub m: usize,
    /// What the reference is.
    pub reference: String,
    /// Where the reference itself refused, if it did (every row stops there).
    pub reference_failure: Option<Failure>,
    /// Every configuration.
    pub rows: Vec<Row>,
}

/// One point of a case: a problem's report, and the swept parameter's value if any.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Point {
    /// The swept parameter's value.
    pub value: Option<f64>,
    /// A name for the point (a trajectory) when it is not a swept value.
    pub label: Option<String>,
    /// The report.
    pub report: Report,
}

/// A catalogue case's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseReport {
    /// Case id.
    pub id: String,
    /// One-line description.
    pub title: String,
    /// Where the problem comes from.
    pub source: String,
    /// The swept parameter, if the case is a sweep.
    pub parameter: Option<String>,
    /// The points (one for a case without a sweep).
    pub points: Vec<Point>,
}

/// The health score over a set of cases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Score {
    /// Configurations that failed.
    pub failing: usize,
    /// Of those, flagged in time.
    pub flagged_in_time: usize,
    /// Configurations within `1e-6` throughout (both measures), positive semi-definite,
    /// never refused.
    pub accurate: usize,
    /// Of those, flagged `failing`.
    pub false_alarms: usize,
    /// Configurations more than `1e-3` wrong in their worst direction.
    pub direction_failing: usize,
    /// Of those, flagged in time.
    pub direction_flagged_in_time: usize,
}

impl Score {
    /// The score of the given cases.
    pub fn of(cases: &[CaseReport]) -> Score {
        let mut s = Score::default();
        for row in cases
            .iter()
            .flat_map(|c| &c.points)
            .flat_map(|p| &p.report.rows)
        {
            if let Some(in_time) = row.flagged_in_time() {
                s.failing += 1;
                s.flagged_in_time += usize::from(in_time);
            }
            if let Some(in_time) = row.direction_flagged_in_time() {
                s.direction_failing += 1;
                s.direction_flagged_in_time += usize::from(in_time);
            }
            if row.accurate() {
                s.accurate += 1;
                s.false_alarms += usize::from(row.false_alarm());
            }
        }
        s
    }
}

fn sci(v: f64) -> String {
    if v.is_nan() {
        "-".to_string()
    } else if v == 0.0 {
        "0".to_string()
    } else {
        format!("{v:.1e}")
    }
}

/// `v` with `decimals` fixed decimals below `1e4` in magnitude, in [`sci`] notation beyond
/// (a mean NIS or a ratio of `1e40` would otherwise print forty digits).
fn fixed(v: f64, decimals: usize) -> String {
    if v.abs() < 1e4 {
        format!("{v:.decimals$}")
    } else {
        sci(v)
    }
}

impl CaseReport {
    /// The case as Markdown: a heading, its source, then one table per point.
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "## `{}`: {}\n\nSource: {}\n\n",
            self.id, self.title, self.source
        );
        for p in &self.points {
            let r = &p.report;
            if let (Some(name), Some(v)) = (&self.parameter, p.value) {
                s += &format!("### {name} = {v:e}\n\n");
            }
            if let Some(label) = &p.label {
                s += &format!("### {label}\n\n");
            }
            s += &format!(
                "{} epochs, N = {}, M = {}; reference: {}.\n\n",
                r.epochs, r.n, r.m, r.reference
            );
            if let Some(f) = &r.reference_failure {
                s += &format!(
                    "**The reference refused at epoch {}** ({}); every row stops there.\n\n",
                    f.epoch, f.error
                );
            }
            s += "| form | mode | precision | max e_P | final e_P | max e_x (σ, state) | worst direction | worst variance (final) | first failure | non-PSD epochs | asymmetry | mean NIS | first flag | ns/epoch |\n";
            s += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
            for row in &r.rows {
                let failure = row.failure.as_ref().map_or("-".to_string(), |f| {
                    format!(
                        "{}: {}",
                        f.epoch,
                        f.error.chars().take(60).collect::<String>()
                    )
                });
                let flag = row
                    .flag
                    .as_ref()
                    .map_or("-".to_string(), |f| format!("{} @ {}", f.verdict, f.epoch));
                // A verdict can turn degraded and failing within one epoch (after two of
                // its updates): that epoch is shown as failing.
                let flag = match (&row.failing_flag, &row.flag) {
                    (Some(ff), Some(f)) if ff.epoch != f.epoch => {
                        format!("{flag}, failing @ {}", ff.epoch)
                    }
                    (Some(ff), _) => format!("failing @ {}", ff.epoch),
                    _ => flag,
                };
                let got = |v: f64| {
                    if row.has_results() {
                        sci(v)
                    } else {
                        "-".to_string()
                    }
                };
                let ratio = |v: f64| {
                    if v.is_finite() && row.has_results() {
                        if v - 1.0 < 0.01 {
                            format!("1 + {:.0e}", v - 1.0)
                        } else {
                            fixed(v, 3)
                        }
                    } else if v.is_infinite() {
                        "∞".to_string()
                    } else {
                        "-".to_string()
                    }
                };
                let worst = row
                    .worst_variance
                    .as_ref()
                    .map_or("-".to_string(), |(n, e)| format!("{n} ({})", sci(*e)));
                s += &format!(
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                    row.form,
                    row.mode,
                    row.precision,
                    got(row.max_rel_p),
                    got(row.final_rel_p),
                    match (&row.max_x_state, row.has_results()) {
                        (Some(n), true) if row.max_x_sigma > 0.0 => {
                            format!("{} ({n})", sci(row.max_x_sigma))
                        }
                        _ => got(row.max_x_sigma),
                    },
                    ratio(row.max_direction_ratio),
                    worst,
                    failure,
                    row.not_psd_epochs,
                    got(row.max_asymmetry),
                    row.mean_nis.map_or("-".to_string(), |v| fixed(v, 2)),
                    flag,
                    row.ns_per_epoch
                        .map_or("-".to_string(), |v| format!("{v:.0}")),
                );
            }
            s += "\n";
        }
        s
    }

    /// One CSV line per point × configuration (the columns of [`CSV_HEADER`]).
    pub fn csv_rows(&self, out: &mut String) {
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:e}"));
        let quote = |s: &str| format!("\"{}\"", s.replace('"', "'"));
        for p in &self.points {
            for row in &p.report.rows {
                let fields = [
                    self.id.clone(),
                    self.parameter.clone().unwrap_or_default(),
                    opt(p.value),
                    p.label.as_deref().map_or(String::new(), quote),
                    row.form.clone(),
                    row.mode.clone(),
                    row.precision.clone(),
                    format!("{:e}", row.max_rel_p),
                    format!("{:e}", row.final_rel_p),
                    format!("{:e}", row.max_x_sigma),
                    row.max_x_state.as_deref().map_or(String::new(), quote),
                    format!("{:e}", row.final_x_sigma),
                    format!("{:e}", row.max_direction_ratio),
                    row.worst_variance
                        .as_ref()
                        .map_or(String::new(), |(n, _)| quote(n)),
                    opt(row.worst_variance.as_ref().map(|(_, e)| *e)),
                    row.failure
                        .as_ref()
                        .map_or(String::new(), |f| f.epoch.to_string()),
                    row.failure
                        .as_ref()
                        .map_or(String::new(), |f| quote(&f.error)),
                    row.not_psd_epochs.to_string(),
                    format!("{:e}", row.max_asymmetry),
                    opt(row.mean_nis),
                    row.flag
                        .as_ref()
                        .map_or(String::new(), |f| f.epoch.to_string()),
                    row.failing_flag
                        .as_ref()
                        .map_or(String::new(), |f| f.epoch.to_string()),
                    opt(row.ns_per_epoch),
                ];
                *out += &fields.join(",");
                out.push('\n');
            }
        }
    }
}

/// The CSV header matching [`CaseReport::csv_rows`].
pub const CSV_HEADER: &str = "case,parameter,value,label,form,mode,precision,max_rel_p,final_rel_p,max_x_sigma,max_x_state,final_x_sigma,max_direction_ratio,worst_variance_state,worst_variance_error,failure_epoch,failure,not_psd_epochs,max_asymmetry,mean_nis,first_flag_epoch,failing_flag_epoch,ns_per_epoch\n";
