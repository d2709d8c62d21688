//! Studies beyond one machine: a deterministic share of a study's runs (`--shard K/N`, `K`
//! from 0 as a Slurm array task counts) computed as a mergeable, versioned partial result, and
//! the merge of the shares into the outputs one machine would have written.
//!
//! The engine folds the runs of each trajectory in [`kestrel_sim::block_count`] fixed blocks
//! (see [`kestrel_sim::engine`]); shard `K` of `N` computes blocks `⌊K B / N⌋ .. ⌊(K+1) B / N⌋`
//! of the `B` blocks, and its partial keeps each block's accumulator as it is. The merge adds
//! every block to the total in block order, exactly as one machine's run does, so the merged
//! summary is byte-identical to `kestrel run` on the same scenario and seed (a test runs the
//! shards as separate processes and compares the bytes). A study has at most
//! [`kestrel_sim::BLOCKS`] blocks: more shards than blocks leave some shards empty (still valid,
//! and still required by the merge).
//!
//! A partial (format [`PARTIAL_FORMAT`]): the magic `KESTRELP`, the format, the kestrel version
//! that wrote it, the shard `K/N`, the scenario as resolved (TOML, with its runs and seed), and
//! per trajectory its blocks (index and accumulator bytes). The merge refuses partials of
//! different scenarios, seeds, run counts, shard counts, formats or kestrel versions, and
//! names a missing or duplicated shard.

use std::str::FromStr;

use kestrel_sim::bytes::{Reader, put_text, put_word};
use kestrel_sim::stats::Accumulator;
use kestrel_sim::{Experiment, Settings};

use crate::experiment::VerticalExperiment;
use crate::reproduce::{ReproduceError, TrajectoryResult, check_footprint};
use crate::scenario::{Resolved, Scenario};

/// The version of the partial-result format.
pub const PARTIAL_FORMAT: u32 = 1;

const MAGIC: &[u8; 8] = b"KESTRELP";

/// One share of a study: `index` of `count`, `index` from 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// From 0 to `count - 1`.
    pub index: usize,
    /// The number of shards (at least 1).
    pub count: usize,
}

impl FromStr for Shard {
    type Err = String;
    /// `K/N`, `0 <= K < N`.
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "{s:?}: a shard is K/N with 0 <= K < N (K counts from 0, as Slurm array task ids do)"
            )
        };
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// The blocks of a study of `runs` runs that this shard computes.
    pub fn blocks(&self, runs: usize) -> std::ops::Range<usize> {
        let nb = kestrel_sim::block_count(runs);
        self.index * nb / self.count..(self.index + 1) * nb / self.count
    }

    /// The file name of its partial: `partial-K-of-N.kestrel`.
    pub fn file_name(&self) -> String {
        format!("partial-{}-of-{}.kestrel", self.index, self.count)
    }
}

/// A shard's partial result.
#[derive(Debug, Clone)]
pub struct Partial {
    /// The kestrel version that wrote it.
    pub version: String,
    /// The shard.
    pub shard: Shard,
    /// The scenario as resolved (runs and seed included), as TOML.
    pub scenario: String,
    /// Per trajectory, its blocks: `(block index, accumulator)`, in block order.
    pub blocks: Vec<Vec<(usize, Accumulator)>>,
}

/// Why partials cannot be read or merged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MergeError {
    /// A file is not a partial, or is damaged.
    #[error("{0}")]
    Format(String),
    /// Partials that are not shares of one study.
    #[error("{0}")]
    Mismatch(String),
    /// Shards are missing or given twice.
    #[error("{0}")]
    Shards(String),
    /// The study cannot be rebuilt or folded.
    #[error("{0}")]
    Study(String),
}

/// The current kestrel version.
fn version() -> String {
    env!("CARGO_PKG_VERSION").to_string()
}

/// The scenario as a partial records it.
fn scenario_text(r: &Resolved) -> Result<String, ReproduceError> {
    toml::to_string(&r.scenario).map_err(|e| {
        ReproduceError::Scenario(crate::scenario::ScenarioError::Parse(format!(
            "the scenario does not serialise: {e}"
        )))
    })
}

/// The engine settings of trajectory `i` of `r`.
fn settings(r: &Resolved, i: usize, threads: usize) -> Settings {
    let sc = &r.scenario;
    Settings {
        runs: sc.run.runs,
        seed: sc.run.trajectory_streams.seed(sc.run.seed, i),
        threads,
        windows: sc.run.windows.iter().map(|w| (w[0], w[1])).collect(),
    }
}

