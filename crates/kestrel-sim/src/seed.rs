//! Seeding: one independent, reproducible random stream per (master seed, run, source).
//!
//! `seed(master, run, stream) = mix(mix(mix(master) ^ run) ^ stream)` with SplitMix64's
//! finaliser `mix` (Steele, Lea & Flood 2014), which is a bijection on `u64` with full
//! avalanche, so distinct `(run, stream)` pairs give unrelated ChaCha8 keys. Streams are per
//! *noise source* (baro, GPS, accelerometer, initial errors …), not per variant: every variant
//! of one run sees the same truth and the same sensor noise (common random numbers), so
//! variant comparisons are paired.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// SplitMix64 finaliser.
#[inline]
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A noise source's stream: a named handle an experiment declares once per source (e.g.
/// `const ACCEL: Stream = Stream::new(4);`), so that a run index or a sensor index cannot be
/// passed where a stream is meant. Two sources must not share an id; the ids are the
/// experiment's to allocate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Stream(u64);

impl Stream {
    /// The stream with identifier `id`.
    pub const fn new(id: u64) -> Self {
        Self(id)
    }
    /// Its identifier.
    pub const fn id(self) -> u64 {
        self.0
    }
}

/// The seeds of one Monte Carlo run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeedBank {
    /// The experiment's master seed.
    pub master: u64,
    /// The run index.
    pub run: u64,
}

impl SeedBank {
    /// The 64-bit seed of a stream.
    pub fn seed(&self, stream: Stream) -> u64 {
        mix(mix(mix(self.master) ^ self.run) ^ stream.0)
    }
    /// A fresh generator for a stream.
    pub fn rng(&self, stream: Stream) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(self.seed(stream))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn streams_differ_and_repeat() {
        let a = SeedBank { master: 1, run: 0 };
        let b = SeedBank { master: 1, run: 1 };
        let s = Stream::new;
        assert_ne!(a.seed(s(0)), a.seed(s(1)));
        assert_ne!(a.seed(s(0)), b.seed(s(0)));
        assert_eq!(a.seed(s(7)), SeedBank { master: 1, run: 0 }.seed(s(7)));
    }
}
