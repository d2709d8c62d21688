//! A scenario's filters as forms-lab problems (`kestrel forms --scenario FILE`, and the
//! built-in cases `paper-conventional` and `paper-proposed` on the embedded scenario).
//!
//! One run (run 0 of the scenario's seed) of each trajectory is flown as in the Monte Carlo
//! experiment ([`crate::experiment`], the same loop and the same assembled model), and what the
//! variant's filter sees is recorded: at each filter epoch its time update `(Φ, Q_d)` and
//! every scalar update `z = q(nav) - y`, `H`, `R` of its sensors, in order. That record is
//! the lab's fixed problem, with the assembled model's prior and state names.
//!
//! Only a variant whose inputs do not depend on its filter is a fixed problem: feedforward
//! compensation with `F(h)` linearised at the navigator's height. Feedback feeds each form's
//! own estimate back into the mechanization and the EKF linearisation reads it, so the forms
//! would no longer see the same inputs. A gated variant's record holds every reading offered
//! to its filter; the lab applies them all (it compares forms, not gates). The recording
//! flight runs no filter (its inputs do not depend on one), so that a form that fails on this
//! problem is reported by the lab rather than stopping the recording.

use std::sync::Arc;

use kestrel_filter::FormKind;
use kestrel_lab::problem::{Epoch, Problem, Update};
use kestrel_lab::report::{CaseReport, Point};
use kestrel_lab::{Config, compare};
use kestrel_sim::{Experiment, RunRecord, SeedBank};
use nalgebra::{SMatrix, SVector};

use crate::experiment::{RunError, Tap, VerticalExperiment};
use crate::mechanization::with_states;
use crate::scenario::Resolved;
use crate::variant::{Compensation, Linearisation, ResolvedVariant, Variant};

/// The ids and titles of the built-in cases: the paper's two feedforward filters on the
/// embedded scenario.
pub const CASES: [(&str, &str); 2] = [
    (
        "paper-conventional",
        "the paper's conventional filter (baro and GPS), feedforward, over each trajectory",
    ),
    (
        "paper-proposed",
        "the paper's proposed filter (GPS on the loop's error dynamics), feedforward, over each trajectory",
    ),
];

/// Whether variant `v` is a fixed problem for the lab (see the module documentation).
pub fn replayable(v: &ResolvedVariant) -> bool {
    v.model.is_some()
        && v.spec.compensation == Compensation::Feedforward
        && v.spec.linearise == Linearisation::Navigation
}

/// The lab's case id of variant `v`: `paper-conventional` and `paper-proposed` for the paper's
/// feedforward filters, the variant's name for any other.
pub fn case_id(v: &ResolvedVariant) -> &str {
    match v.preset {
        Some(Variant::ConventionalFeedforward) => CASES[0].0,
        Some(Variant::ProposedFeedforward) => CASES[1].0,
        _ => v.id(),
    }
}

