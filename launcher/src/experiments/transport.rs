//! How an experiment runs one scenario: in this process, or as plant and controller
//! processes over Zenoh.

use crate::assemble::Run;
use crate::inprocess;
use crate::network::{self, Binaries, NetOptions};
use anyhow::Context;
use murmur_common::config::Scenario;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Where the runs of an experiment execute. Both give identical traces and summaries
/// for the same scenario (the networked co-simulation uses the same endpoints).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Transport {
    /// Plant and controller composed in this process (see `inprocess::run`).
    #[value(name = "inprocess", alias = "in-process")]
    InProcess,
    /// Plant and controller as separate processes exchanging messages over Zenoh.
    Zenoh,
}

impl Transport {
    /// The name used on the command line and in CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Transport::InProcess => "inprocess",
            Transport::Zenoh => "zenoh",
        }
    }

    /// Run `scenario` to its end. `out_dir` and `run_id` are used by the networked
    /// transport only (its processes' folder and the Zenoh key prefix `murmur/<run_id>/`).
    pub fn run(self, scenario: &Scenario, out_dir: &Path, run_id: &str) -> anyhow::Result<Run> {
        match self {
            Transport::InProcess => inprocess::run(scenario).context("starting the run"),
            Transport::Zenoh => run_networked(scenario, out_dir, run_id),
        }
    }
}

/// The networked run behind `--transport zenoh`: plant and controller as child processes
/// ([`crate::network::run`]) on a free loopback port, with the Zenoh key prefix
/// `murmur/<run_id>/`, so concurrent runs never see each other. The node binaries are
/// found as by `murmur run` (`$MURMUR_BIN_DIR`, else next to this executable).
///
/// Errors if either process fails; the error names it (its log is in `out_dir`).
pub fn run_networked(scenario: &Scenario, out_dir: &Path, run_id: &str) -> anyhow::Result<Run> {
    let mut o = NetOptions::new(Binaries::locate(None)?);
    o.run_id = Some(run_id.to_string());
    let net =
        network::run(scenario, out_dir, &o).with_context(|| format!("networked run {run_id}"))?;
    let problems = net.problems();
    match net.collected {
        Ok(c) if problems.is_empty() => Ok(c.run),
        _ => anyhow::bail!("networked run {run_id}: {}", problems.join("; ")),
    }
}
