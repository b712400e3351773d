//! The medium the two links share: two independent links, or one half-duplex modem pair.
//!
//! A vehicle modem and a controller modem form **one half-duplex pair**: the sensor uplink
//! and the actuator downlink share the same water, and a modem cannot receive while it
//! transmits (`shared/channel-facts.md`, "One medium, two directions"). On a pair:
//!
//! - a message whose reception interval at the receiving modem, `[arrival − airtime,
//!   arrival)`, overlaps a transmission `[start, end)` of that modem is lost, with the loss
//!   cause `deaf` ([`LossCause::Deaf`](super::LossCause::Deaf));
//! - a MAC decides when each modem may transmit:
//!   - **TDMA** ([`TdmaSchedule`]): a cycle with one slot per direction, the sensor slot
//!     first from t = 0. A transmission may start at `s` only if
//!     `s + airtime + propagation + jitter bound` lies in the same slot of its direction,
//!     so every reception ends before the other modem's slot begins: no message is ever
//!     lost to deafness (the link log property test checks it). A message waits in its
//!     modem's queue for a slot it fits. A slot's length is given, or derived as
//!     `airtime(the direction's message) + propagation + jitter bound + guard`.
//!   - **ALOHA**: a modem sends as soon as its own transmitter is idle (the queue rules of
//!     [`AcousticLink`](super::AcousticLink)); deafness losses happen and are counted.
//!
//! The links keep their own modem settings (preset or custom). Deafness needs the
//! receiving modem's transmissions, which the other link's model knows: on an ALOHA pair
//! each link reports its modem's transmissions to the other ([`TxReport`]; both models run
//! beside the plant, which hands the reports over every round), and a link decides a
//! message's fate once it knows every transmission of the receiving modem that starts
//! before the message's arrival (see
//! [`AcousticLink::peer_transmissions`](super::AcousticLink::peer_transmissions)). Under
//! TDMA no report is needed, except when the delay comes from the geometry
//! ([`geometry`](super::geometry)): a vehicle farther than the slots' design range makes a
//! reception outlast its slot, and the receiving modem may then be transmitting in its own
//! slot, so those links decide deafness as on an ALOHA pair.
//!
//! ```
//! use murmur_common::channel::TdmaSchedule;
//! use murmur_common::SimTime;
//!
//! // 1.2 s sensor slot, then 1.2 s actuator slot: the loop closes every 2.4 s.
//! let tdma = TdmaSchedule::new(SimTime::from_millis(1200), SimTime::from_millis(1200));
//! let sensor = tdma.sensor_gate(SimTime::from_millis(667));
//! // A 0.41 s message offered at 0.5 s still fits: 0.5 + 0.41 + 0.667 ≤ 1.2.
//! assert_eq!(sensor.next_start(SimTime::from_millis(100), SimTime::from_millis(410)),
//!            Some(SimTime::from_millis(100)));
//! // Offered at 0.2 s it no longer fits, and waits for the next sensor slot at 2.4 s.
//! assert_eq!(sensor.next_start(SimTime::from_millis(200), SimTime::from_millis(410)),
//!            Some(SimTime::from_millis(2400)));
//! ```

use crate::config::Range;
use crate::time::SimTime;
use serde::{Deserialize, Serialize};

/// The default guard added to a derived TDMA slot, s.
pub const DEFAULT_TDMA_GUARD_S: f64 = 0.05;

/// Largest accepted TDMA slot or guard, s.
pub const MAX_SLOT_S: f64 = 3600.0;

/// A given TDMA slot, s: `(0, MAX_SLOT_S]` (and it must hold one message of its direction).
pub const SLOT_RANGE: Range = Range::open_closed(0.0, MAX_SLOT_S);
/// A TDMA guard, s: `[0, MAX_SLOT_S]`.
pub const GUARD_RANGE: Range = Range::closed(0.0, MAX_SLOT_S);

