//! The live view: the run's channels served over the Foxglove WebSocket protocol while the
//! run goes (the Foxglove SDK's server).
//!
//! Two feeds, one set of messages:
//! - **in-process** ([`Live::round`]): called by the in-process runner after each round
//!   with the endpoints' rows and link logs; rows are sent once neither side will change
//!   them (the plant's last row waits for its τ), and with `--realtime` the call sleeps
//!   until the newest row's simulation time has come on the wall clock;
//! - **two processes** ([`Live::telemetry`]): the nodes' telemetry batches
//!   ([`crate::network::Telemetry`]), joined row by row as both sides' rows arrive.
//!
//! [`Live::finish`] then sends whatever the feed has not (read back from the run's folder:
//! rows, link events decided at the end, a batch that never arrived), the summary, waits
//! [`LINGER`] for the clients' queues to drain and stops the server. Sending never blocks
//! the run: a client that cannot keep up loses the oldest messages of its queue.

use super::topics::{Topics, SCENE_PERIOD_NS};
use super::RecordError;
use crate::network::Telemetry;
use foxglove::websocket::Capability;
use foxglove::{Context, FoxgloveError, WebSocketServerHandle};
use murmur_common::config::Scenario;
use murmur_common::trace::{ControllerRow, LinkEvent, PlantRow, Summary, TraceRow};
use std::collections::HashSet;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long the server stays up after the run's last message.
pub const LINGER: Duration = Duration::from_secs(2);

/// Messages each client's queue holds before the oldest are dropped.
pub const CLIENT_BACKLOG: usize = 1 << 16;

/// A running live view.
pub struct Live {
    _ctx: Arc<Context>,
    server: Option<WebSocketServerHandle>,
    topics: Topics,
    addr: SocketAddr,
    rows_sent: usize,
    /// The link events sent (two processes: the telemetry and the read-back at the end
    /// may both carry one). One entry per link message of the run: the one part of the
    /// live view that grows with the horizon.
    emitted: HashSet<(bool, u64)>,
    plant_rows: Vec<PlantRow>,
    ctl_rows: Vec<ControllerRow>,
    gaps: u64,
    pace: Option<(Instant, f64)>,
    last_time_ns: u64,
}

impl std::fmt::Debug for Live {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Live")
            .field("addr", &self.addr)
            .field("rows_sent", &self.rows_sent)
            .finish_non_exhaustive()
    }
}

impl Live {
    /// Starts the server on `addr` for a run of `scenario`. `realtime`: pace the
    /// in-process feed at this multiple of real time.
    pub fn start(
        addr: SocketAddr,
        scenario: &Scenario,
        realtime: Option<f64>,
    ) -> Result<Self, RecordError> {
        let ctx = Context::new();
        let server = ctx
            .websocket_server()
            .name(format!("murmur {}", scenario.name))
            .bind(addr.ip().to_string(), addr.port())
            .capabilities([Capability::Time])
            .message_backlog_size(CLIENT_BACKLOG)
            .start_blocking()
            .map_err(|e| match e {
                FoxgloveError::Bind(io) => RecordError::Bind {
                    addr,
                    reason: io.to_string(),
                },
                other => RecordError::Sdk {
                    context: format!("starting the live view on {addr}"),
                    reason: other.to_string(),
                },
            })?;
        let topics = Topics::new(&ctx, scenario)?;
        let addr = SocketAddr::new(addr.ip(), server.port());
        tracing::info!(%addr, "live view listening");
        Ok(Self {
            _ctx: ctx,
            server: Some(server),
            topics,
            addr,
            rows_sent: 0,
            emitted: HashSet::new(),
            plant_rows: Vec::new(),
            ctl_rows: Vec::new(),
            gaps: 0,
            pace: realtime
                .filter(|f| f.is_finite() && *f > 0.0)
                .map(|f| (Instant::now(), f)),
            last_time_ns: 0,
        })
    }

    /// The address the server listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The Foxglove app's URL that opens this live view.
    pub fn app_url(&self) -> String {
        self.server
            .as_ref()
            .map(|s| s.app_url().to_string())
            .unwrap_or_default()
    }

    /// Sends the rows both sides have delivered, then drops them: the two row buffers
    /// start at row `rows_sent` and hold only what one side sent ahead of the other.
    fn send_rows(&mut self) {
        let n = self.plant_rows.len().min(self.ctl_rows.len());
        for (i, (p, c)) in self
            .plant_rows
            .iter()
            .zip(&self.ctl_rows)
            .take(n)
            .enumerate()
        {
            self.topics
                .row((self.rows_sent + i) as u64, &TraceRow::join(p, c));
        }
        self.plant_rows.drain(..n);
        self.ctl_rows.drain(..n);
        if n > 0 {
            self.rows_sent += n;
            self.tick(self.topics.sample_ns(self.rows_sent as u64 - 1));
        }
    }

    fn send_link(&mut self, e: &LinkEvent) {
        if self.emitted.insert((e.link == "sensor", e.id)) {
            self.topics.link(e);
        }
    }

    fn tick(&mut self, ns: u64) {
        if ns > self.last_time_ns || self.last_time_ns == 0 {
            self.last_time_ns = ns;
            if let Some(s) = &self.server {
                s.broadcast_time(ns);
            }
        }
    }

