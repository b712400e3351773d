//! Output files that a reader never sees half written.

use super::error::NetError;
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
