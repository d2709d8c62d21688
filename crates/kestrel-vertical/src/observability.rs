//! Observability of the paper's two filters at fixed heights and along trajectories I–III,
//! and of every variant a scenario declares (its assembled model, with its state names).
//!
//! Configurations: the conventional filter with baro + GPS (eq. 3–5), with GPS only, and the
//! proposed filter with GPS (eq. 7–8). States are scaled by their initial sigmas (table 1).
//!
//! - At a fixed height: the LTI analysis of `(F, H)` ([`kestrel_analysis::observability::rank_report`]).
//! - Along a trajectory: windows of the filter steps (`Φ` at the baro rate, baro rows every
//!   step where used, GPS rows at the GPS rate, `H` and `F` at the true height), the
//!   finite-horizon Gramian per window, and the posterior correlation of the baro bias and
//!   scale factor, `ρ(B, S)` of `(P0^{-1} + W)^{-1}`: |ρ| near 1 means the window cannot tell
//!   them apart. With the conventional filter the baro measures `B + S h`: at constant height
//!   only that sum is seen (and the bias's decay with τ separates them slowly); a height change
//!   separates them.

use faer::Mat;
use kestrel_analysis::AnalysisError;
use kestrel_analysis::convert::to_faer;
use kestrel_analysis::observability::{
    GramianReport, RankReport, Step, correlation, gramian, gramian_report, posterior,
};
use kestrel_analysis::system::{self, Sensor};
use kestrel_core::{Discretiser, VanLoan};
use kestrel_ins::conventional::{BaroMeasurement, ConventionalModel, GpsMeasurement};
use kestrel_ins::proposed::ProposedModel;
use serde::Serialize;

use crate::scenario::{PaperSensors, Resolved};

/// Names of the conventional filter's states.
pub const CONVENTIONAL_STATES: [&str; 4] = ["dh", "dVz", "B", "S"];
/// Names of the proposed filter's states.
pub const PROPOSED_STATES: [&str; 5] = ["dh", "dVz", "da", "B", "S"];

/// A filter configuration analysed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Config {
    /// Conventional filter, baro and GPS.
    ConventionalBaroGps,
    /// Conventional filter, GPS only.
    ConventionalGps,
    /// Proposed filter, GPS.
    ProposedGps,
}

impl Config {
    /// All configurations.
    pub const ALL: [Config; 3] = [
        Config::ConventionalBaroGps,
        Config::ConventionalGps,
        Config::ProposedGps,
    ];
    /// Identifier.
    pub fn id(self) -> &'static str {
        match self {
            Config::ConventionalBaroGps => "conventional-baro-gps",
            Config::ConventionalGps => "conventional-gps",
            Config::ProposedGps => "proposed-gps",
        }
    }
    fn states(self) -> &'static [&'static str] {
        match self {
            Config::ProposedGps => &PROPOSED_STATES,
            _ => &CONVENTIONAL_STATES,
        }
    }
}

/// The LTI analysis of one configuration at one height.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AtHeight {
    /// Configuration.
    pub config: Config,
    /// Height, m.
    pub height: f64,
    /// State names.
    pub states: Vec<&'static str>,
    /// The rank analysis.
    pub report: RankReport,
}

/// One window along a trajectory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowResult {
    /// Window start, s.
    pub start: f64,
    /// Window end, s.
    pub end: f64,
    /// Height change over the window, m.
    pub height_change: f64,
    /// Gramian analysis in scaled coordinates.
    pub gramian: GramianReport,
    /// Posterior correlation of `B` and `S` (prior: the initial sigmas).
    pub rho_bias_scale: f64,
    /// Posterior sigmas of every state (prior + window information).
    pub posterior_sigma: Vec<f64>,
}

/// One configuration along one trajectory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlongTrajectory {
    /// Configuration.
    pub config: Config,
    /// Trajectory.
    pub trajectory: String,
    /// State names.
    pub states: Vec<&'static str>,
    /// Windows.
    pub windows: Vec<WindowResult>,
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// At fixed heights.
    pub at_heights: Vec<AtHeight>,
    /// Along trajectories.
    pub along: Vec<AlongTrajectory>,
    /// Window length, s.
    pub window: f64,
    /// The scenario's declared variants ([`variant_reports`]).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub variants: Vec<VariantReport>,
}

