//! Writing results: a staging directory that becomes the output directory only when every
//! file is written (no half-written output), CSV series and JSON summaries.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::stats::Summary;

/// Output errors.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// A file-system operation failed.
    #[error("{path}: {source}")]
    Io {
        /// The path involved.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// CSV writing failed.
    #[error("{path}: {source}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// The CSV error.
        source: csv::Error,
    },
    /// JSON serialisation failed.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// Plotting failed.
    #[error("plot {path}: {message}")]
    Plot {
        /// The file.
        path: PathBuf,
        /// What plotters reported.
        message: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A directory being written; [`Staging::commit`] moves it into place atomically (a rename),
/// and dropping it uncommitted deletes it.
#[derive(Debug)]
pub struct Staging {
    dir: PathBuf,
    target: PathBuf,
    committed: bool,
}

impl Staging {
    /// Starts writing `target` (created next to it as `.{name}.partial-{pid}`).
    pub fn begin(target: &Path) -> Result<Self, OutputError> {
        let parent = target
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        fs::create_dir_all(parent).map_err(io(parent))?;
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        let dir = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if dir.exists() {
            fs::remove_dir_all(&dir).map_err(io(&dir))?;
        }
        fs::create_dir_all(&dir).map_err(io(&dir))?;
        Ok(Self {
            dir,
            target: target.to_path_buf(),
            committed: false,
        })
    }

    /// The staging directory (write files here).
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Writes a whole file into the staging directory.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<(), OutputError> {
        let p = self.dir.join(name);
        if let Some(parent) = p.parent() {
            fs::create_dir_all(parent).map_err(io(parent))?;
        }
        let mut f = fs::File::create(&p).map_err(io(&p))?;
        f.write_all(bytes).map_err(io(&p))?;
        f.sync_all().map_err(io(&p))
    }

    /// Replaces `target` with the staging directory. An existing target is moved aside first
    /// and removed only after the rename succeeded.
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        let old = self.target.with_extension("old-results");
        let had_old = self.target.exists();
        if had_old {
            if old.exists() {
                fs::remove_dir_all(&old).map_err(io(&old))?;
            }
            fs::rename(&self.target, &old).map_err(io(&self.target))?;
        }
        if let Err(e) = fs::rename(&self.dir, &self.target) {
            if had_old {
                let _ = fs::rename(&old, &self.target);
            }
            return Err(OutputError::Io {
                path: self.target.clone(),
                source: e,
            });
        }
        self.committed = true;
        if had_old {
            fs::remove_dir_all(&old).map_err(io(&old))?;
        }
        Ok(self.target.clone())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.dir);
        }
    }
}

/// The per-epoch series as CSV: `time`, the caller's extra columns, then for each variant and
/// channel `{variant}.{channel}.rms`, `.sigma`, `.mean`, and `{variant}.anees`.
pub fn series_csv(summary: &Summary, extra: &[(&str, &[f64])]) -> Result<Vec<u8>, OutputError> {
    let path = PathBuf::from("<series csv>");
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["time".to_string()];
    header.extend(extra.iter().map(|(n, _)| n.to_string()));
    for vs in &summary.series {
        for ch in &vs.channels {
            for q in ["rms", "sigma", "mean"] {
                header.push(format!("{}.{}.{}", vs.variant, ch.channel, q));
            }
        }
        header.push(format!("{}.anees", vs.variant));
    }
    w.write_record(&header).map_err(|source| OutputError::Csv {
        path: path.clone(),
        source,
    })?;
    for (k, t) in summary.layout.times.iter().enumerate() {
        let mut row = vec![format!("{t:.3}")];
        row.extend(extra.iter().map(|(_, v)| format!("{}", v[k])));
        for vs in &summary.series {
            for ch in &vs.channels {
                row.push(format!("{:.6e}", ch.rms[k]));
                row.push(format!("{:.6e}", ch.sigma[k]));
                row.push(format!("{:.6e}", ch.mean[k]));
            }
            row.push(format!("{:.6e}", vs.anees[k]));
        }
        w.write_record(&row).map_err(|source| OutputError::Csv {
            path: path.clone(),
            source,
        })?;
    }
    w.into_inner().map_err(|e| OutputError::Io {
        path,
        source: e.into_error(),
    })
}
