//! The fleet's medium: the one place where every link message of a fleet passes and its
//! fate is decided once (issue 19, a pure core not yet wired into the co-simulation).
//!
//! A [`FleetMedium`] holds a [`Water`] (N modems at fixed positions, the station modem 0), a
//! MAC ([`FleetMac`]) that says when each modem transmits, the modems' framing
//! ([`FrameTiming`]) and one seeded random stream. Endpoints offer messages to their modem
//! ([`FleetMedium::offer`]) and receive what the medium delivers
//! ([`FleetMedium::advance`]); they hold no channel model. The chain for one message:
//!
//! 1. **Offer.** `offer(modem, t, id, bytes, to)` hands a message to `modem`'s queue at `t`,
//!    for one modem or for all ([`Destination`]). Offers are kept by `(t, modem, id)` until
//!    the medium reaches `t`, so the order in which they are handed over does not matter.
//! 2. **Queue.** Each modem has one FIFO queue of messages not yet on the water, at most
//!    [`queue_capacity`](FleetMedium::queue_capacity) of them
//!    ([`DEFAULT_QUEUE_CAPACITY`]; [`FleetMedium::with_queue_capacity`]) counted after the
//!    transmissions that start at that instant: an offer that finds the queue full is
//!    dropped (tail drop, as ns-3's `DropTail` queue), and every addressed receiver gets a
//!    [`DeliveryFate::Dropped`]. A capacity of 0 sends a message only if it can start at its
//!    offer instant: under ALOHA that is ns-3's `UanMacAloha`, which has no queue and sends
//!    a packet only if its PHY is not transmitting (`Enqueue`: `!m_phy->IsStateTx()`),
//!    dropping it otherwise.
//! 3. **MAC.** Each transmission carries one message, its whole on-air shape (fragments,
//!    framing, padding and guard of [`FrameTiming::shape`], as the single link sends it):
//!    - [`FleetMac::Aloha`]: pure ALOHA (ns-3's `UanMacAloha`), the head of the queue starts
//!      as soon as the modem's transmitter is idle; no carrier sense, no acknowledgement,
//!      no retry;
//!    - [`FleetMac::Tdma`]: [`FleetTdma`], the head starts at the first start of the modem's
//!      own slot at or after it is ready, one message a slot. A message whose airtime plus
//!      the longest delay between two modems exceeds the slot is refused at its offer: it
//!      would reach some modem during the next slot;
//!    - [`FleetMac::Polling`]: [`StationPolling`], the station polls each vehicle in turn,
//!      and every exchange puts a poll (the station's frame, of the timing's poll airtime)
//!      and a reply (the vehicle's, of its reply airtime) on the water, each carrying at
//!      most one message, or none: the poll of vehicle `v` carries the station's oldest
//!      message for `v` or for all (or, [`FleetMedium::with_polls_carrying_any`], else its
//!      oldest for another), the reply of `v` the head of `v`'s queue. The station
//!      polls the next vehicle when it has heard the reply (its fate at the station,
//!      [`StationPolling::after`]), else at the timeout. A message larger than its frame is
//!      refused at its offer, as is one of a vehicle that is not polled or for one.
//!
//!    A message offered at `t` may go in a transmission that starts at `t` (a TDMA slot or a
//!    poll that starts at its offer instant carries it).
//! 4. **Water.** Each transmission reaches every other modem after its delay, and
//!    [`Water`] decides each reception of it: [`Reception::Received`], a
//!    [`Reception::Collision`] (the capture-free rule), [`Reception::Deaf`] (the receiver
//!    was transmitting) or [`Reception::Lost`] (the SINR rule: its PER against a uniform
//!    draw, as ns-3's `UanPhyGen::RxEndEvent`). The draws are the medium's: when a
//!    transmission is put on the water, one `u ∈ [0, 1)` is drawn for every other modem in
//!    modem order, from one `ChaCha8Rng` seeded with the medium's seed (as
//!    [`AcousticLink`] seeds its own). Transmissions are put on the water in the order of
//!    their starts (then modem), so the draws, like the fates, do not depend on how the
//!    caller steps the medium.
//! 5. **Delivery.** A message's fate at each addressed receiver (the one modem, or every
//!    other modem for a broadcast) is returned once, by the first
//!    [`advance`](FleetMedium::advance) after which it is final: [`Water::final_at`] with,
//!    for every modem, the earliest start of a transmission it has not yet put on the water
//!    (from its queue, the offers it may still make and the MAC). A batch is sorted by
//!    arrival (the last bit at the receiver; for a dropped message, the drop instant), then
//!    receiver, then message id, then sender. Across batches each receiver's deliveries
//!    come in arrival order too: a reception that ends before a final one at the same
//!    receiver is final as well, or not yet on the water and then ends later.
//!
//! Under polling the station decides whether it heard a reply as soon as the reply is on
//! the water: nothing else is sent until the next poll, which starts after the reply's last
//! bit has reached the station, so that fate is already final. Polls and replies are
//! decided by the SINR rule on their airtime × the water's bit rate in bits
//! ([`Water::transmit`]); ALOHA and TDMA frames on their message's bits. The water's bit
//! rate (for Eb/N0) is its own: the medium cannot check that it is the framing's.
//!
//! **Conservative time.** `advance(until, known_until)` puts on the water every
//! transmission that starts before `until`, so every offer with `t < until` must have been
//! handed over before it. `known_until[m] ≥ until` is a promise that modem `m` offers
//! nothing more before `known_until[m]`; a later offer that breaks it is refused. Deliveries
//! become final as soon as the promises allow, never earlier: advancing in small steps or in
//! one step gives the same deliveries.
//!
//! **Counters** ([`FleetMedium::report`], a [`Report`] for a summary): per modem the
//! messages offered, dropped and sent, the frames (transmissions, empty polls and replies
//! included), their airtime, bits and transmit energy; per receiver the fates of the
//! messages addressed to it; the channel's utilisation (the time some modem transmits, over
//! the elapsed time) and load (the sum of all airtime over the elapsed time, above 1 when
//! ALOHA frames overlap).
//!
//! ```
//! use murmur_common::channel::fleet::{DeliveryFate, Destination, FleetMac, FleetMedium, FrameTiming};
//! use murmur_common::channel::water::Water;
//! use murmur_common::SimTime;
//!
//! // A station and two vehicles 1.5 km from it (1 s of flight), under pure ALOHA.
//! let w = Water::new(&[[0.0, 0.0, 0.0], [1500.0, 0.0, 0.0], [0.0, 1500.0, 0.0]], 1500.0)?;
//! let frame = FrameTiming::preset("whoi-psk5000")?; // one 256-byte frame: 0.4096 s
//! let mut medium = FleetMedium::new(w, FleetMac::Aloha, frame, 42)?;
//! let ms = SimTime::from_millis;
//! medium.offer(1, ms(0), 7, 40, Destination::Modem(0))?;
//! medium.offer(2, ms(300), 7, 40, Destination::Modem(0))?;
//! // Not final yet: vehicle 2 might still send over vehicle 1's frame.
//! assert!(medium.advance(ms(200), &[ms(200); 3])?.is_empty());
//! let out = medium.advance(ms(5000), &[ms(5000); 3])?;
//! // Both reach the station 1 s after they start, and overlap there.
//! assert_eq!(out.len(), 2);
//! assert!(out.iter().all(|d| d.to == 0 && d.fate == DeliveryFate::Collision));
//! assert_eq!((out[0].from, out[0].at), (1, SimTime::from_nanos(1_409_600_000)));
//! assert_eq!(medium.report().fates.collisions, 2);
//! # Ok::<(), murmur_common::channel::ChannelError>(())
//! ```

