//! # kestrel-testkit
//!
//! Reference models with known answers and proptest strategies, shared by the integration
//! tests, the benchmarks and the examples (one place, no copies).
//!
//! - [`reference`](mod@reference): scalar random walk (closed-form steady-state Riccati), constant velocity
//!   (closed-form `Φ`, `Q_d`), the Brown & Hwang oscillator (published `Q_d`), a system with a
//!   known unobservable direction, the Grewal & Andrews ill-conditioned update, and the 5-state
//!   benchmark model.
//! - [`strategies`]: proptest strategies for SPD matrices with condition numbers up to 1e10,
//!   stable and unstable transition matrices, measurement rows, the same draws rounded to
//!   `f32` ([`strategies::in_precision`]), aiding-sensor error models, navigation points and
//!   measurement runs.
//! - [`forms`]: build every numerical form from one prior, for conformance runs.
//! - [`conformance`]: the checks for your own models in your own CI — the measurement Jacobian
//!   against finite differences, every form through your model (one verdict, symmetric, PSD,
//!   within the propagated rounding bound), a Monte Carlo NEES/NIS test, and that rounding
//!   bound itself ([`conformance::RoundingBound`]).
//! - [`sensor`]: the checks for an aiding-sensor kind — its measurement row against finite
//!   differences of its truth simulator, its simulator against its error-state block and
//!   noise by Monte Carlo, its filter through every numerical form in `f32` and `f64`, and a
//!   Monte Carlo NEES/NIS test of that filter.
//! - [`exact`]: exact rational values of `f32`/`f64`/`Dd` numbers, for references computed in
//!   rational arithmetic.

pub mod conformance;
pub mod exact;
pub mod forms;
pub mod reference;
pub mod sensor;
pub mod strategies;
