#![doc = include_str!("../README.md")]
//!
//! ## Crate map
//!
//! - [`analysis`]: observability and consistency statistics;
//! - [`core`]: scalar trait, model traits, discretisation, noise processes, kernels;
//! - [`filter`]: the numerical forms behind one trait;
//! - [`ins`]: the INS vertical channel (damping loops, sensor models, the paper's filters);
//! - [`sim`]: the Monte Carlo engine;
//! - [`vertical`]: the paper's study (mechanizations, compensation, scenarios, report).

pub use kestrel_analysis as analysis;
pub use kestrel_core as core;
pub use kestrel_filter as filter;
pub use kestrel_ins as ins;
pub use kestrel_sim as sim;
pub use kestrel_vertical as vertical;

/// The names most programs need.
pub mod prelude {
    pub use kestrel_core::{
        ContinuousModel, DiscreteStep, Discretiser, FirstOrder, LinearSensor, LtiModel,
        MeasurementModel, Scalar, SpectralDensity, Taylor, VanLoan,
    };
    pub use kestrel_filter::{
        AnyFilter, CovarianceFilter, FilterError, FormKind, Gate, KalmanFilter, SqrtFilter,
        UdFilter, UpdateMode, UpdateOutcome,
    };
}
