//! The pure, seeded model of one half-duplex acoustic link.

use super::config::{Jitter, LinkConfig, QueuePolicy};
use super::loss::LossProcess;
use super::stats::LinkStats;
use super::ChannelError;
use crate::time::{SimTime, NANOS_PER_SEC};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::VecDeque;

/// Why a transmitted message was lost (the cause of its first lost packet).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LossCause {
    /// A Bernoulli draw.
    Bernoulli,
    /// A Gilbert–Elliott draw in the good state.
    GoodState,
    /// A Gilbert–Elliott draw in the bad state.
    BadState,
}

/// Why a message was dropped by the queue before it was transmitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DropCause {
    /// FIFO full: offered while `capacity` messages already waited.
    Overflow,
    /// Keep-latest: a newer message replaced it while it waited.
    Replaced,
}

/// What became of a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Fate {
    /// Transmitted and received; it arrives at the far end at `at`.
    Delivered {
        /// Arrival time: transmission start + airtime + propagation delay + jitter.
        at: SimTime,
    },
    /// Transmitted but lost on the channel.
    Lost(LossCause),
    /// Dropped by the queue, never transmitted.
    QueueDropped(DropCause),
    /// Still waiting in the queue when the run was finished.
    Unsent,
}

/// The decided fate of one offered message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Outcome {
    /// The caller's id, as given to [`AcousticLink::offer`].
    pub id: u64,
    /// When the message was offered.
    pub offered_at: SimTime,
    /// When its transmission started (`None` if it was never transmitted).
    pub tx_start: Option<SimTime>,
    /// What became of it.
    pub fate: Fate,
}

/// A message waiting for the channel.
#[derive(Debug, Clone, Copy)]
struct Pending {
    id: u64,
    offered_at: SimTime,
    payload_bytes: usize,
}

/// On-air size of one message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    /// Packets (fragments) on the air.
    pub packets: u64,
    /// Bits on the air, framing and padding included.
    pub air_bits: u64,
    /// Time the message occupies the channel, guards included.
    pub airtime: SimTime,
}

/// One half-duplex acoustic link: a queue in front of a modem that sends one message at a
/// time, then a lossy, delaying channel.
///
/// The model is pure: time is passed in explicitly ([`offer`](Self::offer),
/// [`advance`](Self::advance), [`finish`](Self::finish)), nothing reads a clock or does I/O,
/// and all randomness comes from one `ChaCha8Rng` seeded with the given seed. A message's
/// fate is decided when its transmission starts (or when the queue drops it); the random
/// draws happen then, in transmission order — per packet a loss draw (Gilbert–Elliott: a
/// loss draw then a state-step draw), then, if delivered and jitter is on, one jitter draw.
/// So the decisions depend only on the config, the seed and the offers, not on how often
/// `advance` is called.
///
/// Timing: a message offered at `t` starts at `max(t, end of the previous transmission)`
/// (subject to the queue policy) and arrives at `start + airtime + propagation + jitter`.
/// A transmission due at the same instant as an offer starts before the offer is queued.
#[derive(Debug, Clone)]
pub struct AcousticLink {
    prop: SimTime,
    /// Nanoseconds per on-air bit; `None` for unlimited rate.
    ns_per_bit: Option<f64>,
    overhead: usize,
    min_frame: usize,
    max_payload: Option<usize>,
    guard_ns: u64,
    /// Full-size fragment (payload `max_payload`): (bits, airtime ns).
    full_frame: (u64, u64),
    jitter_max_ns: u64,
    policy: QueuePolicy,
    lookahead: SimTime,

    rng: ChaCha8Rng,
    loss: LossProcess,
    /// Latest time seen by `offer`, `advance` or `finish`.
    now: SimTime,
    /// End of the latest transmission: the channel is free from then on.
    busy_until: SimTime,
    queue: VecDeque<Pending>,
    /// Decided outcomes not yet handed out, with their decision time (non-decreasing).
    decided: VecDeque<(SimTime, Outcome)>,
    /// Arrival times of delivered messages that may not have arrived by `now`.
    arrivals: VecDeque<SimTime>,
    finished: bool,
    stats: LinkStats,
}