fn default_guard() -> f64 {
    DEFAULT_TDMA_GUARD_S
}

/// `[medium]`: how the two links share the water.
///
/// The variants without fields are written `Independent {}` so that serde rejects extra
/// keys on them (an internally tagged unit variant would ignore them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum MediumConfig {
    /// Two independent links: both directions may be on the air at once (the default,
    /// and murmur's behaviour before the pair existed).
    Independent {},
    /// One half-duplex modem pair shared by both directions.
    HalfDuplexPair {
        /// The medium access control (default: TDMA with derived slots).
        #[serde(default)]
        mac: MacConfig,
    },
}

impl Default for MediumConfig {
    fn default() -> Self {
        MediumConfig::Independent {}
    }
}

impl MediumConfig {
    /// True for [`MediumConfig::Independent`].
    pub fn is_independent(&self) -> bool {
        matches!(self, MediumConfig::Independent {})
    }
}

/// `[medium.mac]`: when each modem of a pair may transmit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum MacConfig {
    /// A cycle of one sensor slot then one actuator slot.
    Tdma {
        /// Guard added to a derived slot, s (default [`DEFAULT_TDMA_GUARD_S`]).
        #[serde(default = "default_guard")]
        #[schemars(extend("x-range" = GUARD_RANGE))]
        guard_s: f64,
        /// Length of the sensor (vehicle → controller) slot, s; derived if absent.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(extend("x-range" = SLOT_RANGE))]
        sensor_slot_s: Option<f64>,
        /// Length of the actuator (controller → vehicle) slot, s; derived if absent.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(extend("x-range" = SLOT_RANGE))]
        actuator_slot_s: Option<f64>,
        /// Where the pair's sensor slot starts in each cycle, s (default 0). With
        /// `cycle_s`, the pair owns two slots of a longer cycle whose other slots are other
        /// modems' (as a member of a fleet's TDMA is given it).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(extend("x-range" = GUARD_RANGE))]
        offset_s: Option<f64>,
        /// The cycle, s (default: the offset and the two slots): at least both slots, and
        /// longer than `offset_s` (the actuator slot may reach into the next cycle).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(extend("x-range" = SLOT_RANGE))]
        cycle_s: Option<f64>,
    },
    /// Send when the own modem is idle; receptions that overlap the receiver's own
    /// transmissions are lost (`deaf`).
    Aloha {},
}

impl Default for MacConfig {
    fn default() -> Self {
        MacConfig::Tdma {
            guard_s: DEFAULT_TDMA_GUARD_S,
            sensor_slot_s: None,
            actuator_slot_s: None,
            offset_s: None,
            cycle_s: None,
        }
    }
}

/// Which direction of the pair a link carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Vehicle → controller (the sensor link).
    Sensor,
    /// Controller → vehicle (the actuator link).
    Actuator,
}

/// A TDMA cycle: the sensor slot `[O + k C, O + k C + S)` then the actuator slot
/// `[O + k C + S, O + k C + S + A)`, with `C = S + A + I`: the pair's two slots start `O`
/// into each cycle, and the cycle's other `I` belong to other modems (a pair of a fleet's
/// TDMA; `O = I = 0` for a pair alone on its water). The actuator slot may reach into the
/// next cycle (`O + S + A > C`): a polled vehicle reports at `O`, and its commands come
/// with the station's next poll, a round after the last.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TdmaSchedule {
    /// Sensor slot length S.
    pub sensor_slot: SimTime,
    /// Actuator slot length A.
    pub actuator_slot: SimTime,
    /// O, where the sensor slot starts in each cycle.
    pub offset: SimTime,
    /// I, the rest of the cycle (other modems' slots).
    pub idle: SimTime,
}

impl TdmaSchedule {
    /// A schedule with these slot lengths, alone on its water (`O = I = 0`).
    pub fn new(sensor_slot: SimTime, actuator_slot: SimTime) -> Self {
        Self {
            sensor_slot,
            actuator_slot,
            offset: SimTime::ZERO,
            idle: SimTime::ZERO,
        }
    }