/// One declared variant's assembled model at one height.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantAtHeight {
    /// Height, m.
    pub height: f64,
    /// The LTI analysis, with state and sensor names.
    pub report: system::LtiReport,
}

/// One window of a declared variant along a trajectory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantWindow {
    /// Start, s.
    pub start: f64,
    /// End, s.
    pub end: f64,
    /// The window's Gramian and posterior sigmas.
    pub window: system::Window,
}

/// One declared variant along one trajectory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantAlong {
    /// Trajectory.
    pub trajectory: String,
    /// Windows.
    pub windows: Vec<VariantWindow>,
}

/// The observability of one declared variant's assembled model: at fixed heights (LTI, every
/// measured sensor's row at that height, level flight, `t = 0`) and along each trajectory
/// (the filter's steps at the true height, each sensor's row at the epochs where it delivers
/// a reading: its rate, validity region and outages), states scaled by their prior sigmas (1
/// for a state with a zero prior variance).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantReport {
    /// The variant.
    pub variant: String,
    /// Its state names.
    pub states: Vec<String>,
    /// The states' scales: their prior sigmas (1 for a zero prior variance).
    pub scales: Vec<f64>,
    /// The sensors it measures.
    pub sensors: Vec<String>,
    /// At the heights asked for.
    pub at_heights: Vec<VariantAtHeight>,
    /// Along the trajectories.
    pub along: Vec<VariantAlong>,
}

fn diag(v: &[f64]) -> Mat<f64> {
    Mat::from_fn(v.len(), v.len(), |i, j| if i == j { v[i] } else { 0.0 })
}

/// The paper's sensors of `r`, which its three configurations need.
fn paper(r: &Resolved) -> Result<&PaperSensors, AnalysisError> {
    r.paper.as_ref().ok_or(AnalysisError::InvalidParameter {
        name: "scenario",
        reason: "the paper's configurations need its sensors: `baro` (kind baro, a Gauss-Markov bias and a scale factor, a reading every filter step) and `gps` (kind gps, no bias or scale factor)",
    })
}

fn scales(r: &Resolved, config: Config) -> Result<Vec<f64>, AnalysisError> {
    let sc = &r.scenario;
    let p = paper(r)?;
    Ok(match config {
        Config::ProposedGps => vec![
            sc.initial.height_sigma,
            sc.initial.velocity_sigma,
            sc.initial.compensator_sigma,
            p.baro.bias_initial_sigma,
            p.baro.scale_sigma,
        ],
        _ => vec![
            sc.initial.height_sigma,
            sc.initial.velocity_sigma,
            p.baro.bias_initial_sigma,
            p.baro.scale_sigma,
        ],
    })
}

fn h_rows(config: Config, h: f64, with_baro: bool) -> Vec<(Vec<f64>, f64)> {
    // (row, variance) pairs; the variances are filled in by the caller.
    match config {
        Config::ConventionalBaroGps if with_baro => vec![
            (vec![1.0, 0.0, -1.0, -h], 0.0),
            (vec![1.0, 0.0, 0.0, 0.0], 1.0),
        ],
        Config::ConventionalBaroGps => vec![(vec![1.0, 0.0, -1.0, -h], 0.0)],
        Config::ConventionalGps => vec![(vec![1.0, 0.0, 0.0, 0.0], 1.0)],
        Config::ProposedGps => vec![(vec![1.0, 0.0, 0.0, 0.0, 0.0], 1.0)],
    }
}