impl AcousticLink {
    /// Builds a link from a validated copy of `cfg`, seeding its random stream with `seed`.
    /// Use different seeds for the two links of a run.
    pub fn new(cfg: &LinkConfig, seed: u64) -> Result<Self, ChannelError> {
        cfg.validate("")?;
        let prop = cfg.propagation_delay()?;
        let ns_per_bit = cfg.bitrate_bps.map(|r| NANOS_PER_SEC as f64 / r);
        let guard_ns = secs_to_ns(cfg.guard_s);
        let jitter_max_ns = match cfg.jitter {
            Jitter::None => 0,
            Jitter::Uniform { max_s } => secs_to_ns(max_s),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let loss = LossProcess::new(&cfg.loss, &mut rng);
        let mut link = AcousticLink {
            prop,
            ns_per_bit,
            overhead: cfg.frame_overhead_bytes,
            min_frame: cfg.min_frame_bytes,
            max_payload: cfg.max_payload_bytes,
            guard_ns,
            full_frame: (0, 0),
            jitter_max_ns,
            policy: cfg.queue,
            lookahead: SimTime::ZERO,
            rng,
            loss,
            now: SimTime::ZERO,
            busy_until: SimTime::ZERO,
            queue: VecDeque::new(),
            decided: VecDeque::new(),
            arrivals: VecDeque::new(),
            finished: false,
            stats: LinkStats::default(),
        };
        if let Some(m) = link.max_payload {
            link.full_frame = link.frame(m);
        }
        // The smallest packet is an empty payload; every message has at least one packet.
        let (_, min_ns) = link.frame(0);
        link.lookahead = prop + SimTime::from_nanos(min_ns);
        Ok(link)
    }

    /// Bits and airtime (ns) of one packet carrying `chunk` payload bytes.
    #[inline]
    fn frame(&self, chunk: usize) -> (u64, u64) {
        let bytes = chunk.saturating_add(self.overhead).max(self.min_frame) as u64;
        let bits = bytes.saturating_mul(8);
        let ns = match self.ns_per_bit {
            None => 0,
            Some(k) => (bits as f64 * k).round() as u64,
        };
        (bits, ns.saturating_add(self.guard_ns))
    }

    /// The on-air size of a message of `payload_bytes` (fragmentation, framing, padding
    /// and guards included).
    pub fn shape(&self, payload_bytes: usize) -> Shape {
        let (packets, bits, ns) = match self.max_payload {
            Some(m) if payload_bytes > m => {
                let n = payload_bytes.div_ceil(m);
                let last = payload_bytes - (n - 1) * m;
                let (lb, lns) = self.frame(last);
                let (fb, fns) = self.full_frame;
                let full = (n - 1) as u64;
                (
                    n as u64,
                    fb.saturating_mul(full).saturating_add(lb),
                    fns.saturating_mul(full).saturating_add(lns),
                )
            }
            _ => {
                let (b, ns) = self.frame(payload_bytes);
                (1, b, ns)
            }
        };
        Shape {
            packets,
            air_bits: bits,
            airtime: SimTime::from_nanos(ns),
        }
    }

    /// The airtime of a message of `payload_bytes`: how long it holds the channel.
    pub fn airtime(&self, payload_bytes: usize) -> SimTime {
        self.shape(payload_bytes).airtime
    }

    /// The one-way propagation delay.
    pub fn propagation_delay(&self) -> SimTime {
        self.prop
    }

    /// A lower bound on arrival − offer time of any message: propagation delay plus the
    /// airtime of the smallest packet (empty payload). For conservative co-simulation.
    pub fn lookahead(&self) -> SimTime {
        self.lookahead
    }

    /// When the next queued transmission will start, if any message is waiting.
    pub fn next_event_time(&self) -> Option<SimTime> {
        self.queue
            .front()
            .map(|m| self.busy_until.max(m.offered_at))
    }

    /// The end of the latest transmission (the channel is free from then on).
    pub fn busy_until(&self) -> SimTime {
        self.busy_until
    }

    /// How many messages wait for the channel.
    pub fn queued(&self) -> usize {
        self.queue.len()
    }

    /// The counts so far.
    pub fn stats(&self) -> &LinkStats {
        &self.stats
    }

    /// Hands the modem a message of `payload_bytes` at `t`. `id` is the caller's and is
    /// returned in the [`Outcome`]; the link does not check that ids are unique.
    ///
    /// Errors if `t` is earlier than any time already given to `offer`, `advance` or
    /// `finish` (those decisions would be wrong), or after `finish`.
    pub fn offer(&mut self, t: SimTime, id: u64, payload_bytes: usize) -> Result<(), ChannelError> {
        if self.finished {
            return Err(ChannelError::Finished);
        }
        if t < self.now {
            return Err(ChannelError::TimeWentBackwards { t, now: self.now });
        }
        self.now = t;
        self.stats.offered += 1;
        self.start_due(t);
        self.prune_arrivals();
        let msg = Pending {
            id,
            offered_at: t,
            payload_bytes,
        };
        if self.queue.is_empty() && self.busy_until <= t {
            self.transmit(msg, t);
            return Ok(());
        }
        match self.policy {
            QueuePolicy::Fifo { capacity } => {
                if capacity.is_some_and(|c| self.queue.len() >= c) {
                    self.drop_msg(msg, t, DropCause::Overflow);
                } else {
                    self.queue.push_back(msg);
                }
            }
            QueuePolicy::KeepLatest => {
                while let Some(old) = self.queue.pop_front() {
                    self.drop_msg(old, t, DropCause::Replaced);
                }
                self.queue.push_back(msg);
            }
        }
        Ok(())
    }

    /// Starts every transmission due at or before `t` and hands out, in decision order,
    /// the outcome of every message decided at or before `t` (transmission start or queue
    /// drop). A `t` earlier than the link's current time only hands out older outcomes.
    /// Outcomes not consumed from the iterator are discarded when it is dropped.
    ///
    /// Later offers must not be earlier than `t`.
    pub fn advance(&mut self, t: SimTime) -> impl Iterator<Item = Outcome> + '_ {
        if t > self.now {
            self.now = t;
        }
        self.start_due(t);
        self.prune_arrivals();
        let k = self.decided.partition_point(|(d, _)| *d <= t);
        self.decided.drain(..k).map(|(_, o)| o)
    }

