//! The pure, seeded model of one half-duplex acoustic link.

use super::config::{Jitter, LinkConfig, ModemPower, QueuePolicy};
use super::geometry::{Path, TrackPoint};
use super::loss::LossProcess;
use super::medium::{SlotGate, TxReport};
use super::phy::{self, PhyConfig, WaterConfig};
use super::stats::{LinkReport, LinkStats};
use super::ChannelError;
use crate::time::{SimTime, NANOS_PER_SEC};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};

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
    /// The receiving modem of a half-duplex pair was transmitting during the reception
    /// (see [`medium`](super::medium)).
    Deaf,
    /// The physical layer's draw against the packet error rate at the receiver's SINR
    /// (see [`phy`](super::phy)).
    Snr,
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

/// What the geometry and the physical layer gave one transmitted message.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PathRecord {
    /// Range between the modems when the last bit left the sender, m.
    pub range_m: f64,
    /// The physical layer's budget, if the link has one.
    pub phy: Option<PhyRecord>,
}

/// One message's link budget at the receiver (for a message of several packets: its
/// first packet's levels, the worst packet's SINR and the message's PER).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhyRecord {
    /// Received level, dB re 1 µPa.
    pub rl_db: f64,
    /// Noise in the band, dB re 1 µPa².
    pub noise_db: f64,
    /// Signal to interference and noise ratio the PER was drawn against, dB (fading
    /// included).
    pub sinr_db: f64,
    /// Probability that the message was lost to the SINR.
    pub per: f64,
}

/// The decided fate of one offered message.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Outcome {
    /// The caller's id, as given to [`AcousticLink::offer`].
    pub id: u64,
    /// When the message was offered.
    pub offered_at: SimTime,
    /// When its transmission started (`None` if it was never transmitted).
    pub tx_start: Option<SimTime>,
    /// When its transmission ended (`None` if it was never transmitted).
    pub tx_end: Option<SimTime>,
    /// Its payload, bytes.
    pub payload_bytes: usize,
    /// Bits it put on the air (0 if never transmitted).
    pub air_bits: u64,
    /// What became of it.
    pub fate: Fate,
    /// Its range and link budget, on a link with a geometry or a physical layer (`None`
    /// if never transmitted).
    pub path: Option<PathRecord>,
}

impl Outcome {
    fn untransmitted(m: &Pending, fate: Fate) -> Self {
        Outcome {
            id: m.id,
            offered_at: m.offered_at,
            tx_start: None,
            tx_end: None,
            payload_bytes: m.payload_bytes,
            air_bits: 0,
            fate,
            path: None,
        }
    }
}

/// A link's physical layer: its modems, the water, and the noise in its band (which
/// depends on nothing else, so it is computed once).
#[derive(Debug, Clone, Copy)]
struct PhyLayer {
    cfg: PhyConfig,
    water: WaterConfig,
    noise_db: f64,
    /// The range of a `range` propagation (without a geometry), m.
    fixed_range_m: Option<f64>,
}

impl PhyLayer {
    fn new(cfg: PhyConfig, water: WaterConfig, fixed_range_m: Option<f64>) -> Self {
        Self {
            noise_db: phy::noise_in_band_db(cfg.carrier_khz, cfg.bandwidth_khz, &water),
            cfg,
            water,
            fixed_range_m,
        }
    }
}

/// One message's physical-layer draws.
struct PhyDraw {
    record: PhyRecord,
    lost: bool,
}

