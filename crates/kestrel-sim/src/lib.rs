//! # kestrel-sim
//!
//! A generic, seeded Monte Carlo engine (nothing in it is specific to the vertical channel):
//!
//! - [`seed`]: one reproducible stream per (master seed, run, noise source), so every variant
//!   of a run sees the same random numbers (paired comparisons);
//! - [`record`]: an experiment's [`Layout`] and one run's [`RunRecord`];
//! - [`engine`]: the [`Experiment`] trait and the parallel, thread-count-independent [`run`];
//! - [`stats`]: streaming per-epoch and per-window statistics, NEES consistency bands;
//! - [`output`]: atomic output directories, CSV series;
//! - `plot` (feature `plots`, on by default): PNG/SVG figures with an embedded font.

pub mod bootstrap;
pub mod bytes;
pub mod engine;
pub mod output;
#[cfg(feature = "plots")]
pub mod plot;
pub mod record;
pub mod seed;
pub mod stats;

/// The memory this machine has available for a new computation, bytes: `MemAvailable` of
/// `/proc/meminfo` on Linux; elsewhere, or if it cannot be read, 16 GiB.
pub fn available_memory() -> f64 {
    const FALLBACK: f64 = 16.0 * 1024.0 * 1024.0 * 1024.0;
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find_map(|l| l.strip_prefix("MemAvailable:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        })
        .map_or(FALLBACK, |kib| kib * 1024.0)
}

pub use engine::{
    BLOCKS, CHUNK, Experiment, SimError, block_count, block_size, fold_blocks, run, run_blocks,
};
pub use record::{Channel, ChannelId, Layout, RecordError, RunRecord, Settings, StatId, VariantId};
pub use seed::{SeedBank, Stream};
pub use stats::Summary;