use super::config::{Jitter, LinkConfig, LossModel, ModemPower};
use super::link::{AcousticLink, Shape};
use super::polling::{PollSlot, StationPolling, STATION};
use super::schedule::FleetTdma;
use super::water::{Reception, ReceptionRule, Water};
use super::{preset, ChannelError};
use crate::time::SimTime;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::{BTreeMap, HashSet, VecDeque};

/// Messages a modem's queue holds by default besides the one it is sending: 8, a few
/// seconds of `whoi-psk5000` frames (3.3 s of 0.41 s frames).
pub const DEFAULT_QUEUE_CAPACITY: usize = 8;

fn invalid(
    field: impl Into<String>,
    expected: impl Into<String>,
    got: impl ToString,
) -> ChannelError {
    ChannelError::InvalidField {
        field: field.into(),
        expected: expected.into(),
        got: got.to_string(),
    }
}

/// The modems' framing: a message's airtime and bits from its payload bytes, as the single
/// link computes them ([`AcousticLink::shape`]: bytes plus header, padded to the smallest
/// frame, split into packets of at most the largest payload, at the bit rate, plus the
/// guard per packet). Built from a [`LinkConfig`] or a preset; `whoi-psk5000` gives one
/// 256-byte frame, 2048 bits and 0.4096 s, for any message up to 256 bytes.
///
/// Only the framing fields and the power of the config are used: the water decides the
/// delay and the losses, the medium queues. So a config with a loss model or jitter is
/// refused (naming `loss` or `jitter`) rather than silently ignored, and one without a bit
/// rate (`bitrate_bps`: a shared medium needs airtime).
#[derive(Debug, Clone)]
pub struct FrameTiming {
    /// Used for [`AcousticLink::shape`] only (no draw, no queue).
    link: AcousticLink,
    bitrate_bps: f64,
    power: Option<ModemPower>,
}

impl FrameTiming {
    /// The framing of `cfg` (see the type's docs for what is refused).
    pub fn from_link(cfg: &LinkConfig) -> Result<Self, ChannelError> {
        let link = AcousticLink::new(cfg, 0)?;
        let Some(bitrate_bps) = cfg.bitrate_bps else {
            return Err(invalid(
                "bitrate_bps",
                "must be set: frames on a shared medium need airtime",
                "none (unlimited)",
            ));
        };
        if cfg.loss != LossModel::None {
            return Err(invalid(
                "loss",
                "must be none: the fleet's water decides the losses",
                format!("{:?}", cfg.loss),
            ));
        }
        if cfg.jitter != Jitter::None {
            return Err(invalid(
                "jitter",
                "must be none: the fleet's water decides the delays",
                format!("{:?}", cfg.jitter),
            ));
        }
        Ok(Self {
            link,
            bitrate_bps,
            power: cfg.power,
        })
    }

