//! The variants a study compares: the paper's six, by identifier ([`Variant`]), and any
//! declared in a scenario's `[[variant]]` tables ([`VariantSpec`]). A variant is a
//! mechanization (the navigator the filter corrects, see [`crate::mechanization`]), a
//! compensation (feedforward or feedback), the aiding sensors its filter measures, the
//! linearisation point of the loop's `F(h)`, and an optional χ² innovation gate.
//!
//! The paper's six:
//!
//! | id | filter | INS / loop | compensation | states reset after each update |
//! |---|---|---|---|---|
//! | `conventional-feedback` | eq. 3–5, baro + GPS | free-inertial | INS `h`, `V` corrected | `δh`, `δV` (now in the INS); `B`, `S` kept: they are sensor errors the filter keeps estimating |
//! | `conventional-feedforward` | eq. 3–5, baro + GPS | free-inertial, never corrected | output `h - δĥ` | none (eq. 4 with the raw, diverging INS height) |
//! | `proposed-feedforward` | eq. 7–8, GPS | 3rd-order baro loop | output `h_loop - δĥ` | none |
//! | `proposed-feedforward-ekf` | eq. 7–8, GPS, `F(h)` at the estimated true height `h_loop - δĥ` | 3rd-order baro loop | output `h_loop - δĥ` | none |
//! | `proposed-feedback` | eq. 7–8, GPS | 3rd-order baro loop | loop `h`, `V`, `a` corrected; `B̂`, `Ŝ` applied to the loop's baro input | all five: the loop errors are in the loop, the baro errors in the baro correction |
//! | `baro-loop` | none | 3rd-order baro loop | none | — (baseline: what the loop alone achieves) |
//!
//! Why `proposed-feedforward-ekf`: in feedforward the loop's error `δh` is never removed (it
//! carries the whole baro bias and scale-factor error, tens of metres), so linearising `F(h)`
//! at the raw loop height leaves an unmodelled bilinear term `K·S·δh` in the loop's baro input.
//! It does not change the altitude output but biases the `B`, `S` estimates and makes the
//! filter inconsistent (ANEES 11 against 5 by 600 s on trajectory II, 1000 runs). Linearising
//! at the filter's best estimate of the true height, as an extended Kalman filter would,
//! removes it; we show both readings.
//!
//! In `proposed-feedback` the applied baro correction `B_c` is propagated between updates with
//! the bias's own mean dynamics (`B_c ← e^{-Δt/τ} B_c`), so that the residual `B - B_c` obeys
//! the model's `Ḃ = -B/τ + w` and the zeroed filter states remain valid; `S_c` is constant.

use serde::{Deserialize, Serialize};

/// One of the paper's mechanizations (a preset [`VariantSpec`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variant {
    /// Conventional filter, INS corrected after each update.
    ConventionalFeedback,
    /// Conventional filter, INS never corrected.
    ConventionalFeedforward,
    /// Proposed filter, loop output corrected.
    ProposedFeedforward,
    /// Proposed filter, loop output corrected, `F(h)` linearised at the estimated true height.
    ProposedFeedforwardEkf,
    /// Proposed filter, loop and baro input corrected.
    ProposedFeedback,
    /// The baro-inertial loop alone.
    BaroLoop,
}

impl Variant {
    /// Every variant.
    pub const ALL: [Variant; 6] = [
        Variant::ConventionalFeedback,
        Variant::ConventionalFeedforward,
        Variant::ProposedFeedforward,
        Variant::ProposedFeedforwardEkf,
        Variant::ProposedFeedback,
        Variant::BaroLoop,
    ];

