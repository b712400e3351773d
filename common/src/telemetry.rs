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
//! - **Final rows only.** The node hands over ([`TelemetryPublisher::push`]) only rows
//!   its endpoint will not change again (the plant's newest row waits for the τ applied
//!   over its sample); [`TelemetryPublisher::finish`] sends the rest and the link events
//!   decided at the end, marked `last`. What is pushed is held until it is sent: until an
//!   observer matches, that is everything so far (an observer such as `murmur run --live`
//!   subscribes before the nodes start).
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
    rows: Vec<R>,
    links: Vec<LinkEvent>,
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
            rows: Vec::new(),
            links: Vec::new(),
            matched: false,
            next: Instant::now(),
            _rows: std::marker::PhantomData,
        }))
    }

    /// Holds the node's next final `rows` and the link's newly decided outcomes `log`
    /// for the next batch.
    pub fn push(&mut self, rows: &[R], log: &[Outcome]) {
        self.rows.extend_from_slice(rows);
        self.push_links(self.link, log);
    }

    /// Holds the decided outcomes of another link this node's medium decides (the
    /// plant's actuator link), as events of `link`.
    pub fn push_links(&mut self, link: &'static str, log: &[Outcome]) {
        self.links
            .extend(log.iter().map(|o| LinkEvent::from_outcome(link, o)));
    }

    /// Publishes what is held, if [`BATCH_PERIOD`] has passed since the last batch and an
    /// observer is subscribed.
    pub fn poll(&mut self) {
        let now = Instant::now();
        if now < self.next {
            return;
        }
        self.next = now + BATCH_PERIOD;
        self.send(false);
    }

    /// Publishes everything held, marked as the node's last batch.
    pub fn finish(&mut self) {
        self.send(true);
    }

    fn send(&mut self, last: bool) {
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
        if self.rows.is_empty() && self.links.is_empty() && !last {
            return;
        }
        let batch = Telemetry {
            first_row: self.rows_sent as u64,
            rows: std::mem::take(&mut self.rows),
            first_link: self.links_sent as u64,
            links: std::mem::take(&mut self.links),
            last,
        };
        match wire::encode(&batch) {
            Ok(bytes) => match self.publisher.put(bytes).wait() {
                Ok(()) => {
                    self.rows_sent += batch.rows.len();
                    self.links_sent += batch.links.len();
                    return;
                }
                Err(e) => tracing::debug!(error = %e, "telemetry batch not published"),
            },
            Err(e) => tracing::warn!(error = %e, "telemetry batch not encoded"),
        }
        // Not sent: hold it for the next batch.
        let Telemetry {
            mut rows,
            mut links,
            ..
        } = batch;
        rows.append(&mut self.rows);
        links.append(&mut self.links);
        self.rows = rows;
        self.links = links;
    }
}
