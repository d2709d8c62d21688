//! # kestrel-filter
//!
//! Four numerical forms of the Kalman filter behind one trait, [`KalmanFilter`]:
//!
//! | form | type | time update | measurement update |
//! |---|---|---|---|
//! | conventional | [`CovarianceFilter`] | `Φ P Φ^T + Q_d` | `P - K H P` (batch or sequential) |
//! | Joseph | [`CovarianceFilter`] | `Φ P Φ^T + Q_d` | `(I-KH) P (I-KH)^T + K R K^T` (batch or sequential) |
//! | UD | [`UdFilter`] | Thornton MWGS | Bierman scalar updates |
//! | square root | [`SqrtFilter`] | Householder array | Potter scalar updates |
//!
//! A model from `kestrel-core` is written once and runs through every form unchanged.
//! Every update computes the innovation, `S` and the NIS first ([`Innovation`]), can gate on a
//! chi-square threshold ([`Gate`]), and commits all or nothing: no result that is not finite is
//! ever stored (the covariance form proves most of its results finite from magnitude bounds it
//! carries, and checks the rest). See `docs/forms.md` for the equations, costs and failure modes.
//!
//! ```
//! use kestrel_core::{DiscreteStep, MeasurementModel};
//! use kestrel_filter::{KalmanFilter, UdFilter};
//! use nalgebra::{Matrix1, Matrix1x2, Matrix2, Vector1, Vector2};
//!
//! struct Position;
//! impl MeasurementModel<f64, 2, 1> for Position {
//!     type Op = ();
//!     fn h(&self, _: &()) -> Matrix1x2<f64> { Matrix1x2::new(1.0, 0.0) }
//!     fn r(&self, _: &()) -> Matrix1<f64> { Matrix1::new(0.25) }
//! }
//!
//! let mut kf = UdFilter::new(Vector2::zeros(), Matrix2::identity() * 10.0).unwrap();
//! let step = DiscreteStep::new(Matrix2::new(1.0, 0.1, 0.0, 1.0), Matrix2::identity() * 1e-3).unwrap();
//! kf.predict(&step).unwrap();
//! let outcome = kf.update(&Position, &(), &Vector1::new(1.2), None).unwrap();
//! assert!(outcome.is_accepted());
//! assert!(kf.covariance()[(0, 0)] < 0.25);
//! ```

mod any;
mod bound;
mod covariance;
mod error;
mod innovation;
mod sqrt;
mod traits;
mod ud;

pub use any::AnyFilter;
pub use covariance::{CovarianceFilter, CovarianceUpdate};
pub use error::FilterError;
pub use innovation::{Gate, Innovation, UpdateOutcome};
pub use sqrt::SqrtFilter;
pub use traits::{FormKind, Health, KalmanFilter, UpdateMode};
pub use ud::UdFilter;
