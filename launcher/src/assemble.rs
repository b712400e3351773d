//! Turning the two sides' results into one trace and one summary. The in-process runner
//! and the networked launcher both end here, so their outputs are comparable byte for
//! byte.
//!
//! Two ways in: [`assemble`] joins two whole lists of rows in memory (sweeps, benches,
//! tests), and [`Joiner`] with [`TraceStream`] joins them as they come and writes each
//! row to `trace.csv` at once (`murmur run`, `murmur collect`): memory then does not grow
//! with the horizon. Both record every sample into the same [`SummaryBuilder`] in the same
//! order, so their summaries are the same to the bit, and [`finish_summary`] completes
//! either.

use crate::output::OutputError;
use murmur_common::channel::LinkReport;
use murmur_common::config::Scenario;
use murmur_common::funnel::Side;
use murmur_common::report::SideReport;
use murmur_common::time::SimTime;
use murmur_common::trace::{
    keeps_sample, merge, ControllerRow, LinkEvent, LinkSummary, LinksSummary, PlantRow, RunStatus,
    Summary, SummaryBuilder, TraceRow,
};
use std::collections::VecDeque;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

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

/// The summary builder of a run of `s` whose controller reports the trigger `trigger`.
pub fn summary_builder(s: &Scenario, trigger: &str) -> SummaryBuilder {
    SummaryBuilder::new(
        &s.name,
        trigger,
        SimTime::from_secs_f64(s.time.steady_state_from_s).unwrap_or(SimTime::ZERO),
        s.time.sample(),
    )
}

/// The time of sample `k` of `s`.
pub fn sample_time(s: &Scenario, k: u64) -> SimTime {
    SimTime::from_nanos(k * s.time.sample().as_nanos())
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
    let trigger = controller.trigger.clone().unwrap_or_default();
    let mut b = summary_builder(s, &trigger);
    for (k, row) in trace.iter().enumerate() {
        b.record(sample_time(s, k as u64), row);
    }
    let summary = finish_summary(s, b, trace.len() as u64, plant, controller);
    Run {
        trace,
        summary,
        links: Vec::new(),
    }
}

/// The summary of a run whose `samples` joined rows were all recorded into `b`, with the
/// end and the link reports of both sides.
pub fn finish_summary(
    s: &Scenario,
    mut b: SummaryBuilder,
    samples: u64,
    plant: &SideReport,
    controller: &SideReport,
) -> Summary {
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
    // The stop's time is the stopping side's own (the controller may have run ahead of
    // the joined trace on a delayed link); the end of the trace where it gave none.
    if let (Some(stop), Some(t)) = (summary.stop.as_mut(), end.t_s) {
        stop.t_s = t;
    }
    let samples = samples.max(1) as f64;
    // Both links' models run beside the plant; the bytes are what the sender handed to
    // Zenoh on its link key.
    let link =
        |report: &Option<LinkReport>, sender: &SideReport, receiver: &SideReport, label: String| {
            let report = report.clone().unwrap_or_default();
            LinkSummary {
                channel: label,
                percent_of_time_triggered: 100.0 * report.stats.sent as f64 / samples,
                report,
                zenoh_bytes: sender.zenoh_bytes,
                stale_discarded: receiver.stale_received,
            }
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
        sensor: link(&plant.link, plant, controller, s.links.sensor.label()),
        actuator: link(
            &plant.actuator_link,
            controller,
            plant,
            s.links.actuator.label(),
        ),
    });
    summary.actuators = plant.actuators.clone();
    summary.compensation = controller.compensation.clone();
    summary
}

/// Joins the plant's and the controller's rows sample by sample as they come: holds only
/// the rows one side has recorded ahead of the other.
#[derive(Debug, Default)]
pub struct Joiner {
    plant: VecDeque<PlantRow>,
    controller: VecDeque<ControllerRow>,
}

impl Joiner {
    /// Rows of the plant, in sample order, continuing the previous ones.
    pub fn plant(&mut self, rows: impl IntoIterator<Item = PlantRow>) {
        self.plant.extend(rows);
    }

    /// Rows of the controller, in sample order, continuing the previous ones.
    pub fn controller(&mut self, rows: impl IntoIterator<Item = ControllerRow>) {
        self.controller.extend(rows);
    }

    /// The next joined row, once both sides have recorded it.
    pub fn pop(&mut self) -> Option<TraceRow> {
        if self.plant.is_empty() || self.controller.is_empty() {
            return None;
        }
        let (p, c) = (self.plant.pop_front()?, self.controller.pop_front()?);
        Some(TraceRow::join(&p, &c))
    }

    /// Rows waiting for the other side.
    pub fn waiting(&self) -> usize {
        self.plant.len() + self.controller.len()
    }
}

/// Writes a run's joined rows to `trace.csv` as they come (buffered), keeping every
/// `every`-th sample ([`keeps_sample`]), and records every sample into the summary.
pub struct TraceStream {
    path: PathBuf,
    writer: csv::Writer<BufWriter<File>>,
    every: u64,
    samples: u64,
    builder: SummaryBuilder,
    sample_ns: u64,
}

impl std::fmt::Debug for TraceStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TraceStream")
            .field("path", &self.path)
            .field("every", &self.every)
            .field("samples", &self.samples)
            .finish_non_exhaustive()
    }
}

impl TraceStream {
    /// Creates (or truncates) `path`. The summary is built from every sample; `trace.csv`
    /// gets samples 0, `every`, 2 `every`, …
    pub fn create(
        path: &Path,
        s: &Scenario,
        trigger: &str,
        every: u64,
    ) -> Result<Self, OutputError> {
        let file = File::create(path).map_err(|source| OutputError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Ok(Self {
            path: path.to_path_buf(),
            writer: csv::Writer::from_writer(BufWriter::with_capacity(1 << 16, file)),
            every: every.max(1),
            samples: 0,
            builder: summary_builder(s, trigger),
            sample_ns: s.time.sample().as_nanos(),
        })
    }

    /// Records the next sample and writes it if kept.
    pub fn push(&mut self, row: &TraceRow) -> Result<(), OutputError> {
        let k = self.samples;
        self.builder
            .record(SimTime::from_nanos(k * self.sample_ns), row);
        self.samples += 1;
        if keeps_sample(k, self.every) {
            self.writer
                .serialize(row)
                .map_err(|source| OutputError::Csv {
                    path: self.path.display().to_string(),
                    source,
                })?;
        }
        Ok(())
    }

    /// Samples recorded so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Flushes `trace.csv` and gives back the summary builder and the sample count.
    pub fn finish(mut self) -> Result<(SummaryBuilder, u64), OutputError> {
        self.writer.flush().map_err(|source| OutputError::Io {
            path: self.path.display().to_string(),
            source,
        })?;
        Ok((self.builder, self.samples))
    }
}