/// Computes shard `shard` of the study `resolved` on `threads` workers;
/// `progress(trajectory, done, total)`.
///
/// # Errors
///
/// As [`crate::reproduce::simulate`].
pub fn simulate_shard(
    resolved: &Resolved,
    threads: usize,
    shard: Shard,
    mut progress: impl FnMut(&str, usize, usize),
) -> Result<Partial, ReproduceError> {
    check_footprint(resolved, threads)?;
    let mut blocks = Vec::with_capacity(resolved.trajectories.len());
    let range = shard.blocks(resolved.scenario.run.runs);
    for i in 0..resolved.trajectories.len() {
        let x = VerticalExperiment::new(resolved, i)?;
        let name = x.trajectory.name.clone();
        let accs = kestrel_sim::run_blocks(
            &x,
            &settings(resolved, i, threads),
            range.clone(),
            |d, t| progress(&name, d, t),
        )
        .map_err(|source| ReproduceError::Sim {
            trajectory: name.clone(),
            source,
        })?;
        blocks.push(range.clone().zip(accs).collect());
    }
    Ok(Partial {
        version: version(),
        shard,
        scenario: scenario_text(resolved)?,
        blocks,
    })
}

impl Partial {
    /// The partial as bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = MAGIC.to_vec();
        b.extend_from_slice(&PARTIAL_FORMAT.to_le_bytes());
        put_text(&mut b, &self.version);
        put_word(&mut b, self.shard.index);
        put_word(&mut b, self.shard.count);
        put_text(&mut b, &self.scenario);
        put_word(&mut b, self.blocks.len());
        for t in &self.blocks {
            put_word(&mut b, t.len());
            for (k, acc) in t {
                put_word(&mut b, *k);
                b.extend_from_slice(&acc.to_bytes());
            }
        }
        b
    }

    /// Reads a partial.
    ///
    /// # Errors
    ///
    /// [`MergeError::Format`] for bytes that are not a partial of this format, or are
    /// damaged or truncated.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, MergeError> {
        let format_error = |m: String| MergeError::Format(format!("partial result: {m}"));
        let mut c = Reader::new(bytes);
        if c.take(8).map_err(format_error)? != MAGIC {
            return Err(MergeError::Format("not a kestrel partial result".into()));
        }
        let format = c.u32().map_err(format_error)?;
        if format != PARTIAL_FORMAT {
            return Err(MergeError::Format(format!(
                "partial format {format}; this kestrel reads format {PARTIAL_FORMAT}"
            )));
        }
        let version = c.text().map_err(format_error)?;
        let (index, count) = (
            c.word().map_err(format_error)?,
            c.word().map_err(format_error)?,
        );
        if count == 0 || index >= count {
            return Err(MergeError::Format(format!("shard {index}/{count}")));
        }
        let scenario = c.text().map_err(format_error)?;
        let trajectories = c.word().map_err(format_error)?;
        let mut blocks = Vec::with_capacity(trajectories.min(c.rest.len()));
        for _ in 0..trajectories {
            let n = c.word().map_err(format_error)?;
            let mut t = Vec::with_capacity(n.min(c.rest.len()));
            for _ in 0..n {
                let k = c.word().map_err(format_error)?;
                let (acc, rest) = Accumulator::from_bytes(c.rest).map_err(format_error)?;
                c.rest = rest;
                t.push((k, acc));
            }
            blocks.push(t);
        }
        if !c.rest.is_empty() {
            return Err(MergeError::Format("bytes after the partial's end".into()));
        }
        Ok(Self {
            version,
            shard: Shard { index, count },
            scenario,
            blocks,
        })
    }
}

/// The first line in which two resolved scenarios differ, as both have it (a seed, a run
/// count, a noise level), with the table it is in (and the table's name in an array of
/// tables, `[[sensor]] name = "baro"`).
fn first_difference(a: &str, b: &str) -> String {
    let (mut table, mut la, mut lb) = (String::new(), a.lines(), b.lines());
    loop {
        match (la.next(), lb.next()) {
            (Some(x), Some(y)) if x == y => {
                let x = x.trim();
                if x.starts_with('[') {
                    table = format!(" in {x}");
                } else if (x.starts_with("name ") || x.starts_with("name="))
                    && table.starts_with(" in [[")
                {
                    table = format!("{table} {x}");
                }
            }
            (None, None) => return "they differ only in line endings".into(),
            (x, y) => {
                let show = |l: Option<&str>| {
                    l.map_or("(the end)".to_string(), |l| format!("`{}`", l.trim()))
                };
                return format!("{} against {}{table}", show(x), show(y));
            }
        }
    }
}

