//! # kestrel-ins
//!
//! The INS vertical channel, the first application of kestrel: the system of Seo, Lee & Park,
//! "A new error compensation scheme for INS vertical channel", IFAC 2004.
//!
//! - [`constants`]: `g0`, Earth radius, Schuler frequency, the gravity model;
//! - [`gains`]: damping-loop gain design (direct, time constant with a triple root, poles);
//! - [`channel`]: the free-inertial channel and the damping loop as nonlinear simulations;
//! - [`aiding`]: aiding sensors as plug-ins (the [`aiding::AidingSensor`] trait, a shared
//!   error model, its error-state block, measurement row and simulator; baro, GPS, radar
//!   altimeter, vertical-velocity sensor);
//! - [`sensors`]: barometer (eq. 2), GPS, accelerometer error models and simulators;
//! - [`trajectory`]: declarative constant-acceleration segments and the paper's presets;
//! - [`conventional`]: the 4-state filter of eq. 3–5 with its baro and GPS measurements;
//! - [`proposed`]: the 5-state filter on the loop's error dynamics, eq. 6–8.
//!
//! Everything here is a *model*: it knows nothing of the numerical form that will carry its
//! covariance (that is `kestrel-filter`), nor of Monte Carlo (that is `kestrel-sim`).

pub mod aiding;
pub mod channel;
pub mod constants;
pub mod conventional;
pub mod error;
pub mod gains;
pub mod proposed;
pub mod sensors;
pub mod trajectory;

pub use error::InsError;