    /// The framing of the preset `name` ([`preset`]).
    pub fn preset(name: &str) -> Result<Self, ChannelError> {
        Self::from_link(&preset(name)?)
    }

    /// The on-air shape of a message of `bytes`.
    pub fn shape(&self, bytes: usize) -> Shape {
        self.link.shape(bytes)
    }

    /// The airtime of a message of `bytes`.
    pub fn airtime(&self, bytes: usize) -> SimTime {
        self.shape(bytes).airtime
    }

    /// The bit rate, bit/s.
    pub fn bitrate_bps(&self) -> f64 {
        self.bitrate_bps
    }

    /// The modems' power, if the config gives one (for the transmit energy).
    pub fn power(&self) -> Option<ModemPower> {
        self.power
    }
}

/// When each modem may transmit (module docs).
#[derive(Debug, Clone)]
pub enum FleetMac {
    /// Slots in a fixed order, one per modem per cycle unless the order gives more.
    Tdma(FleetTdma),
    /// Pure ALOHA: send when the transmitter is idle.
    Aloha,
    /// The station (modem 0) polls each vehicle in turn.
    Polling(StationPolling),
}

impl FleetMac {
    /// TDMA over `water` for messages of up to `max_bytes` in `frame`: slots derived from
    /// the geometry ([`FleetTdma::derived`], rounded up to `sample`) or, with `slot_s`,
    /// given ([`FleetTdma::given`], whose refusal names `mac.slot_s`: a schedule that
    /// cannot fit the fleet). `max_bytes` 0 is refused.
    pub fn tdma(
        water: &Water,
        frame: &FrameTiming,
        max_bytes: usize,
        guard: SimTime,
        sample: SimTime,
        slot_s: Option<f64>,
    ) -> Result<Self, ChannelError> {
        if max_bytes == 0 {
            return Err(invalid("max_bytes", "must be ≥ 1", 0));
        }
        let air = frame.airtime(max_bytes);
        Ok(FleetMac::Tdma(match slot_s {
            None => FleetTdma::derived(water, air, guard, sample),
            Some(s) => FleetTdma::given(water, air, guard, s, "mac.slot_s")?,
        }))
    }
}

/// Who a message is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Destination {
    /// One modem.
    Modem(usize),
    /// Every other modem.
    Broadcast,
}

/// What became of a message at one addressed receiver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum DeliveryFate {
    /// Received whole.
    Received,
    /// Another modem's frame overlapped it there (the capture-free rule).
    Collision,
    /// The receiver was transmitting during it.
    Deaf,
    /// Its SINR lost it (the SINR rule's PER draw).
    Lost,
    /// Its sender's queue was full: never sent.
    Dropped,
}

impl From<Reception> for DeliveryFate {
    fn from(r: Reception) -> Self {
        match r {
            Reception::Received => DeliveryFate::Received,
            Reception::Collision => DeliveryFate::Collision,
            Reception::Deaf => DeliveryFate::Deaf,
            Reception::Lost => DeliveryFate::Lost,
        }
    }
}

/// One message's fate at one receiver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Delivery {
    /// The sender's id for the message.
    pub message_id: u64,
    /// The sending modem.
    pub from: usize,
    /// The receiving modem.
    pub to: usize,
    /// True if the message was for every other modem.
    pub broadcast: bool,
    /// Payload bytes.
    pub bytes: usize,
    /// When it was offered.
    pub offered_at: SimTime,
    /// The transmission that carried it, `[start, end)` at the sender; `None` if dropped.
    pub sent: Option<(SimTime, SimTime)>,
    /// Its last bit at the receiver (arrived or not); for a dropped message, the instant it
    /// was dropped.
    pub at: SimTime,
    /// What became of it.
    pub fate: DeliveryFate,
}

impl Delivery {
    fn key(&self) -> (SimTime, usize, u64, usize) {
        (self.at, self.to, self.message_id, self.from)
    }
}

/// Counts of fates.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct FateCounts {
    /// Received whole.
    pub received: u64,
    /// Lost to a collision.
    pub collisions: u64,
    /// Lost to the receiver's own transmission.
    pub deaf: u64,
    /// Lost to the SINR.
    pub lost: u64,
    /// Dropped from the sender's full queue.
    pub dropped: u64,
}

impl FateCounts {
    fn add(&mut self, f: DeliveryFate) {
        match f {
            DeliveryFate::Received => self.received += 1,
            DeliveryFate::Collision => self.collisions += 1,
            DeliveryFate::Deaf => self.deaf += 1,
            DeliveryFate::Lost => self.lost += 1,
            DeliveryFate::Dropped => self.dropped += 1,
        }
    }

    fn merge(&mut self, o: &FateCounts) {
        self.received += o.received;
        self.collisions += o.collisions;
        self.deaf += o.deaf;
        self.lost += o.lost;
        self.dropped += o.dropped;
    }

