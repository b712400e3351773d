//! CSV files of the experiments: whole files written at once, and the sweep's
//! append-only, resumable `runs.csv`.

use anyhow::{bail, Context, Result};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

fn header_line(header: &[&str]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header)?;
    w.into_inner().context("encoding the CSV header")
}

fn row_line<T: Serialize>(row: &T) -> Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    w.serialize(row)?;
    w.into_inner().context("encoding a CSV row")
}

/// Write `rows` to `path` under the header `header` (whose names must be the field names
/// of `T`, in order), replacing the file. The header is written even with no rows.
pub fn write_csv<T: Serialize>(path: &Path, header: &[&str], rows: &[T]) -> Result<()> {
    let mut bytes = header_line(header)?;
    for row in rows {
        bytes.extend(row_line(row)?);
    }
    fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// Read every row of a CSV file whose header must be exactly `header`.
pub fn read_csv<T: DeserializeOwned>(path: &Path, header: &[&str]) -> Result<Vec<T>> {
    let bytes = fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    parse_rows(path, header, &bytes)
}

fn parse_rows<T: DeserializeOwned>(path: &Path, header: &[&str], bytes: &[u8]) -> Result<Vec<T>> {
    let mut r = csv::Reader::from_reader(bytes);
    let found = r
        .headers()
        .with_context(|| format!("reading the header of {}", path.display()))?
        .clone();
    if found.iter().ne(header.iter().copied()) {
        bail!(
            "{} has other columns than this version of murmur writes:\n  expected: {}\n  found:    {}",
            path.display(),
            header.join(","),
            found.iter().collect::<Vec<_>>().join(",")
        );
    }
    r.deserialize()
        .enumerate()
        .map(|(k, row)| row.with_context(|| format!("{} line {}", path.display(), k + 2)))
        .collect()
}

/// An append-only CSV file: one header, then one row per call to
/// [`append`](Self::append), each written whole and handed to the operating system at
/// once (so it survives the process being interrupted or killed; not a power cut).
#[derive(Debug)]
pub struct AppendCsv {
    path: PathBuf,
    file: File,
}

/// What [`AppendCsv::open`] had to repair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Repair {
    /// Bytes of a partial last line (an interrupted write) that were cut off.
    pub torn_bytes: usize,
}

impl AppendCsv {
    /// Open `path` for appending, creating it with `header` if it does not exist or is
    /// empty, and return the rows it already holds.
    ///
    /// A partial last line (no final newline: a write that was interrupted) is truncated
    /// away and reported in [`Repair`]. A file with another header, or a complete row
    /// that does not parse, is an error naming the file and the line.
    pub fn open<T: DeserializeOwned>(
        path: &Path,
        header: &[&str],
    ) -> Result<(Self, Vec<T>, Repair)> {
        let head = header_line(header)?;
        let mut repair = Repair::default();
        let mut bytes = match fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
        };
        if !bytes.is_empty() && !bytes.ends_with(b"\n") {
            let keep = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
            repair.torn_bytes = bytes.len() - keep;
            bytes.truncate(keep);
        }
        if bytes.is_empty() {
            // New, empty, or only a torn header: start the file afresh.
            fs::write(path, &head).with_context(|| format!("writing {}", path.display()))?;
            bytes = head;
        } else if repair.torn_bytes > 0 {
            let f = OpenOptions::new()
                .write(true)
                .open(path)
                .with_context(|| format!("opening {}", path.display()))?;
            f.set_len(bytes.len() as u64).with_context(|| {
                format!("truncating the partial last line of {}", path.display())
            })?;
        }
        let rows = parse_rows(path, header, &bytes)?;
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .with_context(|| format!("opening {} for appending", path.display()))?;
        Ok((
            Self {
                path: path.to_path_buf(),
                file,
            },
            rows,
            repair,
        ))
    }

    /// Append one row and hand it to the operating system.
    pub fn append<T: Serialize>(&mut self, row: &T) -> Result<()> {
        let line = row_line(row)?;
        self.file
            .write_all(&line)
            .and_then(|()| self.file.flush())
            .with_context(|| format!("appending to {}", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    struct Row {
        a: u32,
        b: Option<f64>,
    }

    const H: [&str; 2] = ["a", "b"];

    #[test]
    fn append_reopen_and_repair_a_torn_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.csv");
        let (mut f, rows, rep) = AppendCsv::open::<Row>(&p, &H).unwrap();
        assert!(rows.is_empty());
        assert_eq!(rep.torn_bytes, 0);
        f.append(&Row { a: 1, b: Some(0.5) }).unwrap();
        f.append(&Row { a: 2, b: None }).unwrap();
        drop(f);
        assert_eq!(fs::read_to_string(&p).unwrap(), "a,b\n1,0.5\n2,\n");
        // An interrupted write of a third row.
        let mut raw = OpenOptions::new().append(true).open(&p).unwrap();
        raw.write_all(b"3,0.2").unwrap();
        drop(raw);
        let (mut f, rows, rep) = AppendCsv::open::<Row>(&p, &H).unwrap();
        assert_eq!(rep.torn_bytes, 5);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1], Row { a: 2, b: None });
        f.append(&Row {
            a: 3,
            b: Some(0.25),
        })
        .unwrap();
        assert_eq!(fs::read_to_string(&p).unwrap(), "a,b\n1,0.5\n2,\n3,0.25\n");
    }

    #[test]
    fn torn_header_restarts_and_other_header_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.csv");
        fs::write(&p, "a,").unwrap();
        let (_, rows, rep) = AppendCsv::open::<Row>(&p, &H).unwrap();
        assert!(rows.is_empty());
        assert_eq!(rep.torn_bytes, 2);
        assert_eq!(fs::read_to_string(&p).unwrap(), "a,b\n");
        fs::write(&p, "a,c\n1,2\n").unwrap();
        let e = AppendCsv::open::<Row>(&p, &H).unwrap_err().to_string();
        assert!(e.contains("other columns"), "{e}");
        fs::write(&p, "a,b\n1,2\nx,3\n").unwrap();
        let e = format!("{:#}", AppendCsv::open::<Row>(&p, &H).unwrap_err());
        assert!(e.contains("line 3"), "{e}");
    }
}
