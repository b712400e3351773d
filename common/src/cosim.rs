//! Conservative co-simulation time: the rules that let the plant and the controller run
//! in separate processes and still give exactly the in-process result.
//!
//! Each side is a pure endpoint (`murmur_plant::endpoint`, `murmur_controller::endpoint`)
//! that advances as far as it safely can and reports a strict bound on what it may still
//! send:
//!
//! - the plant, having taken (and offered to the sensor link) every sample up to `p`,
//!   guarantees that every sensor message arriving before `p + L_s + 1 ns` is known
//!   ([`known_before`]), where `L_s` is the sensor link's lookahead (propagation delay plus
//!   the airtime of the smallest frame);
//! - the controller, having processed every sample up to `c`, has offered every message
//!   it offers before `c + 1 ns` to its modem; the actuator link's model (beside the
//!   plant, which decides every message's fate) then knows every actuator message
//!   arriving before `c + L_a + 1 ns`.
//!
//! The plant applies the commands of sample `t` (those arriving at or before `t`) only
//! once the controller's bound is past `t`; the controller processes sample `t` only once
//! the plant's bound is past `t`. With zero delays this is one exchange per sample; with a
//! delay `d` each exchange covers about `d / T_s` samples. Message order is fixed by
//! (arrival time, sequence number), never by when the network delivered it, so the result
//! does not depend on the transport.

use crate::time::SimTime;
use std::collections::BTreeMap;

/// A message the channel model delivered, with its simulated arrival time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Delivery<T> {
    /// Simulated arrival time at the receiver's modem.
    pub arrive: SimTime,
    /// The sender's sequence number.
    pub seq: u64,
    /// The message.
    pub msg: T,
}

impl<T> Delivery<T> {
    /// The same delivery carrying `f(msg)`.
    pub fn map<U>(self, f: impl FnOnce(T) -> U) -> Delivery<U> {
        Delivery {
            arrive: self.arrive,
            seq: self.seq,
            msg: f(self.msg),
        }
    }
}

/// The strict bound a side announces after completing every sample up to `last_done`
/// (`None` before the first): every message it can still send arrives at or after it.
pub fn known_before(last_done: Option<SimTime>, lookahead: SimTime) -> SimTime {
    match last_done {
        None => lookahead,
        Some(t) => t
            .saturating_add(lookahead)
            .saturating_add(SimTime::from_nanos(1)),
    }
}

/// A message a sender handed to its modem at simulated time `at`, before the medium has
/// decided its fate: what a controller publishes on the actuator key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Offer<T> {
    /// When the sender offered it (a sample instant).
    pub at: SimTime,
    /// The sender's sequence number.
    pub seq: u64,
    /// The message.
    pub msg: T,
}

impl<T> Offer<T> {
    /// The frame of this offer on a link key, whose time is the offer's.
    pub fn as_frame(self) -> Delivery<T> {
        Delivery {
            arrive: self.at,
            seq: self.seq,
            msg: self.msg,
        }
    }

    /// The offer a frame on the actuator key carries (its time is the offer time).
    pub fn from_frame(d: Delivery<T>) -> Self {
        Self {
            at: d.arrive,
            seq: d.seq,
            msg: d.msg,
        }
    }
}

/// Received deliveries, ordered by (arrival, sequence) whatever order they came in.
#[derive(Debug, Clone)]
pub struct Inbox<T> {
    pending: BTreeMap<(SimTime, u64), T>,
    last_seq: Option<u64>,
    stale: u64,
    received: u64,
}

impl<T> Default for Inbox<T> {
    fn default() -> Self {
        Self {
            pending: BTreeMap::new(),
            last_seq: None,
            stale: 0,
            received: 0,
        }
    }
}

impl<T> Inbox<T> {
    /// Store a delivery. A duplicate (same arrival and sequence) replaces the first.
    pub fn push(&mut self, d: Delivery<T>) {
        self.received += 1;
        self.pending.insert((d.arrive, d.seq), d.msg);
    }

    /// The newest message (by sequence number) among those arrived at or before `t`,
    /// removing them all. A message older than one already taken is stale (jitter can
    /// reorder arrivals) and is discarded and counted.
    pub fn take_latest(&mut self, t: SimTime) -> Option<(u64, T)> {
        let mut newest: Option<(u64, T)> = None;
        while let Some(entry) = self.pending.first_entry() {
            if entry.key().0 > t {
                break;
            }
            let ((_, seq), msg) = entry.remove_entry();
            let is_stale = self.last_seq.is_some_and(|l| seq <= l)
                || newest.as_ref().is_some_and(|(n, _)| seq <= *n);
            if is_stale {
                self.stale += 1;
            } else {
                if newest.is_some() {
                    // Superseded within the same sample by a newer message.
                    self.stale += 1;
                }
                newest = Some((seq, msg));
            }
        }
        if let Some((seq, _)) = &newest {
            self.last_seq = Some(*seq);
        }
        newest
    }