    /// All fates counted.
    pub fn total(&self) -> u64 {
        self.received + self.collisions + self.deaf + self.lost + self.dropped
    }
}

/// One modem's counts ([`Report::modems`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModemReport {
    /// The modem's index.
    pub modem: usize,
    /// Messages offered to it.
    pub offered: u64,
    /// Of those, dropped from its full queue.
    pub dropped: u64,
    /// Of those, put on the water.
    pub messages_sent: u64,
    /// Transmissions (under polling, polls and replies without a message too).
    pub frames: u64,
    /// Their airtime, s.
    pub airtime_s: f64,
    /// Their bits on the air.
    pub bits: u64,
    /// Airtime over the elapsed time.
    pub airtime_share: f64,
    /// Transmit energy, J: the power's `tx_w` × airtime (`None` without a power).
    pub tx_energy_j: Option<f64>,
    /// The fates of the messages addressed to this modem.
    pub heard: FateCounts,
}

/// The channel over a run ([`FleetMedium::report`]), for a summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// `tdma`, `aloha` or `polling`.
    pub mac: String,
    /// `capture-free` or `sinr`.
    pub rule: String,
    /// The medium's time, s.
    pub elapsed_s: f64,
    /// The time during which at least one modem transmits, over the elapsed time (≤ 1).
    pub utilisation: f64,
    /// All modems' airtime over the elapsed time (above 1 when frames overlap).
    pub load: f64,
    /// The queue bound of every modem.
    pub queue_capacity: usize,
    /// Per modem.
    pub modems: Vec<ModemReport>,
    /// The fates at all receivers.
    pub fates: FateCounts,
}

#[derive(Debug, Clone, Copy)]
struct Queued {
    id: u64,
    offered_at: SimTime,
    bytes: usize,
    to: Destination,
}

/// A fate waiting to be final.
#[derive(Debug, Clone, Copy)]
struct Awaiting {
    k: usize,
    from: usize,
    to: usize,
    msg: Queued,
    u: f64,
}

#[derive(Debug, Clone, Copy, Default)]
struct TxCounts {
    offered: u64,
    dropped: u64,
    sent: u64,
    frames: u64,
    airtime: SimTime,
    bits: u64,
}

#[derive(Debug, Clone)]
struct Poll {
    polling: StationPolling,
    /// The current exchange: its index in the round and its times.
    i: usize,
    slot: PollSlot,
    /// Whether its poll is on the water (its reply is then due).
    poll_sent: bool,
    /// A poll with no message for its vehicle carries the station's oldest for another
    /// ([`FleetMedium::with_polls_carrying_any`]).
    carry_any: bool,
}

#[derive(Debug, Clone)]
enum Mac {
    Tdma(FleetTdma),
    Aloha,
    Polling(Box<Poll>),
}

impl Mac {
    fn name(&self) -> &'static str {
        match self {
            Mac::Tdma(_) => "tdma",
            Mac::Aloha => "aloha",
            Mac::Polling(_) => "polling",
        }
    }
}

/// The fleet's medium (module docs).
#[derive(Debug, Clone)]
pub struct FleetMedium {
    water: Water,
    mac: Mac,
    frame: FrameTiming,
    rng: ChaCha8Rng,
    capacity: usize,
    /// Every transmission starting before `now` is on the water.
    now: SimTime,
    /// Per modem, the latest `known_until` promised.
    promised: Vec<SimTime>,
    /// Offers not yet reached, by (t, modem, id).
    pending: BTreeMap<(SimTime, usize, u64), (usize, Destination)>,
    /// (modem, id) of every offer.
    seen: HashSet<(usize, u64)>,
    queues: Vec<VecDeque<Queued>>,
    busy_until: Vec<SimTime>,
    awaiting: Vec<Awaiting>,
    /// Decided (dropped), returned by the next advance.
    decided: Vec<Delivery>,
    tx: Vec<TxCounts>,
    heard: Vec<FateCounts>,
    /// The union of all transmissions' intervals: its measure and its end.
    union_busy: SimTime,
    union_end: SimTime,
    /// Per modem, the earliest start of a transmission not yet on the water, as of the
    /// last advance.
    horizons: Vec<SimTime>,
}

