//! The rows of `runs.csv` and `grid.csv`, and their columns.
//!
//! The fixed columns are [`RUNS_HEADER`] and [`GRID_HEADER`] (the fields of [`RunRow`] and
//! [`GridRow`]), exactly as before `--vary` and `--sample` existed: a sweep without them
//! writes the same files byte for byte. A sweep with them gets one column per key, named
//! by the key (`controller.kappa_1`, `initial.eta_m[0]`), after `range_m` (the point's
//! columns stay together), and a Monte-Carlo sweep a last column `message` ([`Columns`]).
//!
//! # Invalid points
//!
//! A Monte-Carlo point the scenario's validation rejects (e.g. a drawn initial error
//! outside the funnel's initial bounds) gets one row per seed with status `invalid`, the
//! validation message in `message`, and zeros and empty cells for the run's quantities
//! (nothing ran). In `grid.csv` such a point has `runs` = 0, empty rates and medians, and
//! the message. (A grid without `--sample` is validated before its first run instead, and
//! an invalid point is an error naming it.)

use super::GridPoint;
use crate::experiments::table::{opt, opt_e, render};
use crate::experiments::{median, succeeded, Transport};
use anyhow::{bail, Context, Result};
use murmur_common::trace::{RunStatus, Summary};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::BTreeMap;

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

/// How a row's run ended, or that its point is not a valid scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowStatus {
    /// The run's own status (`complete`, `funnel-violation`, `diverged`, `incomplete`).
    Run(RunStatus),
    /// The point is not a valid scenario; nothing ran (`invalid`).
    Invalid,
}

impl Serialize for RowStatus {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            RowStatus::Run(r) => r.serialize(s),
            RowStatus::Invalid => s.serialize_str("invalid"),
        }
    }
}

impl<'de> Deserialize<'de> for RowStatus {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        if text == "invalid" {
            return Ok(RowStatus::Invalid);
        }
        RunStatus::deserialize(serde::de::value::StrDeserializer::<D::Error>::new(&text))
            .map(RowStatus::Run)
    }
}

/// One row of `runs.csv`: one run of one point.
///
/// The first four columns are the point's link (`delay_s` is the propagation delay,
/// derived from `range_m` when the sweep is over ranges, and the scenario's own delay
/// without a link grid; `loss` is empty without a link grid, `bitrate_bps` when the
/// scenario's is kept, `range_m` when the sweep is over delays), then the `--vary` and
/// `--sample` columns ([`values`](Self::values)). `act_*` are the actuator link's counts
/// and rates. Empty cells are values that do not exist.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRow {
    /// One-way propagation delay, s.
    pub delay_s: f64,
    /// Bernoulli loss probability (empty: no link grid, the scenario's loss model).
    pub loss: Option<f64>,
    /// Bit rate, bits per second (empty: the scenario's).
    pub bitrate_bps: Option<f64>,
    /// Range, m (empty: a fixed delay, or no link grid).
    pub range_m: Option<f64>,
    /// Which of the point's seeds, from 0.
    pub seed_index: u32,
    /// The scenario seed used: the scenario's seed + `seed_index`.
    pub seed: u64,
    /// How the run ended, or `invalid` (the point is not a valid scenario; nothing ran).
    pub status: RowStatus,
    /// Whole horizon simulated and funnel held.
    pub success: bool,
    /// Whether the run reached its horizon inside the funnel (`summary.json`
    /// `funnel_held`: false for a run that stopped early, so equal to `success`).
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
    /// The cells of the `--vary` and `--sample` columns, in column order (written between
    /// `range_m` and `seed_index`; not read by a plain `csv` deserialisation of this type).
    #[serde(skip)]
    pub values: Vec<String>,
    /// Why the point is invalid (the `message` column of a Monte-Carlo sweep).
    #[serde(skip)]
    pub message: Option<String>,
}

/// One row of `grid.csv`: one point over its runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridRow {
    /// One-way propagation delay, s.
    pub delay_s: f64,
    /// Bernoulli loss probability (empty: no link grid).
    pub loss: Option<f64>,
    /// Bit rate, bits per second (empty: the scenario's).
    pub bitrate_bps: Option<f64>,
    /// Range, m (empty: a fixed delay, or no link grid).
    pub range_m: Option<f64>,
    /// Runs of this point in `runs.csv` that ran (`invalid` rows are not counted).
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
    /// The `--vary` and `--sample` cells, as in [`RunRow::values`].
    #[serde(skip)]
    pub values: Vec<String>,
    /// Why the point is invalid, if it is (Monte-Carlo sweeps).
    #[serde(skip)]
    pub message: Option<String>,
}

