//! Running a scenario end to end and writing its results.
//!
//! Output directory layout (written to a staging directory and moved into place only when
//! complete, so an error leaves no partial output):
//!
//! ```text
//! {out}/summary.md                     tables and the claim-by-claim verdicts
//! {out}/summary.json                   window statistics, consistency, paired comparisons, claims, scenario
//! {out}/scenario.toml                  the scenario that produced these results
//! {out}/{trajectory}.csv               per-epoch RMS, predicted sigma, mean error, ANEES
//! {out}/figures/{trajectory}-*.png|svg trajectory; altitude/velocity RMS, feedforward and feedback
//! ```

use std::path::{Path, PathBuf};

use kestrel_sim::output::{OutputError, Replace, Staging, series_csv};
use kestrel_sim::{Settings, SimError, plot};
use rayon::prelude::*;

use crate::experiment::{RunError, VerticalExperiment};
use crate::report;
pub use crate::results::TrajectoryResult;
use crate::scenario::{Footprint, Resolved, Scenario};
use crate::variant::Variant;

/// Options that override the scenario from the command line (threads and figures are
/// arguments of [`simulate`] and [`write`](fn@write), not scenario settings).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// Runs per trajectory.
    pub runs: Option<usize>,
    /// Master seed.
    pub seed: Option<u64>,
}

/// Errors of a reproduction.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReproduceError {
    /// The scenario is invalid.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The Monte Carlo failed.
    #[error("{trajectory}: {source}")]
    Sim {
        /// Trajectory.
        trajectory: String,
        /// The error.
        source: SimError<RunError>,
    },
    /// Setup failed.
    #[error(transparent)]
    Setup(#[from] RunError),
    /// Writing failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The worker thread pool could not be built.
    #[error("thread pool: {0}")]
    ThreadPool(String),
    /// The study would not fit this machine (estimated before any simulation).
    #[error(
        "the study needs about {estimate:.3e} {unit} of {what}, more than {limit:.3e} {unit}; it is set by {fields}"
    )]
    TooLarge {
        /// `memory` or `work`.
        what: &'static str,
        /// The estimate.
        estimate: f64,
        /// The limit.
        limit: f64,
        /// `bytes` or `INS steps`.
        unit: &'static str,
        /// The scenario fields that make it large.
        fields: &'static str,
    },
}

/// Refuses a study that would not fit: more memory than the machine has available
/// ([`kestrel_sim::available_memory`]) or more than [`Footprint::MAX_WORK`] INS steps.
///
/// # Errors
///
/// [`ReproduceError::TooLarge`] naming the quantity, the estimate and the fields.
pub fn check_footprint(resolved: &Resolved, threads: usize) -> Result<Footprint, ReproduceError> {
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let f = resolved.footprint(threads);
    let memory = kestrel_sim::available_memory();
    if f.bytes.is_nan() || f.bytes > memory {
        return Err(ReproduceError::TooLarge {
            what: "memory",
            estimate: f.bytes,
            limit: memory,
            unit: "bytes",
            fields: "run.duration × rates.ins_hz (truth and sensor samples per run), rates.filter_hz and run.variants (records per epoch)",
        });
    }
    if f.work.is_nan() || f.work > Footprint::MAX_WORK {
        return Err(ReproduceError::TooLarge {
            what: "work",
            estimate: f.work,
            limit: Footprint::MAX_WORK,
            unit: "INS steps",
            fields: "run.duration × rates.ins_hz × run.variants × run.runs × the trajectories",
        });
    }
    Ok(f)
}

/// Applies overrides and validates.
///
/// # Errors
///
/// [`ReproduceError::Scenario`] naming the first invalid field (after the overrides).
pub fn resolve(scenario: &Scenario, o: &Overrides) -> Result<Resolved, ReproduceError> {
    let mut sc = scenario.clone();
    if let Some(r) = o.runs {
        sc.run.runs = r;
    }
    if let Some(s) = o.seed {
        sc.run.seed = s;
    }
    Ok(sc.resolve()?)
}