/// The lab's cases of the scenario: every [`replayable`] variant whose case id `wanted`
/// accepts, one point per trajectory (a case not wanted is not computed).
///
/// # Errors
///
/// [`RunError`] if a trajectory cannot be sampled, its sensors simulated or the recording
/// flight fails (what the Monte Carlo experiment would report for the same scenario).
pub fn cases(
    resolved: &Resolved,
    cfg: &Config,
    wanted: impl Fn(&str) -> bool,
) -> Result<Vec<CaseReport>, RunError> {
    // The recording flight builds a filter it never runs: of the Joseph form, which takes any
    // positive semi-definite prior (the information form refuses a zero variance).
    let mut recording = resolved.clone();
    recording.form = FormKind::Joseph;
    let resolved = &recording;
    let chosen: Vec<usize> = (0..resolved.variants.len())
        .filter(|&i| {
            let v = &resolved.variants[i];
            replayable(v) && wanted(case_id(v))
        })
        .collect();
    let mut points: Vec<Vec<Point>> = vec![Vec::new(); chosen.len()];
    for t in 0..resolved.trajectories.len() {
        let e = VerticalExperiment::new(resolved, t)?;
        let sc = &resolved.scenario;
        let seeds = SeedBank {
            master: sc.run.trajectory_streams.seed(sc.run.seed, t),
            run: 0,
        };
        let s = e.sensors(seeds)?;
        let mut out = RunRecord::new(&e.layout());
        for (c, &vi) in chosen.iter().enumerate() {
            let v = &resolved.variants[vi];
            let n = v.nees_dof();
            let mut tap = Record::new(n);
            e.run_variant(e.handles.variants[vi], v, &s, false, &mut out, &mut tap)?;
            let report = with_states!(n, |N| compare(&tap.problem::<N>(v), cfg), continue);
            points[c].push(Point {
                value: None,
                label: Some(e.trajectory.name.clone()),
                report,
            });
        }
    }
    Ok(chosen
        .iter()
        .zip(points)
        .map(|(&vi, points)| {
            let v = &resolved.variants[vi];
            let (title, source) = match CASES.iter().find(|(id, _)| *id == case_id(v)) {
                Some((_, title)) => (
                    title.to_string(),
                    "Seo, Lee & Park (IFAC 2004): the conventional filter (eq. 4-8) and the \
                     proposed filter on the loop's error dynamics (eq. 9-12), feedforward, run 0 \
                     of the scenario"
                        .to_string(),
                ),
                None => (
                    format!(
                        "variant {} ({:?} mechanization, feedforward; states {}), over each trajectory",
                        v.id(),
                        v.spec.mechanization,
                        v.model.as_ref().map_or(String::new(), |m| m.names.join(", "))
                    ),
                    "the scenario's declared variant, run 0 of the scenario".to_string(),
                ),
            };
            CaseReport {
                id: case_id(v).into(),
                title,
                source,
                parameter: None,
                points,
            }
        })
        .collect())
}

/// One recorded epoch: the time update `(Φ, Q_d)` and the scalar updates `(H, R, z)`,
/// matrices column-major.
type Recorded = (Option<(Vec<f64>, Vec<f64>)>, Vec<(Vec<f64>, f64, f64)>);

/// The record of one flight, epoch by epoch.
struct Record {
    n: usize,
    epochs: Vec<Recorded>,
    current: Recorded,
}

impl Record {
    fn new(n: usize) -> Self {
        Self {
            n,
            epochs: Vec::new(),
            current: (None, Vec::new()),
        }
    }

    /// The record as a lab problem of dimension `N` (the recorded dimension), with the
    /// variant's prior and state names.
    fn problem<const N: usize>(&self, v: &ResolvedVariant) -> Problem<N, 1> {
        debug_assert_eq!(N, self.n);
        let epochs: Vec<Epoch<N, 1>> = self
            .epochs
            .iter()
            .map(|(step, updates)| Epoch {
                step: step.as_ref().map(|(phi, qd)| {
                    (
                        SMatrix::<f64, N, N>::from_column_slice(phi),
                        SMatrix::<f64, N, N>::from_column_slice(qd),
                    )
                }),
                updates: updates
                    .iter()
                    .map(|(h, r, z)| Update {
                        h: SMatrix::<f64, 1, N>::from_column_slice(h),
                        r: SMatrix::<f64, 1, 1>::new(*r),
                        z: SVector::<f64, 1>::new(*z),
                    })
                    .collect(),
            })
            .collect();
        let (p0, names) = match v.model.as_ref() {
            Some(m) => (m.prior::<N>(), m.names.clone()),
            None => (SMatrix::zeros(), Vec::new()),
        };
        let epochs = Arc::new(epochs);
        let count = epochs.len();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        Problem::new(SVector::zeros(), p0, count, move |k, e| {
            e.step = epochs[k].step;
            e.updates.extend(epochs[k].updates.iter().cloned());
        })
        .with_state_names(&names)
    }
}

impl Tap for Record {
    const FILTERS: bool = false;
    fn step(&mut self, phi: &[f64], qd: &[f64]) {
        debug_assert_eq!(phi.len(), self.n * self.n);
        self.current.0 = Some((phi.to_vec(), qd.to_vec()));
    }
    fn update(&mut self, h: &[f64], r: f64, z: f64) {
        self.current.1.push((h.to_vec(), r, z));
    }
    fn end_epoch(&mut self) {
        self.epochs.push(std::mem::take(&mut self.current));
    }
}
