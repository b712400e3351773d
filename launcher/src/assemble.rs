//! Turning the two sides' results into one trace and one summary. The in-process runner
//! and the networked launcher both end here, so their outputs are comparable byte for
//! byte.

use murmur_common::channel::LinkReport;
use murmur_common::config::Scenario;
use murmur_common::time::SimTime;
use murmur_common::trace::{
    merge, ControllerRow, LinkSummary, LinksSummary, PlantRow, RunStatus, Summary, SummaryBuilder,
    TraceRow,
};
use murmur_controller::endpoint::ControllerStop;
use murmur_plant::endpoint::PlantStop;
use serde::{Deserialize, Serialize};

/// A finished (or stopped) run: the per-sample trace and its summary.
#[derive(Debug, Clone)]
pub struct Run {
    /// One row per simulated sample.
    pub trace: Vec<TraceRow>,
    /// The summary, with the status saying how the run ended.
    pub summary: Summary,
}

/// How one side ended, in words and as a status (written by each process).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SideEnd {
    /// The status this side implies for the run.
    pub status: RunStatus,
    /// Why, if not complete.
    pub detail: Option<String>,
    /// Funnel violation (plant only): time in s, 0-based axis, side ("lower"/"upper").
    pub violation: Option<(f64, usize, String)>,
}

impl SideEnd {
    /// From the plant's stop reason (`None`: still running, i.e. cut short).
    pub fn from_plant(stop: Option<&PlantStop>) -> Self {
        match stop {
            Some(PlantStop::Horizon) => Self::ok(),
            Some(PlantStop::Funnel { t, axis, side }) => Self {
                status: RunStatus::FunnelViolation,
                detail: Some(format!(
                    "s{} left the funnel at t = {:.3} s",
                    axis + 1,
                    t.as_secs_f64()
                )),
                violation: Some((
                    t.as_secs_f64(),
                    *axis,
                    match side {
                        murmur_common::funnel::Side::Lower => "lower".into(),
                        murmur_common::funnel::Side::Upper => "upper".into(),
                    },
                )),
            },
            Some(PlantStop::Diverged(why)) => {
                Self::bad(RunStatus::Diverged, format!("plant: {why}"))
            }
            Some(PlantStop::Aborted(why)) => {
                Self::bad(RunStatus::Incomplete, format!("plant: {why}"))
            }
            None => Self::bad(
                RunStatus::Incomplete,
                "plant: stopped before the horizon".into(),
            ),
        }
    }

    /// From the controller's stop reason.
    pub fn from_controller(stop: Option<&ControllerStop>) -> Self {
        match stop {
            Some(ControllerStop::Horizon) => Self::ok(),
            Some(ControllerStop::Failed(why)) => {
                Self::bad(RunStatus::Diverged, format!("controller: {why}"))
            }
            Some(ControllerStop::Aborted(why)) => {
                Self::bad(RunStatus::Incomplete, format!("controller: {why}"))
            }
            None => Self::bad(
                RunStatus::Incomplete,
                "controller: stopped before the horizon".into(),
            ),
        }
    }

    fn ok() -> Self {
        Self {
            status: RunStatus::Complete,
            detail: None,
            violation: None,
        }
    }

    fn bad(status: RunStatus, why: String) -> Self {
        Self {
            status,
            detail: Some(why),
            violation: None,
        }
    }
}

/// One side's link as it reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SideLink {
    /// The channel model's report.
    pub report: LinkReport,
    /// Receiver-side stale discards.
    pub stale_discarded: u64,
    /// Bytes handed to Zenoh on the key, if networked.
    pub zenoh_bytes: Option<u64>,
}

/// Everything needed to build the run's outputs.
#[derive(Debug, Clone)]
pub struct Parts<'a> {
    /// The plant's rows.
    pub plant_rows: &'a [PlantRow],
    /// The controller's rows.
    pub controller_rows: &'a [ControllerRow],
    /// How the plant ended.
    pub plant_end: SideEnd,
    /// How the controller ended.
    pub controller_end: SideEnd,
    /// The sensor link (reported by the plant).
    pub sensor: SideLink,
    /// The actuator link (reported by the controller).
    pub actuator: SideLink,
    /// The trigger's name.
    pub trigger: String,
}

/// Merge the two sides into the run's trace and summary.
pub fn assemble(s: &Scenario, parts: Parts<'_>) -> Run {
    let trace = merge(parts.plant_rows, parts.controller_rows);
    let sample = s.time.sample();
    let mut b = SummaryBuilder::new(
        &s.name,
        &parts.trigger,
        SimTime::from_secs_f64(s.time.steady_state_from_s).unwrap_or(SimTime::ZERO),
        sample,
    );
    for (k, row) in trace.iter().enumerate() {
        b.record(SimTime::from_nanos(k as u64 * sample.as_nanos()), row);
    }
    if let Some((t, axis, side)) = &parts.plant_end.violation {
        let side = if side == "lower" {
            murmur_common::funnel::Side::Lower
        } else {
            murmur_common::funnel::Side::Upper
        };
        b.violate(
            SimTime::from_secs_f64(*t).unwrap_or(SimTime::ZERO),
            *axis,
            side,
        );
    }
    // The plant's end explains the run unless the plant merely followed the controller.
    let end = match (&parts.plant_end.status, &parts.controller_end.status) {
        (RunStatus::Complete, RunStatus::Complete) => parts.plant_end.clone(),
        (RunStatus::Complete, _) => parts.controller_end.clone(),
        (RunStatus::Incomplete, c) if *c != RunStatus::Complete && *c != RunStatus::Incomplete => {
            parts.controller_end.clone()
        }
        _ => parts.plant_end.clone(),
    };
    let mut summary = b.finish(end.status, end.detail);
    let samples = trace.len().max(1) as f64;
    let link = |l: SideLink, label: String| LinkSummary {
        channel: label,
        percent_of_time_triggered: 100.0 * l.report.stats.sent as f64 / samples,
        report: l.report,
        zenoh_bytes: l.zenoh_bytes,
        stale_discarded: l.stale_discarded,
    };
    summary.links = Some(LinksSummary {
        sensor: link(parts.sensor, s.links.sensor.label()),
        actuator: link(parts.actuator, s.links.actuator.label()),
    });
    Run { trace, summary }
}