/// Runs every trajectory of a resolved scenario. `progress(trajectory, done, total)`.
///
/// # Errors
///
/// [`ReproduceError::TooLarge`] before anything runs if the study would not fit
/// ([`check_footprint`]); [`ReproduceError::Setup`] or [`ReproduceError::Sim`] naming the
/// trajectory, variant, time and scenario fields of a failure.
pub fn simulate(
    resolved: &Resolved,
    threads: usize,
    mut progress: impl FnMut(&str, usize, usize),
) -> Result<Vec<TrajectoryResult>, ReproduceError> {
    check_footprint(resolved, threads)?;
    let sc = &resolved.scenario;
    let mut settings = Settings {
        runs: sc.run.runs,
        seed: sc.run.seed,
        threads,
        windows: sc.run.windows.iter().map(|w| (w[0], w[1])).collect(),
    };
    let mut out = Vec::new();
    for i in 0..resolved.trajectories.len() {
        settings.seed = sc.run.trajectory_streams.seed(sc.run.seed, i);
        let x = VerticalExperiment::new(resolved, i)?;
        let name = x.trajectory.name.clone();
        let summary =
            kestrel_sim::run(&x, &settings, |d, t| progress(&name, d, t)).map_err(|source| {
                ReproduceError::Sim {
                    trajectory: name.clone(),
                    source,
                }
            })?;
        out.push(TrajectoryResult {
            name,
            times: x.times(),
            height: x.true_heights(),
            summary,
        });
    }
    Ok(out)
}

fn present<'a>(resolved: &Resolved, ids: &[&'a str]) -> Vec<&'a str> {
    ids.iter()
        .copied()
        .filter(|id| resolved.variants.iter().any(|v| v.id() == *id))
        .collect()
}

/// One file of a trajectory's output (a CSV, or a figure as PNG and SVG).
enum Piece<'a> {
    Csv(&'a TrajectoryResult),
    Trajectory(&'a TrajectoryResult),
    Rms {
        r: &'a TrajectoryResult,
        kind: &'static str,
        vars: &'a [&'a str],
        ch: &'static str,
        unit: &'static str,
    },
    /// The average GPS NIS of every filter with its χ² band.
    Anis {
        r: &'a TrajectoryResult,
        vars: &'a [&'a str],
    },
    /// The forest plot of one claim's paired comparisons.
    Forest(crate::report::Forest),
    /// The ANEES of one filter family (one state dimension) with its χ² band.
    Anees {
        r: &'a TrajectoryResult,
        family: &'a str,
        vars: &'a [&'a str],
    },
}

impl Piece<'_> {
    fn write(&self, staging: &Staging, figures: &Path) -> Result<(), OutputError> {
        match *self {
            Piece::Csv(r) => {
                let csv = series_csv(&r.summary, &[("true_height", &r.height)])?;
                staging.write(&format!("{}.csv", r.name), &csv)
            }
            Piece::Trajectory(r) => plot::trajectory(
                figures,
                &format!("{}-trajectory", r.name),
                &format!("{}: true height", r.name),
                &r.times,
                &r.height,
            ),
            Piece::Rms {
                r,
                kind,
                vars,
                ch,
                unit,
            } => plot::rms(
                figures,
                &format!("{}-{ch}-{kind}", r.name),
                &format!("{}: {ch} error, {}", r.name, vars.join(", ")),
                &r.summary,
                ch,
                unit,
                vars,
                Some(&r.height),
            ),
            Piece::Anis { r, vars } => plot::anis(
                figures,
                &format!("{}-nis", r.name),
                &format!("{}: average GPS NIS of the filters", r.name),
                &r.summary,
                vars,
            )
            .map(|_| ()),
            Piece::Forest(ref f) => plot::forest(figures, &f.stem, &f.title, &f.x_desc, &f.rows),
            Piece::Anees { r, family, vars } => plot::anees(
                figures,
                &format!("{}-anees-{family}", r.name),
                &format!(
                    "{}: ANEES of the {family} filters, {}",
                    r.name,
                    vars.join(", ")
                ),
                &r.summary,
                vars,
            )
            .map(|_| ()),
        }
    }
}