    /// The same slots, starting `offset` into cycles of `cycle`; `None` unless
    /// `S + A ≤ cycle` and `offset < cycle`.
    pub fn in_cycle(self, offset: SimTime, cycle: SimTime) -> Option<Self> {
        let used = self.sensor_slot.saturating_add(self.actuator_slot);
        (used <= cycle && used < SimTime::MAX && offset < cycle).then(|| Self {
            offset,
            idle: cycle - self.sensor_slot - self.actuator_slot,
            ..self
        })
    }

    /// The cycle length C = S + A + I.
    pub fn cycle(&self) -> SimTime {
        self.sensor_slot + self.actuator_slot + self.idle
    }

    /// Where the first sensor slot starts: O.
    pub fn sensor_start(&self) -> SimTime {
        self.offset
    }

    /// Where the first actuator slot starts: O + S.
    pub fn actuator_start(&self) -> SimTime {
        self.offset + self.sensor_slot
    }

    /// The gate of the sensor direction, for a link whose receptions end `tail` after its
    /// transmissions (propagation plus the jitter bound).
    pub fn sensor_gate(&self, tail: SimTime) -> SlotGate {
        SlotGate {
            cycle_ns: self.cycle().as_nanos(),
            offset_ns: self.sensor_start().as_nanos(),
            len_ns: self.sensor_slot.as_nanos(),
            tail_ns: tail.as_nanos(),
        }
    }

    /// The gate of the actuator direction (see [`sensor_gate`](Self::sensor_gate)).
    pub fn actuator_gate(&self, tail: SimTime) -> SlotGate {
        SlotGate {
            cycle_ns: self.cycle().as_nanos(),
            offset_ns: self.actuator_start().as_nanos(),
            len_ns: self.actuator_slot.as_nanos(),
            tail_ns: tail.as_nanos(),
        }
    }

    /// The gate of `dir`.
    pub fn gate(&self, dir: Direction, tail: SimTime) -> SlotGate {
        match dir {
            Direction::Sensor => self.sensor_gate(tail),
            Direction::Actuator => self.actuator_gate(tail),
        }
    }

    /// The slot `[start, end)` of `dir` that contains `t`, if `t` is in one.
    pub fn slot_of(&self, dir: Direction, t: SimTime) -> Option<(SimTime, SimTime)> {
        let g = self.gate(dir, SimTime::ZERO);
        let start = g.slot_start_at_or_before(t.as_nanos())?;
        let end = start.saturating_add(g.len_ns);
        (t.as_nanos() < end).then(|| (SimTime::from_nanos(start), SimTime::from_nanos(end)))
    }
}

/// When a link's modem may start a transmission under TDMA: inside its own slot, early
/// enough that the reception ends inside the same slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SlotGate {
    cycle_ns: u64,
    offset_ns: u64,
    len_ns: u64,
    tail_ns: u64,
}

impl SlotGate {
    /// Start of the latest own slot that starts at or before `t`, if any.
    fn slot_start_at_or_before(&self, t: u64) -> Option<u64> {
        if t < self.offset_ns || self.cycle_ns == 0 {
            return (t >= self.offset_ns).then_some(self.offset_ns);
        }
        let k = (t - self.offset_ns) / self.cycle_ns;
        Some(self.offset_ns + k * self.cycle_ns)
    }

    /// The end of the own slot that contains `t` (or of the latest one before it).
    pub fn slot_end(&self, t: SimTime) -> SimTime {
        let start = self
            .slot_start_at_or_before(t.as_nanos())
            .unwrap_or(self.offset_ns);
        SimTime::from_nanos(start.saturating_add(self.len_ns))
    }