/// The deafness bookkeeping of a link on an ALOHA pair: the receiving modem's
/// transmissions as reported by its side, and the deliveries that wait for them.
#[derive(Debug, Clone, Default)]
struct Deafness {
    /// The receiving modem's transmissions, start → end (they never overlap).
    peer_tx: BTreeMap<SimTime, SimTime>,
    /// Every transmission of the receiving modem starting before this is in `peer_tx`.
    peer_known_until: SimTime,
    /// Candidate deliveries whose reception the peer's transmissions may still overlap:
    /// (outcome, airtime).
    held: Vec<(Outcome, SimTime)>,
    /// Outcomes decided by [`AcousticLink::peer_transmissions`], not yet handed out.
    resolved: VecDeque<Outcome>,
    /// This modem's own transmissions not yet reported to the peer.
    unreported: Vec<[u64; 2]>,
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
    /// The TDMA gate of this link's direction, on a TDMA pair.
    gate: Option<SlotGate>,
    /// Deafness bookkeeping, on an ALOHA pair.
    deaf: Option<Deafness>,
    /// The modems' geometry, when the delay comes from it.
    path: Option<Path>,
    /// The physical layer, when the loss comes from the SNR.
    phy: Option<PhyLayer>,
    bitrate_bps: Option<f64>,
    power: Option<ModemPower>,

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
            gate: None,
            deaf: None,
            path: None,
            phy: cfg.phy.map(|c| {
                PhyLayer::new(
                    c,
                    WaterConfig::default(),
                    match cfg.propagation {
                        super::config::Propagation::Range { range_m, .. } => Some(range_m),
                        _ => None,
                    },
                )
            }),
            bitrate_bps: cfg.bitrate_bps,
            power: cfg.power,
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

    /// This link on a TDMA pair: its transmissions start only where `gate` lets them (see
    /// [`medium`](super::medium)). Build the gate with this link's
    /// [`reception_tail`](Self::reception_tail).
    pub fn with_tdma(mut self, gate: SlotGate) -> Self {
        self.gate = Some(gate);
        self
    }

    /// This link on an ALOHA pair: a delivery's fate waits until the receiving modem's
    /// transmissions up to its arrival are known
    /// ([`peer_transmissions`](Self::peer_transmissions)), and a reception that overlaps one
    /// is lost as [`LossCause::Deaf`].
    pub fn with_deafness(mut self) -> Self {
        self.deaf = Some(Deafness::default());
        self
    }

    /// This link with its delay from the modems' geometry ([`Path`]): each message's
    /// flight is solved from the station and the vehicle's track, fed by
    /// [`observe`](Self::observe). The configured propagation (the design range) still
    /// sizes TDMA slots ([`reception_tail`](Self::reception_tail)).
    pub fn with_path(mut self, path: Path) -> Self {
        self.path = Some(path);
        self
    }

    /// This link in `water` (its ambient noise and spreading; the default is
    /// [`WaterConfig::default`]). Does nothing without a physical layer.
    pub fn with_water(mut self, water: WaterConfig) -> Self {
        if let Some(p) = self.phy.take() {
            self.phy = Some(PhyLayer::new(p.cfg, water, p.fixed_range_m));
        }
        self
    }

    /// True if the delay comes from the geometry.
    pub fn has_path(&self) -> bool {
        self.path.is_some()
    }

    /// A point of the vehicle's track, for a link with a [`Path`] (ignored otherwise).
    /// Give every point at or before a time before advancing the link to that time.
    pub fn observe(&mut self, p: TrackPoint) -> Result<(), ChannelError> {
        match &mut self.path {
            Some(path) => path.push(p),
            None => Ok(()),
        }
    }

    /// How long after a transmission ends its reception may still go on: the propagation
    /// delay (with a [`Path`], the design range's) plus the jitter bound.
    pub fn reception_tail(&self) -> SimTime {
        self.prop + SimTime::from_nanos(self.jitter_max_ns)
    }

