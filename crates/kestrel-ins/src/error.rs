//! Typed errors of the vertical-channel crate.

/// Errors from building vertical-channel models, sensors, trajectories and loops.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InsError {
    /// A parameter was outside its valid range.
    #[error("invalid {name}: {reason}")]
    InvalidParameter {
        /// The parameter (as named in scenario files).
        name: &'static str,
        /// Why.
        reason: &'static str,
    },
    /// The loop gains give an unstable loop.
    #[error("loop gains K1={k1:?}, K2={k2:?}, K3={k3:?} give an unstable loop")]
    UnstableLoop {
        /// K1.
        k1: f64,
        /// K2.
        k2: f64,
        /// K3.
        k3: f64,
    },
    /// The truth samples of a trajectory cannot be allocated.
    #[error("{samples} truth samples cannot be allocated")]
    TooLarge {
        /// Samples asked for.
        samples: usize,
    },
    /// A trajectory segment does not fit the integration grid.
    #[error(
        "trajectory segment {index}: duration {duration:?} s is not a whole number of INS steps of {dt:?} s"
    )]
    SegmentOffGrid {
        /// Segment index.
        index: usize,
        /// Its duration.
        duration: f64,
        /// The INS step.
        dt: f64,
    },
}