    /// The identifier used on the command line and in scenario files.
    pub fn id(self) -> &'static str {
        match self {
            Variant::ConventionalFeedback => "conventional-feedback",
            Variant::ConventionalFeedforward => "conventional-feedforward",
            Variant::ProposedFeedforward => "proposed-feedforward",
            Variant::ProposedFeedforwardEkf => "proposed-feedforward-ekf",
            Variant::ProposedFeedback => "proposed-feedback",
            Variant::BaroLoop => "baro-loop",
        }
    }

    /// Parses an identifier.
    pub fn from_id(id: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|v| v.id() == id)
    }

    /// The preset's specification: the paper's sensors `baro` and `gps`, no gate.
    pub fn spec(self) -> VariantSpec {
        let (mechanization, compensation, linearise) = match self {
            Variant::ConventionalFeedback => (
                Mechanization::Conventional,
                Compensation::Feedback,
                Linearisation::Navigation,
            ),
            Variant::ConventionalFeedforward => (
                Mechanization::Conventional,
                Compensation::Feedforward,
                Linearisation::Navigation,
            ),
            Variant::ProposedFeedforward => (
                Mechanization::Proposed,
                Compensation::Feedforward,
                Linearisation::Navigation,
            ),
            Variant::ProposedFeedforwardEkf => (
                Mechanization::Proposed,
                Compensation::Feedforward,
                Linearisation::Estimate,
            ),
            Variant::ProposedFeedback => (
                Mechanization::Proposed,
                Compensation::Feedback,
                Linearisation::Navigation,
            ),
            Variant::BaroLoop => (
                Mechanization::Loop,
                Compensation::Feedforward,
                Linearisation::Navigation,
            ),
        };
        let sensors = match mechanization {
            Mechanization::Conventional => vec!["baro".into(), "gps".into()],
            Mechanization::Proposed => vec!["gps".into()],
            Mechanization::Loop => vec![],
        };
        VariantSpec {
            name: self.id().into(),
            mechanization,
            compensation,
            sensors,
            input: "baro".into(),
            linearise,
            gate: None,
        }
    }
}

/// The navigator a variant's filter estimates the errors of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mechanization {
    /// The free-inertial channel, error states `[δh, δv]` (eq. 3), every sensor measured.
    Conventional,
    /// The 3rd-order baro-inertial loop, error states `[δh, δv, δa]` plus its input
    /// barometer's bias and scale factor (eq. 7), the other sensors measured.
    Proposed,
    /// The loop alone, no filter.
    Loop,
}

/// How a variant's estimates reach its output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Compensation {
    /// The output is the navigator's minus the estimated error; the navigator is never
    /// corrected.
    Feedforward,
    /// The estimated errors are fed back into the navigator after each update and the
    /// corresponding states reset to zero.
    Feedback,
}

/// Where the proposed filter linearises `F(h)` (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Linearisation {
    /// At the navigator's height (the paper).
    Navigation,
    /// At the estimated true height, navigator minus estimated error (an EKF).
    Estimate,
}

/// A variant: a `[[variant]]` table of a scenario, or a preset's [`Variant::spec`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariantSpec {
    /// Identifier (unique; not a preset's).
    pub name: String,
    /// The navigator the filter corrects.
    pub mechanization: Mechanization,
    /// Feedforward or feedback.
    #[serde(default = "feedforward")]
    pub compensation: Compensation,
    /// The sensors the filter measures, by name, in update order.
    #[serde(default)]
    pub sensors: Vec<String>,
    /// The loop's input barometer (proposed and loop mechanizations).
    #[serde(default = "baro")]
    pub input: String,
    /// Where `F(h)` is linearised (proposed mechanization).
    #[serde(default = "navigation")]
    pub linearise: Linearisation,
    /// A χ² innovation gate: the acceptance probability of a consistent filter's scalar
    /// update (none: every measurement is applied).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gate: Option<f64>,
}

fn feedforward() -> Compensation {
    Compensation::Feedforward
}
fn baro() -> String {
    "baro".into()
}
fn navigation() -> Linearisation {
    Linearisation::Navigation
}

/// A variant ready to run: its specification, its sensors by index and its assembled model.
#[derive(Debug, Clone)]
pub struct ResolvedVariant {
    /// The specification.
    pub spec: VariantSpec,
    /// The preset it is, if it is one of the paper's.
    pub preset: Option<Variant>,
    /// The measured sensors' indices in [`crate::scenario::Resolved::sensors`], in update order.
    pub sensors: Vec<usize>,
    /// The loop's input barometer's index (proposed and loop mechanizations).
    pub input: Option<usize>,
    /// The filter's assembled model (`None` for the loop alone).
    pub model: Option<crate::mechanization::Assembled>,
    /// The innovation gate.
    pub gate: Option<kestrel_filter::Gate<f64>>,
    /// The scenario fields that feed its filter (named in its errors).
    pub fields: String,
}

impl ResolvedVariant {
    /// The identifier.
    pub fn id(&self) -> &str {
        &self.spec.name
    }
    /// NEES degrees of freedom (the filter's state dimension; 0 without a filter).
    pub fn nees_dof(&self) -> usize {
        self.model.as_ref().map_or(0, |m| m.len())
    }
    /// Whether the filter measures sensor `s`.
    pub fn measures(&self, s: usize) -> bool {
        self.sensors.contains(&s)
    }
}
