//! # kestrel-sim
//!
//! A generic, seeded Monte Carlo engine (nothing in it is specific to the vertical channel):
//!
//! - [`seed`]: one reproducible stream per (master seed, run, noise source), so every variant
//!   of a run sees the same random numbers (paired comparisons);
//! - [`engine`]: the [`Experiment`] trait and the parallel, thread-count-independent [`run`];
//! - [`stats`]: streaming per-epoch and per-window statistics, NEES consistency bands;
//! - [`output`]: atomic output directories, CSV series;
//! - [`plot`]: PNG/SVG figures with an embedded font.

pub mod engine;
pub mod output;
pub mod plot;
pub mod seed;
pub mod stats;

pub use engine::{CHUNK, Channel, Experiment, Layout, RunRecord, Settings, SimError, run};
pub use seed::SeedBank;
pub use stats::Summary;