    /// The earliest time at or after `t` at which a transmission of `airtime` may start:
    /// `t` itself if `[t, t + airtime + tail]` lies in one own slot, else the start of the
    /// next own slot. `None` if it fits in no slot at all.
    pub fn next_start(&self, t: SimTime, airtime: SimTime) -> Option<SimTime> {
        let need = airtime.as_nanos().saturating_add(self.tail_ns);
        if need > self.len_ns {
            return None;
        }
        let t = t.as_nanos();
        let start = match self.slot_start_at_or_before(t) {
            Some(s) if t.saturating_add(need) <= s.saturating_add(self.len_ns) => t,
            Some(s) => s.saturating_add(self.cycle_ns),
            None => self.offset_ns,
        };
        Some(SimTime::from_nanos(start))
    }
}

/// One side's report of its own modem's transmissions, for deafness on an ALOHA pair:
/// every transmission that starts before `until_ns` and was not in an earlier report.
/// Reports are idempotent (an interval given twice counts once).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TxReport {
    /// `[start_ns, end_ns)` of each transmission, in start order.
    pub intervals: Vec<[u64; 2]>,
    /// Every transmission of the sender that starts before this is reported, ns.
    pub until_ns: u64,
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn ms(x: u64) -> SimTime {
        SimTime::from_millis(x)
    }

    #[test]
    fn gates_alternate_and_never_let_a_reception_cross_into_the_other_slot() {
        let tdma = TdmaSchedule::new(ms(1000), ms(500));
        let prop = ms(300);
        let (s, a) = (tdma.sensor_gate(prop), tdma.actuator_gate(prop));
        // Sensor slots [0, 1000), [1500, 2500), ...; actuator [1000, 1500), [2500, 3000).
        assert_eq!(s.next_start(ms(0), ms(700)), Some(ms(0)));
        assert_eq!(s.next_start(ms(1), ms(700)), Some(ms(1500)));
        assert_eq!(s.next_start(ms(1200), ms(100)), Some(ms(1500)));
        assert_eq!(a.next_start(ms(0), ms(200)), Some(ms(1000)));
        assert_eq!(a.next_start(ms(1000), ms(200)), Some(ms(1000)));
        assert_eq!(a.next_start(ms(1001), ms(200)), Some(ms(2500)));
        assert_eq!(a.next_start(ms(2600), ms(100)), Some(ms(2600)));
        // Too long for its slot: never.
        assert_eq!(a.next_start(ms(0), ms(201)), None);
        assert_eq!(
            tdma.slot_of(Direction::Actuator, ms(1499)),
            Some((ms(1000), ms(1500)))
        );
        assert_eq!(tdma.slot_of(Direction::Actuator, ms(1500)), None);
        assert_eq!(
            tdma.slot_of(Direction::Sensor, ms(1500)),
            Some((ms(1500), ms(2500)))
        );
    }

    #[test]
    fn a_pair_in_a_longer_cycle_keeps_its_slots_in_their_place() {
        // Slots of 1 s at 2 s into cycles of 6 s: sensor [2, 3), actuator [3, 4), then 6 s on.
        let tdma = TdmaSchedule::new(ms(1000), ms(1000))
            .in_cycle(ms(2000), ms(6000))
            .unwrap();
        assert_eq!(tdma.cycle(), ms(6000));
        assert_eq!(
            (tdma.sensor_start(), tdma.actuator_start()),
            (ms(2000), ms(3000))
        );
        let (s, a) = (tdma.sensor_gate(ms(300)), tdma.actuator_gate(ms(300)));
        assert_eq!(s.next_start(ms(0), ms(500)), Some(ms(2000)));
        assert_eq!(s.next_start(ms(2100), ms(500)), Some(ms(2100)));
        assert_eq!(s.next_start(ms(2300), ms(500)), Some(ms(8000)));
        assert_eq!(a.next_start(ms(0), ms(500)), Some(ms(3000)));
        assert_eq!(a.next_start(ms(4000), ms(500)), Some(ms(9000)));
        assert_eq!(tdma.slot_of(Direction::Sensor, ms(1999)), None);
        assert_eq!(
            tdma.slot_of(Direction::Actuator, ms(9999)),
            Some((ms(9000), ms(10000)))
        );
        assert_eq!(tdma.slot_of(Direction::Actuator, ms(10000)), None);
        // The slots must fit the cycle, and the offset must lie in it.
        assert!(TdmaSchedule::new(ms(1000), ms(1000))
            .in_cycle(ms(6000), ms(6000))
            .is_none());
        assert!(TdmaSchedule::new(ms(4000), ms(2001))
            .in_cycle(SimTime::ZERO, ms(6000))
            .is_none());
        assert_eq!(
            TdmaSchedule::new(ms(1000), ms(500)).in_cycle(SimTime::ZERO, ms(1500)),
            Some(TdmaSchedule::new(ms(1000), ms(500)))
        );
    }

    #[test]
    fn an_actuator_slot_may_reach_into_the_next_cycle() {
        // A polled vehicle: it reports at 3 s of a 5 s round, and its commands come with the
        // next poll at 5 + 1 s: sensor [3, 6), actuator [6, 8), then 5 s on.
        let tdma = TdmaSchedule::new(ms(3000), ms(2000))
            .in_cycle(ms(3000), ms(5000))
            .unwrap();
        assert_eq!(tdma.cycle(), ms(5000));
        assert_eq!(tdma.actuator_start(), ms(6000));
        let (s, a) = (tdma.sensor_gate(ms(300)), tdma.actuator_gate(ms(300)));
        assert_eq!(s.next_start(ms(0), ms(500)), Some(ms(3000)));
        assert_eq!(s.next_start(ms(5000), ms(500)), Some(ms(5000)));
        assert_eq!(s.next_start(ms(5500), ms(500)), Some(ms(8000)));
        // No actuator slot before the first at 6 s, then one every 5 s.
        assert_eq!(a.next_start(ms(1000), ms(500)), Some(ms(6000)));
        assert_eq!(a.next_start(ms(7500), ms(500)), Some(ms(11000)));
        assert_eq!(tdma.slot_of(Direction::Actuator, ms(1000)), None);
        assert_eq!(
            tdma.slot_of(Direction::Actuator, ms(12000)),
            Some((ms(11000), ms(13000)))
        );
        assert_eq!(
            tdma.slot_of(Direction::Sensor, ms(10000)),
            Some((ms(8000), ms(11000)))
        );
    }

    #[test]
    fn medium_config_parses_with_defaults_and_rejects_unknowns() {
        #[derive(Deserialize)]
        struct W {
            medium: MediumConfig,
        }
        let w: W = toml::from_str("[medium]\nkind = \"half-duplex-pair\"").unwrap();
        assert_eq!(
            w.medium,
            MediumConfig::HalfDuplexPair {
                mac: MacConfig::default()
            }
        );
        let w: W = toml::from_str(
            "[medium]\nkind = \"half-duplex-pair\"\nmac = { kind = \"tdma\", sensor_slot_s = 1.2 }",
        )
        .unwrap();
        assert!(matches!(
            w.medium,
            MediumConfig::HalfDuplexPair {
                mac: MacConfig::Tdma {
                    sensor_slot_s: Some(_),
                    actuator_slot_s: None,
                    ..
                }
            }
        ));
        let w: W = toml::from_str("[medium]\nkind = \"independent\"").unwrap();
        assert!(w.medium.is_independent());
        for bad in [
            "[medium]\nkind = \"half-duplex-pair\"\nmac = { kind = \"csma\" }",
            "[medium]\nkind = \"independent\"\nmac = { kind = \"aloha\" }",
            "[medium]\nkind = \"shared\"",
            "[medium]\nkind = \"half-duplex-pair\"\nmac = { kind = \"aloha\", guard_s = 1 }",
        ] {
            assert!(toml::from_str::<W>(bad).is_err(), "{bad}");
        }
    }
}
