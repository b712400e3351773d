//! Writing a run's output folder: `trace.csv`, `links.csv`, `summary.json`, `scenario.toml`
//! and `provenance.json`.

use crate::assemble::Run;
use murmur_common::config::Scenario;
use murmur_common::trace::TraceRow;
use std::fs;
use std::io::Write;
use std::path::Path;

/// Why an output folder could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A file system error on a named path.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// CSV serialisation failed.
    #[error("{path}: {source}")]
    Csv {
        /// The file.
        path: String,
        /// The underlying error.
        source: csv::Error,
    },
    /// JSON serialisation failed.
    #[error("summary.json: {0}")]
    Json(#[from] serde_json::Error),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Write `trace` as CSV to `path` (one header row, one row per sample).
pub fn write_trace(path: &Path, trace: &[TraceRow]) -> Result<(), OutputError> {
    write_rows(path, trace)
}

/// Write `rows` as CSV to `path` (one header row, one row per item).
pub fn write_rows<T: serde::Serialize>(path: &Path, rows: &[T]) -> Result<(), OutputError> {
    let csv_err = |source| OutputError::Csv {
        path: path.display().to_string(),
        source,
    };
    let file = fs::File::create(path).map_err(io(path))?;
    let mut w = csv::Writer::from_writer(std::io::BufWriter::new(file));
    for row in rows {
        w.serialize(row).map_err(csv_err)?;
    }
    w.flush().map_err(io(path))?;
    Ok(())
}

/// Write a run's folder: `trace.csv`, `links.csv`, `summary.json` and the scenario as
/// used.
pub fn write_run(dir: &Path, scenario: &Scenario, run: &Run) -> Result<(), OutputError> {
    fs::create_dir_all(dir).map_err(io(dir))?;
    write_trace(&dir.join("trace.csv"), &run.trace)?;
    write_rows(&dir.join("links.csv"), &run.links)?;
    let summary_path = dir.join("summary.json");
    let mut f = fs::File::create(&summary_path).map_err(io(&summary_path))?;
    serde_json::to_writer_pretty(&mut f, &run.summary)?;
    writeln!(f).map_err(io(&summary_path))?;
    let scen = dir.join("scenario.toml");
    fs::write(&scen, scenario.to_toml()).map_err(io(&scen))?;
    crate::provenance::Provenance::current(scenario.seed)
        .write(dir)
        .map_err(io(&dir.join("provenance.json")))?;
    Ok(())
}