impl FleetMedium {
    /// The medium of `water` under `mac` with `frame`, its draws seeded with `seed`.
    ///
    /// Refused naming the field: a TDMA schedule for another number of modems than the
    /// water's, or whose slot cannot hold the smallest frame and the longest delay
    /// (`mac.tdma`, "a TDMA schedule that cannot fit the fleet"); a polling built on
    /// another water (its exchanges differ from this water's delays: `mac.polling`), or
    /// whose poll or reply airtime cannot hold the smallest frame
    /// (`mac.polling.poll_airtime`, `mac.polling.reply_airtime`).
    pub fn new(
        water: Water,
        mac: FleetMac,
        frame: FrameTiming,
        seed: u64,
    ) -> Result<Self, ChannelError> {
        let n = water.modems();
        let longest_delay = water.longest_delay();
        let smallest = frame.airtime(1);
        let mac = match mac {
            FleetMac::Aloha => Mac::Aloha,
            FleetMac::Tdma(s) => {
                if let Some(why) = s.misfit(n) {
                    return Err(invalid(
                        "mac.tdma",
                        format!(
                            "{why}, of the fleet's {n} modems: a TDMA schedule that cannot fit the fleet"
                        ),
                        format!("slots owned by {:?}", s.order()),
                    ));
                }
                let need = smallest.saturating_add(longest_delay);
                if s.slot() < need {
                    return Err(invalid(
                        "mac.tdma.slot",
                        format!(
                            "must be ≥ {need}: the smallest frame {smallest} and the longest \
                             delay between two modems {longest_delay} (a TDMA schedule that \
                             cannot fit the fleet)"
                        ),
                        s.slot(),
                    ));
                }
                Mac::Tdma(s)
            }
            FleetMac::Polling(p) => {
                let timing = p.timing();
                let vehicles: Vec<usize> = p.slots().iter().map(|s| s.vehicle).collect();
                let here = StationPolling::new(&water, &vehicles, &timing, None)
                    .map_err(|e| invalid("mac.polling", "must be built on this water", e))?;
                // The exchanges' times (the timeout aside, which need not be derived).
                let times = |s: &PollSlot| {
                    (
                        s.vehicle,
                        s.poll_start,
                        s.poll_heard,
                        s.reply_start,
                        s.reply_heard,
                        s.next_poll,
                    )
                };
                if !here
                    .slots()
                    .iter()
                    .map(times)
                    .eq(p.slots().iter().map(times))
                {
                    return Err(invalid(
                        "mac.polling",
                        "must be built on this water: its exchanges differ from this \
                         water's delays",
                        format!("{} polled vehicles", vehicles.len()),
                    ));
                }
                for (field, air) in [
                    ("mac.polling.poll_airtime", timing.poll_airtime),
                    ("mac.polling.reply_airtime", timing.reply_airtime),
                ] {
                    if air < smallest {
                        return Err(invalid(
                            field,
                            format!("must hold the smallest frame, {smallest}"),
                            air,
                        ));
                    }
                }
                let Some(&slot) = p.slots().first() else {
                    return Err(invalid(
                        "mac.polling",
                        "must poll at least one vehicle",
                        "none",
                    ));
                };
                Mac::Polling(Box::new(Poll {
                    polling: p,
                    i: 0,
                    slot,
                    poll_sent: false,
                    carry_any: false,
                }))
            }
        };
        Ok(Self {
            water,
            mac,
            frame,
            rng: ChaCha8Rng::seed_from_u64(seed),
            capacity: DEFAULT_QUEUE_CAPACITY,
            now: SimTime::ZERO,
            promised: vec![SimTime::ZERO; n],
            pending: BTreeMap::new(),
            seen: HashSet::new(),
            queues: vec![VecDeque::new(); n],
            busy_until: vec![SimTime::ZERO; n],
            awaiting: Vec::new(),
            decided: Vec::new(),
            tx: vec![TxCounts::default(); n],
            heard: vec![FateCounts::default(); n],
            union_busy: SimTime::ZERO,
            union_end: SimTime::ZERO,
            horizons: vec![SimTime::ZERO; n],
        })
    }

    /// This medium with every modem's queue bounded at `capacity` waiting messages
    /// (module docs; 0: send only what can start at once).
    pub fn with_queue_capacity(mut self, capacity: usize) -> Self {
        self.capacity = capacity;
        self
    }

    /// Under polling, this medium with every poll that has no message for its own vehicle
    /// (nor for all) carrying the station's oldest message for another: the frame polls
    /// one vehicle and brings another its commands, as a station does that answers each
    /// reply in the poll that follows it (the fleet's run, `config::fleet_layout`). Every
    /// frame reaches every modem, so only the addressing changes; the fates are the
    /// water's. Other MACs are unchanged.
    pub fn with_polls_carrying_any(mut self) -> Self {
        if let Mac::Polling(p) = &mut self.mac {
            p.carry_any = true;
        }
        self
    }

    /// The queue bound.
    pub fn queue_capacity(&self) -> usize {
        self.capacity
    }

    /// The water, with every transmission so far.
    pub fn water(&self) -> &Water {
        &self.water
    }

    /// The framing.
    pub fn frame(&self) -> &FrameTiming {
        &self.frame
    }

    /// Every transmission starting before this is on the water.
    pub fn now(&self) -> SimTime {
        self.now
    }

    /// Messages waiting in `modem`'s queue (offers not yet reached excluded).
    pub fn queued(&self, modem: usize) -> usize {
        self.queues.get(modem).map_or(0, VecDeque::len)
    }

    /// Fates on the water not yet final.
    pub fn awaiting(&self) -> usize {
        self.awaiting.len()
    }

