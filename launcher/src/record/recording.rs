//! `run.mcap`, written with the Foxglove SDK's MCAP writer: from a finished [`Run`]
//! ([`write_mcap`]), or as the run goes ([`Recorder`]: on a thread of its own, fed rows and
//! link events in batches through a bounded queue, so that the recording neither holds the
//! run in memory nor, while a core is free, adds much to its wall time).

use super::topics::{secs_to_ns, Topics};
use super::RecordError;
use crate::assemble::Run;
use foxglove::{McapCompression, McapWriteOptions};
use murmur_common::config::Scenario;
use murmur_common::trace::{keeps_sample, LinkEvent, Summary, TraceRow};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc;

/// Uncompressed bytes per MCAP chunk (each chunk is LZ4-compressed and indexed).
pub const CHUNK_BYTES: u64 = 4 * 1024 * 1024;

/// Rows per batch handed to the recording thread.
pub const BATCH_ROWS: usize = 512;

/// Batches the queue to the recording thread holds before the run waits for it (bounds
/// the memory of a recording that falls behind).
pub const QUEUE_BATCHES: usize = 16;

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> RecordError + '_ {
    move |source| RecordError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The open MCAP file of a run: its channels and the metadata known at the start.
struct Mcap {
    path: PathBuf,
    topics: Topics,
    meta: BTreeMap<String, String>,
}

/// An MCAP writer of `path` with `scenario.toml` attached, and the metadata known at the
/// start.
type Writer = mcap::Writer<BufWriter<File>>;

impl Mcap {
    fn create(path: &Path, scenario: &Scenario) -> Result<Self, RecordError> {
        let (writer, meta) = Self::open(path, scenario)?;
        Ok(Self {
            path: path.to_path_buf(),
            topics: Topics::mcap(writer, scenario)?,
            meta,
        })
    }

    fn open(
        path: &Path,
        scenario: &Scenario,
    ) -> Result<(Writer, BTreeMap<String, String>), RecordError> {
        let file = File::create(path).map_err(io_error(path))?;
        let options = McapWriteOptions::default()
            // LZ4: the paper run's 11 MB of messages become 5.8 MB; without compression the
            // recording used as much CPU (its larger writes cost as much system time).
            .compression(Some(McapCompression::Lz4))
            .chunk_size(Some(CHUNK_BYTES))
            .profile("")
            .library(format!("murmur {}", env!("CARGO_PKG_VERSION")));
        let mcap_err = |context: &'static str| {
            move |e: mcap::McapError| RecordError::Sdk {
                context: context.to_string(),
                reason: e.to_string(),
            }
        };
        let mut writer = options
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(mcap_err("starting the MCAP writer"))?;
        writer
            .attach(&mcap::Attachment {
                log_time: 0,
                create_time: 0,
                name: "scenario.toml".into(),
                media_type: "application/toml".into(),
                data: Cow::Owned(scenario.to_toml().into_bytes()),
            })
            .map_err(mcap_err("attaching scenario.toml"))?;
        let meta: BTreeMap<String, String> = [
            ("scenario", scenario.name.clone()),
            ("seed", scenario.seed.to_string()),
            ("murmur_version", env!("CARGO_PKG_VERSION").to_string()),
            (
                "time",
                "simulation time: log_time = ns since t = 0".to_string(),
            ),
            (
                "frames",
                "world: ENU; vehicle: FLU (converted from NED / FRD)".to_string(),
            ),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        Ok((writer, meta))
    }

