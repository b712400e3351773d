//! Station polling over one [`Water`] (issue 19, a pure core not yet wired into the
//! co-simulation): the station (modem 0) asks each vehicle in turn and the vehicle answers,
//! the practice of real multi-vehicle operations (`shared/channel-facts.md`, "Many modems
//! on one medium": the WHOI Micro-Modem's networking polls up to 16 units). The frames meet
//! on the water as [`Water`] decides (half-duplex as ns-3's `UanPhyGen`, and either
//! reception rule); this module only says when each modem transmits.
//!
//! **One exchange.** The station starts a poll of airtime `a_p` (it carries the polled
//! vehicle's commands) at `P`, a sample instant. Its last bit reaches vehicle `v` at
//! `P + a_p + d_0v`; the vehicle starts its reply (its report, airtime `a_r`) at the first
//! sample instant at or after that plus the turnaround; the reply's last bit reaches the
//! station `d_v0` later, and the station polls the next vehicle at the first sample instant
//! at or after that plus the guard. Every start is a whole number of samples, rounded up as
//! [`FleetTdma`](super::schedule::FleetTdma) rounds its slot, so a round repeats exactly and
//! its length is a whole number of samples ([`StationPolling::round`]).
//!
//! **Nothing collides.** The station transmits only after the reply it waits for has
//! arrived, and a vehicle only after its poll has; at any modem `j` the reply of `v` ends by
//! `reply start + a_r + d_vj ≤ reply start + a_r + d_v0 + d_0j` (the triangle inequality),
//! which is before the next poll reaches `j`. So in a round whose replies all arrive every
//! frame is received whole by every modem under either reception rule of the water, SNR
//! permitting (tested against the water's fates).
//!
//! **A lost reply.** The station cannot tell a late reply from a lost one, so it waits a
//! timeout from the poll's start before it polls the next vehicle
//! ([`StationPolling::after`]). The derived timeout is the longest exchange of the round
//! (the farthest vehicle's, guard included): what a station that knows its vehicles' ranges
//! would configure. A given timeout shorter than the longest round trip (poll start to the
//! reply's last bit at the station) is refused, naming the field: the next poll could then
//! start while a reply is still arriving, and the station would be deaf to it.
//!
//! **Polling against TDMA.** A polling exchange pays its own vehicle's delay twice; a
//! [`FleetTdma`](super::schedule::FleetTdma) slot pays the longest delay between any two
//! modems once per slot, whoever sends. Polling's round is shorter where the ranges differ;
//! where they do not it is about even with a TDMA that gives the station a slot per vehicle
//! (`fleet-4`: 9.46 s against 9.48 s); TDMA's cycle is shorter when one station frame serves
//! the whole fleet (5.925 s; [`broadcast_saving`] says when one frame can).
//! `docs/channels.md` ("Towards a fleet") has the numbers.
//!
//! ```
//! use murmur_common::channel::polling::{PollTiming, StationPolling};
//! use murmur_common::channel::water::Water;
//! use murmur_common::SimTime;
//!
//! // A station, a vehicle 750 m away (0.5 s) and one 1.5 km away (1 s).
//! let w = Water::new(&[[0.0, 0.0, 0.0], [750.0, 0.0, 0.0], [1500.0, 0.0, 0.0]], 1500.0)?;
//! let ms = SimTime::from_millis;
//! let timing = PollTiming {
//!     poll_airtime: ms(410),
//!     reply_airtime: ms(410),
//!     turnaround: ms(0),
//!     guard: ms(100),
//!     sample: ms(5),
//! };
//! let p = StationPolling::new(&w, &[1, 2], &timing, None)?;
//! // Vehicle 1: poll heard at 0.91 s, reply from 0.91 s, at the station by 1.82 s.
//! let s = p.slots()[0];
//! assert_eq!((s.poll_heard, s.reply_start, s.reply_heard), (ms(910), ms(910), ms(1820)));
//! // Vehicle 2 is polled at 1.92 s; the round is 1.92 + 0.41 + 1 + 0.41 + 1 + 0.1 s.
//! assert_eq!(p.slots()[1].poll_start, ms(1920));
//! assert_eq!(p.round(), ms(4840));
//! // A lost reply of vehicle 1 costs the timeout (the farthest exchange, 2.92 s).
//! assert_eq!(p.timeout(), ms(2920));
//! assert_eq!(p.after(&s, false), ms(2920));
//! # Ok::<(), murmur_common::channel::ChannelError>(())
//! ```

use super::config::BITRATE_RANGE;
use super::water::Water;
use super::ChannelError;
use crate::time::SimTime;

/// The station's modem index in the water.
pub const STATION: usize = 0;