    /// Modem `modem` offers message `message_id` of `bytes` for `to` at `t`.
    ///
    /// Refused naming the field: `modem` not a modem of the water (or, under polling, a
    /// vehicle not polled); `to` not a modem, `modem` itself, or under polling a station
    /// message for a vehicle not polled; `bytes` 0 or too large for the MAC (a TDMA slot:
    /// airtime + the longest delay; a poll or reply frame); `message_id` already offered by
    /// this modem. A `t` before the medium's time or before what `modem` promised
    /// (`known_until`) is [`ChannelError::TimeWentBackwards`].
    pub fn offer(
        &mut self,
        modem: usize,
        t: SimTime,
        message_id: u64,
        bytes: usize,
        to: Destination,
    ) -> Result<(), ChannelError> {
        let n = self.water.modems();
        if modem >= n {
            return Err(invalid("modem", format!("must be below {n}"), modem));
        }
        if let Destination::Modem(j) = to {
            if j >= n {
                return Err(invalid("to", format!("must be below {n}"), j));
            }
            if j == modem {
                return Err(invalid(
                    "to",
                    format!("must differ from the sending modem {modem} (a message to itself)"),
                    j,
                ));
            }
        }
        if bytes == 0 {
            return Err(invalid("bytes", "must be ≥ 1", 0));
        }
        let air = self.frame.airtime(bytes);
        match &self.mac {
            Mac::Aloha => {}
            Mac::Tdma(s) => {
                let longest_delay = self.water.longest_delay();
                if air.saturating_add(longest_delay) > s.slot() {
                    return Err(invalid(
                        "bytes",
                        format!(
                            "must fit the TDMA slot {}: its airtime {air} and the longest \
                             delay between two modems {longest_delay} exceed it",
                            s.slot(),
                        ),
                        bytes,
                    ));
                }
            }
            Mac::Polling(p) => {
                let polled = |v: usize| p.polling.slots().iter().any(|s| s.vehicle == v);
                let (frame, limit) = if modem == STATION {
                    ("poll", p.polling.timing().poll_airtime)
                } else {
                    ("reply", p.polling.timing().reply_airtime)
                };
                if modem != STATION && !polled(modem) {
                    return Err(invalid(
                        "modem",
                        "must be the station or a polled vehicle",
                        modem,
                    ));
                }
                if let (STATION, Destination::Modem(v)) = (modem, to) {
                    if !polled(v) {
                        return Err(invalid(
                            "to",
                            "must be a polled vehicle (the station sends only in its polls)",
                            v,
                        ));
                    }
                }
                if air > limit {
                    return Err(invalid(
                        "bytes",
                        format!("must fit the {frame} frame {limit}: its airtime is {air}"),
                        bytes,
                    ));
                }
            }
        }
        if t < self.now {
            return Err(ChannelError::TimeWentBackwards { t, now: self.now });
        }
        if t < self.promised[modem] {
            return Err(ChannelError::TimeWentBackwards {
                t,
                now: self.promised[modem],
            });
        }
        if !self.seen.insert((modem, message_id)) {
            return Err(invalid(
                "message_id",
                format!("must be new for modem {modem}"),
                message_id,
            ));
        }
        self.pending.insert((t, modem, message_id), (bytes, to));
        Ok(())
    }

    /// Puts on the water every transmission that starts before `until` and returns every
    /// fate that has become final, sorted (module docs). `known_until[m]`, one per modem and
    /// each at least `until`, promises that modem `m` offers nothing more before it.
    /// Refused: `until` before the medium's time ([`ChannelError::TimeWentBackwards`]),
    /// `known_until` of the wrong length or below `until` (naming `known_until[m]`).
    pub fn advance(
        &mut self,
        until: SimTime,
        known_until: &[SimTime],
    ) -> Result<Vec<Delivery>, ChannelError> {
        let n = self.water.modems();
        if until < self.now {
            return Err(ChannelError::TimeWentBackwards {
                t: until,
                now: self.now,
            });
        }
        if known_until.len() != n {
            return Err(invalid(
                "known_until",
                format!("must have one time per modem ({n})"),
                format!("{} times", known_until.len()),
            ));
        }
        if let Some(m) = (0..n).find(|&m| known_until[m] < until) {
            return Err(invalid(
                format!("known_until[{m}]"),
                format!("must be ≥ until ({until})"),
                known_until[m],
            ));
        }
        loop {
            let t_offer = self.pending.keys().next().map(|k| k.0);
            let t_start = (0..n).filter_map(|m| self.next_start(m)).min();
            let Some(t) = [t_offer, t_start].into_iter().flatten().min() else {
                break;
            };
            if t >= until {
                break;
            }
            // Offers at t join their queues, in (modem, id) order...
            while let Some(entry) = self.pending.first_entry() {
                if entry.key().0 != t {
                    break;
                }
                let ((_, modem, id), (bytes, to)) = entry.remove_entry();
                self.tx[modem].offered += 1;
                self.queues[modem].push_back(Queued {
                    id,
                    offered_at: t,
                    bytes,
                    to,
                });
            }
            // ...the transmissions due at t start...
            for m in 0..n {
                if self.next_start(m) == Some(t) {
                    self.start(m, t)?;
                }
            }
            // ...and what is left beyond the bound is dropped: only offers of t can be.
            for m in 0..n {
                while self.queues[m].len() > self.capacity {
                    let Some(q) = self.queues[m].pop_back() else {
                        break;
                    };
                    debug_assert_eq!(q.offered_at, t);
                    self.drop_msg(m, q, t);
                }
            }
        }
        self.now = until;
        for (p, &k) in self.promised.iter_mut().zip(known_until) {
            *p = (*p).max(k);
        }
        let h = self.horizons(until);
        self.horizons.clone_from(&h);
        let mut out = std::mem::take(&mut self.decided);
        let mut keep = Vec::with_capacity(self.awaiting.len());
        for a in std::mem::take(&mut self.awaiting) {
            if self.water.final_at(a.k, a.to, &h) {
                let fate = DeliveryFate::from(self.water.fate_drawn(a.k, a.to, a.u));
                let t = self.water.transmissions()[a.k];
                self.heard[a.to].add(fate);
                out.push(Delivery {
                    message_id: a.msg.id,
                    from: a.from,
                    to: a.to,
                    broadcast: a.msg.to == Destination::Broadcast,
                    bytes: a.msg.bytes,
                    offered_at: a.msg.offered_at,
                    sent: Some((t.start, t.end)),
                    at: self.water.arrival(a.k, a.to).1,
                    fate,
                });
            } else {
                keep.push(a);
            }
        }
        self.awaiting = keep;
        out.sort_by_key(Delivery::key);
        Ok(out)
    }