    /// Writes the summary and the metadata record (scenario, seed, trigger, status,
    /// version) and closes the file.
    fn close(mut self, s: &Summary) -> Result<(), RecordError> {
        self.topics.summary(s);
        self.meta.insert("trigger".into(), s.trigger.clone());
        self.meta.insert(
            "status".into(),
            serde_json::to_value(s.status)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
        );
        let sdk = |context: &'static str| {
            move |e: mcap::McapError| RecordError::Sdk {
                context: context.to_string(),
                reason: e.to_string(),
            }
        };
        let Some(mut m) = self.topics.into_mcap() else {
            return Err(RecordError::Sdk {
                context: "the recording".into(),
                reason: "its channels are not an MCAP file".into(),
            });
        };
        if let Some(e) = m.error.take() {
            return Err(sdk("writing a message")(e));
        }
        m.writer
            .write_metadata(&mcap::records::Metadata {
                name: "murmur".into(),
                metadata: std::mem::take(&mut self.meta),
            })
            .map_err(sdk("writing the metadata"))?;
        m.writer.finish().map_err(sdk("finishing the MCAP file"))?;
        let mut out = m.writer.into_inner();
        std::io::Write::flush(&mut out).map_err(io_error(&self.path))?;
        Ok(())
    }
}

/// Writes a fleet's runs as one MCAP recording to `path`, creating or replacing it: vehicle
/// K's channels under `/vehicle-K` with its body frame `vehicle-K`
/// ([`Topics::mcap_vehicle`]), one vehicle after the other (readers order the messages by
/// log time; the file is indexed). The fleet's scenario is attached and the `murmur`
/// metadata names it and the vehicles; `members` are each vehicle's scenario and run.
pub fn write_fleet_mcap(
    path: &Path,
    fleet: &Scenario,
    members: &[(&Scenario, &Run)],
) -> Result<(), RecordError> {
    let (mut writer, mut meta) = Mcap::open(path, fleet)?;
    meta.insert("vehicles".into(), members.len().to_string());
    meta.insert(
        "frames".into(),
        "world: ENU; vehicle-K: vehicle K's FLU body frame (converted from NED / FRD)".into(),
    );
    let sdk = |context: &'static str| {
        move |e: mcap::McapError| RecordError::Sdk {
            context: context.to_string(),
            reason: e.to_string(),
        }
    };
    for (k, (s, run)) in members.iter().enumerate() {
        let mut topics = Topics::mcap_vehicle(writer, s, Some(k))?;
        let mut links = run.links.iter().peekable();
        for (i, row) in run.trace.iter().enumerate() {
            let i = i as u64;
            topics.row(i, row);
            let ns = topics.sample_ns(i);
            while let Some(e) = links.next_if(|e| secs_to_ns(e.offered_s) <= ns) {
                topics.link(e);
            }
        }
        for e in links {
            topics.link(e);
        }
        topics.summary(&run.summary);
        let Some(mut m) = topics.into_mcap() else {
            return Err(RecordError::Sdk {
                context: "the fleet's recording".into(),
                reason: "its channels are not an MCAP file".into(),
            });
        };
        if let Some(e) = m.error.take() {
            return Err(sdk("writing a message")(e));
        }
        writer = m.writer;
    }
    writer
        .write_metadata(&mcap::records::Metadata {
            name: "murmur".into(),
            metadata: meta,
        })
        .map_err(sdk("writing the metadata"))?;
    writer.finish().map_err(sdk("finishing the MCAP file"))?;
    let mut out = writer.into_inner();
    std::io::Write::flush(&mut out).map_err(io_error(path))?;
    Ok(())
}

/// Writes `run` (of `scenario`) as an MCAP recording to `path`, creating or replacing it.
///
/// Messages are written in log-time order: each trace row's messages, then the link events
/// offered up to that row's time, and the summary last. The scenario as run is attached
/// (`scenario.toml`) and the recording carries a `murmur` metadata record (scenario name,
/// seed, trigger, status, murmur version).
pub fn write_mcap(path: &Path, scenario: &Scenario, run: &Run) -> Result<(), RecordError> {
    let mut m = Mcap::create(path, scenario)?;
    let mut links = run.links.iter().peekable();
    for (k, row) in run.trace.iter().enumerate() {
        let k = k as u64;
        m.topics.row(k, row);
        let ns = m.topics.sample_ns(k);
        while let Some(e) = links.next_if(|e| secs_to_ns(e.offered_s) <= ns) {
            m.topics.link(e);
        }
    }
    for e in links {
        m.topics.link(e);
    }
    m.close(&run.summary)
}

