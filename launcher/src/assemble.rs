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
use std::io::{BufWriter, Write};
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
///
/// The header and the first kept row go through the `csv` crate's serde writer, as
/// [`write_trace`](crate::output::write_trace) writes them; the later rows through
/// [`RowFormatter`], which writes the same bytes in less time (a sixth of the paper run's
/// CPU was formatting this file).
pub struct TraceStream {
    path: PathBuf,
    writer: Option<csv::Writer<Vec<u8>>>,
    out: BufWriter<File>,
    format: RowFormatter,
    every: u64,
    samples: u64,
    builder: SummaryBuilder,
    sample_ns: u64,
}

/// Formats [`TraceRow`]s as CSV lines byte for byte as the `csv` crate's serde writer
/// does with its default settings (fields in declaration order, `,`, `\n`; an `f64` as
/// `ryu` prints it, `NaN` and `inf` included; the event flag as an integer; no field of
/// these needs quotes), remembering each column's last value and text: a value that
/// repeats (the funnel's bounds once settled, τ held between events) is copied, not
/// formatted again.
#[derive(Debug)]
pub struct RowFormatter {
    last: [Option<(u64, Field)>; 38],
}

impl Default for RowFormatter {
    fn default() -> Self {
        Self { last: [None; 38] }
    }
}

/// One formatted `f64`: ryu's text is at most 24 bytes.
#[derive(Debug, Clone, Copy)]
struct Field {
    len: u8,
    text: [u8; 24],
}

impl RowFormatter {
    /// The row's `f64` columns in declaration order, without the event flag (the 32nd
    /// column, after `tau_check_n`).
    fn floats(r: &TraceRow) -> [f64; 38] {
        [
            r.t_s,
            r.x,
            r.y,
            r.z,
            r.phi,
            r.theta,
            r.psi,
            r.u,
            r.v,
            r.w,
            r.p,
            r.q,
            r.r,
            r.x_d,
            r.y_d,
            r.z_d,
            r.s1,
            r.s2,
            r.s3,
            r.lower1,
            r.lower2,
            r.lower3,
            r.upper1,
            r.upper2,
            r.upper3,
            r.tau_x,
            r.tau_m,
            r.tau_n,
            r.tau_check_x,
            r.tau_check_m,
            r.tau_check_n,
            // `event` goes here (see `EVENT_AT`).
            r.nn1,
            r.nn2,
            r.nn3,
            r.nn4,
            r.nn5,
            r.nn6,
            r.epsilon_hat,
        ]
    }

    /// The index in [`floats`](Self::floats) before which the event flag is written.
    const EVENT_AT: usize = 31;