/// Writes every output into `out` (atomically, and only if `out` is kestrel's to replace:
/// [`kestrel_sim::output::staging`]), on `threads` worker threads (0: all cores).
///
/// # Errors
///
/// [`ReproduceError::Output`] if `out` is refused or a file cannot be written (the target is
/// then as it was), [`ReproduceError::ThreadPool`] if the pool cannot be built.
pub fn write(
    resolved: &Resolved,
    results: &[TrajectoryResult],
    out: &Path,
    replace: Replace,
    plots: bool,
    threads: usize,
    extra: &[(&str, String)],
) -> Result<PathBuf, ReproduceError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| ReproduceError::ThreadPool(e.to_string()))?;
    let staging = Staging::begin(out, replace)?;
    let claims = report::evaluate(resolved, results);
    let figures = staging.path().join("figures");
    if plots {
        std::fs::create_dir_all(&figures).map_err(|source| OutputError::Io {
            path: figures.clone(),
            source,
        })?;
    }
    let ff = present(
        resolved,
        &[
            Variant::ProposedFeedforward.id(),
            Variant::ConventionalFeedback.id(),
            Variant::ConventionalFeedforward.id(),
        ],
    );
    let fb = present(
        resolved,
        &[
            Variant::ProposedFeedback.id(),
            Variant::ConventionalFeedback.id(),
            Variant::ConventionalFeedforward.id(),
        ],
    );
    let conventional = present(
        resolved,
        &[
            Variant::ConventionalFeedback.id(),
            Variant::ConventionalFeedforward.id(),
        ],
    );
    let proposed = present(
        resolved,
        &[
            Variant::ProposedFeedforward.id(),
            Variant::ProposedFeedforwardEkf.id(),
            Variant::ProposedFeedback.id(),
        ],
    );
    // The scenario's declared variants: one comparison figure, and their ANEES grouped by
    // state dimension (the NEES's degrees of freedom).
    let declared: Vec<&str> = resolved
        .variants
        .iter()
        .filter(|v| v.preset.is_none() && v.model.is_some())
        .map(|v| v.id())
        .collect();
    let mut families: Vec<(String, Vec<&str>)> = Vec::new();
    for v in resolved
        .variants
        .iter()
        .filter(|v| declared.contains(&v.id()))
    {
        let family = format!("{}-state", v.nees_dof());
        match families.iter_mut().find(|(f, _)| *f == family) {
            Some((_, vars)) => vars.push(v.id()),
            None => families.push((family, vec![v.id()])),
        }
    }
    let filters: Vec<&str> = conventional
        .iter()
        .chain(&proposed)
        .copied()
        .chain(
            resolved
                .variants
                .iter()
                .filter(|v| {
                    declared.contains(&v.id()) && resolved.nis_sensor.is_some_and(|k| v.measures(k))
                })
                .map(|v| v.id()),
        )
        .collect();
    let mut pieces = Vec::new();
    for r in results {
        pieces.push(Piece::Csv(r));
        if plots {
            pieces.push(Piece::Trajectory(r));
            if !filters.is_empty() {
                pieces.push(Piece::Anis { r, vars: &filters });
            }
            for (family, vars) in [("conventional", &conventional), ("proposed", &proposed)]
                .into_iter()
                .chain(families.iter().map(|(f, v)| (f.as_str(), v)))
            {
                if !vars.is_empty() {
                    pieces.push(Piece::Anees { r, family, vars });
                }
            }
            if !declared.is_empty() {
                for (ch, unit) in [("altitude", "m"), ("velocity", "m/s")] {
                    pieces.push(Piece::Rms {
                        r,
                        kind: "declared",
                        vars: &declared,
                        ch,
                        unit,
                    });
                }
            }
            // A comparison figure only for a proposed variant the scenario contains.
            for (kind, vars) in [("feedforward", &ff), ("feedback", &fb)]
                .into_iter()
                .filter(|(kind, vars)| vars.iter().any(|v| *v == format!("proposed-{kind}")))
            {
                for (ch, unit) in [("altitude", "m"), ("velocity", "m/s")] {
                    pieces.push(Piece::Rms {
                        r,
                        kind,
                        vars,
                        ch,
                        unit,
                    });
                }
            }
        }
    }
    // The claims' forest plots, for the paper's study only (`report::claims_apply`).
    if plots && crate::report::claims_apply(resolved).is_ok() {
        pieces.extend(
            crate::report::forests(results)
                .into_iter()
                .map(Piece::Forest),
        );
    }
    // Every piece is its own file, so they are written in parallel (rendering a figure is
    // most of the output's time); the first error aborts, and the staging directory is then
    // deleted whole.
    pool.install(|| {
        pieces
            .par_iter()
            .try_for_each(|piece| piece.write(&staging, &figures))
    })?;
    let json = serde_json::json!({
        "tool": concat!("kestrel ", env!("CARGO_PKG_VERSION")),
        "runs": resolved.scenario.run.runs,
        "seed": resolved.scenario.run.seed,
        "form": resolved.form.id(),
        "gains": resolved.gains,
        // Each variant's filter: its sensors and its assembled state, named.
        "variants": resolved.variants.iter().map(|v| serde_json::json!({
            "name": v.id(),
            "paper": v.preset.is_some(),
            "mechanization": v.spec.mechanization,
            "compensation": v.spec.compensation,
            "sensors": v.sensors.iter().map(|&k| resolved.sensors[k].name()).collect::<Vec<_>>(),
            "states": v.model.as_ref().map_or(Vec::new(), |m| m.names.clone()),
        })).collect::<Vec<_>>(),
        "trajectories": results.iter().map(|r| serde_json::json!({
            "name": r.name,
            "window_stats": r.summary.window_stats,
            "consistency": r.summary.consistency,
            "paired": r.summary.paired,
            "run_stats": r.summary.run_stats,
        })).collect::<Vec<_>>(),
        "claims": claims,
        "scenario": resolved.scenario,
    });
    staging.write(
        "summary.json",
        serde_json::to_string_pretty(&json)
            .map_err(OutputError::Json)?
            .as_bytes(),
    )?;
    let toml = toml::to_string_pretty(&resolved.scenario)
        .unwrap_or_else(|e| format!("# could not serialise: {e}\n"));
    staging.write("scenario.toml", toml.as_bytes())?;
    staging.write(
        "summary.md",
        report::markdown(resolved, results, &claims).as_bytes(),
    )?;
    for (name, text) in extra {
        staging.write(name, text.as_bytes())?;
    }
    Ok(staging.commit()?)
}