    /// The in-process feed: called after each round with the rows joined in it and the
    /// link outcomes decided in it ([`crate::inprocess::RoundOut`]).
    pub fn round(&mut self, r: crate::inprocess::RoundOut<'_>) {
        let first = r.first as usize;
        for (i, row) in r.rows.iter().enumerate() {
            let k = first + i;
            if k >= self.rows_sent {
                self.topics.row(k as u64, row);
            }
        }
        let upto = first + r.rows.len();
        if upto > self.rows_sent {
            self.rows_sent = upto;
            self.tick(self.topics.sample_ns(upto as u64 - 1));
        }
        // Each outcome comes once in-process, and `finish` sends nothing more: no need to
        // remember them.
        for o in r.sensor {
            self.topics.link(&LinkEvent::from_outcome("sensor", o));
        }
        for o in r.actuator {
            self.topics.link(&LinkEvent::from_outcome("actuator", o));
        }
        if let Some((start, factor)) = self.pace {
            let due = start + Duration::from_secs_f64(self.last_time_ns as f64 * 1e-9 / factor);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
    }

    /// The two-process feed: one telemetry batch from a node.
    pub fn telemetry(&mut self, batch: Telemetry) {
        match batch {
            Telemetry::Plant(b) => {
                if !self.append_plant(b.first_row, b.rows) {
                    self.gap("plant", b.first_row);
                }
                for e in &b.links {
                    self.send_link(e);
                }
            }
            Telemetry::Controller(b) => {
                if !self.append_ctl(b.first_row, b.rows) {
                    self.gap("controller", b.first_row);
                }
                for e in &b.links {
                    self.send_link(e);
                }
            }
        }
        self.send_rows();
    }

    fn append_plant(&mut self, first: u64, rows: Vec<PlantRow>) -> bool {
        append(&mut self.plant_rows, self.rows_sent as u64, first, rows)
    }

    fn append_ctl(&mut self, first: u64, rows: Vec<ControllerRow>) -> bool {
        append(&mut self.ctl_rows, self.rows_sent as u64, first, rows)
    }

    fn gap(&mut self, role: &str, first_row: u64) {
        self.gaps += 1;
        if self.gaps == 1 {
            tracing::warn!(
                role,
                first_row,
                "a telemetry batch is missing; the live view continues once the run ends"
            );
        }
    }

    /// Sends what the live feed has not sent of the finished run and its summary, waits
    /// [`LINGER`] and stops the server. The rows and link events not sent yet are read
    /// back from the run folder `dir` (its `trace.csv`, which keeps every `every`-th
    /// sample, and `links.csv`), if given; `samples` is the run's sample count.
    pub fn finish(mut self, summary: &Summary, samples: u64, dir: Option<(&Path, u64)>) {
        if let Some((dir, every)) = dir {
            if let Err(e) = self.send_rest(dir, every) {
                tracing::warn!(dir = %dir.display(), error = %e, "the live view could not read the run's files");
            }
        }
        self.topics.summary(summary);
        let end = self.topics.sample_ns(samples).max(self.last_time_ns);
        self.topics
            .scene_at(end.saturating_sub(end % SCENE_PERIOD_NS));
        self.tick(end);
        std::thread::sleep(LINGER);
        if let Some(s) = self.server.take() {
            s.stop().wait_blocking();
        }
    }

    /// Sends the rows of `dir/trace.csv` from the first not sent, and the events of
    /// `dir/links.csv` not sent.
    fn send_rest(&mut self, dir: &Path, every: u64) -> Result<(), csv::Error> {
        let every = every.max(1);
        let mut trace = csv::Reader::from_path(dir.join("trace.csv"))?;
        let mut last = None;
        for (i, row) in trace.deserialize::<TraceRow>().enumerate() {
            let k = i as u64 * every;
            if k as usize >= self.rows_sent {
                self.topics.row(k, &row?);
                last = Some(k);
            }
        }
        if let Some(k) = last {
            self.rows_sent = k as usize + 1;
        }
        let mut links = csv::Reader::from_path(dir.join("links.csv"))?;
        for e in links.deserialize::<LinkEvent>() {
            self.send_link(&e?);
        }
        Ok(())
    }
}

/// Appends a batch's rows that start at row `first` to `rows`, which start at row `base`;
/// `false` if rows are missing in between (the batch is then dropped).
fn append<R>(rows: &mut Vec<R>, base: u64, first: u64, batch: Vec<R>) -> bool {
    let have = base + rows.len() as u64;
    if first > have {
        return false;
    }
    let skip = (have - first) as usize;
    rows.extend(batch.into_iter().skip(skip));
    true
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::append;

    #[test]
    fn batches_append_without_gaps_or_repeats() {
        let mut rows = vec![0, 1, 2];
        assert!(append(&mut rows, 0, 3, vec![3, 4]));
        assert!(append(&mut rows, 0, 4, vec![4, 5]), "an overlap is skipped");
        assert_eq!(rows, [0, 1, 2, 3, 4, 5]);
        assert!(!append(&mut rows, 0, 9, vec![9]), "a gap is refused");
        assert_eq!(rows.len(), 6);
        // Rows already sent and dropped: the buffer starts at row 6.
        let mut rest = vec![6, 7];
        assert!(append(&mut rest, 6, 7, vec![7, 8]));
        assert_eq!(rest, [6, 7, 8]);
        assert!(!append(&mut rest, 6, 10, vec![10]));
    }
}