    /// Appends `row` as one CSV line (with its `\n`) to `out`.
    pub fn line(&mut self, row: &TraceRow, out: &mut Vec<u8>) {
        let mut buf = ryu::Buffer::new();
        for (i, (v, last)) in Self::floats(row).iter().zip(&mut self.last).enumerate() {
            if i > 0 {
                out.push(b',');
            }
            if i == Self::EVENT_AT {
                // Writing into a Vec cannot fail.
                let _ = write!(out, "{},", row.event);
            }
            let bits = v.to_bits();
            match last {
                Some((b, f)) if *b == bits => out.extend_from_slice(&f.text[..f.len as usize]),
                _ => {
                    let text = buf.format(*v).as_bytes();
                    out.extend_from_slice(text);
                    let mut f = Field {
                        len: 0,
                        text: [0; 24],
                    };
                    if let Some(dst) = f.text.get_mut(..text.len()) {
                        dst.copy_from_slice(text);
                        f.len = text.len() as u8;
                        *last = Some((bits, f));
                    }
                }
            }
        }
        out.push(b'\n');
    }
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
            writer: Some(csv::Writer::from_writer(Vec::new())),
            out: BufWriter::with_capacity(1 << 16, file),
            format: RowFormatter::default(),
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
            let io = |source| OutputError::Io {
                path: self.path.display().to_string(),
                source,
            };
            match self.writer.take() {
                // The header and the first row, by the csv crate.
                Some(mut w) => {
                    w.serialize(row).map_err(|source| OutputError::Csv {
                        path: self.path.display().to_string(),
                        source,
                    })?;
                    let bytes = w.into_inner().map_err(|e| io(e.into_error()))?;
                    std::io::Write::write_all(&mut self.out, &bytes).map_err(io)?;
                }
                None => {
                    let mut line = Vec::with_capacity(512);
                    self.format.line(row, &mut line);
                    std::io::Write::write_all(&mut self.out, &line).map_err(io)?;
                }
            }
        }
        Ok(())
    }

    /// Samples recorded so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Flushes `trace.csv` and gives back the summary builder and the sample count.
    pub fn finish(mut self) -> Result<(SummaryBuilder, u64), OutputError> {
        if let Some(w) = self.writer.take() {
            // No row kept: the file is empty, as the csv crate leaves it.
            let bytes = w.into_inner().map_err(|e| OutputError::Io {
                path: self.path.display().to_string(),
                source: e.into_error(),
            })?;
            std::io::Write::write_all(&mut self.out, &bytes).map_err(|source| OutputError::Io {
                path: self.path.display().to_string(),
                source,
            })?;
        }
        std::io::Write::flush(&mut self.out).map_err(|source| OutputError::Io {
            path: self.path.display().to_string(),
            source,
        })?;
        Ok((self.builder, self.samples))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// A row whose every column is drawn from `vals` (by a small deterministic generator).
    fn row(state: &mut u64, vals: &[f64]) -> TraceRow {
        let mut next = || {
            *state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            vals[(*state >> 33) as usize % vals.len()]
        };
        let mut r: TraceRow = serde_json::from_value(serde_json::json!({
            "t_s": 0.0, "x": 0.0, "y": 0.0, "z": 0.0, "phi": 0.0, "theta": 0.0, "psi": 0.0,
            "u": 0.0, "v": 0.0, "w": 0.0, "p": 0.0, "q": 0.0, "r": 0.0,
            "x_d": 0.0, "y_d": 0.0, "z_d": 0.0, "s1": 0.0, "s2": 0.0, "s3": 0.0,
            "lower1": 0.0, "lower2": 0.0, "lower3": 0.0,
            "upper1": 0.0, "upper2": 0.0, "upper3": 0.0,
            "tau_x": 0.0, "tau_m": 0.0, "tau_n": 0.0,
            "tau_check_x": 0.0, "tau_check_m": 0.0, "tau_check_n": 0.0, "event": 0,
            "nn1": 0.0, "nn2": 0.0, "nn3": 0.0, "nn4": 0.0, "nn5": 0.0, "nn6": 0.0,
            "epsilon_hat": 0.0
        }))
        .unwrap();
        for f in [
            &mut r.t_s,
            &mut r.x,
            &mut r.y,
            &mut r.z,
            &mut r.phi,
            &mut r.theta,
            &mut r.psi,
            &mut r.u,
            &mut r.v,
            &mut r.w,
            &mut r.p,
            &mut r.q,
            &mut r.r,
            &mut r.x_d,
            &mut r.y_d,
            &mut r.z_d,
            &mut r.s1,
            &mut r.s2,
            &mut r.s3,
            &mut r.lower1,
            &mut r.lower2,
            &mut r.lower3,
            &mut r.upper1,
            &mut r.upper2,
            &mut r.upper3,
            &mut r.tau_x,
            &mut r.tau_m,
            &mut r.tau_n,
            &mut r.tau_check_x,
            &mut r.tau_check_m,
            &mut r.tau_check_n,
            &mut r.nn1,
            &mut r.nn2,
            &mut r.nn3,
            &mut r.nn4,
            &mut r.nn5,
            &mut r.nn6,
            &mut r.epsilon_hat,
        ] {
            *f = next();
        }
        r.event = u8::from(next() > 0.0);
        r
    }

    #[test]
    fn the_row_formatter_writes_the_csv_crates_bytes() {
        // Repeats (the memo), signs, zeros, extremes, the values ryu writes longest, and
        // the ones that are not finite.
        let vals = [
            0.0,
            -0.0,
            1.0,
            -1.5,
            0.005,
            1e-7,
            123456789.125,
            -1.2345678901234567e-308,
            f64::MAX,
            f64::MIN_POSITIVE,
            1e21,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            std::f64::consts::PI,
            -2.0 / 3.0,
        ];
        let mut st = 11;
        let rows: Vec<TraceRow> = (0..2000).map(|_| row(&mut st, &vals)).collect();
        let mut want = csv::Writer::from_writer(Vec::new());
        for r in &rows {
            want.serialize(r).unwrap();
        }
        let want = String::from_utf8(want.into_inner().unwrap()).unwrap();
        let mut f = RowFormatter::default();
        let mut got = Vec::new();
        for r in &rows {
            f.line(r, &mut got);
        }
        let got = String::from_utf8(got).unwrap();
        let want_rows: Vec<&str> = want.lines().skip(1).collect();
        let got_rows: Vec<&str> = got.lines().collect();
        assert_eq!(got_rows.len(), rows.len());
        for (k, (g, w)) in got_rows.iter().zip(&want_rows).enumerate() {
            assert_eq!(g, w, "row {k}");
        }
        assert!(want.ends_with('\n') && got.ends_with('\n'));
    }
}