/// The LTI analysis at a height.
///
/// # Errors
///
/// [`AnalysisError`] from the LTI analysis (a non-finite model at this height, an
/// eigen-decomposition that fails).
pub fn at_height(r: &Resolved, config: Config, h: f64) -> Result<AtHeight, AnalysisError> {
    let sc = &r.scenario;
    let p = paper(r)?;
    let gps = Sensor::of::<_, 4, 1>("gps", &GpsMeasurement::new(&p.gps), &());
    let s = scales(r, config)?;
    let report = match config {
        Config::ProposedGps => system::lti(
            &ProposedModel::new(r.gains, &p.baro, &sc.accel, r.baro_dt()),
            &h,
            &[Sensor::of::<_, 5, 1>(
                "gps",
                &GpsMeasurement::new(&p.gps),
                &(),
            )],
            &PROPOSED_STATES,
            &s,
            1e-3,
        )?,
        Config::ConventionalBaroGps => system::lti(
            &ConventionalModel::new(&p.baro, &sc.accel),
            &(),
            &[Sensor::of("baro", &BaroMeasurement::new(&p.baro), &h), gps],
            &CONVENTIONAL_STATES,
            &s,
            1e-3,
        )?,
        Config::ConventionalGps => system::lti(
            &ConventionalModel::new(&p.baro, &sc.accel),
            &(),
            &[gps],
            &CONVENTIONAL_STATES,
            &s,
            1e-3,
        )?,
    }
    .report;
    Ok(AtHeight {
        config,
        height: h,
        states: config.states().to_vec(),
        report,
    })
}

/// The windowed analysis along trajectory `index`.
///
/// # Errors
///
/// [`AnalysisError::InvalidParameter`] for an `index` beyond the scenario's trajectories, a
/// trajectory that does not fit the INS grid or a `window` that is not positive; as
/// [`gramian`] for the windows.
pub fn along(
    r: &Resolved,
    config: Config,
    index: usize,
    window: f64,
) -> Result<AlongTrajectory, AnalysisError> {
    let sc = &r.scenario;
    let p = paper(r)?;
    let traj = r
        .trajectories
        .get(index)
        .ok_or(AnalysisError::InvalidParameter {
            name: "trajectory index",
            reason: "beyond the scenario's trajectories",
        })?;
    let truth = traj
        .sample(r.ins_dt(), r.baro_epochs * r.ins_per_baro)
        .map_err(|_| AnalysisError::InvalidParameter {
            name: "trajectory",
            reason: "does not fit the INS grid",
        })?;
    let bdt = r.baro_dt();
    let per_window = (window / bdt).round() as usize;
    if per_window == 0 || per_window > r.baro_epochs {
        return Err(AnalysisError::InvalidParameter {
            name: "window",
            reason: "must be at least one baro interval and at most the duration",
        });
    }
    let (rb, rg) = (p.baro.noise_sigma.powi(2), p.gps.noise_sigma.powi(2));
    let conv = ConventionalModel::new(&p.baro, &sc.accel);
    let conv_phi = to_faer(
        VanLoan
            .discretise_model(&conv, &(), bdt)
            .map_err(|_| AnalysisError::InvalidParameter {
                name: "model",
                reason: "discretisation failed",
            })?
            .step
            .phi(),
    );
    let prop = ProposedModel::new(r.gains, &p.baro, &sc.accel, bdt);
    let affine = prop
        .affine_step::<f64>(bdt)
        .map_err(|_| AnalysisError::InvalidParameter {
            name: "model",
            reason: "discretisation failed",
        })?;
    let s = scales(r, config)?;
    let p0 = diag(&s.iter().map(|x| x * x).collect::<Vec<_>>());
    let (ib, is) = match config {
        Config::ProposedGps => (3, 4),
        _ => (2, 3),
    };
    let mut windows = Vec::new();
    let mut j0 = 0;
    while j0 + per_window <= r.baro_epochs {
        let mut steps = Vec::with_capacity(per_window);
        for j in j0..j0 + per_window {
            let h = truth.h[j * r.ins_per_baro];
            let gps = p.gps_fix(j);
            let phi = match config {
                Config::ProposedGps => to_faer(
                    affine
                        .at(h)
                        .map_err(|_| AnalysisError::InvalidParameter {
                            name: "trajectory",
                            reason: "Phi(h) is not finite at a height of the trajectory",
                        })?
                        .phi(),
                ),
                _ => conv_phi.clone(),
            };
            let mut rows = h_rows(config, h, gps);
            if !gps && config != Config::ConventionalBaroGps {
                rows.clear();
            }
            let n = phi.ncols();
            let (hm, rm) = if rows.is_empty() {
                (Mat::<f64>::zeros(1, n), diag(&[1.0]))
            } else {
                let var: Vec<f64> = rows
                    .iter()
                    .map(|(_, g)| if *g == 0.0 { rb } else { rg })
                    .collect();
                (Mat::from_fn(rows.len(), n, |i, k| rows[i].0[k]), diag(&var))
            };
            steps.push(Step { phi, h: hm, r: rm });
        }
        let w = gramian(&steps)?;
        let post = posterior(&p0, &w)?;
        let h_start = truth.h[j0 * r.ins_per_baro];
        let h_end = truth.h[(j0 + per_window) * r.ins_per_baro];
        windows.push(WindowResult {
            start: j0 as f64 * bdt,
            end: (j0 + per_window) as f64 * bdt,
            height_change: h_end - h_start,
            gramian: gramian_report(&w, &s)?,
            rho_bias_scale: correlation(&post, ib, is)?,
            posterior_sigma: (0..post.nrows()).map(|i| post[(i, i)].sqrt()).collect(),
        });
        j0 += per_window;
    }
    Ok(AlongTrajectory {
        config,
        trajectory: traj.name.clone(),
        states: config.states().to_vec(),
        windows,
    })
}

