//! `sweep.toml`, and the check that a folder holds the sweep being run.

use super::SweepDefinition;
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
    pub loss: String,
    /// `--bitrate`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bitrate: Option<String>,
    /// `--range`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<String>,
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
    /// The options as given.
    pub options: SweepOptions,
    /// The definition (compared on resume).
    pub sweep: SweepDefinition,
    /// The scenario as used, before each point's actuator link and seed (compared on
    /// resume).
    pub scenario: Scenario,
}

/// Whether `name` is one of the files a sweep folder may hold before its `sweep.toml`.
fn is_sweep_file(name: &std::ffi::OsStr) -> bool {
    name == "sweep.lock"
}

/// Prepare the folder: create it with `record`, or check that it holds the same sweep.
pub(super) fn prepare_folder(dir: &Path, record: &SweepRecord) -> Result<()> {
    let toml_path = dir.join("sweep.toml");
    if toml_path.exists() {
        let text = std::fs::read_to_string(&toml_path)
            .with_context(|| format!("reading {}", toml_path.display()))?;
        let old: SweepRecord = toml::from_str(&text).with_context(|| {
            format!(
                "{} is not a sweep record this murmur can read; use another --out",
                toml_path.display()
            )
        })?;
        let mut diffs = record.sweep.differences(&old.sweep);
        if old.scenario != record.scenario {
            diffs.push(format!(
                "scenario: the [scenario] of {} differs from {}",
                toml_path.display(),
                record.scenario_file
            ));
        }
        if !diffs.is_empty() {
            bail!(
                "{} holds a different sweep:\n  {}\nuse another --out, or delete the folder to start afresh",
                dir.display(),
                diffs.join("\n  ")
            );
        }
        if old.git_revision != record.git_revision || old.murmur_version != record.murmur_version {
            eprintln!(
                "warning: {} was started by murmur {} at git revision {}; this is murmur {} at {}. Resuming anyway: the rows may come from different code.",
                dir.display(),
                old.murmur_version,
                old.git_revision,
                record.murmur_version,
                record.git_revision
            );
        }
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
    let text = toml::to_string_pretty(record).context("encoding sweep.toml")?;
    std::fs::write(&toml_path, text).with_context(|| format!("writing {}", toml_path.display()))
}
