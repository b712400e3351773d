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

use super::csvio::{self, AppendCsv};
use super::pool::{default_jobs, parse_jobs, run_jobs};
use super::ranges::{parse_list, parse_range};
use super::table::{opt, opt_e, render};
use super::{
    actuator_link, create_dir, load_scenario, median, progress_bar, succeeded, Distance, LinkPoint,
    Transport, BITRATE_DOMAIN, DELAY_DOMAIN, LOSS_DOMAIN, RANGE_DOMAIN,
};
use anyhow::{bail, Context, Result};
use murmur_common::config::Scenario;
use murmur_common::trace::{RunStatus, Summary};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The columns of `runs.csv`, in order (the fields of [`RunRow`]).
pub const RUNS_HEADER: [&str; 35] = [
    "delay_s",
    "loss",
    "bitrate_bps",
    "range_m",
    "seed_index",
    "seed",
    "status",
    "success",
    "funnel_held",
    "violation_t_s",
    "violation_axis",
    "simulated_s",
    "samples",
    "events",
    "event_ratio",
    "mse_s1",
    "mse_s2",
    "mse_s3",
    "min_inter_event_s",
    "mean_inter_event_s",
    "peak_tau_x",
    "peak_tau_m",
    "peak_tau_n",
    "peak_roll_rad",
    "act_offered",
    "act_sent",
    "act_lost",
    "act_queue_dropped",
    "act_delivered",
    "act_stale_discarded",
    "act_air_bits",
    "act_mean_bps",
    "act_peak_bps_1s",
    "act_latency_mean_s",
    "transport",
];

/// The columns of `grid.csv`, in order (the fields of [`GridRow`]).
pub const GRID_HEADER: [&str; 10] = [
    "delay_s",
    "loss",
    "bitrate_bps",
    "range_m",
    "runs",
    "funnel_success_rate",
    "median_mse_s1",
    "median_mse_s2",
    "median_mse_s3",
    "median_event_ratio",
];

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

/// What defines a sweep: two folders with the same definition and scenario hold the same
/// runs. The job count and the transport are not part of it (they do not change
/// results; each row records its transport).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepDefinition {
    /// Fixed propagation delays, s (absent with ranges).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delays_s: Option<Vec<f64>>,
    /// Ranges, m (absent with delays).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ranges_m: Option<Vec<f64>>,
    /// Bernoulli loss probabilities.
    pub losses: Vec<f64>,
    /// Bit rates, bits per second (absent: the scenario's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bitrates_bps: Option<Vec<f64>>,
    /// Runs per point.
    pub seeds: u32,
}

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

/// One row of `runs.csv`: one run of one grid point.
///
/// The first four columns are the point (`delay_s` is the propagation delay, derived from
/// `range_m` when the sweep is over ranges; `bitrate_bps` is empty when the scenario's is
/// kept, `range_m` when the sweep is over delays). `act_*` are the actuator link's counts
/// and rates. Empty cells are values that do not exist.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRow {
    /// One-way propagation delay, s.
    pub delay_s: f64,
    /// Bernoulli loss probability.
    pub loss: f64,
    /// Bit rate, bits per second (empty: the scenario's).
    pub bitrate_bps: Option<f64>,
    /// Range, m (empty: a fixed delay).
    pub range_m: Option<f64>,
    /// Which of the point's seeds, from 0.
    pub seed_index: u32,
    /// The scenario seed used: the scenario's seed + `seed_index`.
    pub seed: u64,
    /// How the run ended.
    pub status: RunStatus,
    /// Whole horizon simulated and funnel held.
    pub success: bool,
    /// Whether the funnel held over the simulated span.
    pub funnel_held: bool,
    /// When the funnel was first left, s.
    pub violation_t_s: Option<f64>,
    /// Which axis left it (1-based).
    pub violation_axis: Option<usize>,
    /// Simulated span, s.
    pub simulated_s: f64,
    /// Samples simulated.
    pub samples: u64,
    /// Trigger events.
    pub events: u64,
    /// events ÷ samples.
    pub event_ratio: f64,
    /// Steady-state MSE of s1, m².
    pub mse_s1: Option<f64>,
    /// Steady-state MSE of s2, m².
    pub mse_s2: Option<f64>,
    /// Steady-state MSE of s3, m².
    pub mse_s3: Option<f64>,
    /// Shortest time between events, s.
    pub min_inter_event_s: Option<f64>,
    /// Mean time between events, s.
    pub mean_inter_event_s: Option<f64>,
    /// Peak |τX|, N.
    pub peak_tau_x: f64,
    /// Peak |τM|, N m.
    pub peak_tau_m: f64,
    /// Peak |τN|, N m.
    pub peak_tau_n: f64,
    /// Peak |φ|, rad.
    pub peak_roll_rad: f64,
    /// Commands offered to the actuator link.
    pub act_offered: u64,
    /// Commands transmitted.
    pub act_sent: u64,
    /// Commands lost on the channel.
    pub act_lost: u64,
    /// Commands dropped by the queue.
    pub act_queue_dropped: u64,
    /// Commands delivered.
    pub act_delivered: u64,
    /// Delivered commands the plant discarded as stale.
    pub act_stale_discarded: u64,
    /// Bits on the air.
    pub act_air_bits: u64,
    /// Air bits ÷ simulated span, bits per second.
    pub act_mean_bps: f64,
    /// Most air bits in any 1 s window, bits per second.
    pub act_peak_bps_1s: f64,
    /// Mean latency of delivered commands (offer to arrival), s.
    pub act_latency_mean_s: Option<f64>,
    /// Where the run executed.
    pub transport: Transport,
}