enum Batch {
    /// Joined rows from sample `first` on.
    Rows { first: u64, rows: Vec<TraceRow> },
    /// Link events, each link's in order.
    Links(Vec<LinkEvent>),
    /// The end: the summary.
    Summary(Box<Summary>),
}

/// A recording written as the run goes, on a thread of its own.
///
/// Every sample is handed over ([`row`](Self::row)); the per-row channels (`/tf`, the
/// poses, `/tracking/errors`, `/control/tau`) get the samples `trace.csv` keeps (every
/// `every`-th, `--trace-every`), `/trigger/events` gets every event and the link channels
/// every message. Link events are logged as they are decided, so in the file they can
/// follow rows of later log times (MCAP readers order by log time; the file is indexed).
pub struct Recorder {
    tx: Option<mpsc::SyncSender<Batch>>,
    thread: Option<std::thread::JoinHandle<Result<(), RecordError>>>,
    rows: Vec<TraceRow>,
    first: u64,
    next: u64,
    links: Vec<LinkEvent>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("next", &self.next)
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// Starts recording a run of `scenario` to `path` (created or replaced), keeping
    /// every `every`-th sample on the per-row channels.
    pub fn start(path: &Path, scenario: &Scenario, every: u64) -> Result<Self, RecordError> {
        let mut m = Mcap::create(path, scenario)?;
        let (tx, rx) = mpsc::sync_channel::<Batch>(QUEUE_BATCHES);
        let thread = std::thread::Builder::new()
            .name("murmur-recording".into())
            .spawn(move || -> Result<(), RecordError> {
                for b in rx {
                    match b {
                        Batch::Rows { first, rows } => {
                            for (i, r) in rows.iter().enumerate() {
                                let k = first + i as u64;
                                if keeps_sample(k, every) {
                                    m.topics.row(k, r);
                                } else if r.event != 0 {
                                    m.topics.event(k, r);
                                }
                            }
                        }
                        Batch::Links(links) => {
                            for e in &links {
                                m.topics.link(e);
                            }
                        }
                        Batch::Summary(s) => return m.close(&s),
                    }
                }
                Err(RecordError::Sdk {
                    context: "the recording".into(),
                    reason: "the run ended without a summary".into(),
                })
            })
            .map_err(io_error(path))?;
        Ok(Self {
            tx: Some(tx),
            thread: Some(thread),
            rows: Vec::with_capacity(BATCH_ROWS),
            first: 0,
            next: 0,
            links: Vec::new(),
        })
    }

    fn send(&mut self, b: Batch) {
        // A send fails only if the thread has stopped (an error): `finish` reports it.
        if let Some(tx) = &self.tx {
            if tx.send(b).is_err() {
                self.tx = None;
            }
        }
    }

    fn flush_rows(&mut self) {
        if !self.rows.is_empty() {
            let rows = std::mem::replace(&mut self.rows, Vec::with_capacity(BATCH_ROWS));
            self.send(Batch::Rows {
                first: self.first,
                rows,
            });
        }
        self.first = self.next;
    }

    /// The next sample's joined row.
    pub fn row(&mut self, row: &TraceRow) {
        self.rows.push(*row);
        self.next += 1;
        if self.rows.len() >= BATCH_ROWS {
            self.flush_rows();
        }
    }

    /// Link events (each link's in sequence-number order).
    pub fn links(&mut self, events: impl IntoIterator<Item = LinkEvent>) {
        self.links.extend(events);
        if self.links.len() >= BATCH_ROWS {
            let links = std::mem::take(&mut self.links);
            self.send(Batch::Links(links));
        }
    }

    /// Sends what is held and the summary, and waits for the file to be complete.
    pub fn finish(mut self, summary: &Summary) -> Result<(), RecordError> {
        self.flush_rows();
        let links = std::mem::take(&mut self.links);
        self.send(Batch::Links(links));
        self.send(Batch::Summary(Box::new(summary.clone())));
        self.tx = None;
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) | None => Err(RecordError::Sdk {
                context: "the recording thread".into(),
                reason: "panicked".into(),
            }),
        }
    }
}