/// One claim's tally: its id, statement, and each distinct verdict with the replicates that
/// gave it.
pub type ClaimTally = (&'static str, &'static str, Vec<(String, usize)>);

/// How often each claim's verdict came out over independent replicates of the whole study.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplicateTally {
    /// The master seed of each replicate.
    pub seeds: Vec<u64>,
    /// Per claim: its id, statement, and each distinct verdict with the replicates that gave it
    /// (most frequent first).
    pub claims: Vec<ClaimTally>,
}

/// Runs `k` independent replicates of the study, the `i`-th with master seed
/// `scenario seed + i` (so the first is the study itself), and tallies each claim's verdicts.
/// `progress(i)` is called after replicate `i`.
///
/// # Errors
///
/// As [`simulate`].
pub fn replicates(
    resolved: &Resolved,
    k: usize,
    threads: usize,
    mut progress: impl FnMut(usize),
) -> Result<ReplicateTally, ReproduceError> {
    let mut seeds = Vec::with_capacity(k);
    let mut tally: Vec<ClaimTally> = Vec::new();
    for i in 0..k {
        let mut r = resolved.clone();
        r.scenario.run.seed = resolved.scenario.run.seed.wrapping_add(i as u64);
        seeds.push(r.scenario.run.seed);
        let results = simulate(&r, threads, |_, _, _| {})?;
        for c in report::evaluate(&r, &results) {
            let entry = match tally.iter_mut().find(|t| t.0 == c.id) {
                Some(e) => e,
                None => {
                    tally.push((c.id, c.statement, Vec::new()));
                    tally.last_mut().expect("just pushed")
                }
            };
            match entry.2.iter_mut().find(|(v, _)| *v == c.verdict) {
                Some((_, n)) => *n += 1,
                None => entry.2.push((c.verdict, 1)),
            }
        }
        progress(i);
    }
    for t in &mut tally {
        t.2.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    }
    Ok(ReplicateTally {
        seeds,
        claims: tally,
    })
}

impl ReplicateTally {
    /// The tally as Markdown (`replicates.md`).
    pub fn markdown(&self, runs: usize) -> String {
        let k = self.seeds.len();
        let mut s = format!(
            "# kestrel: the claims' verdicts over {k} replicates\n\n{k} independent replicates of the whole study ({runs} runs per trajectory each; master seeds {} to {}). A verdict that changes between replicates is decided by the draw, not by the filters.\n\n",
            self.seeds.first().copied().unwrap_or(0),
            self.seeds.last().copied().unwrap_or(0)
        );
        for (id, statement, verdicts) in &self.claims {
            s.push_str(&format!(
                "## ({id}) {statement}\n\n| verdict | replicates |\n|---|---|\n"
            ));
            for (v, n) in verdicts {
                // A `|` inside a cell would end it.
                let v = v.replace('|', "\\|");
                s.push_str(&format!("| {v} | {n} of {k} |\n"));
            }
            s.push('\n');
        }
        s
    }
}
