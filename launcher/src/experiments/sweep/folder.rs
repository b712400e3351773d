//! A sweep folder: `sweep.toml`, the check that a folder holds the sweep being run, and
//! reading a folder's rows back (resume, merge).

use super::rows::{Columns, RunRow};
use super::shard::Shard;
use super::SweepDefinition;
use crate::experiments::csvio::AppendCsv;
use crate::experiments::{create_dir, Transport};
use anyhow::{bail, Context, Result};
use murmur_common::config::Scenario;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The options as given on the command line (for people; not compared).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepOptions {
    /// `--delay`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay: Option<String>,
    /// `--loss`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<String>,
    /// `--bitrate`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bitrate: Option<String>,
    /// `--range`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<String>,
    /// `--vary`, as given.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vary: Vec<String>,
    /// `--sample`, as given.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sample: Vec<String>,
    /// `--transport` of the invocation that created the folder.
    pub transport: Transport,
}

/// `sweep.toml`: what a sweep folder holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRecord {
    /// `CARGO_PKG_VERSION` of the murmur that created the folder.
    pub murmur_version: String,
    /// `git rev-parse HEAD` when the folder was created, or `unknown`.
    pub git_revision: String,
    /// The scenario file given (the scenario itself is in `scenario`).
    pub scenario_file: String,
    /// The shard this folder holds (absent: the whole sweep). Compared on resume.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    /// The folders `murmur sweep merge` combined into this one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub merged_from: Vec<String>,
    /// The options as given.
    pub options: SweepOptions,
    /// The definition (compared on resume).
    pub sweep: SweepDefinition,
    /// The scenario as used, before each point's settings, actuator link and seed
    /// (compared on resume).
    pub scenario: Scenario,
}

/// Whether `name` is one of the files a sweep folder may hold before its `sweep.toml`.
fn is_sweep_file(name: &std::ffi::OsStr) -> bool {
    name == "sweep.lock"
}

/// Read `dir/sweep.toml`.
pub fn read_record(dir: &Path) -> Result<SweepRecord> {
    let path = dir.join("sweep.toml");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    toml::from_str(&text).with_context(|| {
        format!(
            "{} is not a sweep record this murmur can read",
            path.display()
        )
    })
}

/// The dotted paths at which two TOML values differ, appended to `out`.
fn toml_differences(a: &toml::Value, b: &toml::Value, path: &str, out: &mut Vec<String>) {
    match (a, b) {
        (toml::Value::Table(x), toml::Value::Table(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let sub = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => toml_differences(p, q, &sub, out),
                    _ => out.push(sub),
                }
            }
        }
        (p, q) if p != q => out.push(path.to_string()),
        _ => {}
    }
}

/// What differs between two scenarios, as a list of dotted paths ("name, controller.kappa_1").
pub fn scenario_differences(a: &Scenario, b: &Scenario) -> String {
    let (x, y) = (toml::Value::try_from(a), toml::Value::try_from(b));
    let mut out = Vec::new();
    if let (Ok(x), Ok(y)) = (x, y) {
        toml_differences(&x, &y, "", &mut out);
    }
    const SHOWN: usize = 8;
    let more = out.len().saturating_sub(SHOWN);
    out.truncate(SHOWN);
    if more > 0 {
        out.push(format!("and {more} more"));
    }
    if out.is_empty() {
        "the fields compare unequal".into()
    } else {
        out.join(", ")
    }
}

/// What differs between the sweeps of two records (definition and scenario), one line
/// each, naming them `this_name` and `other_name`; empty if they hold the same sweep.
pub fn record_differences(
    this: &SweepRecord,
    other: &SweepRecord,
    this_name: &str,
    other_name: &str,
) -> Vec<String> {
    let mut diffs = this.sweep.differences(&other.sweep, other_name, this_name);
    if other.scenario != this.scenario {
        diffs.push(format!(
            "scenario: the [scenario] of {other_name} differs from that of {this_name} in {}",
            scenario_differences(&other.scenario, &this.scenario)
        ));
    }
    diffs
}

/// Warn if `other` was written by another murmur than `this`.
pub fn warn_if_other_code(dir: &Path, other: &SweepRecord, this: &SweepRecord) {
    if other.git_revision != this.git_revision || other.murmur_version != this.murmur_version {
        eprintln!(
            "warning: {} was started by murmur {} at git revision {}; this is murmur {} at {}. Going on anyway: the rows may come from different code.",
            dir.display(),
            other.murmur_version,
            other.git_revision,
            this.murmur_version,
            this.git_revision
        );
    }
}