/// One row of `grid.csv`: one grid point over its runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridRow {
    /// One-way propagation delay, s.
    pub delay_s: f64,
    /// Bernoulli loss probability.
    pub loss: f64,
    /// Bit rate, bits per second (empty: the scenario's).
    pub bitrate_bps: Option<f64>,
    /// Range, m (empty: a fixed delay).
    pub range_m: Option<f64>,
    /// Runs of this point in `runs.csv`.
    pub runs: u64,
    /// Fraction of the runs that succeeded (empty with no run).
    pub funnel_success_rate: Option<f64>,
    /// Median steady-state MSE of s1 over the successful runs, m².
    pub median_mse_s1: Option<f64>,
    /// Median steady-state MSE of s2 over the successful runs, m².
    pub median_mse_s2: Option<f64>,
    /// Median steady-state MSE of s3 over the successful runs, m².
    pub median_mse_s3: Option<f64>,
    /// Median event ratio over all the runs.
    pub median_event_ratio: Option<f64>,
}

/// A grid point's identity: exact bits of its columns.
type PointKey = (u64, u64, Option<u64>, Option<u64>);

fn point_key(delay_s: f64, loss: f64, bitrate: Option<f64>, range: Option<f64>) -> PointKey {
    (
        delay_s.to_bits(),
        loss.to_bits(),
        bitrate.map(f64::to_bits),
        range.map(f64::to_bits),
    )
}

impl RunRow {
    fn point_key(&self) -> PointKey {
        point_key(self.delay_s, self.loss, self.bitrate_bps, self.range_m)
    }

    /// The row of a finished run.
    pub fn from_summary(
        point: &GridPoint,
        seed_index: u32,
        seed: u64,
        sum: &Summary,
        transport: Transport,
    ) -> Result<Self> {
        let act = &sum
            .links
            .as_ref()
            .context("the run reported no link traffic")?
            .actuator;
        let st = &act.report.stats;
        Ok(RunRow {
            delay_s: point.delay_s,
            loss: point.loss,
            bitrate_bps: point.bitrate_bps,
            range_m: point.range_m,
            seed_index,
            seed,
            status: sum.status,
            success: succeeded(sum),
            funnel_held: sum.funnel_held,
            violation_t_s: sum.violation.as_ref().map(|v| v.t),
            violation_axis: sum.violation.as_ref().map(|v| v.axis),
            simulated_s: sum.simulated_s,
            samples: sum.samples,
            events: sum.events,
            event_ratio: sum.event_ratio,
            mse_s1: sum.mse[0],
            mse_s2: sum.mse[1],
            mse_s3: sum.mse[2],
            min_inter_event_s: sum.min_inter_event_s,
            mean_inter_event_s: sum.mean_inter_event_s,
            peak_tau_x: sum.peak_tau[0],
            peak_tau_m: sum.peak_tau[1],
            peak_tau_n: sum.peak_tau[2],
            peak_roll_rad: sum.peak_roll_rad,
            act_offered: st.offered,
            act_sent: st.sent,
            act_lost: st.lost.total,
            act_queue_dropped: st.queue_dropped.total,
            act_delivered: st.delivered,
            act_stale_discarded: act.stale_discarded,
            act_air_bits: st.air_bits,
            act_mean_bps: act.report.mean_bps,
            act_peak_bps_1s: act.report.peak_bps_1s,
            act_latency_mean_s: act.report.latency_s.map(|l| l.mean),
            transport,
        })
    }
}