/// The times of one polling exchange (module docs). All are [`SimTime`]s; the errors name
/// the fields as written here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PollTiming {
    /// The station's poll on the air (a frame carrying the polled vehicle's commands); > 0.
    pub poll_airtime: SimTime,
    /// The vehicle's reply on the air (its report); > 0.
    pub reply_airtime: SimTime,
    /// From the poll's last bit at the vehicle to the reply's first, before rounding.
    pub turnaround: SimTime,
    /// From the reply's last bit at the station to the next poll, before rounding.
    pub guard: SimTime,
    /// Every transmission starts on this grid (the loop's sample period); > 0.
    pub sample: SimTime,
}

/// One vehicle's exchange in a round: when each frame starts and when its last bit arrives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PollSlot {
    /// The polled vehicle's modem.
    pub vehicle: usize,
    /// The station starts the poll.
    pub poll_start: SimTime,
    /// The poll's last bit reaches the vehicle.
    pub poll_heard: SimTime,
    /// The vehicle starts its reply.
    pub reply_start: SimTime,
    /// The reply's last bit reaches the station.
    pub reply_heard: SimTime,
    /// The next poll starts, if the reply was heard.
    pub next_poll: SimTime,
    /// The next poll starts, if it was not (the poll's start + the timeout).
    pub timeout_at: SimTime,
}

impl PollSlot {
    /// Poll start to the reply's last bit at the station.
    pub fn round_trip(&self) -> SimTime {
        self.reply_heard.saturating_sub(self.poll_start)
    }

    /// Poll start to the next poll when the reply is heard.
    pub fn exchange(&self) -> SimTime {
        self.next_poll.saturating_sub(self.poll_start)
    }
}

/// The station polls `vehicles` in turn, one exchange each per round (module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StationPolling {
    /// The first round, from t = 0, with every reply heard.
    slots: Vec<PollSlot>,
    /// Per slot, its exchange's offsets from the poll start: the poll heard, the reply's
    /// start, the reply heard, the next poll (each a whole number of samples where it is
    /// a start).
    offsets: Vec<[SimTime; 4]>,
    timeout: SimTime,
    timing: PollTiming,
}

impl StationPolling {
    /// The polling of `vehicles` (modem indices of `water`, in polling order; the station
    /// is modem 0) with `timing`, and a timeout of `timeout_s` seconds (rounded up to a
    /// whole sample) or, with `None`, the longest exchange of the round.
    ///
    /// Refused naming the field: `vehicles` empty, `vehicles[i]` the station, not a modem of
    /// `water` or polled twice; `poll_airtime`, `reply_airtime` or `sample` zero;
    /// `timeout_s` not finite, negative, or shorter than the longest round trip.
    pub fn new(
        water: &Water,
        vehicles: &[usize],
        timing: &PollTiming,
        timeout_s: Option<f64>,
    ) -> Result<Self, ChannelError> {
        let bad = |field: String, expected: String, got: String| ChannelError::InvalidField {
            field,
            expected,
            got,
        };
        if vehicles.is_empty() {
            return Err(bad(
                "vehicles".into(),
                format!(
                    "must name at least one vehicle to poll (modems 1 to {} of the water)",
                    water.modems() - 1
                ),
                "[]".into(),
            ));
        }
        for (i, &v) in vehicles.iter().enumerate() {
            if v == STATION || v >= water.modems() {
                return Err(bad(
                    format!("vehicles[{i}]"),
                    format!(
                        "must be a vehicle's modem, 1 to {} (modem 0 is the station)",
                        water.modems() - 1
                    ),
                    v.to_string(),
                ));
            }
            if let Some(j) = vehicles[..i].iter().position(|&u| u == v) {
                return Err(bad(
                    format!("vehicles[{i}]"),
                    format!("must differ from vehicles[{j}] (one exchange per vehicle a round)"),
                    v.to_string(),
                ));
            }
        }
        for (name, t) in [
            ("poll_airtime", timing.poll_airtime),
            ("reply_airtime", timing.reply_airtime),
            ("sample", timing.sample),
        ] {
            if t == SimTime::ZERO {
                return Err(bad(name.into(), "must be > 0".into(), t.to_string()));
            }
        }
        let ts = timing.sample;
        let offsets: Vec<[SimTime; 4]> = vehicles
            .iter()
            .map(|&v| {
                let poll_heard = timing.poll_airtime + water.delay(STATION, v);
                let reply_start = (poll_heard + timing.turnaround).ceil_to(ts);
                let reply_heard = reply_start + timing.reply_airtime + water.delay(v, STATION);
                let next_poll = (reply_heard + timing.guard).ceil_to(ts);
                [poll_heard, reply_start, reply_heard, next_poll]
            })
            .collect();
        let longest = |i: usize| offsets.iter().map(|o| o[i]).max().unwrap_or(SimTime::ZERO);
        let round_trip = longest(2);
        let timeout = match timeout_s {
            None => longest(3),
            Some(s) => match SimTime::from_secs_f64(s).filter(|t| *t >= round_trip) {
                Some(t) => t.ceil_to(ts),
                None => {
                    return Err(bad(
                        "timeout_s".into(),
                        format!(
                            "must be ≥ {:.6} s, the longest round trip of the {} polled vehicles \
                             (poll start to the reply's last bit at the station), so that the \
                             station never polls over a reply",
                            round_trip.as_secs_f64(),
                            vehicles.len()
                        ),
                        format!("{s}"),
                    ))
                }
            },
        };
        let mut p = Self {
            slots: Vec::with_capacity(vehicles.len()),
            offsets,
            timeout,
            timing: *timing,
        };
        let mut t = SimTime::ZERO;
        for (i, &v) in vehicles.iter().enumerate() {
            let s = p.slot_of(i, v, t);
            t = s.next_poll;
            p.slots.push(s);
        }
        Ok(p)
    }