/// The full report: every configuration at `heights` and along every trajectory.
///
/// # Errors
///
/// As [`at_height`] and [`along`].
pub fn report(r: &Resolved, heights: &[f64], window: f64) -> Result<Report, AnalysisError> {
    report_with(r, heights, window, false)
}

/// [`report`], the declared variants' windows accumulating from `t = 0` if `cumulative`.
///
/// # Errors
///
/// As [`report`].
pub fn report_with(
    r: &Resolved,
    heights: &[f64],
    window: f64,
    cumulative: bool,
) -> Result<Report, AnalysisError> {
    let mut at_heights = Vec::new();
    for &h in heights {
        for c in Config::ALL {
            at_heights.push(at_height(r, c, h)?);
        }
    }
    let mut al = Vec::new();
    for i in 0..r.trajectories.len() {
        for c in Config::ALL {
            al.push(along(r, c, i, window)?);
        }
    }
    Ok(Report {
        at_heights,
        along: al,
        window,
        variants: variant_reports(r, heights, window, cumulative)?,
    })
}

/// [`VariantReport`]s of the scenario's declared variants with a filter, in order; with
/// `cumulative`, every window accumulates the information from `t = 0`.
///
/// # Errors
///
/// [`AnalysisError`] from the analyses, or [`AnalysisError::InvalidParameter`] naming
/// `trajectory` or `sensor` if a trajectory's truth or a sensor's schedule cannot be built
/// (which the scenario's validation already refuses).
pub fn variant_reports(
    r: &Resolved,
    heights: &[f64],
    window: f64,
    cumulative: bool,
) -> Result<Vec<VariantReport>, AnalysisError> {
    let mut out = Vec::new();
    for v in r.variants.iter().filter(|v| v.preset.is_none()) {
        let Some(m) = &v.model else { continue };
        let n = m.len();
        out.push(crate::mechanization::with_states!(
            n,
            |N| variant_report::<N>(r, v, m, heights, window, cumulative),
            Err(AnalysisError::InvalidParameter {
                name: "states",
                reason: "more states than the compiled filter sizes",
            })
        )?);
    }
    Ok(out)
}