/// One point of the grid, with the values its CSV rows carry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPoint {
    /// The link settings.
    pub link: LinkPoint,
    /// One-way propagation delay, s.
    pub delay_s: f64,
    /// Loss probability.
    pub loss: f64,
    /// Bit rate (`None`: the scenario's).
    pub bitrate_bps: Option<f64>,
    /// Range, m (`None`: a fixed delay).
    pub range_m: Option<f64>,
}

impl GridPoint {
    fn key(&self) -> PointKey {
        point_key(self.delay_s, self.loss, self.bitrate_bps, self.range_m)
    }
}

impl SweepDefinition {
    /// Parse the grid options, checking every value.
    pub fn from_args(args: &SweepArgs) -> Result<Self> {
        let (delays_s, ranges_m) = match (&args.delay, &args.range) {
            (Some(d), None) => (Some(parse_range("--delay", d, DELAY_DOMAIN)?), None),
            (None, Some(r)) => (None, Some(parse_list("--range", r, RANGE_DOMAIN)?)),
            (Some(_), Some(_)) => bail!("give either --delay or --range, not both"),
            (None, None) => bail!("give --delay A:B:STEP or --range LIST"),
        };
        let losses = parse_range("--loss", &args.loss, LOSS_DOMAIN)?;
        let bitrates_bps = args
            .bitrate
            .as_deref()
            .map(|b| parse_list("--bitrate", b, BITRATE_DOMAIN))
            .transpose()?;
        if args.seeds == 0 {
            bail!("--seeds must be ≥ 1");
        }
        Ok(Self {
            delays_s,
            ranges_m,
            losses,
            bitrates_bps,
            seeds: args.seeds,
        })
    }

    /// Every grid point, in order: delay (or range), then loss, then bit rate.
    pub fn points(&self, base: &Scenario) -> Result<Vec<GridPoint>> {
        let link = actuator_link(base)?;
        let distances: Vec<Distance> = match (&self.delays_s, &self.ranges_m) {
            (Some(d), _) => d.iter().map(|x| Distance::Delay(*x)).collect(),
            (None, Some(r)) => r.iter().map(|x| Distance::Range(*x)).collect(),
            (None, None) => Vec::new(),
        };
        let bitrates: Vec<Option<f64>> = match &self.bitrates_bps {
            Some(b) => b.iter().copied().map(Some).collect(),
            None => vec![None],
        };
        let mut out = Vec::new();
        for d in &distances {
            for loss in &self.losses {
                for b in &bitrates {
                    let lp = LinkPoint {
                        distance: *d,
                        loss: *loss,
                        bitrate_bps: *b,
                    };
                    out.push(GridPoint {
                        link: lp,
                        delay_s: lp.delay_s(&link),
                        loss: *loss,
                        bitrate_bps: *b,
                        range_m: match d {
                            Distance::Range(r) => Some(*r),
                            Distance::Delay(_) => None,
                        },
                    });
                }
            }
        }
        Ok(out)
    }

    /// What differs from `other`, one line per field.
    fn differences(&self, other: &Self) -> Vec<String> {
        let mut d = Vec::new();
        let mut cmp = |name: &str, a: String, b: String| {
            if a != b {
                d.push(format!("{name}: folder has {a}, this sweep {b}"));
            }
        };
        cmp(
            "delays_s",
            format!("{:?}", other.delays_s),
            format!("{:?}", self.delays_s),
        );
        cmp(
            "ranges_m",
            format!("{:?}", other.ranges_m),
            format!("{:?}", self.ranges_m),
        );
        cmp(
            "losses",
            format!("{:?}", other.losses),
            format!("{:?}", self.losses),
        );
        cmp(
            "bitrates_bps",
            format!("{:?}", other.bitrates_bps),
            format!("{:?}", self.bitrates_bps),
        );
        cmp("seeds", other.seeds.to_string(), self.seeds.to_string());
        d
    }
}

