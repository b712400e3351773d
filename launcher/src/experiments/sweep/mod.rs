//! `murmur sweep`: a grid of actuator-link settings × seeds, resumable.
//!
//! # The grid
//!
//! Each grid point sets the actuator link (controller → plant) of the scenario: a fixed
//! one-way propagation delay (`--delay`) or a range at the link's speed of sound
//! (`--range`, instead of `--delay`), a Bernoulli packet loss probability (`--loss`), and
//! optionally a bit rate (`--bitrate`); framing, queue and jitter stay the scenario's
//! (see [`LinkPoint`]). The sensor link stays as in the scenario. Points are ordered
//! delay (or range), then loss, then bit rate.
//!
//! # Seeds
//!
//! Each point is run `--seeds N` times: seed `i` (0-based) of every point runs with
//! scenario seed `scenario.seed + i`, so the points share their random streams (common
//! random numbers, which makes neighbouring points directly comparable).
//!
//! # Output folder
//!
//! - `sweep.toml` ([`SweepRecord`]): the sweep definition, the scenario as used, the
//!   murmur version and the git revision. A folder whose `sweep.toml` holds a different
//!   definition or scenario is refused; a non-empty folder without one is refused too.
//! - `runs.csv` ([`RUNS_HEADER`], [`RunRow`]): one row per run, appended and handed to the
//!   operating system as each run finishes (completion order). Rerunning the same sweep
//!   into the same folder resumes it: rows already there are kept, their (point, seed)
//!   runs are skipped, and a partial last line left by an interrupted write is cut off.
//!   Every column is a deterministic function of the sweep, so a resumed sweep ends with
//!   the same rows as an uninterrupted one (possibly in another order).
//! - `grid.csv` ([`GRID_HEADER`], [`GridRow`]): rewritten at the end, one row per grid
//!   point: success rate over its runs, medians of the steady-state MSE over its
//!   successful runs (a failed run's MSE covers a truncated window, so it is left out),
//!   median event ratio over all its runs. Cells with no value are empty.

mod command;
mod dims;
mod folder;
mod lock;
mod rows;

pub use command::cmd_sweep;
pub use dims::{GridPoint, SweepDefinition};
pub use folder::{SweepOptions, SweepRecord};
pub use lock::FolderLock;
pub use rows::{grid_rows, GridRow, RunRow, GRID_HEADER, RUNS_HEADER};

use super::pool::{default_jobs, parse_jobs};
use super::Transport;
use std::path::PathBuf;

/// Arguments of `murmur sweep`.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// The scenario TOML file (e.g. scenarios/paper.toml).
    pub scenario: PathBuf,
    /// Change one scenario field, KEY=VALUE: a dotted path and a TOML value, e.g.
    /// `--set controller.kappa_1=50` or `--set medium.kind='"half-duplex-pair"'`
    /// (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<murmur_common::config::Setting>,
    /// Actuator-link propagation delays, s: A:B:STEP (B included) or one value.
    #[arg(
        long,
        value_name = "A:B:STEP",
        required_unless_present = "range",
        conflicts_with = "range"
    )]
    pub delay: Option<String>,
    /// Actuator-link Bernoulli loss probabilities: A:B:STEP (B included) or one value.
    #[arg(long, value_name = "A:B:STEP")]
    pub loss: String,
    /// Actuator-link bit rates, bits per second, comma-separated (default: the
    /// scenario's).
    #[arg(long, value_name = "LIST")]
    pub bitrate: Option<String>,
    /// Actuator-link ranges, m, comma-separated, instead of --delay (delay = range ÷
    /// speed of sound).
    #[arg(long, value_name = "LIST")]
    pub range: Option<String>,
    /// Runs per grid point; seed i uses the scenario's seed + i.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub seeds: u32,
    /// Runs in parallel (default: the number of cores).
    #[arg(short, long, default_value_t = default_jobs(), value_parser = parse_jobs)]
    pub jobs: usize,
    /// Output folder for sweep.toml, runs.csv and grid.csv; an existing folder of the
    /// same sweep is resumed.
    #[arg(short, long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Where the runs execute.
    #[arg(long, value_enum, default_value_t = Transport::InProcess)]
    pub transport: Transport,
}