    /// Every reception at modem `to` that [`advance`](Self::advance) has not returned yet
    /// ends (its last bit at `to`) at or after this: the earliest end of those on the water,
    /// and of any transmission not yet on it (from each other modem's horizon, its delay to
    /// `to` and the shortest frame). What a receiver needs to act on its deliveries up to
    /// an instant (a plant applying the commands that have arrived); a message dropped
    /// from a full queue is no reception and may be returned with an earlier instant.
    pub fn known_before(&self, to: usize) -> SimTime {
        let on_water = self
            .awaiting
            .iter()
            .filter(|a| a.to == to)
            .map(|a| self.water.arrival(a.k, to).1)
            .min();
        let shortest = self.frame.airtime(1);
        let to_come = (0..self.water.modems())
            .filter(|&m| m != to)
            .map(|m| {
                let h = self
                    .horizons
                    .get(m)
                    .copied()
                    .unwrap_or(self.now)
                    .max(self.now);
                h.saturating_add(self.water.delay(m, to))
                    .saturating_add(shortest)
            })
            .min();
        [on_water, to_come]
            .into_iter()
            .flatten()
            .min()
            .unwrap_or(SimTime::MAX)
    }

    /// The receivers a message of `from` for `to` is addressed to.
    fn receivers(&self, from: usize, to: Destination) -> Vec<usize> {
        match to {
            Destination::Modem(j) => vec![j],
            Destination::Broadcast => (0..self.water.modems()).filter(|&j| j != from).collect(),
        }
    }

    /// When modem `m` next starts a transmission, as far as its queue and the MAC say now.
    fn next_start(&self, m: usize) -> Option<SimTime> {
        let ready = |q: &Queued| q.offered_at.max(self.busy_until[m]);
        match &self.mac {
            Mac::Aloha => self.queues[m].front().map(ready),
            Mac::Tdma(s) => self.queues[m]
                .front()
                .map(|q| s.next_slot_start(m, ready(q))),
            Mac::Polling(p) => {
                if m == STATION {
                    (!p.poll_sent).then_some(p.slot.poll_start)
                } else {
                    (p.poll_sent && m == p.slot.vehicle).then_some(p.slot.reply_start)
                }
            }
        }
    }

    /// Per modem, the earliest start of a transmission not yet on the water, given the
    /// queues, the offers not yet reached, the promises and the MAC (each at least
    /// `until`).
    fn horizons(&self, until: SimTime) -> Vec<SimTime> {
        (0..self.water.modems())
            .map(|m| {
                let h = match &self.mac {
                    Mac::Polling(p) => {
                        let station = if p.poll_sent {
                            p.slot.next_poll.min(p.slot.timeout_at)
                        } else {
                            p.slot.poll_start
                        };
                        if m != STATION && p.poll_sent && m == p.slot.vehicle {
                            p.slot.reply_start
                        } else {
                            // A vehicle replies only after a poll.
                            station
                        }
                    }
                    Mac::Aloha | Mac::Tdma(_) => {
                        let offer = self
                            .pending
                            .keys()
                            .filter(|k| k.1 == m)
                            .map(|k| k.0)
                            .next()
                            .map_or(self.promised[m], |t| t.min(self.promised[m]));
                        let ready = offer.max(self.busy_until[m]);
                        let new = match &self.mac {
                            Mac::Tdma(s) => s.next_slot_start(m, ready),
                            _ => ready,
                        };
                        self.next_start(m).map_or(new, |s| s.min(new))
                    }
                };
                h.max(until)
            })
            .collect()
    }

