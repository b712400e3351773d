//! Turning the two sides' results into one trace and one summary. The in-process runner
//! and the networked launcher both end here, so their outputs are comparable byte for
//! byte.

use murmur_common::config::Scenario;
use murmur_common::funnel::Side;
use murmur_common::report::SideReport;
use murmur_common::time::SimTime;
use murmur_common::trace::{
    merge, ControllerRow, LinkEvent, LinkSummary, LinksSummary, PlantRow, RunStatus, Summary,
    SummaryBuilder, TraceRow,
};

/// A finished (or stopped) run: the per-sample trace and its summary.
#[derive(Debug, Clone)]
pub struct Run {
    /// One row per simulated sample.
    pub trace: Vec<TraceRow>,
    /// The summary, with the status saying how the run ended.
    pub summary: Summary,
    /// Every message on both links (`links.csv`), in [`merge_link_events`] order.
    ///
    /// [`merge_link_events`]: murmur_common::trace::merge_link_events
    pub links: Vec<LinkEvent>,
}

/// Merge the two sides into the run's trace and summary.
pub fn assemble(
    s: &Scenario,
    plant_rows: &[PlantRow],
    controller_rows: &[ControllerRow],
    plant: &SideReport,
    controller: &SideReport,
) -> Run {
    let trace = merge(plant_rows, controller_rows);
    let sample = s.time.sample();
    let trigger = controller.trigger.clone().unwrap_or_default();
    let mut b = SummaryBuilder::new(
        &s.name,
        &trigger,
        SimTime::from_secs_f64(s.time.steady_state_from_s).unwrap_or(SimTime::ZERO),
        sample,
    );
    for (k, row) in trace.iter().enumerate() {
        b.record(SimTime::from_nanos(k as u64 * sample.as_nanos()), row);
    }
    if let Some(v) = &plant.end.violation {
        let side = if v.side == "lower" {
            Side::Lower
        } else {
            Side::Upper
        };
        b.violate(
            SimTime::from_secs_f64(v.t_s).unwrap_or(SimTime::ZERO),
            v.axis,
            side,
        );
    }
    // The plant's end explains the run, unless the plant merely stopped because the
    // controller had failed; an interrupted side makes the run interrupted.
    let (p, c) = (&plant.end, &controller.end);
    let end = match (p.status, c.status) {
        (RunStatus::Complete, RunStatus::Complete) => p,
        (RunStatus::Interrupted, _) => p,
        (_, RunStatus::Interrupted) => c,
        (RunStatus::Complete, _) => c,
        (RunStatus::Incomplete, RunStatus::Diverged) => c,
        _ => p,
    };
    let mut summary = b.finish(end.status, end.detail.clone());
    let samples = trace.len().max(1) as f64;
    let link = |sender: &SideReport, receiver: &SideReport, label: String| LinkSummary {
        channel: label,
        percent_of_time_triggered: 100.0 * sender.link.stats.sent as f64 / samples,
        report: sender.link.clone(),
        zenoh_bytes: sender.zenoh_bytes,
        stale_discarded: receiver.stale_received,
    };
    let medium = match s.medium() {
        Ok(murmur_common::config::Medium::Independent) => "independent".to_string(),
        Ok(murmur_common::config::Medium::Aloha) => "half-duplex-pair/aloha".to_string(),
        Ok(murmur_common::config::Medium::Tdma(t)) => format!(
            "half-duplex-pair/tdma ({:.4} s + {:.4} s)",
            t.sensor_slot.as_secs_f64(),
            t.actuator_slot.as_secs_f64()
        ),
        Err(e) => format!("invalid: {e}"),
    };
    summary.links = Some(LinksSummary {
        medium,
        sensor: link(plant, controller, s.links.sensor.label()),
        actuator: link(controller, plant, s.links.actuator.label()),
    });
    summary.actuators = plant.actuators.clone();
    summary.compensation = controller.compensation.clone();
    Run {
        trace,
        summary,
        links: Vec::new(),
    }
}
