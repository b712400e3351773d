//! Writing a run's output folder: `trace.csv`, `links.csv`, `summary.json`, `scenario.toml`,
//! `provenance.json` and (cargo feature `foxglove`) the recording `run.mcap`.
//!
//! The recording is written on a thread of its own while the other files are written, to
//! `run.mcap.tmp`, and renamed to `run.mcap` once both are done: the run's data never
//! waits for, or depends on, the recording (see [`crate::record`]).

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
    /// Every other file of the run is written, but its recording failed.
    #[error("recording {path} (the run's CSV and JSON files are written): {source}")]
    Recording {
        /// The recording's path.
        path: String,
        /// Why.
        #[source]
        source: crate::record::RecordError,
    },
}

/// What [`write_run_with`] writes besides the CSV and JSON files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriteOptions {
    /// Write the recording `run.mcap` (needs the `foxglove` feature; without it, `true`
    /// is an [`OutputError::Recording`] after the other files are written).
    pub mcap: bool,
}

impl Default for WriteOptions {
    /// A recording when this build has the `foxglove` feature.
    fn default() -> Self {
        Self {
            mcap: cfg!(feature = "foxglove"),
        }
    }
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

/// Write a run's folder: `trace.csv`, `links.csv`, `summary.json`, the scenario as used,
/// `provenance.json`, and `run.mcap` when this build has the `foxglove` feature
/// ([`WriteOptions::default`]).
pub fn write_run(dir: &Path, scenario: &Scenario, run: &Run) -> Result<(), OutputError> {
    write_run_with(dir, scenario, run, WriteOptions::default())
}

/// [`write_run`] with the recording on or off. The CSV and JSON files are written first
/// and whatever happens to the recording; a recording failure is
/// [`OutputError::Recording`], returned after they are on disk.
pub fn write_run_with(
    dir: &Path,
    scenario: &Scenario,
    run: &Run,
    options: WriteOptions,
) -> Result<(), OutputError> {
    fs::create_dir_all(dir).map_err(io(dir))?;
    let mcap = dir.join(crate::record::MCAP_FILE);
    if !options.mcap {
        // A recording left by an earlier run in this folder would not be this run's.
        if mcap.exists() {
            fs::remove_file(&mcap).map_err(io(&mcap))?;
        }
        return write_data(dir, scenario, run);
    }
    let tmp = dir.join(format!("{}.tmp", crate::record::MCAP_FILE));
    let (data, recording) = std::thread::scope(|scope| {
        let recorder = scope.spawn(|| crate::record::write_mcap(&tmp, scenario, run));
        let data = write_data(dir, scenario, run);
        let recording = recorder.join().unwrap_or_else(|_| {
            Err(crate::record::RecordError::Sdk {
                context: "the recording thread".into(),
                reason: "panicked".into(),
            })
        });
        (data, recording)
    });
    if let Err(e) = data {
        let _ = fs::remove_file(&tmp);
        return Err(e);
    }
    let recording = recording.and_then(|()| {
        fs::rename(&tmp, &mcap).map_err(|source| crate::record::RecordError::Io {
            path: mcap.display().to_string(),
            source,
        })
    });
    recording.map_err(|source| {
        let _ = fs::remove_file(&tmp);
        OutputError::Recording {
            path: mcap.display().to_string(),
            source,
        }
    })
}

/// The CSV and JSON files of a run's folder.
fn write_data(dir: &Path, scenario: &Scenario, run: &Run) -> Result<(), OutputError> {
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