/// Prepare the folder: create it with `record`, or check that it holds the same sweep
/// (and the same shard).
pub(super) fn prepare_folder(dir: &Path, record: &SweepRecord) -> Result<()> {
    let toml_path = dir.join("sweep.toml");
    if toml_path.exists() {
        let old = read_record(dir).context("use another --out")?;
        let this = format!("this sweep ({})", record.scenario_file);
        let mut diffs = record_differences(record, &old, &this, &toml_path.display().to_string());
        if old.shard != record.shard {
            let name = |s: Option<Shard>| {
                s.map_or("the whole sweep".to_string(), |s| format!("shard {s}"))
            };
            diffs.push(format!(
                "shard: folder has {}, this sweep {}",
                name(old.shard),
                name(record.shard)
            ));
        }
        if !diffs.is_empty() {
            bail!(
                "{} holds a different sweep:\n  {}\nuse another --out, or delete the folder to start afresh",
                dir.display(),
                diffs.join("\n  ")
            );
        }
        warn_if_other_code(dir, &old, record);
        return Ok(());
    }
    if dir.exists() {
        let mut entries = std::fs::read_dir(dir)
            .with_context(|| format!("reading the folder {}", dir.display()))?
            .filter_map(|e| e.ok())
            .filter(|e| !is_sweep_file(&e.file_name()));
        if entries.next().is_some() {
            bail!(
                "{} is not empty and holds no sweep.toml, so it is not a sweep folder; use another --out",
                dir.display()
            );
        }
    }
    create_dir(dir)?;
    write_record(dir, record)
}

/// Write `dir/sweep.toml`.
pub(super) fn write_record(dir: &Path, record: &SweepRecord) -> Result<()> {
    let path = dir.join("sweep.toml");
    let text = toml::to_string_pretty(record).context("encoding sweep.toml")?;
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
}

/// Whether `dir` is missing or empty (but for a lock file).
pub(super) fn is_new_or_empty(dir: &Path) -> Result<bool> {
    if !dir.exists() {
        return Ok(true);
    }
    let mut entries = std::fs::read_dir(dir)
        .with_context(|| format!("reading the folder {}", dir.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| !is_sweep_file(&e.file_name()));
    Ok(entries.next().is_none())
}

/// Open `dir/runs.csv` for appending (created if missing, a torn last line cut off) and
/// return its rows.
pub(super) fn open_runs(dir: &Path, columns: &Columns) -> Result<(AppendCsv, Vec<RunRow>)> {
    let path = dir.join("runs.csv");
    let header = columns.runs_header();
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let (csv, cells, repair) = AppendCsv::open::<Vec<String>>(&path, &header)?;
    if repair.torn_bytes > 0 {
        eprintln!(
            "note: cut a partial last line ({} bytes, an interrupted write) from {}",
            repair.torn_bytes,
            path.display()
        );
    }
    let rows = parse_runs(&path, columns, cells)?;
    Ok((csv, rows))
}

/// Read the rows of `dir/runs.csv` without changing the file.
pub(super) fn read_runs(dir: &Path, columns: &Columns) -> Result<Vec<RunRow>> {
    let path = dir.join("runs.csv");
    let header = columns.runs_header();
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    if !path.exists() {
        // A sweep stopped between writing sweep.toml and its first row: no runs yet.
        return Ok(Vec::new());
    }
    let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
    // A torn last line (an interrupted write) is not a row.
    let keep = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
    if keep < bytes.len() {
        eprintln!(
            "note: {} ends in a partial line ({} bytes, an interrupted write); it is not read",
            path.display(),
            bytes.len() - keep
        );
    }
    let mut r = csv::Reader::from_reader(&bytes[..keep]);
    let found = r
        .headers()
        .with_context(|| format!("reading the header of {}", path.display()))?
        .clone();
    if found.iter().ne(header.iter().copied()) {
        bail!(
            "{} has other columns than its sweep.toml describes:\n  expected: {}\n  found:    {}",
            path.display(),
            header.join(","),
            found.iter().collect::<Vec<_>>().join(",")
        );
    }
    let cells = r
        .deserialize::<Vec<String>>()
        .enumerate()
        .map(|(k, row)| row.with_context(|| format!("{} line {}", path.display(), k + 2)))
        .collect::<Result<Vec<_>>>()?;
    parse_runs(&path, columns, cells)
}

fn parse_runs(path: &Path, columns: &Columns, cells: Vec<Vec<String>>) -> Result<Vec<RunRow>> {
    cells
        .into_iter()
        .enumerate()
        .map(|(k, c)| {
            columns
                .parse_run(c)
                .with_context(|| format!("{} line {}", path.display(), k + 2))
        })
        .collect()
}
