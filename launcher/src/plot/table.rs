//! A CSV file read by header name, with errors that name the file, the column and the row.

use anyhow::{anyhow, bail, Context, Result};
use std::path::{Path, PathBuf};

/// A CSV file held as text records; columns are picked by header name.
#[derive(Debug, Clone)]
pub struct Table {
    path: PathBuf,
    headers: Vec<String>,
    rows: Vec<csv::StringRecord>,
}

impl Table {
    /// Read `path` (one header row; fields trimmed).
    pub fn read(path: &Path) -> Result<Self> {
        let mut r = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_path(path)
            .with_context(|| format!("opening {}", path.display()))?;
        let headers = r
            .headers()
            .with_context(|| format!("reading the header of {}", path.display()))?
            .iter()
            .map(str::to_string)
            .collect();
        let rows = r
            .records()
            .collect::<Result<Vec<_>, _>>()
            .with_context(|| format!("reading {}", path.display()))?;
        Ok(Self {
            path: path.to_path_buf(),
            headers,
            rows,
        })
    }

    /// The file this table came from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of data rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether the table has no data rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Whether column `name` exists.
    pub fn has(&self, name: &str) -> bool {
        self.headers.iter().any(|h| h == name)
    }

    fn index(&self, name: &str) -> Result<usize> {
        self.headers.iter().position(|h| h == name).ok_or_else(|| {
            anyhow!(
                "{}: no column `{name}` (the columns are: {})",
                self.path.display(),
                self.headers.join(", ")
            )
        })
    }

    /// Column `name` as numbers; an empty field is NaN. Errors name the file, the column
    /// and the line of a field that is not a number.
    pub fn f64s(&self, name: &str) -> Result<Vec<f64>> {
        let i = self.index(name)?;
        self.rows
            .iter()
            .enumerate()
            .map(|(k, row)| {
                let field = row.get(i).unwrap_or("");
                if field.is_empty() {
                    return Ok(f64::NAN);
                }
                field.parse::<f64>().map_err(|_| {
                    anyhow!(
                        "{} line {}: column `{name}` holds `{field}`, not a number",
                        self.path.display(),
                        k + 2
                    )
                })
            })
            .collect()
    }

    /// Column `name` as text, or `None` if the file has no such column.
    pub fn strs(&self, name: &str) -> Option<Vec<String>> {
        let i = self.index(name).ok()?;
        Some(
            self.rows
                .iter()
                .map(|row| row.get(i).unwrap_or("").to_string())
                .collect(),
        )
    }

    /// Fail unless every column in `names` exists, listing all that are missing.
    pub fn require(&self, names: &[&str]) -> Result<()> {
        let missing: Vec<&str> = names.iter().copied().filter(|n| !self.has(n)).collect();
        if !missing.is_empty() {
            bail!(
                "{}: missing column{} {}",
                self.path.display(),
                if missing.len() == 1 { "" } else { "s" },
                missing
                    .iter()
                    .map(|m| format!("`{m}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> Result<(tempfile::TempDir, Table)> {
        let d = tempfile::tempdir()?;
        let p = d.path().join("t.csv");
        std::fs::write(&p, text)?;
        let t = Table::read(&p)?;
        Ok((d, t))
    }

    #[test]
    fn columns_by_name_with_empty_as_nan() -> Result<()> {
        let (_d, t) = table("b, a,extra\n1, 2,x\n,4.5,y\n")?;
        assert_eq!(t.len(), 2);
        assert_eq!(t.f64s("a")?, vec![2.0, 4.5]);
        let b = t.f64s("b")?;
        assert_eq!(b[0], 1.0);
        assert!(b[1].is_nan());
        assert_eq!(t.strs("extra"), Some(vec!["x".into(), "y".into()]));
        assert_eq!(t.strs("nope"), None);
        Ok(())
    }

    #[test]
    fn errors_name_the_file_column_and_line() -> Result<()> {
        let (_d, t) = table("a,b\n1,2\n3,zz\n")?;
        let e = format!(
            "{:#}",
            t.f64s("c").err().ok_or_else(|| anyhow!("no error"))?
        );
        assert!(e.contains("t.csv") && e.contains("`c`"), "{e}");
        let e = format!(
            "{:#}",
            t.f64s("b").err().ok_or_else(|| anyhow!("no error"))?
        );
        assert!(e.contains("line 3") && e.contains("zz"), "{e}");
        let e = format!(
            "{:#}",
            t.require(&["a", "x", "y"])
                .err()
                .ok_or_else(|| anyhow!("ok"))?
        );
        assert!(e.contains("`x`, `y`"), "{e}");
        Ok(())
    }
}