/// A point's identity: the exact bits of its link columns and the text of its key cells.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PointKey {
    link: (u64, Option<u64>, Option<u64>, Option<u64>),
    cells: Vec<String>,
}

impl PointKey {
    /// The identity of the point with these columns.
    pub fn new(
        delay_s: f64,
        loss: Option<f64>,
        bitrate: Option<f64>,
        range: Option<f64>,
        cells: &[String],
    ) -> Self {
        Self {
            link: (
                delay_s.to_bits(),
                loss.map(f64::to_bits),
                bitrate.map(f64::to_bits),
                range.map(f64::to_bits),
            ),
            cells: cells.to_vec(),
        }
    }
}

/// The columns of one sweep's CSV files: the fixed ones, one per key after `range_m`,
/// and `message` last in a Monte-Carlo sweep.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Columns {
    /// The `--vary` then `--sample` keys.
    pub keys: Vec<String>,
    /// Whether the files end with a `message` column.
    pub message: bool,
}

/// How many fixed columns come before the key columns (`delay_s` … `range_m`).
const POINT_COLUMNS: usize = 4;

/// A row's cells as the `csv` crate writes them.
fn csv_cells<T: Serialize>(row: &T) -> Result<Vec<String>> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    w.serialize(row)?;
    let bytes = w.into_inner().context("encoding a CSV row")?;
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(bytes.as_slice());
    let record = r
        .records()
        .next()
        .context("internal: an encoded row reads back as nothing")??;
    Ok(record.iter().map(str::to_string).collect())
}

impl Columns {
    fn header(&self, fixed: &[&str]) -> Vec<String> {
        let mut h: Vec<String> = fixed[..POINT_COLUMNS]
            .iter()
            .map(|s| s.to_string())
            .collect();
        h.extend(self.keys.iter().cloned());
        h.extend(fixed[POINT_COLUMNS..].iter().map(|s| s.to_string()));
        if self.message {
            h.push("message".into());
        }
        h
    }

    /// The header of `runs.csv`.
    pub fn runs_header(&self) -> Vec<String> {
        self.header(&RUNS_HEADER)
    }

    /// The header of `grid.csv`.
    pub fn grid_header(&self) -> Vec<String> {
        self.header(&GRID_HEADER)
    }

    fn cells<T: Serialize>(
        &self,
        row: &T,
        values: &[String],
        message: &Option<String>,
    ) -> Result<Vec<String>> {
        if values.len() != self.keys.len() {
            bail!(
                "internal: a row has {} key cells for the {} keys {:?}",
                values.len(),
                self.keys.len(),
                self.keys
            );
        }
        let mut cells = csv_cells(row)?;
        let tail = cells.split_off(POINT_COLUMNS);
        cells.extend(values.iter().cloned());
        cells.extend(tail);
        if self.message {
            cells.push(message.clone().unwrap_or_default());
        }
        Ok(cells)
    }

    fn parse<T: serde::de::DeserializeOwned>(
        &self,
        fixed: &[&str],
        mut cells: Vec<String>,
    ) -> Result<(T, Vec<String>, Option<String>)> {
        let want = fixed.len() + self.keys.len() + usize::from(self.message);
        if cells.len() != want {
            bail!("{} cells, expected {want}", cells.len());
        }
        let message = if self.message {
            cells.pop().filter(|m| !m.is_empty())
        } else {
            None
        };
        let tail = cells.split_off(POINT_COLUMNS + self.keys.len());
        let values = cells.split_off(POINT_COLUMNS);
        cells.extend(tail);
        let record = csv::StringRecord::from(cells);
        let header = csv::StringRecord::from(fixed.to_vec());
        let row: T = record.deserialize(Some(&header))?;
        Ok((row, values, message))
    }

    /// The cells of a `runs.csv` row.
    pub fn run_cells(&self, row: &RunRow) -> Result<Vec<String>> {
        self.cells(row, &row.values, &row.message)
    }

    /// A `runs.csv` row from its cells.
    pub fn parse_run(&self, cells: Vec<String>) -> Result<RunRow> {
        let (mut row, values, message): (RunRow, _, _) = self.parse(&RUNS_HEADER, cells)?;
        row.values = values;
        row.message = message;
        Ok(row)
    }

    /// The cells of a `grid.csv` row.
    pub fn grid_cells(&self, row: &GridRow) -> Result<Vec<String>> {
        self.cells(row, &row.values, &row.message)
    }

