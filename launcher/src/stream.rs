//! Constant-memory output: one link's events written as they are decided, and the two
//! links' files merged into `links.csv` without reading either whole.
//!
//! Each side's events go through a [`LinkReorder`] into a file in sequence-number order
//! ([`LinkFile`]); [`merge_link_files`] then merges two such files into the order of
//! `links.csv` ([`link_order`]) holding one event of each. A file not in that order (the
//! outputs of an older node, which wrote its events in decision order) is merged in memory
//! instead, with the same result.

use crate::output::OutputError;
use murmur_common::channel::Outcome;
use murmur_common::trace::{link_order, LinkEvent, LinkMerge, LinkMergeError, LinkReorder};
use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.display().to_string(),
        source,
    }
}

fn csv_err(path: &Path) -> impl Fn(csv::Error) -> OutputError + '_ {
    move |source| OutputError::Csv {
        path: path.display().to_string(),
        source,
    }
}

/// One link's events, decided in any order, written to a CSV file in sequence-number
/// order as soon as no earlier message is undecided.
pub struct LinkFile {
    link: &'static str,
    path: PathBuf,
    writer: csv::Writer<BufWriter<File>>,
    reorder: LinkReorder,
    written: u64,
}

impl std::fmt::Debug for LinkFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkFile")
            .field("link", &self.link)
            .field("path", &self.path)
            .field("held", &self.reorder.len())
            .field("written", &self.written)
            .finish()
    }
}

impl LinkFile {
    /// Creates (or truncates) `path` for the events of `link` (`sensor` or `actuator`).
    pub fn create(path: &Path, link: &'static str) -> Result<Self, OutputError> {
        let file = File::create(path).map_err(io(path))?;
        Ok(Self {
            link,
            path: path.to_path_buf(),
            writer: csv::Writer::from_writer(BufWriter::with_capacity(1 << 16, file)),
            reorder: LinkReorder::default(),
            written: 0,
        })
    }

    /// Takes `outcomes` (drained) and writes every event below `floor`, the link's
    /// smallest undecided sequence number (`None`: nothing is undecided); the events
    /// written are also appended to `released`.
    pub fn push(
        &mut self,
        outcomes: &mut Vec<Outcome>,
        floor: Option<u64>,
        released: &mut Vec<LinkEvent>,
    ) -> Result<(), OutputError> {
        for o in outcomes.drain(..) {
            self.reorder.push(LinkEvent::from_outcome(self.link, &o));
        }
        let (w, path) = (&mut self.writer, &self.path);
        let mut result = Ok(());
        let mut n = 0;
        self.reorder.release(floor, |e| {
            if result.is_ok() {
                result = w.serialize(&e).map_err(csv_err(path));
                n += 1;
                released.push(e);
            }
        });
        self.written += n;
        result
    }

    /// Writes what is held and flushes the file.
    pub fn finish(mut self) -> Result<u64, OutputError> {
        self.push(&mut Vec::new(), None, &mut Vec::new())?;
        self.writer.flush().map_err(io(&self.path))?;
        Ok(self.written)
    }
}

fn reader(path: &Path) -> Result<csv::Reader<BufReader<File>>, OutputError> {
    let f = File::open(path).map_err(io(path))?;
    Ok(csv::Reader::from_reader(BufReader::with_capacity(
        1 << 16,
        f,
    )))
}

/// Writes `out` (`links.csv`): the events of the sensor file and of the actuator file
/// merged in [`link_order`], streaming. Returns the number of events written.
pub fn merge_link_files(sensor: &Path, actuator: &Path, out: &Path) -> Result<u64, OutputError> {
    match merge_sorted(sensor, actuator, out) {
        Err(MergeFailure::Unsorted(why)) => {
            tracing::info!(
                sensor = %sensor.display(),
                actuator = %actuator.display(),
                reason = %why,
                "the link files are not in sequence-number order (an older node?): merging them in memory"
            );
            merge_in_memory(sensor, actuator, out)
        }
        Err(MergeFailure::Output(e)) => Err(e),
        Ok(n) => Ok(n),
    }
}

enum MergeFailure {
    Unsorted(String),
    Output(OutputError),
}

impl From<OutputError> for MergeFailure {
    fn from(e: OutputError) -> Self {
        MergeFailure::Output(e)
    }
}

fn merge_sorted(sensor: &Path, actuator: &Path, out: &Path) -> Result<u64, MergeFailure> {
    let mut rs = reader(sensor)?;
    let mut ra = reader(actuator)?;
    // Tag each input's errors with its path.
    let a = rs
        .deserialize::<LinkEvent>()
        .map(|r| r.map_err(csv_err(sensor)));
    let b = ra
        .deserialize::<LinkEvent>()
        .map(|r| r.map_err(csv_err(actuator)));
    let file = File::create(out).map_err(io(out))?;
    let mut w = csv::Writer::from_writer(BufWriter::with_capacity(1 << 16, file));
    let mut n = 0;
    for e in LinkMerge::new(a, b) {
        match e {
            Ok(e) => w.serialize(&e).map_err(csv_err(out))?,
            Err(LinkMergeError::Input(e)) => return Err(e.into()),
            Err(u @ LinkMergeError::Unsorted { .. }) => {
                return Err(MergeFailure::Unsorted(u.to_string()))
            }
        }
        n += 1;
    }
    w.flush().map_err(io(out))?;
    Ok(n)
}

fn merge_in_memory(sensor: &Path, actuator: &Path, out: &Path) -> Result<u64, OutputError> {
    let read = |p: &Path| -> Result<Vec<LinkEvent>, OutputError> {
        reader(p)?
            .deserialize()
            .map(|r| r.map_err(csv_err(p)))
            .collect()
    };
    let mut all = read(sensor)?;
    all.extend(read(actuator)?);
    all.sort_by(link_order);
    crate::output::write_rows(out, &all)?;
    Ok(all.len() as u64)
}

/// Removes `path` if it exists.
pub fn remove_if_exists(path: &Path) -> Result<(), OutputError> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(OutputError::Io {
            path: path.display().to_string(),
            source: e,
        }),
        _ => Ok(()),
    }
}