    /// Closes the run at `t_end`: starts the transmissions due by then, marks every message
    /// still waiting as [`Fate::Unsent`], sets `unsent` and `in_flight` in the stats, and
    /// hands out all remaining outcomes. Afterwards every offered message has had exactly
    /// one outcome; further offers are refused.
    pub fn finish(
        &mut self,
        t_end: SimTime,
    ) -> Result<impl Iterator<Item = Outcome> + '_, ChannelError> {
        if self.finished {
            return Err(ChannelError::Finished);
        }
        if t_end < self.now {
            return Err(ChannelError::TimeWentBackwards {
                t: t_end,
                now: self.now,
            });
        }
        self.now = t_end;
        self.start_due(t_end);
        while let Some(m) = self.queue.pop_front() {
            self.stats.unsent += 1;
            self.decided.push_back((
                t_end,
                Outcome {
                    id: m.id,
                    offered_at: m.offered_at,
                    tx_start: None,
                    fate: Fate::Unsent,
                },
            ));
        }
        self.stats.in_flight = self.arrivals.iter().filter(|a| **a > t_end).count() as u64;
        self.arrivals.clear();
        self.finished = true;
        Ok(self.decided.drain(..).map(|(_, o)| o))
    }

    /// Starts, in order, every queued transmission whose start time is at or before `t`.
    fn start_due(&mut self, t: SimTime) {
        while let Some(head) = self.queue.front() {
            let start = self.busy_until.max(head.offered_at);
            if start > t {
                break;
            }
            let m = *head;
            self.queue.pop_front();
            self.transmit(m, start);
        }
    }

    fn drop_msg(&mut self, m: Pending, t: SimTime, cause: DropCause) {
        self.stats.queue_dropped.add(cause);
        self.decided.push_back((
            t,
            Outcome {
                id: m.id,
                offered_at: m.offered_at,
                tx_start: None,
                fate: Fate::QueueDropped(cause),
            },
        ));
    }

    /// Puts `m` on the air at `start` and decides its fate.
    fn transmit(&mut self, m: Pending, start: SimTime) {
        let shape = self.shape(m.payload_bytes);
        let end = start + shape.airtime;
        self.busy_until = end;
        self.stats
            .record_transmission(start, end, &shape, m.payload_bytes);

        let mut cause = None;
        if !self.loss.is_none() {
            for _ in 0..shape.packets {
                if let Some(c) = self.loss.packet(&mut self.rng) {
                    cause.get_or_insert(c);
                }
            }
        }
        let fate = match cause {
            Some(c) => {
                self.stats.lost.add(c);
                Fate::Lost(c)
            }
            None => {
                let jitter = if self.jitter_max_ns > 0 {
                    self.rng.random_range(0..=self.jitter_max_ns)
                } else {
                    0
                };
                let at = end + self.prop + SimTime::from_nanos(jitter);
                self.stats.record_delivery(at - m.offered_at);
                if at > self.now {
                    self.arrivals.push_back(at);
                }
                Fate::Delivered { at }
            }
        };
        self.decided.push_back((
            start,
            Outcome {
                id: m.id,
                offered_at: m.offered_at,
                tx_start: Some(start),
                fate,
            },
        ));
    }

    /// Forgets arrivals at or before `now` at the front (arrivals may be out of order
    /// with jitter; the rest are filtered in `finish`).
    fn prune_arrivals(&mut self) {
        while self.arrivals.front().is_some_and(|a| *a <= self.now) {
            self.arrivals.pop_front();
        }
    }
}

/// Seconds (validated: finite, non-negative, bounded) to whole nanoseconds.
fn secs_to_ns(s: f64) -> u64 {
    SimTime::from_secs_f64(s).map_or(0, SimTime::as_nanos)
}