    /// Whether a message of `payload_bytes` fits the TDMA slot of this link (always true
    /// off TDMA).
    pub fn fits_slot(&self, payload_bytes: usize) -> bool {
        match &self.gate {
            None => true,
            Some(g) => g
                .next_start(SimTime::ZERO, self.airtime(payload_bytes))
                .is_some(),
        }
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

    /// The strict bound a sender announces after handing the link every offer up to
    /// `last_offer` (`None`: none yet) and taking every outcome decided by then: every
    /// message still to be handed out as delivered arrives at or after it.
    ///
    /// Off a pair this is [`cosim::known_before`](crate::cosim::known_before) with the
    /// [`lookahead`](Self::lookahead). Under TDMA a transmission can only start in the
    /// link's next slot window, which pushes the bound out to that window; on an ALOHA pair
    /// it is also at most the arrival of any delivery still waiting for the peer's
    /// transmissions.
    pub fn known_before(&self, last_offer: Option<SimTime>) -> SimTime {
        let earliest_start = match last_offer {
            None => SimTime::ZERO,
            Some(t) => t.saturating_add(SimTime::from_nanos(1)),
        };
        let (_, min_ns) = self.frame(0);
        let min_air = SimTime::from_nanos(min_ns);
        let start = match &self.gate {
            None => Some(earliest_start),
            Some(g) => g.next_start(earliest_start, min_air),
        };
        let mut bound = match (start, &self.path) {
            (Some(s), None) => s.saturating_add(min_air).saturating_add(self.prop),
            (Some(s), Some(path)) => path.min_arrival(s, s.saturating_add(min_air)),
            (None, _) => SimTime::MAX,
        };
        if let Some(d) = &self.deaf {
            for (o, _) in &d.held {
                if let Fate::Delivered { at } = o.fate {
                    bound = bound.min(at);
                }
            }
        }
        bound
    }

    /// When the next queued transmission will start, if any message is waiting.
    pub fn next_event_time(&self) -> Option<SimTime> {
        self.queue.front().map(|m| self.start_of(m))
    }

    /// When `m`, at the head of the queue, may start: once the channel is free and, under
    /// TDMA, in a slot it fits (`SimTime::MAX` if it fits none; validation prevents that).
    fn start_of(&self, m: &Pending) -> SimTime {
        let ready = self.busy_until.max(m.offered_at);
        match &self.gate {
            None => ready,
            Some(g) => g
                .next_start(ready, self.airtime(m.payload_bytes))
                .unwrap_or(SimTime::MAX),
        }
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
        if self.queue.is_empty() && self.start_of(&msg) == t {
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
        let resolved = self
            .deaf
            .as_mut()
            .map(|d| std::mem::take(&mut d.resolved))
            .unwrap_or_default();
        resolved
            .into_iter()
            .chain(self.decided.drain(..k).map(|(_, o)| o))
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
            self.decided
                .push_back((t_end, Outcome::untransmitted(&m, Fate::Unsent)));
        }
        // Deliveries still waiting for the peer's transmissions are decided on what is
        // known: the peer has stopped, so nothing it did not report can overlap them.
        if let Some(mut d) = self.deaf.take() {
            d.peer_known_until = SimTime::MAX;
            self.resolve(&mut d);
            for o in d.resolved.drain(..) {
                self.decided.push_back((t_end, o));
            }
            self.deaf = Some(d);
        }
        self.stats.in_flight = self.arrivals.iter().filter(|a| **a > t_end).count() as u64;
        self.arrivals.clear();
        self.finished = true;
        Ok(self.decided.drain(..).map(|(_, o)| o))
    }

    /// Starts, in order, every queued transmission whose start time is at or before `t`,
    /// then forgets the track points no later transmission needs.
    fn start_due(&mut self, t: SimTime) {
        self.start_due_queue(t);
        if let Some(path) = &mut self.path {
            path.forget_before(self.now);
        }
    }

    fn start_due_queue(&mut self, t: SimTime) {
        while let Some(head) = self.queue.front() {
            let start = self.start_of(head);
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
        self.decided
            .push_back((t, Outcome::untransmitted(&m, Fate::QueueDropped(cause))));
    }

    /// Puts `m` on the air at `start` and decides its fate (on an ALOHA pair a delivery
    /// may wait for the peer's transmissions).
    fn transmit(&mut self, m: Pending, start: SimTime) {
        let shape = self.shape(m.payload_bytes);
        let end = start + shape.airtime;
        let mut outcome_path = None;
        self.busy_until = end;
        self.stats
            .record_transmission(start, end, &shape, m.payload_bytes);
        if let Some(d) = &mut self.deaf {
            d.unreported.push([start.as_nanos(), end.as_nanos()]);
        }

        let flight = self.path.as_ref().map(|p| p.flight(start, end));
        let range = flight.map(|f| (f.range_m, f.path_m)).or_else(|| {
            self.phy
                .as_ref()
                .and_then(|p| p.fixed_range_m.map(|r| (r, r)))
        });
        let mut cause = None;
        if let Some((range_m, path_m)) = range {
            let phy = match self.phy {
                Some(layer) => {
                    let rec = self.phy_draws(&layer, path_m, &shape);
                    if rec.lost {
                        cause = Some(LossCause::Snr);
                    }
                    Some(rec.record)
                }
                None => None,
            };
            outcome_path = Some(PathRecord { range_m, phy });
        }
        if !self.loss.is_none() {
            for _ in 0..shape.packets {
                if let Some(c) = self.loss.packet(&mut self.rng) {
                    cause.get_or_insert(c);
                }
            }
        }
        let mut outcome = Outcome {
            id: m.id,
            offered_at: m.offered_at,
            tx_start: Some(start),
            tx_end: Some(end),
            payload_bytes: m.payload_bytes,
            air_bits: shape.air_bits,
            fate: Fate::Unsent,
            path: outcome_path,
        };
        self.stats.record_path(
            outcome_path.map(|p| p.range_m),
            outcome_path.and_then(|p| p.phy.map(|x| x.sinr_db)),
        );
        match cause {
            Some(c) => {
                self.stats.lost.add(c);
                outcome.fate = Fate::Lost(c);
            }
            None => {
                // The jitter is drawn for every message the channel does not lose, so the
                // random stream never depends on the peer's transmissions.
                let jitter = if self.jitter_max_ns > 0 {
                    self.rng.random_range(0..=self.jitter_max_ns)
                } else {
                    0
                };
                let prop = match &flight {
                    None => self.prop,
                    Some(f) => f.delay,
                };
                let at = end + prop + SimTime::from_nanos(jitter);
                if let Some(g) = &self.gate {
                    if self.path.is_some() && at > g.slot_end(start) {
                        self.stats.slot_overruns += 1;
                    }
                }
                outcome.fate = Fate::Delivered { at };
                if let Some(mut d) = self.deaf.take() {
                    d.held.push((outcome, shape.airtime));
                    self.resolve(&mut d);
                    let now: Vec<Outcome> = d.resolved.drain(..).collect();
                    self.deaf = Some(d);
                    for o in now {
                        self.decided.push_back((start, o));
                    }
                    return;
                }
                self.deliver(at, m.offered_at);
            }
        }
        self.decided.push_back((start, outcome));
    }

    /// The physical layer's draws for one message over `path_m`: per packet, a fading draw
    /// (Rayleigh only) then one uniform against the packet's PER. Every packet draws, lost
    /// or not, so the random stream does not depend on the SNR (a sweep over range sees
    /// the same draws at every range).
    fn phy_draws(&mut self, layer: &PhyLayer, path_m: f64, shape: &Shape) -> PhyDraw {
        let tl = phy::transmission_loss_db(path_m, layer.cfg.carrier_khz, layer.water.spreading_k);
        let rl_db = layer.cfg.source_level_db - tl;
        let snr_db = rl_db - layer.noise_db;
        let full_bits = if shape.packets > 1 {
            self.full_frame.0
        } else {
            0
        };
        let last_bits = shape.air_bits - full_bits * (shape.packets - 1);
        let (mut worst, mut survive, mut lost) = (f64::INFINITY, 1.0, false);
        for k in 0..shape.packets {
            let bits = if k + 1 == shape.packets {
                last_bits
            } else {
                full_bits
            };
            let sinr = match layer.cfg.fading {
                phy::Fading::None => snr_db,
                phy::Fading::Rayleigh => snr_db + phy::rayleigh_gain_db(self.rng.random::<f64>()),
            };
            let per = phy::per(
                &layer.cfg.error,
                sinr,
                layer.cfg.bandwidth_hz(),
                self.bitrate_bps,
                bits,
            );
            if self.rng.random::<f64>() < per {
                lost = true;
            }
            worst = worst.min(sinr);
            survive *= 1.0 - per;
        }
        PhyDraw {
            record: PhyRecord {
                rl_db,
                noise_db: layer.noise_db,
                sinr_db: worst,
                per: 1.0 - survive,
            },
            lost,
        }
    }

    /// Counts a delivery arriving at `at` of a message offered at `offered_at`.
    fn deliver(&mut self, at: SimTime, offered_at: SimTime) {
        self.stats.record_delivery(at - offered_at);
        if at > self.now {
            self.arrivals.push_back(at);
        }
    }

    /// Decides every held delivery whose arrival the peer's known transmissions cover,
    /// into `d.resolved`, in hold order.
    fn resolve(&mut self, d: &mut Deafness) {
        let mut keep = Vec::with_capacity(d.held.len());
        for (mut o, airtime) in std::mem::take(&mut d.held) {
            let Fate::Delivered { at } = o.fate else {
                continue;
            };
            if at > d.peer_known_until {
                keep.push((o, airtime));
                continue;
            }
            // The peer's transmissions never overlap, so the one starting last before
            // the arrival is the only candidate.
            let rx_start = at.saturating_sub(airtime);
            let deaf = d
                .peer_tx
                .range(..at)
                .next_back()
                .is_some_and(|(_, end)| *end > rx_start);
            if deaf {
                self.stats.lost.add(LossCause::Deaf);
                self.stats.deaf_airtime += airtime;
                o.fate = Fate::Lost(LossCause::Deaf);
            } else {
                self.deliver(at, o.offered_at);
            }
            d.resolved.push_back(o);
        }
        d.held = keep;
        // Peer transmissions that end before any reception still to be checked can go:
        // receptions of held deliveries, and of transmissions yet to start (at or after
        // the queue head's start, or now).
        let next_own_start = self
            .queue
            .front()
            .map_or(self.now, |m| self.start_of(m))
            .min(self.now);
        let horizon = d
            .held
            .iter()
            .filter_map(|(o, air)| match o.fate {
                Fate::Delivered { at } => Some(at.saturating_sub(*air)),
                _ => None,
            })
            .fold(
                // With a path no propagation is credited: its lower bound needs the track.
                next_own_start.saturating_add(if self.path.is_some() {
                    SimTime::ZERO
                } else {
                    self.prop
                }),
                SimTime::min,
            );
        while let Some((&s, &e)) = d.peer_tx.first_key_value() {
            if e > horizon {
                break;
            }
            d.peer_tx.remove(&s);
        }
    }

    /// On an ALOHA pair: the receiving modem's side reports its transmissions
    /// ([`TxReport`]). Decides the held deliveries the report covers; they are handed out
    /// by the next [`advance`](Self::advance). Off an ALOHA pair this does nothing.
    pub fn peer_transmissions(&mut self, report: &TxReport) {
        let Some(mut d) = self.deaf.take() else {
            return;
        };
        for [s, e] in &report.intervals {
            d.peer_tx
                .insert(SimTime::from_nanos(*s), SimTime::from_nanos(*e));
        }
        d.peer_known_until = d.peer_known_until.max(SimTime::from_nanos(report.until_ns));
        self.resolve(&mut d);
        self.deaf = Some(d);
    }

    /// On an ALOHA pair: this modem's transmissions for the peer, after the sender has
    /// offered everything up to (excluding) `until`: starts every queued transmission due
    /// before `until` (no later offer can change them) and reports each transmission not
    /// reported before. Off an ALOHA pair: an empty report.
    pub fn tx_report(&mut self, until: SimTime) -> TxReport {
        if self.deaf.is_none() {
            return TxReport::default();
        }
        if until > SimTime::ZERO {
            self.start_due(until - SimTime::from_nanos(1));
        }
        let intervals = self
            .deaf
            .as_mut()
            .map(|d| std::mem::take(&mut d.unreported))
            .unwrap_or_default();
        TxReport {
            intervals,
            until_ns: until.as_nanos(),
        }
    }

    /// The modem's power figures, if the link config gives them.
    pub fn power(&self) -> Option<ModemPower> {
        self.power
    }

    /// The report for a run of `duration`: [`LinkStats::summary`] with the energy the
    /// modems spent, if the link has power figures.
    pub fn report(&self, duration: SimTime) -> LinkReport {
        self.stats.summary_with_power(duration, self.power.as_ref())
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