    fn slot_of(&self, i: usize, vehicle: usize, poll_start: SimTime) -> PollSlot {
        let [heard, reply, replied, next] = self.offsets[i];
        PollSlot {
            vehicle,
            poll_start,
            poll_heard: poll_start + heard,
            reply_start: poll_start + reply,
            reply_heard: poll_start + replied,
            next_poll: poll_start + next,
            timeout_at: poll_start + self.timeout,
        }
    }

    /// The first round, from t = 0, with every reply heard: one slot per vehicle, in
    /// polling order.
    pub fn slots(&self) -> &[PollSlot] {
        &self.slots
    }

    /// The length of a round in which every reply is heard: the sum of the exchanges, a
    /// whole number of samples.
    pub fn round(&self) -> SimTime {
        self.slots.last().map_or(SimTime::ZERO, |s| s.next_poll)
    }

    /// The timing this polling was built with.
    pub fn timing(&self) -> PollTiming {
        self.timing
    }

    /// How long the station waits from a poll's start for a reply it does not hear.
    pub fn timeout(&self) -> SimTime {
        self.timeout
    }

    /// The `i`-th exchange of the round (polling order) with its poll at `poll_start`,
    /// rounded up to a sample instant; `None` past the last vehicle.
    pub fn slot(&self, i: usize, poll_start: SimTime) -> Option<PollSlot> {
        let vehicle = self.slots.get(i)?.vehicle;
        Some(self.slot_of(i, vehicle, poll_start.ceil_to(self.timing.sample)))
    }

    /// When the station polls next after `slot`: once the reply has arrived (and the
    /// guard passed) if it was `heard`, else at the timeout.
    pub fn after(&self, slot: &PollSlot, heard: bool) -> SimTime {
        if heard {
            slot.next_poll
        } else {
            slot.timeout_at
        }
    }

    /// One round from `start` (rounded up to a sample instant), `heard(v)` saying whether
    /// the station hears vehicle `v`'s reply; returns the slots and the start of the next
    /// round.
    pub fn round_from(
        &self,
        start: SimTime,
        mut heard: impl FnMut(usize) -> bool,
    ) -> (Vec<PollSlot>, SimTime) {
        let mut t = start.ceil_to(self.timing.sample);
        let mut out = Vec::with_capacity(self.slots.len());
        for (i, s) in self.slots.iter().enumerate() {
            let slot = self.slot_of(i, s.vehicle, t);
            t = self.after(&slot, heard(s.vehicle));
            out.push(slot);
        }
        (out, t)
    }
}

/// A modem's framing for [`broadcast_saving`]: packets are whole frames of `frame_bytes`,
/// at most `max_packet_bytes` a packet, at `bitrate_bps` (the WHOI Micro-Modem's PSK rate 5:
/// 256-byte frames, 8 a packet, about 5000 bit/s; `shared/channel-facts.md`, "Modems").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Framing {
    /// The frame, bytes; > 0.
    pub frame_bytes: usize,
    /// The largest packet, bytes; at least one frame.
    pub max_packet_bytes: usize,
    /// The bit rate, bit/s.
    pub bitrate_bps: f64,
}

/// What the station puts on the water for one set of commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StationSend {
    /// Packets (transmissions).
    pub packets: usize,
    /// Frames in all.
    pub frames: usize,
    /// Bytes in all, before padding to whole frames.
    pub bytes: usize,
    /// Airtime in all: frames × frame bytes × 8 ÷ bit rate.
    pub airtime: SimTime,
}

impl StationSend {
    /// The time these packets hold the station's TDMA slots: each packet's airtime plus a
    /// slot's `longest_delay` and `guard` (not rounded to a sample).
    pub fn slot_time(&self, longest_delay: SimTime, guard: SimTime) -> SimTime {
        let per_packet = longest_delay.saturating_add(guard).as_nanos();
        self.airtime.saturating_add(SimTime::from_nanos(
            per_packet.saturating_mul(self.packets as u64),
        ))
    }
}

