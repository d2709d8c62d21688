//! The mechanizations compared, by identifier.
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

/// One mechanization.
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

    /// Whether the variant runs the conventional filter (which updates with the baro).
    pub fn uses_baro_update(self) -> bool {
        matches!(
            self,
            Variant::ConventionalFeedback | Variant::ConventionalFeedforward
        )
    }

    /// The scenario fields that feed this variant's filter (named in its errors).
    pub fn fields(self) -> &'static str {
        if self.uses_baro_update() {
            crate::experiment::CONVENTIONAL_FIELDS
        } else {
            crate::experiment::PROPOSED_FIELDS
        }
    }

    /// NEES degrees of freedom (the filter's state dimension; 0 without a filter).
    pub fn nees_dof(self) -> usize {
        match self {
            Variant::ConventionalFeedback | Variant::ConventionalFeedforward => 4,
            Variant::ProposedFeedforward
            | Variant::ProposedFeedforwardEkf
            | Variant::ProposedFeedback => 5,
            Variant::BaroLoop => 0,
        }
    }
}