    /// A `grid.csv` row from its cells.
    pub fn parse_grid(&self, cells: Vec<String>) -> Result<GridRow> {
        let (mut row, values, message): (GridRow, _, _) = self.parse(&GRID_HEADER, cells)?;
        row.values = values;
        row.message = message;
        Ok(row)
    }
}

impl RunRow {
    /// The identity of this row's point.
    pub fn point_key(&self) -> PointKey {
        PointKey::new(
            self.delay_s,
            self.loss,
            self.bitrate_bps,
            self.range_m,
            &self.values,
        )
    }

    /// Whether the run ran (its point was a valid scenario).
    pub fn ran(&self) -> bool {
        self.status != RowStatus::Invalid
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
            status: RowStatus::Run(sum.status),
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
            values: point.cells.clone(),
            message: None,
        })
    }

    /// The row of a point that is not a valid scenario (see the module docs). `message`
    /// is put on one line.
    pub fn invalid(
        point: &GridPoint,
        seed_index: u32,
        seed: u64,
        message: &str,
        transport: Transport,
    ) -> Self {
        let message = message
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect::<Vec<_>>()
            .join(" ");
        RunRow {
            delay_s: point.delay_s,
            loss: point.loss,
            bitrate_bps: point.bitrate_bps,
            range_m: point.range_m,
            seed_index,
            seed,
            status: RowStatus::Invalid,
            success: false,
            funnel_held: false,
            violation_t_s: None,
            violation_axis: None,
            simulated_s: 0.0,
            samples: 0,
            events: 0,
            event_ratio: 0.0,
            mse_s1: None,
            mse_s2: None,
            mse_s3: None,
            min_inter_event_s: None,
            mean_inter_event_s: None,
            peak_tau_x: 0.0,
            peak_tau_m: 0.0,
            peak_tau_n: 0.0,
            peak_roll_rad: 0.0,
            act_offered: 0,
            act_sent: 0,
            act_lost: 0,
            act_queue_dropped: 0,
            act_delivered: 0,
            act_stale_discarded: 0,
            act_air_bits: 0,
            act_mean_bps: 0.0,
            act_peak_bps_1s: 0.0,
            act_latency_mean_s: None,
            transport,
            values: point.cells.clone(),
            message: Some(message),
        }
    }
}

/// The rows of `grid.csv` for `points`, from all the runs: success rate over the runs
/// that ran, medians of the steady-state MSE over the successful runs (a failed run's
/// MSE covers a truncated window), median event ratio over the runs that ran.
pub fn grid_rows(points: &[GridPoint], runs: &[RunRow]) -> Vec<GridRow> {
    let mut by_point: BTreeMap<PointKey, Vec<&RunRow>> = BTreeMap::new();
    for r in runs {
        by_point.entry(r.point_key()).or_default().push(r);
    }
    points
        .iter()
        .map(|p| {
            let all = by_point.get(&p.key()).map_or(&[][..], Vec::as_slice);
            let rs: Vec<&&RunRow> = all.iter().filter(|r| r.ran()).collect();
            let ok: Vec<&&&RunRow> = rs.iter().filter(|r| r.success).collect();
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
                values: p.cells.clone(),
                message: all.iter().find_map(|r| r.message.clone()),
            }
        })
        .collect()
}

/// Most grid rows printed as a table; a larger grid gets a summary line.
pub const MAX_TABLE_ROWS: usize = 60;