/// Merges the partials of every shard of one study into its resolved scenario and results,
/// the same to the bit as [`crate::reproduce::simulate`] on one machine.
///
/// # Errors
///
/// [`MergeError::Mismatch`] for partials of different scenarios (seeds and run counts
/// included), shard counts or kestrel versions; [`MergeError::Shards`] naming the missing or
/// duplicated shards; [`MergeError::Study`] if the scenario no longer resolves or the blocks
/// are not the study's.
pub fn merge(parts: &[Partial]) -> Result<(Resolved, Vec<TrajectoryResult>), MergeError> {
    let first = parts
        .first()
        .ok_or_else(|| MergeError::Shards("no partial to merge".into()))?;
    for p in &parts[1..] {
        if p.version != first.version {
            return Err(MergeError::Mismatch(format!(
                "partials written by kestrel {} and {}",
                first.version, p.version
            )));
        }
        if p.shard.count != first.shard.count {
            return Err(MergeError::Mismatch(format!(
                "shard {} is one of {} shards, shard {} one of {}",
                first.shard, first.shard.count, p.shard, p.shard.count
            )));
        }
        if p.scenario != first.scenario {
            return Err(MergeError::Mismatch(format!(
                "shards {} and {} ran different scenarios: {}",
                first.shard,
                p.shard,
                first_difference(&first.scenario, &p.scenario)
            )));
        }
    }
    if first.version != version() {
        return Err(MergeError::Mismatch(format!(
            "the partials were written by kestrel {}; this is kestrel {}",
            first.version,
            version()
        )));
    }
    let n = first.shard.count;
    let mut seen = vec![0usize; n];
    for p in parts {
        seen[p.shard.index] += 1;
    }
    let missing: Vec<String> = (0..n)
        .filter(|&k| seen[k] == 0)
        .map(|k| format!("{k}/{n}"))
        .collect();
    let twice: Vec<String> = (0..n)
        .filter(|&k| seen[k] > 1)
        .map(|k| format!("{k}/{n}"))
        .collect();
    if !missing.is_empty() || !twice.is_empty() {
        let mut m = Vec::new();
        if !missing.is_empty() {
            m.push(format!("missing shards {}", missing.join(", ")));
        }
        if !twice.is_empty() {
            m.push(format!("shards given twice {}", twice.join(", ")));
        }
        return Err(MergeError::Shards(m.join("; ")));
    }
    let resolved = Scenario::from_toml(&first.scenario)
        .and_then(|s| s.resolve())
        .map_err(|e| MergeError::Study(format!("the partials' scenario: {e}")))?;
    let runs = resolved.scenario.run.runs;
    let nb = kestrel_sim::block_count(runs);
    if let Some(p) = parts
        .iter()
        .find(|p| p.blocks.len() != resolved.trajectories.len())
    {
        return Err(MergeError::Study(format!(
            "shard {} holds {} trajectories; the study has {}",
            p.shard,
            p.blocks.len(),
            resolved.trajectories.len()
        )));
    }
    let mut out = Vec::with_capacity(resolved.trajectories.len());
    for i in 0..resolved.trajectories.len() {
        let mut blocks: Vec<&(usize, Accumulator)> = parts
            .iter()
            .flat_map(|p| p.blocks.get(i).into_iter().flatten())
            .collect();
        blocks.sort_by_key(|(k, _)| *k);
        let indices: Vec<usize> = blocks.iter().map(|(k, _)| *k).collect();
        if indices != (0..nb).collect::<Vec<_>>() {
            return Err(MergeError::Study(format!(
                "trajectory {i}: the partials hold blocks {indices:?}; the study has blocks 0..{nb}"
            )));
        }
        let x =
            VerticalExperiment::new(&resolved, i).map_err(|e| MergeError::Study(e.to_string()))?;
        let layout = x.layout();
        let s = settings(&resolved, i, 1);
        let total = kestrel_sim::fold_blocks(&layout, &s, blocks.iter().map(|(_, a)| a))
            .map_err(MergeError::Study)?;
        if total.runs() != runs {
            return Err(MergeError::Study(format!(
                "trajectory {i}: the blocks hold {} runs; the study has {runs}",
                total.runs()
            )));
        }
        out.push(TrajectoryResult {
            name: x.trajectory.name.clone(),
            times: x.times(),
            height: x.true_heights(),
            summary: total.finish(layout, &s),
        });
    }
    Ok((resolved, out))
}

#[cfg(test)]
mod tests {
    use super::first_difference;

    /// The refusal names the first differing line and where it is.
    #[test]
    fn the_first_difference_is_named_with_its_table() {
        let a = "[run]\nruns = 10\nseed = 1\n\n[[sensor]]\nname = \"baro\"\nnoise_sigma = 3.0\n";
        let seed = a.replace("seed = 1", "seed = 5");
        assert_eq!(
            first_difference(a, &seed),
            "`seed = 1` against `seed = 5` in [run]"
        );
        let noise = a.replace("3.0", "1.0");
        assert_eq!(
            first_difference(a, &noise),
            "`noise_sigma = 3.0` against `noise_sigma = 1.0` in [[sensor]] name = \"baro\""
        );
        assert_eq!(
            first_difference(a, a.trim_end()),
            "they differ only in line endings"
        );
        assert_eq!(
            first_difference("[run]\nruns = 10\n", "[run]\nruns = 10\nseed = 2\n"),
            "(the end) against `seed = 2` in [run]"
        );
    }
}
