//! Writing results: a results directory that replaces its target only when every file is
//! written and only if the target is kestrel's to replace ([`staging`]), and CSV series.

use std::path::{Path, PathBuf};

use crate::stats::Summary;

pub mod staging;

pub use staging::{MARKER, Refusal, Replace, Staging, check_target};

/// Output errors.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The output path may not be written or replaced; nothing was touched.
    #[error("{path}: refused: {reason}")]
    Refused {
        /// The path as given.
        path: PathBuf,
        /// Which rule refused it.
        reason: staging::Refusal,
    },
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
    /// A column given for a table has another length than its time column.
    #[error("column {column:?} has {got} values for {expected} epochs")]
    ColumnLength {
        /// The column's name.
        column: String,
        /// The number of epochs.
        expected: usize,
        /// The column's length.
        got: usize,
    },
}

pub(crate) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The per-epoch series as CSV: `time`, the caller's extra columns, then for each variant and
/// channel `{variant}.{channel}.rms`, `.sigma`, `.mean`, and `{variant}.anees`.
///
/// # Errors
///
/// [`OutputError::Csv`] if the CSV writer fails (a series of another length than the time
/// column is written as far as it goes, never read past).
pub fn series_csv(summary: &Summary, extra: &[(&str, &[f64])]) -> Result<Vec<u8>, OutputError> {
    let path = PathBuf::from("<series csv>");
    let epochs = summary.layout.times.len();
    if let Some((name, v)) = extra.iter().find(|(_, v)| v.len() != epochs) {
        return Err(OutputError::ColumnLength {
            column: name.to_string(),
            expected: epochs,
            got: v.len(),
        });
    }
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