/// One packet per vehicle against one broadcast for all ([`broadcast_saving`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BroadcastSaving {
    /// The vehicles served.
    pub vehicles: usize,
    /// One packet per vehicle, its commands alone.
    pub unicast: StationSend,
    /// The vehicles' sections back to back, as few packets as hold them whole.
    pub broadcast: StationSend,
}

impl BroadcastSaving {
    /// Frames not sent.
    pub fn frames_saved(&self) -> usize {
        self.unicast.frames.saturating_sub(self.broadcast.frames)
    }

    /// Airtime not spent.
    pub fn airtime_saved(&self) -> SimTime {
        self.unicast.airtime.saturating_sub(self.broadcast.airtime)
    }

    /// Transmit energy not spent at `tx_w` watts, J.
    pub fn energy_saved_j(&self, tx_w: f64) -> f64 {
        tx_w * self.airtime_saved().as_secs_f64()
    }
}

/// What a station saves by sending the commands of `vehicles` vehicles in one broadcast
/// instead of one packet each (issue 19: "a station that holds commands for several
/// vehicles may send them in one broadcast packet; say what that saves").
///
/// Unicast: each vehicle's `command_bytes` in its own packet, padded to whole frames (the
/// modem addresses the packet, so no address byte). Broadcast: per vehicle a section of
/// `address_bytes` (who it is for) and its `command_bytes`, as many whole sections a packet
/// as `max_packet_bytes` holds, each packet padded to whole frames. The airtime counts
/// whole frames, as the modem sends them; murmur's link charges a packet's bytes past its
/// first frame unpadded (`presets.rs`, `whoi-psk5000`), at most one frame less. A shared
/// header (one send time and t₀ for all vehicles on a common command grid) would save more;
/// it is not assumed.
///
/// Refused naming the field: `frame_bytes` 0, `max_packet_bytes` below a frame,
/// `bitrate_bps` outside (0, 1e9], `vehicles` 0, `command_bytes` 0 or a section larger
/// than a packet.
pub fn broadcast_saving(
    framing: &Framing,
    vehicles: usize,
    command_bytes: usize,
    address_bytes: usize,
) -> Result<BroadcastSaving, ChannelError> {
    let bad = |field: &str, expected: String, got: String| ChannelError::InvalidField {
        field: field.into(),
        expected,
        got,
    };
    let Framing {
        frame_bytes,
        max_packet_bytes,
        bitrate_bps,
    } = *framing;
    if frame_bytes == 0 {
        return Err(bad("frame_bytes", "must be > 0".into(), "0".into()));
    }
    if max_packet_bytes < frame_bytes {
        return Err(bad(
            "max_packet_bytes",
            format!("must be at least frame_bytes ({frame_bytes})"),
            max_packet_bytes.to_string(),
        ));
    }
    if !BITRATE_RANGE.contains(bitrate_bps) {
        return Err(bad(
            "bitrate_bps",
            format!("must be {}", BITRATE_RANGE.phrase()),
            format!("{bitrate_bps}"),
        ));
    }
    if vehicles == 0 {
        return Err(bad("vehicles", "must be ≥ 1".into(), "0".into()));
    }
    let section = command_bytes.saturating_add(address_bytes);
    if command_bytes == 0 || section > max_packet_bytes {
        return Err(bad(
            "command_bytes",
            format!(
                "must be ≥ 1 and, with the {address_bytes}-byte address, at most a packet \
                 ({max_packet_bytes} bytes)"
            ),
            command_bytes.to_string(),
        ));
    }
    let frames = |bytes: usize| bytes.div_ceil(frame_bytes);
    let airtime = |frames: usize| {
        let s = (frames * frame_bytes) as f64 * 8.0 / bitrate_bps;
        // Finite and non-negative (bitrate_bps > 0 was checked); only beyond 584 years of
        // airtime would it not fit, and then it saturates.
        SimTime::from_secs_f64(s).unwrap_or(SimTime::MAX)
    };
    let per_vehicle = frames(command_bytes);
    let unicast_frames = per_vehicle * vehicles;
    let per_packet = max_packet_bytes / section;
    let (full, rest) = (vehicles / per_packet, vehicles % per_packet);
    let broadcast_frames = full * frames(per_packet * section) + frames(rest * section);
    Ok(BroadcastSaving {
        vehicles,
        unicast: StationSend {
            packets: vehicles,
            frames: unicast_frames,
            bytes: command_bytes * vehicles,
            airtime: airtime(unicast_frames),
        },
        broadcast: StationSend {
            packets: full + usize::from(rest > 0),
            frames: broadcast_frames,
            bytes: section * vehicles,
            airtime: airtime(broadcast_frames),
        },
    })
}