    /// Messages discarded as stale or superseded before use.
    pub fn stale(&self) -> u64 {
        self.stale
    }

    /// Deliveries received.
    pub fn received(&self) -> u64 {
        self.received
    }
}

/// One link's channel model with the messages offered to it and its decided outcomes:
/// what the side that runs a link holds (both links run beside the plant). Each decided
/// outcome is logged, its message leaves `pending`, and a delivered one is handed out with
/// its arrival time.
#[derive(Debug)]
pub struct LinkEnd<M> {
    /// The channel model (geometry, deafness reports and bounds are asked of it directly).
    pub link: crate::channel::AcousticLink,
    payload_bytes: usize,
    /// Offered messages whose fate is not yet decided, by sequence number.
    pending: BTreeMap<u64, M>,
    /// Decided outcomes not yet taken, in decision order.
    log: Vec<crate::channel::Outcome>,
}

impl<M> LinkEnd<M> {
    /// `link`, charging `payload_bytes` for every message offered.
    pub fn new(link: crate::channel::AcousticLink, payload_bytes: usize) -> Self {
        Self {
            link,
            payload_bytes,
            pending: BTreeMap::new(),
            log: Vec::new(),
        }
    }

    /// Offers `msg`, sequence number `seq`, to the link at `t`.
    pub fn offer(
        &mut self,
        t: SimTime,
        seq: u64,
        msg: M,
    ) -> Result<(), crate::channel::ChannelError> {
        self.pending.insert(seq, msg);
        self.link.offer(t, seq, self.payload_bytes)
    }

    /// Advances the link to `t`; the deliveries decided by then go into `out`.
    pub fn advance(&mut self, t: SimTime, out: &mut Vec<Delivery<M>>) {
        let outcomes = self.link.advance(t);
        route(outcomes, &mut self.pending, &mut self.log, out);
    }

    /// Closes the link at `duration` (once; later calls do nothing): every message still
    /// queued becomes unsent, and the deliveries decided only now go into `out`.
    pub fn finish(&mut self, duration: SimTime, out: &mut Vec<Delivery<M>>) {
        if let Ok(rest) = self.link.finish(duration) {
            route(rest, &mut self.pending, &mut self.log, out);
            self.pending.clear();
        }
    }

    /// The smallest sequence number offered and not decided yet; every outcome still to
    /// come has a sequence number at least this (or, with `None`, larger than any decided
    /// so far, among the messages offered so far).
    pub fn undecided_floor(&self) -> Option<u64> {
        self.pending.keys().next().copied()
    }

    /// Moves the decided outcomes into `out`, in decision order.
    pub fn take_log(&mut self, out: &mut Vec<crate::channel::Outcome>) {
        out.append(&mut self.log);
    }

    /// The decided outcomes not yet taken, in decision order.
    pub fn log(&self) -> &[crate::channel::Outcome] {
        &self.log
    }
}

/// Logs each of `outcomes`, takes its message out of `pending`, and pushes a delivered
/// one into `out` with its arrival time.
fn route<M>(
    outcomes: impl IntoIterator<Item = crate::channel::Outcome>,
    pending: &mut BTreeMap<u64, M>,
    log: &mut Vec<crate::channel::Outcome>,
    out: &mut Vec<Delivery<M>>,
) {
    for o in outcomes {
        log.push(o);
        let msg = pending.remove(&o.id);
        if let (crate::channel::Fate::Delivered { at }, Some(msg)) = (o.fate, msg) {
            out.push(Delivery {
                arrive: at,
                seq: o.id,
                msg,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d(arrive_ns: u64, seq: u64) -> Delivery<u64> {
        Delivery {
            arrive: SimTime::from_nanos(arrive_ns),
            seq,
            msg: seq * 10,
        }
    }

    #[test]
    fn inbox_orders_by_arrival_and_drops_stale() {
        let mut inbox = Inbox::default();
        // Pushed out of order, as a network may deliver them.
        inbox.push(d(30, 3));
        inbox.push(d(10, 1));
        inbox.push(d(25, 2));
        assert_eq!(inbox.take_latest(SimTime::from_nanos(5)), None);
        assert_eq!(inbox.take_latest(SimTime::from_nanos(10)), Some((1, 10)));
        // Seq 2 and 3 both arrived by t = 30: the newest wins, 2 is superseded.
        assert_eq!(inbox.take_latest(SimTime::from_nanos(30)), Some((3, 30)));
        assert_eq!(inbox.stale(), 1);
        // A reordered old message arriving later is stale.
        inbox.push(d(40, 2));
        assert_eq!(inbox.take_latest(SimTime::from_nanos(50)), None);
        assert_eq!(inbox.stale(), 2);
    }

    #[test]
    fn known_before_is_strict() {
        let l = SimTime::from_millis(667);
        assert_eq!(known_before(None, l), l);
        assert_eq!(
            known_before(Some(SimTime::from_millis(5)), SimTime::ZERO),
            SimTime::from_nanos(5_000_001)
        );
    }
}