    /// Modem `m` starts its due transmission at `t`.
    fn start(&mut self, m: usize, t: SimTime) -> Result<(), ChannelError> {
        let n = self.water.modems();
        // The bits for the counters: the message's shape, or under polling the frame's
        // airtime × the framing's bit rate (saturating, never wrapping).
        let bitrate_bps = self.frame.bitrate_bps;
        let frame_bits = |air: SimTime| (air.as_secs_f64() * bitrate_bps).round() as u64;
        let (k, msg, bits) = match &mut self.mac {
            Mac::Aloha | Mac::Tdma(_) => {
                let Some(q) = self.queues[m].pop_front() else {
                    return Ok(());
                };
                let shape = self.frame.shape(q.bytes);
                let k = self
                    .water
                    .transmit_bits(m, t, shape.airtime, shape.air_bits)?;
                (k, Some(q), shape.air_bits)
            }
            Mac::Polling(p) if m == STATION => {
                let v = p.slot.vehicle;
                let pick = self.queues[m]
                    .iter()
                    .position(|q| q.to == Destination::Modem(v) || q.to == Destination::Broadcast)
                    .or_else(|| (p.carry_any && !self.queues[m].is_empty()).then_some(0));
                let q = pick.and_then(|i| self.queues[m].remove(i));
                let air = p.polling.timing().poll_airtime;
                let k = self.water.transmit(m, t, air)?;
                p.poll_sent = true;
                (k, q, frame_bits(air))
            }
            Mac::Polling(p) => {
                let q = self.queues[m].pop_front();
                let air = p.polling.timing().reply_airtime;
                let k = self.water.transmit(m, t, air)?;
                (k, q, frame_bits(air))
            }
        };
        // One draw for every other modem, in modem order.
        let u: Vec<f64> = (0..n)
            .map(|j| {
                if j == m {
                    0.5
                } else {
                    self.rng.random::<f64>()
                }
            })
            .collect();
        let tx = self.water.transmissions()[k];
        self.record(m, tx.start, tx.end, bits);
        if let Some(q) = msg {
            self.tx[m].sent += 1;
            for j in self.receivers(m, q.to) {
                self.awaiting.push(Awaiting {
                    k,
                    from: m,
                    to: j,
                    msg: q,
                    u: u[j],
                });
            }
        }
        if let Mac::Polling(p) = &mut self.mac {
            if m != STATION {
                // The reply is on the water. Nothing else is until the next poll, which
                // starts after the reply's last bit has reached the station
                // (polling.rs), so its fate there is final now.
                let heard = self.water.fate_drawn(k, STATION, u[STATION]) == Reception::Received;
                let next = p.polling.after(&p.slot, heard);
                p.i = (p.i + 1) % p.polling.slots().len();
                if let Some(s) = p.polling.slot(p.i, next) {
                    p.slot = s;
                }
                p.poll_sent = false;
            }
        }
        Ok(())
    }

    fn record(&mut self, m: usize, start: SimTime, end: SimTime, bits: u64) {
        self.busy_until[m] = end;
        let c = &mut self.tx[m];
        c.frames += 1;
        c.airtime = c.airtime.saturating_add(end.saturating_sub(start));
        c.bits = c.bits.saturating_add(bits);
        // Starts come in order, so the union grows at its end only.
        let added = end.saturating_sub(start.max(self.union_end));
        self.union_busy = self.union_busy.saturating_add(added);
        self.union_end = self.union_end.max(end);
    }

    fn drop_msg(&mut self, m: usize, q: Queued, t: SimTime) {
        self.tx[m].dropped += 1;
        for j in self.receivers(m, q.to) {
            self.heard[j].add(DeliveryFate::Dropped);
            self.decided.push(Delivery {
                message_id: q.id,
                from: m,
                to: j,
                broadcast: q.to == Destination::Broadcast,
                bytes: q.bytes,
                offered_at: q.offered_at,
                sent: None,
                at: t,
                fate: DeliveryFate::Dropped,
            });
        }
    }

    /// The channel's counts so far (module docs), over the medium's time.
    pub fn report(&self) -> Report {
        let elapsed = self.now.as_secs_f64();
        let share = |x: SimTime| {
            if elapsed > 0.0 {
                x.as_secs_f64() / elapsed
            } else {
                0.0
            }
        };
        // Only the last stretch of the union can reach past `now`.
        let beyond = self.union_end.saturating_sub(self.now);
        let total_air = self
            .tx
            .iter()
            .fold(SimTime::ZERO, |a, c| a.saturating_add(c.airtime));
        let mut fates = FateCounts::default();
        let modems = (0..self.water.modems())
            .map(|m| {
                let c = &self.tx[m];
                fates.merge(&self.heard[m]);
                ModemReport {
                    modem: m,
                    offered: c.offered,
                    dropped: c.dropped,
                    messages_sent: c.sent,
                    frames: c.frames,
                    airtime_s: c.airtime.as_secs_f64(),
                    bits: c.bits,
                    airtime_share: share(c.airtime),
                    tx_energy_j: self.frame.power.map(|p| p.tx_w * c.airtime.as_secs_f64()),
                    heard: self.heard[m],
                }
            })
            .collect();
        Report {
            mac: self.mac.name().into(),
            rule: match self.water.rule() {
                ReceptionRule::CaptureFree => "capture-free".into(),
                ReceptionRule::Sinr => "sinr".into(),
            },
            elapsed_s: elapsed,
            utilisation: share(self.union_busy.saturating_sub(beyond)),
            load: share(total_air),
            queue_capacity: self.capacity,
            modems,
            fates,
        }
    }
}