/// The grid as a table for the terminal (the key columns after the link's).
pub(super) fn grid_table(rows: &[GridRow], keys: &[String]) -> String {
    let mut headers: Vec<&str> = vec!["delay s", "loss", "bitrate", "range m"];
    headers.extend(keys.iter().map(String::as_str));
    headers.extend([
        "runs",
        "success",
        "med MSE s1",
        "med MSE s2",
        "med MSE s3",
        "med events",
    ]);
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let mut row = vec![
                format!("{}", r.delay_s),
                r.loss.map_or("-".into(), |l| l.to_string()),
                r.bitrate_bps.map_or("-".into(), |b| b.to_string()),
                r.range_m.map_or("-".into(), |b| b.to_string()),
            ];
            row.extend(r.values.iter().cloned());
            row.extend([
                r.runs.to_string(),
                if r.message.is_some() {
                    "invalid".into()
                } else {
                    opt(r.funnel_success_rate, 2)
                },
                opt_e(r.median_mse_s1, 3),
                opt_e(r.median_mse_s2, 3),
                opt_e(r.median_mse_s3, 3),
                opt(r.median_event_ratio, 4),
            ]);
            row
        })
        .collect();
    render(&headers, &body, 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::{Distance, LinkPoint};

    fn point(loss: f64, cells: &[&str]) -> GridPoint {
        GridPoint {
            link: Some(LinkPoint {
                distance: Distance::Delay(0.0),
                loss,
                bitrate_bps: None,
            }),
            delay_s: 0.0,
            loss: Some(loss),
            bitrate_bps: None,
            range_m: None,
            settings: Vec::new(),
            cells: cells.iter().map(|c| c.to_string()).collect(),
        }
    }

    fn row(success: bool, mse: f64, ratio: f64) -> RunRow {
        RunRow {
            delay_s: 0.0,
            loss: Some(0.0),
            bitrate_bps: None,
            range_m: None,
            seed_index: 0,
            seed: 1,
            status: RowStatus::Run(if success {
                RunStatus::Complete
            } else {
                RunStatus::FunnelViolation
            }),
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
            values: Vec::new(),
            message: None,
        }
    }

    #[test]
    fn grid_medians_use_successful_runs_for_mse_and_all_runs_for_events() {
        let runs = vec![
            row(true, 1.0, 0.1),
            row(true, 3.0, 0.2),
            row(false, 100.0, 0.9),
        ];
        let g = grid_rows(&[point(0.0, &[]), point(0.5, &[])], &runs);
        assert_eq!(g[0].runs, 3);
        assert_eq!(g[0].funnel_success_rate, Some(2.0 / 3.0));
        assert_eq!(g[0].median_mse_s1, Some(2.0));
        assert_eq!(g[0].median_mse_s3, None);
        assert_eq!(g[0].median_event_ratio, Some(0.2));
        assert_eq!((g[1].runs, g[1].funnel_success_rate), (0, None));
        assert_eq!(g[1].median_event_ratio, None);
    }

    #[test]
    fn invalid_rows_are_not_runs_and_carry_their_message() {
        let p = point(0.0, &["61.5"]);
        let mut ok = row(true, 1.0, 0.1);
        ok.values = vec!["61.5".into()];
        let bad = RunRow::invalid(
            &p,
            1,
            2,
            "invalid scenario:\n  - initial.eta_m[0]: outside",
            Transport::InProcess,
        );
        assert_eq!(
            bad.message.as_deref(),
            Some("invalid scenario: - initial.eta_m[0]: outside")
        );
        let g = grid_rows(std::slice::from_ref(&p), &[ok, bad.clone()]);
        assert_eq!((g[0].runs, g[0].funnel_success_rate), (1, Some(1.0)));
        assert_eq!(g[0].message, bad.message);
        let g = grid_rows(&[p], &[bad]);
        assert_eq!((g[0].runs, g[0].funnel_success_rate), (0, None));
        assert_eq!(g[0].median_event_ratio, None);
    }

    #[test]
    fn rows_without_keys_are_the_plain_csv_rows_and_keys_sit_after_range() -> Result<()> {
        let plain = Columns {
            keys: Vec::new(),
            message: false,
        };
        assert_eq!(plain.runs_header(), RUNS_HEADER.map(String::from).to_vec());
        assert_eq!(plain.grid_header(), GRID_HEADER.map(String::from).to_vec());
        let r = row(true, 1.0, 0.1);
        let cells = plain.run_cells(&r)?;
        assert_eq!(cells, csv_cells(&r)?);
        assert_eq!(plain.parse_run(cells)?, r);

        let keyed = Columns {
            keys: vec!["controller.kappa_1".into(), "initial.eta_m[0]".into()],
            message: true,
        };
        let h = keyed.runs_header();
        assert_eq!(
            h[3..7],
            [
                "range_m",
                "controller.kappa_1",
                "initial.eta_m[0]",
                "seed_index"
            ]
        );
        assert_eq!(h.last().map(String::as_str), Some("message"));
        let p = point(0.0, &["50", "44.25"]);
        let bad = RunRow::invalid(&p, 0, 1, "outside, the funnel", Transport::InProcess);
        let cells = keyed.run_cells(&bad)?;
        assert_eq!(cells.len(), h.len());
        assert_eq!((cells[4].as_str(), cells[5].as_str()), ("50", "44.25"));
        assert_eq!(cells[8], "invalid");
        assert_eq!(keyed.parse_run(cells)?, bad);
        let e = format!("{:#}", keyed.parse_run(vec!["1".into()]).unwrap_err());
        assert!(e.contains("1 cells, expected 38"), "{e}");
        let g = grid_rows(&[p], &[bad]);
        let gc = keyed.grid_cells(&g[0])?;
        assert_eq!(gc.len(), keyed.grid_header().len());
        assert_eq!(keyed.parse_grid(gc)?, g[0]);
        Ok(())
    }
}