/// An exclusive claim on a sweep folder while a sweep writes into it: the file
/// `DIR/sweep.lock` holding the process id, removed when dropped. A lock left by a
/// process that no longer runs (killed or interrupted) is taken over; where that cannot be
/// checked (no `/proc`), the message says to delete the file.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
}

impl FolderLock {
    /// Claim `dir` (which must exist).
    pub fn acquire(dir: &Path) -> Result<Self> {
        let path = dir.join("sweep.lock");
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    use std::io::Write;
                    writeln!(f, "{}", std::process::id())
                        .with_context(|| format!("writing {}", path.display()))?;
                    return Ok(Self { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default();
                    let holder = holder.trim();
                    let alive = holder.parse::<u32>().is_ok_and(process_runs);
                    if alive {
                        bail!(
                            "{} is in use by another sweep (process {holder}, see {}); wait for it, or delete that file if no sweep is running",
                            dir.display(),
                            path.display()
                        );
                    }
                    eprintln!(
                        "note: taking over {} left by process {holder:?}, which no longer runs",
                        path.display()
                    );
                    std::fs::remove_file(&path)
                        .with_context(|| format!("removing the stale {}", path.display()))?;
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("creating {}", path.display()));
                }
            }
        }
        bail!(
            "could not claim {} (another sweep keeps recreating {})",
            dir.display(),
            path.display()
        )
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether process `pid` still runs: its `/proc` entry exists and is not a zombie. Where
/// there is no `/proc`, every process is assumed to run (the lock is never taken over).
fn process_runs(pid: u32) -> bool {
    if !Path::new("/proc/self/stat").exists() {
        return true;
    }
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state follows the parenthesised command name: `pid (comm) S …`.
        Ok(stat) => stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().next())
            .is_none_or(|state| state != "Z" && state != "X"),
        Err(_) => false,
    }
}

/// Whether `name` is one of the files a sweep folder may hold before its `sweep.toml`.
fn is_sweep_file(name: &std::ffi::OsStr) -> bool {
    name == "sweep.lock"
}

/// Prepare the folder: create it with `record`, or check that it holds the same sweep.
fn prepare_folder(dir: &Path, record: &SweepRecord) -> Result<()> {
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

/// The per-point rows of `grid.csv` from all the runs.
pub fn grid_rows(points: &[GridPoint], runs: &[RunRow]) -> Vec<GridRow> {
    let mut by_point: BTreeMap<PointKey, Vec<&RunRow>> = BTreeMap::new();
    for r in runs {
        by_point.entry(r.point_key()).or_default().push(r);
    }
    points
        .iter()
        .map(|p| {
            let rs = by_point.get(&p.key()).map_or(&[][..], Vec::as_slice);
            let ok: Vec<&&RunRow> = rs.iter().filter(|r| r.success).collect();
            let mse =
                |f: fn(&RunRow) -> Option<f64>| median(ok.iter().filter_map(|r| f(r)).collect());
            GridRow {
                delay_s: p.delay_s,
                loss: p.loss,
                bitrate_bps: p.bitrate_bps,
                range_m: p.range_m,
                runs: rs.len() as u64,
                funnel_success_rate: (!rs.is_empty()).then(|| ok.len() as f64 / rs.len() as f64),
                median_mse_s1: mse(|r| r.mse_s1),
                median_mse_s2: mse(|r| r.mse_s2),
                median_mse_s3: mse(|r| r.mse_s3),
                median_event_ratio: median(rs.iter().map(|r| r.event_ratio).collect()),
            }
        })
        .collect()
}

fn grid_table(rows: &[GridRow]) -> String {
    let headers = [
        "delay s",
        "loss",
        "bitrate",
        "range m",
        "runs",
        "success",
        "med MSE s1",
        "med MSE s2",
        "med MSE s3",
        "med events",
    ];
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                format!("{}", r.delay_s),
                format!("{}", r.loss),
                r.bitrate_bps.map_or("-".into(), |b| b.to_string()),
                r.range_m.map_or("-".into(), |b| b.to_string()),
                r.runs.to_string(),
                opt(r.funnel_success_rate, 2),
                opt_e(r.median_mse_s1, 3),
                opt_e(r.median_mse_s2, 3),
                opt_e(r.median_mse_s3, 3),
                opt(r.median_event_ratio, 4),
            ]
        })
        .collect();
    render(&headers, &body, 0)
}