fn variant_report<const N: usize>(
    r: &Resolved,
    v: &crate::variant::ResolvedVariant,
    m: &crate::mechanization::Assembled,
    heights: &[f64],
    window: f64,
    cumulative: bool,
) -> Result<VariantReport, AnalysisError> {
    use kestrel_ins::aiding::{self, Kinematics};
    let model = crate::mechanization::Fixed::<N>(m);
    let names: Vec<&str> = m.names.iter().map(|s| s.as_str()).collect();
    let scales: Vec<f64> =
        m.p0.iter()
            .map(|p| if *p > 0.0 { p.sqrt() } else { 1.0 })
            .collect();
    let rows = |at: &Kinematics, delivered: &dyn Fn(usize) -> bool| -> Vec<Sensor> {
        m.measured
            .iter()
            .filter(|b| delivered(b.sensor))
            .map(|b| {
                let s = &*r.sensors[b.sensor];
                let row = aiding::row(s, at);
                let mut h = vec![0.0; N];
                b.fill(&row, &mut h);
                Sensor {
                    name: s.name().to_string(),
                    h: Mat::from_fn(1, N, |_, j| h[j]),
                    r: Mat::from_fn(1, 1, |_, _| row.r),
                }
            })
            .collect()
    };
    let mut at_heights = Vec::new();
    for &h in heights {
        let at = Kinematics { t: 0.0, h, v: 0.0 };
        let report = system::lti(&model, &h, &rows(&at, &|_| true), &names, &scales, 1e-3)?;
        at_heights.push(VariantAtHeight { height: h, report });
    }
    let bad = |name| AnalysisError::InvalidParameter {
        name,
        reason: "refused by the scenario's validation",
    };
    let bdt = r.baro_dt();
    let per_window = ((window / bdt).round() as usize).max(1);
    let mut along = Vec::new();
    for i in 0..r.trajectories.len() {
        let x = crate::experiment::VerticalExperiment::new(r, i).map_err(|_| bad("trajectory"))?;
        let truth = |j: usize| Kinematics {
            t: j as f64 * bdt,
            h: x.truth.h[j * r.ins_per_baro],
            v: x.truth.v[j * r.ins_per_baro],
        };
        // Which readings are delivered depends on the truth, the schedule and the outages
        // only: a noiseless run of each sensor says.
        let mut tracks = Vec::new();
        for b in &m.measured {
            let seeds = kestrel_sim::SeedBank { master: 0, run: 0 };
            let (mut init, mut rng) = (
                seeds.rng(kestrel_sim::Stream::new(0)),
                seeds.rng(kestrel_sim::Stream::new(1)),
            );
            let s = r.sensors[b.sensor].noiseless();
            let t = aiding::simulate(&*s, bdt, r.baro_epochs, truth, &mut init, &mut rng)
                .map_err(|_| bad("sensor"))?;
            tracks.push((b.sensor, t));
        }
        let epochs: Vec<system::Epoch<f64>> = (0..r.baro_epochs)
            .map(|j| {
                let at = truth(j);
                let delivered = |k: usize| {
                    tracks
                        .iter()
                        .any(|(s, t)| *s == k && t.readings[j].is_some())
                };
                system::Epoch {
                    op: at.h,
                    dt: bdt,
                    sensors: rows(&at, &delivered),
                }
            })
            .collect();
        let rep = system::along(
            &model, &VanLoan, &epochs, &names, &scales, per_window, cumulative,
        )?;
        along.push(VariantAlong {
            trajectory: x.trajectory.name.clone(),
            windows: rep
                .windows
                .into_iter()
                .map(|w| VariantWindow {
                    start: w.first as f64 * bdt,
                    end: (w.first + w.epochs) as f64 * bdt,
                    window: w,
                })
                .collect(),
        });
    }
    Ok(VariantReport {
        variant: v.id().to_string(),
        states: m.names.clone(),
        scales,
        sensors: v
            .sensors
            .iter()
            .map(|&k| r.sensors[k].name().to_string())
            .collect(),
        at_heights,
        along,
    })
}

fn fmt_dir(v: &[f64], names: &[&str]) -> String {
    let mut parts: Vec<(f64, String)> = v
        .iter()
        .zip(names)
        .filter(|(x, _)| x.abs() >= 0.05)
        .map(|(x, n)| (x.abs(), format!("{x:+.2} {n}")))
        .collect();
    parts.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap_or(std::cmp::Ordering::Equal));
    parts
        .into_iter()
        .map(|p| p.1)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The report as text.
