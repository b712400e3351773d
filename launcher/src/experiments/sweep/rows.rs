//! The rows of `runs.csv` and `grid.csv`.

use super::GridPoint;
use crate::experiments::table::{opt, opt_e, render};
use crate::experiments::{median, succeeded, Transport};
use anyhow::{Context, Result};
use murmur_common::trace::{RunStatus, Summary};
use serde::{Deserialize, Serialize};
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
pub(super) type PointKey = (u64, u64, Option<u64>, Option<u64>);

pub(super) fn point_key(
    delay_s: f64,
    loss: f64,
    bitrate: Option<f64>,
    range: Option<f64>,
) -> PointKey {
    (
        delay_s.to_bits(),
        loss.to_bits(),
        bitrate.map(f64::to_bits),
        range.map(f64::to_bits),
    )
}

impl RunRow {
    pub(super) fn point_key(&self) -> PointKey {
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

pub(super) fn grid_table(rows: &[GridRow]) -> String {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::{Distance, LinkPoint};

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