/// Run `murmur sweep`.
pub fn cmd_sweep(args: &SweepArgs) -> Result<()> {
    let started = Instant::now();
    let base = load_scenario(&args.scenario, &args.set)?;
    let def = SweepDefinition::from_args(args)?;
    let points = def.points(&base)?;
    // Check every point's link before touching the folder.
    for p in &points {
        p.link
            .scenario(&base, base.seed)
            .with_context(|| format!("grid point delay {} s, loss {}", p.delay_s, p.loss))?;
    }
    let record = SweepRecord {
        murmur_version: crate::provenance::MURMUR_VERSION.to_string(),
        git_revision: crate::provenance::GIT_REVISION.to_string(),
        scenario_file: args.scenario.display().to_string(),
        options: SweepOptions {
            delay: args.delay.clone(),
            loss: args.loss.clone(),
            bitrate: args.bitrate.clone(),
            range: args.range.clone(),
            transport: args.transport,
        },
        sweep: def.clone(),
        scenario: base.clone(),
    };
    create_dir(&args.out)?;
    let _lock = FolderLock::acquire(&args.out)?;
    prepare_folder(&args.out, &record)?;
    let runs_path = args.out.join("runs.csv");
    let (mut runs_csv, mut rows, repair) = AppendCsv::open::<RunRow>(&runs_path, &RUNS_HEADER)?;
    if repair.torn_bytes > 0 {
        eprintln!(
            "note: cut a partial last line ({} bytes, an interrupted write) from {}",
            repair.torn_bytes,
            runs_path.display()
        );
    }
    let known: HashSet<PointKey> = points.iter().map(GridPoint::key).collect();
    let mut done: HashSet<(PointKey, u32)> = HashSet::new();
    let mut kept = Vec::with_capacity(rows.len());
    for r in rows.drain(..) {
        let k = (r.point_key(), r.seed_index);
        if !known.contains(&k.0) || r.seed_index >= def.seeds {
            eprintln!(
                "warning: {} has a row outside this sweep (delay {} s, loss {}, seed index {}); it is ignored",
                runs_path.display(),
                r.delay_s,
                r.loss,
                r.seed_index
            );
            continue;
        }
        if done.insert(k) {
            kept.push(r);
        } else {
            eprintln!(
                "warning: {} has a duplicate row (delay {} s, loss {}, seed index {}); the first is used",
                runs_path.display(),
                r.delay_s,
                r.loss,
                r.seed_index
            );
        }
    }
    let mut rows = kept;
    let resumed = rows.len();
    let jobs: Vec<(usize, u32)> = points
        .iter()
        .enumerate()
        .flat_map(|(i, p)| (0..def.seeds).map(move |s| (i, s, p.key())))
        .filter(|(_, s, k)| !done.contains(&(*k, *s)))
        .map(|(i, s, _)| (i, s))
        .collect();
    let total = points.len() * def.seeds as usize;
    if resumed > 0 {
        println!(
            "resuming {}: {resumed} of {total} runs already done",
            args.out.display()
        );
    }
    let bar = progress_bar(jobs.len() as u64, "sweep");
    let pid = std::process::id();
    let transport = args.transport;
    let runs_dir = args.out.join("runs");
    run_jobs(
        &jobs,
        args.jobs,
        |(i, seed_index)| {
            let p = &points[*i];
            let seed = base.seed.wrapping_add(u64::from(*seed_index));
            let what = || {
                format!(
                    "run delay {} s, loss {}, seed index {seed_index}",
                    p.delay_s, p.loss
                )
            };
            let s = p.link.scenario(&base, seed).with_context(what)?;
            let run_id = format!("sweep-{pid}-p{i}-s{seed_index}");
            let run = transport
                .run(&s, &runs_dir.join(&run_id), &run_id)
                .with_context(what)?;
            RunRow::from_summary(p, *seed_index, seed, &run.summary, transport).with_context(what)
        },
        |_, row| {
            runs_csv.append(&row)?;
            rows.push(row);
            bar.inc(1);
            Ok(())
        },
    )?;
    bar.finish_and_clear();
    let grid = grid_rows(&points, &rows);
    let grid_path = args.out.join("grid.csv");
    csvio::write_csv(&grid_path, &GRID_HEADER, &grid)?;
    print!("{}", grid_table(&grid));
    println!(
        "{} runs ({} new, {resumed} resumed) over {} grid points in {:.1} s; wrote {}, {}, {}",
        rows.len(),
        rows.len() - resumed,
        points.len(),
        started.elapsed().as_secs_f64(),
        args.out.join("sweep.toml").display(),
        runs_path.display(),
        grid_path.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folder_lock_is_exclusive_released_and_taken_over_when_stale() {
        let dir = tempfile::tempdir().unwrap();
        let lock = FolderLock::acquire(dir.path()).unwrap();
        let e = FolderLock::acquire(dir.path()).unwrap_err().to_string();
        assert!(e.contains("in use by another sweep"), "{e}");
        drop(lock);
        assert!(!dir.path().join("sweep.lock").exists());
        let again = FolderLock::acquire(dir.path()).unwrap();
        drop(again);
        if Path::new("/proc/self/stat").exists() {
            assert!(process_runs(std::process::id()));
            assert!(!process_runs(4_294_967));
            // A pid above Linux's pid_max: a process that no longer runs.
            std::fs::write(dir.path().join("sweep.lock"), "4294967\n").unwrap();
            let taken = FolderLock::acquire(dir.path()).unwrap();
            let holder = std::fs::read_to_string(dir.path().join("sweep.lock")).unwrap();
            assert_eq!(holder.trim(), std::process::id().to_string());
            drop(taken);
        }
    }

    #[test]
    fn grid_medians_use_successful_runs_for_mse_and_all_runs_for_events() {
        let p = GridPoint {
            link: LinkPoint {
                distance: Distance::Delay(0.0),
                loss: 0.0,
                bitrate_bps: None,
            },
            delay_s: 0.0,
            loss: 0.0,
            bitrate_bps: None,
            range_m: None,
        };
        let row = |success: bool, mse: f64, ratio: f64| RunRow {
            delay_s: 0.0,
            loss: 0.0,
            bitrate_bps: None,
            range_m: None,
            seed_index: 0,
            seed: 1,
            status: if success {
                RunStatus::Complete
            } else {
                RunStatus::FunnelViolation
            },
            success,
            funnel_held: success,
            violation_t_s: None,
            violation_axis: None,
            simulated_s: 1.0,
            samples: 200,
            events: 10,
            event_ratio: ratio,
            mse_s1: Some(mse),
            mse_s2: Some(mse),
            mse_s3: None,
            min_inter_event_s: None,
            mean_inter_event_s: None,
            peak_tau_x: 0.0,
            peak_tau_m: 0.0,
            peak_tau_n: 0.0,
            peak_roll_rad: 0.0,
            act_offered: 10,
            act_sent: 10,
            act_lost: 0,
            act_queue_dropped: 0,
            act_delivered: 10,
            act_stale_discarded: 0,
            act_air_bits: 0,
            act_mean_bps: 0.0,
            act_peak_bps_1s: 0.0,
            act_latency_mean_s: None,
            transport: Transport::InProcess,
        };
        let runs = vec![
            row(true, 1.0, 0.1),
            row(true, 3.0, 0.2),
            row(false, 100.0, 0.9),
        ];
        let mut other = p;
        other.loss = 0.5;
        let g = grid_rows(&[p, other], &runs);
        assert_eq!(g[0].runs, 3);
        assert_eq!(g[0].funnel_success_rate, Some(2.0 / 3.0));
        assert_eq!(g[0].median_mse_s1, Some(2.0));
        assert_eq!(g[0].median_mse_s3, None);
        assert_eq!(g[0].median_event_ratio, Some(0.2));
        assert_eq!((g[1].runs, g[1].funnel_success_rate), (0, None));
        assert_eq!(g[1].median_event_ratio, None);
    }
}