pub fn text(rep: &Report) -> String {
    let mut s = String::new();
    s.push_str(
        "Observability of the vertical-channel filters (states scaled by their initial sigmas)\n\n",
    );
    s.push_str("At fixed heights (LTI):\n");
    s.push_str(&format!(
        "{:<24} {:>7} {:>5} {:>10}  {:<40} {}\n",
        "configuration", "h [m]", "rank", "condition", "singular values", "weakest direction"
    ));
    for a in &rep.at_heights {
        let sv: Vec<String> = a
            .report
            .singular_values
            .iter()
            .map(|x| format!("{x:.2e}"))
            .collect();
        s.push_str(&format!(
            "{:<24} {:>7.0} {:>5} {:>10.2e}  {:<40} {}\n",
            a.config.id(),
            a.height,
            a.report.rank,
            a.report.condition,
            sv.join(" "),
            fmt_dir(&a.report.weakest_direction, &a.states)
        ));
    }
    s.push_str(&format!("\nAlong trajectories ({} s windows; ρ(B,S) is the posterior bias/scale-factor correlation):\n", rep.window));
    for t in &rep.along {
        s.push_str(&format!("\n{} / {}\n", t.trajectory, t.config.id()));
        s.push_str(&format!(
            "{:>12} {:>9} {:>10} {:>8}  {:<30} {}\n",
            "window [s]", "Δh [m]", "condition", "ρ(B,S)", "posterior σ", "weakest direction"
        ));
        for w in &t.windows {
            let ps: Vec<String> = w
                .posterior_sigma
                .iter()
                .map(|x| format!("{x:.3}"))
                .collect();
            s.push_str(&format!(
                "{:>5.0}-{:<6.0} {:>9.0} {:>10.2e} {:>8.4}  {:<30} {}\n",
                w.start,
                w.end,
                w.height_change,
                w.gramian.condition,
                w.rho_bias_scale,
                ps.join(" "),
                fmt_dir(&w.gramian.weakest_direction, &t.states)
            ));
        }
    }
    if !rep.variants.is_empty() {
        s.push_str(
            "\nDeclared variants (assembled models; states scaled by their prior sigmas):\n",
        );
    }
    for v in &rep.variants {
        let names: Vec<&str> = v.states.iter().map(|x| x.as_str()).collect();
        s.push_str(&format!(
            "\n{}: states {}; measures {}\n",
            v.variant,
            names.join(" "),
            v.sensors.join(", ")
        ));
        s.push_str(&format!(
            "{:>7} {:>5} {:>10}  {:<28} {}\n",
            "h [m]", "rank", "condition", "unobservable", "weakest direction"
        ));
        for a in &v.at_heights {
            s.push_str(&format!(
                "{:>7.0} {:>5} {:>10.2e}  {:<28} {}\n",
                a.height,
                a.report.report.rank,
                a.report.report.condition,
                if a.report.unobservable.is_empty() {
                    "-".to_string()
                } else {
                    a.report.unobservable.join(" ")
                },
                fmt_dir(&a.report.report.weakest_direction, &names)
            ));
        }
        for t in &v.along {
            s.push_str(&format!(
                "  along {} ({} s windows): window [s], condition, posterior σ ({}), weakest direction\n",
                t.trajectory,
                rep.window,
                names.join(" ")
            ));
            for w in &t.windows {
                let ps: Vec<String> = w
                    .window
                    .posterior_sigma
                    .iter()
                    .map(|x| format!("{x:.3}"))
                    .collect();
                s.push_str(&format!(
                    "  {:>5.0}-{:<6.0} {:>10.2e}  {}  {}\n",
                    w.start,
                    w.end,
                    w.window.gramian.condition,
                    ps.join(" "),
                    fmt_dir(&w.window.gramian.weakest_direction, &names)
                ));
            }
        }
    }
    s
}
