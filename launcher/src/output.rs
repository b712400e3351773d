//! Writing a run's output folder: `trace.csv`, `links.csv`, `summary.json`, `scenario.toml`,
//! `provenance.json` and (cargo feature `foxglove`) the recording `run.mcap`.
//!
//! Two writers: [`write_run`] writes a [`Run`] held in memory (sweeps, benches), and
//! [`FolderWriter`] writes a run as it goes, in memory that does not grow with the
//! horizon (`murmur run`, `murmur collect`).
//!
//! The recording is written on a thread of its own while the other files are written, to
//! `run.mcap.tmp`, and renamed to `run.mcap` once both are done: the run's data never
//! waits for, or depends on, the recording (see [`crate::record`]).

use crate::assemble::{Run, TraceStream};
use murmur_common::config::Scenario;
use murmur_common::trace::{LinkEvent, Summary, SummaryBuilder, TraceRow};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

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
    write_meta(dir, scenario, &run.summary)
}

/// `summary.json`, `scenario.toml` and `provenance.json`.
pub fn write_meta(dir: &Path, scenario: &Scenario, summary: &Summary) -> Result<(), OutputError> {
    let summary_path = dir.join("summary.json");
    let mut f =
        std::io::BufWriter::new(fs::File::create(&summary_path).map_err(io(&summary_path))?);
    serde_json::to_writer_pretty(&mut f, summary)?;
    writeln!(f).map_err(io(&summary_path))?;
    f.flush().map_err(io(&summary_path))?;
    let scen = dir.join("scenario.toml");
    fs::write(&scen, scenario.to_toml()).map_err(io(&scen))?;
    crate::provenance::Provenance::current(scenario.seed)
        .write(dir)
        .map_err(io(&dir.join("provenance.json")))?;
    Ok(())
}

/// How a streamed run folder is written ([`FolderWriter`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamOptions {
    /// Keep every N-th sample in `trace.csv` (`--trace-every`; 1: every sample). The
    /// summary always uses every sample.
    pub trace_every: u64,
    /// Write the recording `run.mcap` (as [`WriteOptions::mcap`]).
    pub mcap: bool,
}

impl Default for StreamOptions {
    /// Every sample, and a recording when this build has the `foxglove` feature.
    fn default() -> Self {
        Self {
            trace_every: 1,
            mcap: WriteOptions::default().mcap,
        }
    }
}

/// A run folder written as the run goes, in constant memory: `trace.csv` row by row
/// (buffered), the recording on a thread of its own ([`crate::record::Recorder`]), and
/// at [`finish`](Self::finish) the summary, the scenario and the provenance.
/// `links.csv` is written by the caller ([`crate::stream`]), which hands the events to
/// [`links`](Self::links) for the recording.
pub struct FolderWriter {
    dir: PathBuf,
    trace: TraceStream,
    recorder: Option<crate::record::Recorder>,
    recording: Result<(), crate::record::RecordError>,
}

impl std::fmt::Debug for FolderWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FolderWriter")
            .field("dir", &self.dir)
            .field("trace", &self.trace)
            .finish_non_exhaustive()
    }
}

impl FolderWriter {
    /// Creates `dir` and starts `trace.csv` (and `run.mcap.tmp`) for a run of `scenario`
    /// whose controller's trigger rule is `trigger`.
    pub fn create(
        dir: &Path,
        scenario: &Scenario,
        trigger: &str,
        options: StreamOptions,
    ) -> Result<Self, OutputError> {
        fs::create_dir_all(dir).map_err(io(dir))?;
        let mcap = dir.join(crate::record::MCAP_FILE);
        // A recording left by an earlier run in this folder would not be this run's.
        crate::stream::remove_if_exists(&mcap)?;
        let trace = TraceStream::create(
            &dir.join("trace.csv"),
            scenario,
            trigger,
            options.trace_every,
        )?;
        let (recorder, recording) = if options.mcap {
            match crate::record::Recorder::start(&mcap_tmp(dir), scenario, options.trace_every) {
                Ok(r) => (Some(r), Ok(())),
                Err(e) => (None, Err(e)),
            }
        } else {
            (None, Ok(()))
        };
        Ok(Self {
            dir: dir.to_path_buf(),
            trace,
            recorder,
            recording,
        })
    }

    /// The next sample's joined row.
    pub fn row(&mut self, row: &TraceRow) -> Result<(), OutputError> {
        self.trace.push(row)?;
        if let Some(r) = &mut self.recorder {
            r.row(row);
        }
        Ok(())
    }

    /// Link events for the recording (each link's in sequence-number order).
    pub fn links(&mut self, events: impl IntoIterator<Item = LinkEvent>) {
        if let Some(r) = &mut self.recorder {
            r.links(events);
        }
    }

    /// Samples written so far.
    pub fn samples(&self) -> u64 {
        self.trace.samples()
    }

    /// Flushes `trace.csv`, makes the summary with `summarise` (from the builder that saw
    /// every sample, and the sample count), writes `summary.json`, `scenario.toml` and
    /// `provenance.json`, then completes `run.mcap`. A recording failure is
    /// [`OutputError::Recording`], after the other files are written; the summary is
    /// returned with it in [`Finished`].
    pub fn finish(
        self,
        scenario: &Scenario,
        summarise: impl FnOnce(SummaryBuilder, u64) -> Summary,
    ) -> Result<Finished, OutputError> {
        let (builder, samples) = self.trace.finish()?;
        let summary = summarise(builder, samples);
        write_meta(&self.dir, scenario, &summary)?;
        let mcap = self.dir.join(crate::record::MCAP_FILE);
        let tmp = mcap_tmp(&self.dir);
        let recording = match (self.recording, self.recorder) {
            (Err(e), _) => Err(e),
            (Ok(()), None) => Ok(false),
            (Ok(()), Some(r)) => r.finish(&summary).and_then(|()| {
                fs::rename(&tmp, &mcap).map(|()| true).map_err(|source| {
                    crate::record::RecordError::Io {
                        path: mcap.display().to_string(),
                        source,
                    }
                })
            }),
        };
        let recording = recording.map_err(|source| {
            let _ = fs::remove_file(&tmp);
            OutputError::Recording {
                path: mcap.display().to_string(),
                source,
            }
        });
        Ok(Finished {
            summary,
            samples,
            recording,
        })
    }
}

/// What [`FolderWriter::finish`] wrote.
#[derive(Debug)]
pub struct Finished {
    /// The run's summary (as in `summary.json`).
    pub summary: Summary,
    /// Samples simulated (rows of a trace that keeps every sample).
    pub samples: u64,
    /// Whether `run.mcap` was written, or why it failed (the other files are written).
    pub recording: Result<bool, OutputError>,
}

fn mcap_tmp(dir: &Path) -> PathBuf {
    dir.join(format!("{}.tmp", crate::record::MCAP_FILE))
}
