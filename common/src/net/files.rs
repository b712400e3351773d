//! Output files that a reader never sees half written, whole ([`write_csv`],
//! [`write_json`]) or streamed as the run goes ([`NodeFiles`]).

use super::error::NetError;
use crate::channel::Outcome;
use crate::trace::{LinkEvent, LinkReorder};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> NetError + '_ {
    move |source| NetError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Writes `bytes` to `path` through `path.tmp` and a rename, so that a reader sees the
/// old file or the whole new one, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), NetError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let mut f = std::fs::File::create(&tmp).map_err(io_err(&tmp))?;
    f.write_all(bytes).map_err(io_err(&tmp))?;
    f.flush().map_err(io_err(&tmp))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(io_err(path))
}

/// Writes `rows` as CSV (a header row, then one row per item) to `path`, atomically.
pub fn write_csv<T: Serialize>(path: &Path, rows: &[T]) -> Result<(), NetError> {
    let csv_err = |reason: String| NetError::Csv {
        path: path.display().to_string(),
        reason,
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    for row in rows {
        w.serialize(row).map_err(|e| csv_err(e.to_string()))?;
    }
    let bytes = w.into_inner().map_err(|e| csv_err(e.to_string()))?;
    write_atomic(path, &bytes)
}

/// Writes `value` as pretty JSON (with a final newline) to `path`, atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), NetError> {
    let mut bytes = serde_json::to_vec_pretty(value).map_err(|source| NetError::Json {
        path: path.display().to_string(),
        source,
    })?;
    bytes.push(b'\n');
    write_atomic(path, &bytes)
}

/// A node's rows and link events, written to `ROLE.csv` and one CSV per link as the run
/// goes (buffered), through `.tmp` files renamed at [`commit`](Self::commit): a reader
/// sees no file or the whole one, and the node's memory does not grow with the horizon.
///
/// Each link's events are written in sequence-number order (a [`LinkReorder`] holds
/// those decided before an earlier message), so that the launcher merges the link files
/// without sorting. A write error is kept and returned by [`commit`](Self::commit) (the
/// node loop's per-round hook is the only caller of the writes).
pub struct NodeFiles<R> {
    rows: CsvTmp,
    links: Vec<LinkCsv>,
    error: Option<NetError>,
    flushed: bool,
    _rows: std::marker::PhantomData<fn(R)>,
}

/// One link's events file.
struct LinkCsv {
    csv: CsvTmp,
    link: &'static str,
    reorder: LinkReorder,
}

struct CsvTmp {
    path: PathBuf,
    tmp: PathBuf,
    writer: csv::Writer<std::io::BufWriter<std::fs::File>>,
}

impl CsvTmp {
    fn create(path: PathBuf) -> Result<Self, NetError> {
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        let f = std::fs::File::create(&tmp).map_err(io_err(&tmp))?;
        Ok(Self {
            path,
            writer: csv::Writer::from_writer(std::io::BufWriter::with_capacity(1 << 16, f)),
            tmp,
        })
    }

    fn write<T: Serialize>(&mut self, row: &T) -> Result<(), NetError> {
        self.writer.serialize(row).map_err(|e| NetError::Csv {
            path: self.tmp.display().to_string(),
            reason: e.to_string(),
        })
    }

    fn flush(&mut self) -> Result<(), NetError> {
        self.writer.flush().map_err(io_err(&self.tmp))
    }

    fn commit(&self) -> Result<(), NetError> {
        std::fs::rename(&self.tmp, &self.path).map_err(io_err(&self.path))
    }
}

impl<R> std::fmt::Debug for NodeFiles<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NodeFiles")
            .field("rows", &self.rows.path)
            .field(
                "links",
                &self.links.iter().map(|l| &l.csv.path).collect::<Vec<_>>(),
            )
            .finish_non_exhaustive()
    }
}

impl<R: Serialize> NodeFiles<R> {
    /// Starts `dir/ROLE.csv` and, per `(link, file name)` of `links`, `dir/FILE` for that
    /// link's events (`sensor` or `actuator`).
    pub fn create(
        dir: &Path,
        role: &str,
        links: &[(&'static str, &str)],
    ) -> Result<Self, NetError> {
        Ok(Self {
            rows: CsvTmp::create(dir.join(format!("{role}.csv")))?,
            links: links
                .iter()
                .map(|(link, file)| {
                    Ok(LinkCsv {
                        csv: CsvTmp::create(dir.join(file))?,
                        link,
                        reorder: LinkReorder::default(),
                    })
                })
                .collect::<Result<_, NetError>>()?,
            error: None,
            flushed: false,
            _rows: std::marker::PhantomData,
        })
    }

    /// Writes `rows` (the next ones, final) and, per link in the order of
    /// [`create`](Self::create), its decided outcomes up to the link's smallest undecided
    /// sequence number (`None`: nothing is undecided).
    pub fn write(&mut self, rows: &[R], links: &[(&[Outcome], Option<u64>)]) {
        if self.error.is_some() {
            return;
        }
        self.flushed = false;
        for r in rows {
            if let Err(e) = self.rows.write(r) {
                self.error = Some(e);
                return;
            }
        }
        for (l, (outcomes, floor)) in self.links.iter_mut().zip(links) {
            for o in outcomes.iter() {
                l.reorder.push(LinkEvent::from_outcome(l.link, o));
            }
            let (csv, error) = (&mut l.csv, &mut self.error);
            l.reorder.release(*floor, |e| {
                if error.is_none() {
                    if let Err(err) = csv.write(&e) {
                        *error = Some(err);
                    }
                }
            });
        }
    }

    /// Writes what is held (call once the links are closed) and flushes every file.
    pub fn flush(&mut self) {
        let none: Vec<(&[Outcome], Option<u64>)> = vec![(&[], None); self.links.len()];
        self.write(&[], &none);
        if self.error.is_none() {
            let flushed = self
                .links
                .iter_mut()
                .try_for_each(|l| l.csv.flush())
                .and_then(|()| self.rows.flush());
            if let Err(e) = flushed {
                self.error = Some(e);
            }
        }
        self.flushed = true;
    }

    /// Renames every file into place, or returns the first write error. Call after
    /// [`flush`](Self::flush).
    pub fn commit(&self) -> Result<(), NetError> {
        if let Some(e) = &self.error {
            return Err(NetError::Csv {
                path: self.rows.path.display().to_string(),
                reason: format!("writing the node's outputs: {e}"),
            });
        }
        if !self.flushed {
            return Err(NetError::Csv {
                path: self.rows.path.display().to_string(),
                reason: "not flushed before the end of the run".into(),
            });
        }
        self.rows.commit()?;
        self.links.iter().try_for_each(|l| l.csv.commit())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;

    #[test]
    fn atomic_files() {
        let dir = std::env::temp_dir().join(format!("murmur-net-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.json");
        write_json(&p, &serde_json::json!({"k": 1})).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "{\n  \"k\": 1\n}\n");
        assert!(!dir.join("a.json.tmp").exists());
        #[derive(Serialize)]
        struct Row {
            t_s: f64,
            n: u8,
        }
        let c = dir.join("r.csv");
        write_csv(&c, &[Row { t_s: 0.0, n: 1 }, Row { t_s: 0.005, n: 0 }]).unwrap();
        assert_eq!(
            std::fs::read_to_string(&c).unwrap(),
            "t_s,n\n0.0,1\n0.005,0\n"
        );
        let e = write_atomic(&dir.join("no/such/dir/f"), b"x").unwrap_err();
        assert!(e.to_string().contains("no/such/dir/f.tmp"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
