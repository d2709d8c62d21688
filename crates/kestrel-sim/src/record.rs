//! What a Monte Carlo experiment records: its [`Layout`] (variants, channels, epochs, per-run
//! statistics), one run's [`RunRecord`], and the engine's [`Settings`]. The engine fills
//! records, the statistics fold them; both depend on this module, not on each other.

/// One output channel: an error quantity with the filter's predicted variance of it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Channel {
    /// Short identifier (`altitude`, `velocity`).
    pub name: String,
    /// Unit (`m`, `m/s`).
    pub unit: String,
}

/// The shape of an experiment's output.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Layout {
    /// Variant identifiers.
    pub variants: Vec<String>,
    /// Channels recorded for every variant.
    pub channels: Vec<Channel>,
    /// Epoch times, s.
    pub times: Vec<f64>,
    /// Per variant: the NEES degrees of freedom (0 if the variant has no filter).
    pub nees_dof: Vec<usize>,
    /// Per variant: the dimension of the measurement whose NIS it records per epoch (0: none).
    pub nis_dof: Vec<usize>,
    /// Names of per-run scalar statistics each variant may record (averaged over runs).
    pub run_stats: Vec<String>,
}

impl Layout {
    /// Number of values per (variant, channel).
    pub fn epochs(&self) -> usize {
        self.times.len()
    }
}

/// What one run writes: errors, predicted variances and NEES per (variant, channel, epoch).
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    variants: usize,
    channels: usize,
    epochs: usize,
    /// `[variant][channel][epoch]` errors.
    pub error: Vec<f64>,
    /// `[variant][channel][epoch]` predicted variances (NaN where none).
    pub variance: Vec<f64>,
    /// `[variant][epoch]` NEES (NaN where none).
    pub nees: Vec<f64>,
    /// `[variant][epoch]` NIS of the update at that epoch (NaN where none).
    pub nis: Vec<f64>,
    /// `[variant][statistic]` per-run scalars (NaN where none).
    pub run_stat: Vec<f64>,
}

impl RunRecord {
    /// An empty record for a layout (all NaN: an unwritten value is visible, not zero).
    pub fn new(layout: &Layout) -> Self {
        let (v, c, e) = (
            layout.variants.len(),
            layout.channels.len(),
            layout.epochs(),
        );
        Self {
            variants: v,
            channels: c,
            epochs: e,
            error: vec![f64::NAN; v * c * e],
            variance: vec![f64::NAN; v * c * e],
            nees: vec![f64::NAN; v * e],
            nis: vec![f64::NAN; v * e],
            run_stat: vec![f64::NAN; v * layout.run_stats.len()],
        }
    }
    #[inline]
    fn idx(&self, variant: usize, channel: usize, epoch: usize) -> usize {
        debug_assert!(variant < self.variants && channel < self.channels && epoch < self.epochs);
        (variant * self.channels + channel) * self.epochs + epoch
    }
    /// Records an error and its predicted variance.
    #[inline]
    pub fn set(&mut self, variant: usize, channel: usize, epoch: usize, error: f64, variance: f64) {
        let i = self.idx(variant, channel, epoch);
        self.error[i] = error;
        self.variance[i] = variance;
    }
    /// Records a NEES value.
    #[inline]
    pub fn set_nees(&mut self, variant: usize, epoch: usize, nees: f64) {
        self.nees[variant * self.epochs + epoch] = nees;
    }
    /// Records the NIS of an update at an epoch.
    #[inline]
    pub fn set_nis(&mut self, variant: usize, epoch: usize, nis: f64) {
        self.nis[variant * self.epochs + epoch] = nis;
    }
    /// Records per-run statistic `stat` (an index into `Layout::run_stats`) of a variant.
    #[inline]
    pub fn set_run_stat(&mut self, variant: usize, stat: usize, value: f64) {
        let n = self.run_stat.len() / self.variants.max(1);
        self.run_stat[variant * n + stat] = value;
    }
    /// Dimensions `(variants, channels, epochs)`.
    pub fn dims(&self) -> (usize, usize, usize) {
        (self.variants, self.channels, self.epochs)
    }
}

/// Monte Carlo settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Number of runs (> 0).
    pub runs: usize,
    /// Master seed.
    pub seed: u64,
    /// Worker threads (0: rayon's default, the number of cores).
    pub threads: usize,
    /// Statistics windows `[start, end]` in seconds.
    pub windows: Vec<(f64, f64)>,
}
