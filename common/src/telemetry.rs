//! The nodes' opt-in telemetry (`--telemetry`, cargo feature `net`): batches of the rows
//! and link events a node records, published on
//! [`Keys::telemetry`](crate::keys::Keys::telemetry) for an observer such as
//! `murmur run --live`.
//!
//! Contract:
//! - **Off by default.** Without `--telemetry`, [`TelemetryPublisher::open`] returns `None`
//!   and the node's hooks are a check of an `Option`: nothing is declared or published.
//! - **Never in the way.** Batches go out at most every [`BATCH_PERIOD`] of wall time, on a
//!   publisher with congestion control `Drop` and batching on (not express): a slow or
//!   absent observer never blocks the lockstep. Nothing is sent before an observer's
//!   subscriber matches, so the first batch after the match starts at row 0.
//! - **Final rows only.** While the run goes, the last row is held back (the plant fills
//!   in the τ applied after recording a row); [`TelemetryPublisher::finish`] sends the rest
//!   and the link events decided at the end, marked `last`.
//! - **Not link traffic.** Nothing here touches the link keys or their counters.

use crate::channel::Outcome;
use crate::keys::Role;
use crate::net::{NetError, Node};
use crate::trace::LinkEvent;
use crate::wire::{self, LinkPayload, Telemetry, WireMessage};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// The shortest wall time between two batches.
pub const BATCH_PERIOD: Duration = Duration::from_millis(20);

/// One node's telemetry publisher.
pub struct TelemetryPublisher<R> {
    publisher: zenoh::pubsub::Publisher<'static>,
    link: &'static str,
    rows_sent: usize,
    links_sent: usize,
    matched: bool,
    next: Instant,
    _rows: std::marker::PhantomData<fn(R)>,
}

impl<R> std::fmt::Debug for TelemetryPublisher<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TelemetryPublisher")
            .field("key", &self.publisher.key_expr().as_str())
            .field("rows_sent", &self.rows_sent)
            .field("links_sent", &self.links_sent)
            .finish_non_exhaustive()
    }
}

impl<R: Clone> TelemetryPublisher<R>
where
    Telemetry<R>: WireMessage,
{
    /// The publisher of `node`'s telemetry if `enabled` (the node's `--telemetry`), else
    /// `None`.
    pub fn open<T: LinkPayload, U: LinkPayload>(
        enabled: bool,
        node: &Node<T, U>,
    ) -> Result<Option<Self>, NetError> {
        if !enabled {
            return Ok(None);
        }
        let role = node.role();
        let key = node.keys().telemetry(role);
        let publisher = node
            .session()
            .declare_publisher(key.clone())
            .congestion_control(zenoh::qos::CongestionControl::Drop)
            .wait()
            .map_err(|e| NetError::Zenoh {
                context: format!("declaring the telemetry publisher on {key}"),
                reason: e.to_string(),
            })?;
        tracing::debug!(%role, %key, "telemetry on");
        Ok(Some(Self {
            publisher,
            link: match role {
                Role::Plant => "sensor",
                Role::Controller => "actuator",
            },
            rows_sent: 0,
            links_sent: 0,
            matched: false,
            next: Instant::now(),
            _rows: std::marker::PhantomData,
        }))
    }

    /// Publishes what is new in `rows` (all but the last) and `log`, if [`BATCH_PERIOD`]
    /// has passed since the last batch and an observer is subscribed.
    pub fn poll(&mut self, rows: &[R], log: &[Outcome]) {
        let now = Instant::now();
        if now < self.next {
            return;
        }
        self.next = now + BATCH_PERIOD;
        self.send(&rows[..rows.len().saturating_sub(1)], log, false);
    }

    /// Publishes every row and event not sent yet, marked as the node's last batch.
    pub fn finish(&mut self, rows: &[R], log: &[Outcome]) {
        self.send(rows, log, true);
    }

    fn send(&mut self, rows: &[R], log: &[Outcome], last: bool) {
        if !self.matched {
            self.matched = self
                .publisher
                .matching_status()
                .wait()
                .is_ok_and(|m| m.matching());
            if !self.matched {
                return;
            }
        }
        let (r0, l0) = (
            self.rows_sent.min(rows.len()),
            self.links_sent.min(log.len()),
        );
        if r0 == rows.len() && l0 == log.len() && !last {
            return;
        }
        let batch = Telemetry {
            first_row: r0 as u64,
            rows: rows[r0..].to_vec(),
            first_link: l0 as u64,
            links: log[l0..]
                .iter()
                .map(|o| LinkEvent::from_outcome(self.link, o))
                .collect::<Vec<_>>(),
            last,
        };
        match wire::encode(&batch) {
            Ok(bytes) => match self.publisher.put(bytes).wait() {
                Ok(()) => {
                    self.rows_sent = rows.len();
                    self.links_sent = log.len();
                }
                Err(e) => tracing::debug!(error = %e, "telemetry batch not published"),
            },
            Err(e) => tracing::warn!(error = %e, "telemetry batch not encoded"),
        }
    }
}
