//! `murmur sweep`: a resumable grid or Monte-Carlo study of the scenario × seeds, on all
//! cores or sliced into shards for a cluster, and `murmur sweep merge` to combine shards.
//!
//! # Points
//!
//! A sweep's points combine, in this order ([`dims`]):
//!
//! - the **link grid** (optional): the actuator link (controller → plant) at a fixed
//!   one-way propagation delay (`--delay`) or a range at the link's speed of sound
//!   (`--range`), a Bernoulli loss probability (`--loss`, required with either) and
//!   optionally a bit rate (`--bitrate`); framing, queue and jitter stay the scenario's
//!   (see [`LinkPoint`](crate::experiments::LinkPoint)). Without it the actuator link is
//!   the scenario's, untouched;
//! - **`--vary KEY=LIST` / `KEY=A:B:STEP`** (repeatable, a grid over every key; [`vary`]):
//!   any scenario field by its `--set` path, validated like the file;
//! - **`--sample KEY=normal(MEAN,SD)` / `KEY=uniform(A,B)`** with `--samples N` (a
//!   Monte-Carlo study; [`sample`]): N seeded draws of every sampled key, the same N at
//!   every grid point.
//!
//! # Seeds
//!
//! Each point is run `--seeds N` times: seed `i` (0-based) of a point runs with the
//! point's scenario seed + `i`, so the points share their random streams (common random
//! numbers, which makes neighbouring points directly comparable).
//!
//! # Invalid points
//!
//! A grid (no `--sample`) is validated whole before its first run: a point the scenario's
//! validation rejects is an error naming the point and the field, and nothing runs. In a
//! Monte-Carlo sweep a rejected draw (say, an initial error outside the funnel's initial
//! bounds) is a result, not an error: its rows have status `invalid` and the message
//! ([`rows`]), and the study goes on.
//!
//! # Shards
//!
//! `--shard K/N` (K from 1 to N) runs only the K-th of N disjoint, deterministic slices
//! of the runs ([`shard`]) into its own folder; `murmur sweep merge OUT DIR…` ([`merge`])
//! combines the folders into one equal to the unsharded sweep.
//!
//! # Output folder
//!
//! - `sweep.toml` ([`SweepRecord`]): the sweep definition (with the sampling seed and the
//!   distributions), the scenario as used, the shard, the murmur version and the git
//!   revision. A folder whose `sweep.toml` holds a different definition, scenario or
//!   shard is refused, naming the difference; a non-empty folder without one is refused
//!   too.
//! - `runs.csv` ([`RUNS_HEADER`] plus one column per key, [`RunRow`]): one row per run,
//!   appended and handed to the operating system as each run finishes (completion
//!   order). Rerunning the same sweep into the same folder resumes it: rows already there
//!   are kept, their (point, seed) runs are skipped, and a partial last line left by an
//!   interrupted write is cut off. Every column is a deterministic function of the sweep,
//!   so a resumed sweep ends with the same rows as an uninterrupted one (possibly in
//!   another order).
//! - `grid.csv` ([`GRID_HEADER`] plus one column per key, [`GridRow`]): rewritten at the
//!   end, one row per point (of the shard): success rate over its runs, medians of the
//!   steady-state MSE over its successful runs (a failed run's MSE covers a truncated
//!   window, so it is left out), median event ratio over all its runs. Cells with no value
//!   are empty.

mod command;
pub mod dims;
mod folder;
mod lock;
pub mod merge;
pub mod rows;
pub mod sample;
pub mod shard;
pub mod vary;

pub use dims::{GridPoint, SweepDefinition};
pub use folder::{read_record, SweepOptions, SweepRecord};
pub use lock::FolderLock;
pub use merge::MergeArgs;
pub use rows::{grid_rows, Columns, GridRow, RowStatus, RunRow, GRID_HEADER, RUNS_HEADER};
pub use shard::Shard;

use super::pool::{default_jobs, parse_jobs};
use super::Transport;
use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `murmur sweep`.
#[derive(Debug, Clone, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    /// `murmur sweep merge OUT DIR…` instead of a sweep.
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    /// The scenario TOML file (e.g. scenarios/paper.toml).
    #[arg(required = true)]
    pub scenario: Option<PathBuf>,
    /// Change one scenario field for the whole sweep, KEY=VALUE: a dotted path and a TOML
    /// value, e.g. `--set controller.kappa_1=50` or `--set medium.kind='"half-duplex-pair"'`
    /// (repeatable; validated like the file).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<murmur_common::config::Setting>,
    /// Actuator-link propagation delays, s: A:B:STEP (B included) or one value (needs
    /// --loss).
    #[arg(long, value_name = "A:B:STEP", conflicts_with = "range")]
    pub delay: Option<String>,
    /// Actuator-link Bernoulli loss probabilities: A:B:STEP (B included) or one value
    /// (with --delay or --range).
    #[arg(long, value_name = "A:B:STEP")]
    pub loss: Option<String>,
    /// Actuator-link bit rates, bits per second, comma-separated (default: the
    /// scenario's; with --delay or --range).
    #[arg(long, value_name = "LIST")]
    pub bitrate: Option<String>,
    /// Actuator-link ranges, m, comma-separated, instead of --delay (delay = range ÷
    /// speed of sound; needs --loss).
    #[arg(long, value_name = "LIST")]
    pub range: Option<String>,
    /// Vary one scenario field, KEY=V1,V2,… (TOML values) or KEY=A:B:STEP (B included),
    /// e.g. `--vary controller.kappa_1=25,50,100` or `--vary 'initial.eta_m[0]=40:50:2.5'`
    /// (repeatable: several make a grid; validated like the file).
    #[arg(long, value_name = "KEY=LIST")]
    pub vary: Vec<String>,
    /// Sample one scenario field, KEY=normal(MEAN,SD) or KEY=uniform(A,B), e.g.
    /// `--sample 'initial.zeta_rad[2]=uniform(-3.14159,3.14159)'` (repeatable; needs
    /// --samples). A draw the scenario's validation rejects is recorded as an invalid row.
    #[arg(long, value_name = "KEY=DIST")]
    pub sample: Vec<String>,
    /// Monte-Carlo draws of the --sample keys (the same draws at every grid point).
    #[arg(long, value_name = "N", value_parser = sample::parse_samples)]
    pub samples: Option<u32>,
    /// Seed of the Monte-Carlo draws (recorded in sweep.toml).
    #[arg(long, value_name = "SEED", default_value_t = 1)]
    pub sample_seed: u64,
    /// Runs per point; seed i uses the point's scenario seed + i.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub seeds: u32,
    /// Run only shard K of N (K from 1 to N; e.g. --shard
    /// $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT with sbatch --array=1-N), each into
    /// its own --out; combine them with `murmur sweep merge`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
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
    /// Also write each run's Foxglove recording, `OUT/runs/<run>/run.mcap` (a sweep
    /// writes none by default: a recording is about 6 MB per simulated minute).
    #[arg(long)]
    pub mcap: bool,
}

/// The subcommands of `murmur sweep`.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum SweepCommand {
    /// Combine the folders of one sweep's shards (or of any disjoint parts of it) into
    /// OUT, checking they hold the same sweep, with no run twice and none missing, and
    /// rebuild grid.csv.
    Merge(MergeArgs),
}

/// Run `murmur sweep` (or `murmur sweep merge`).
pub fn cmd_sweep(args: &SweepArgs) -> Result<()> {
    match &args.command {
        Some(SweepCommand::Merge(m)) => merge::cmd_merge(m),
        None => command::run_sweep(args),
    }
}
