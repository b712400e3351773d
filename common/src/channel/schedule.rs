//! TDMA over all the modems of one [`Water`] (issue 19): each modem owns one slot per cycle,
//! in modem order, and sends only at the start of its own slots. A given order
//! ([`FleetTdma::with_order`]) may give a modem several slots of the cycle: a station modem
//! shared by N controllers owns one slot after each vehicle's.
//!
//! **Slot length.** A frame of airtime `a` sent at the start `t` of a slot reaches modem `j`
//! during `[t + d_ij, t + d_ij + a)`, inside `[t, t + a + d_max)` for every `j`, with
//! `d_max` the longest delay between two modems of the water. With slots of at least
//! `a + d_max + guard` those windows of consecutive slots are disjoint at every modem, so
//! no frame collides with another and no modem transmits while a frame reaches it: every
//! frame is received by every other modem ([`FleetTdma::derived`]; tested against the
//! water's fates). A given slot shorter than that is refused, naming the field
//! ([`FleetTdma::given`]), because some pair of modems may then lose frames.
//!
//! ```
//! use murmur_common::channel::schedule::FleetTdma;
//! use murmur_common::channel::water::Water;
//! use murmur_common::SimTime;
//!
//! // A station and two vehicles about 1 km away, 100 m apart: the longest delay is 0.670 s.
//! let w = Water::new(&[[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [1000.0, 100.0, 0.0]], 1500.0)
//!     .unwrap();
//! let ms = SimTime::from_millis;
//! let tdma = FleetTdma::derived(&w, ms(410), ms(100), ms(5));
//! assert_eq!(tdma.slot(), ms(1180)); // 0.41 + 0.670 + 0.1, up to a whole sample
//! assert_eq!(tdma.cycle(), ms(3540));
//! assert_eq!(tdma.next_slot_start(2, ms(0)), ms(2360));
//! ```

use super::water::Water;
use super::ChannelError;
use crate::time::SimTime;

/// Slots of one length, each owned by one modem, in a fixed order per cycle (module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FleetTdma {
    slot: SimTime,
    /// The modem that owns each slot of the cycle, in order.
    order: Vec<usize>,
}

impl FleetTdma {
    /// The shortest slot that keeps every frame of `airtime` received by every modem of
    /// `water`: airtime + the longest delay + `guard`, rounded up to a whole `sample`
    /// (module docs).
    pub fn derived(water: &Water, airtime: SimTime, guard: SimTime, sample: SimTime) -> Self {
        Self {
            slot: Self::shortest(water, airtime, guard).ceil_to(sample),
            order: (0..water.modems()).collect(),
        }
    }

    /// Slots of `slot_s` seconds, refused (naming `field`) if shorter than
    /// [`Self::derived`] needs before rounding, or not finite and positive.
    pub fn given(
        water: &Water,
        airtime: SimTime,
        guard: SimTime,
        slot_s: f64,
        field: &str,
    ) -> Result<Self, ChannelError> {
        let need = Self::shortest(water, airtime, guard);
        let slot = SimTime::from_secs_f64(slot_s).filter(|s| *s >= need && *s > SimTime::ZERO);
        match slot {
            Some(slot) => Ok(Self {
                slot,
                order: (0..water.modems()).collect(),
            }),
            None => Err(ChannelError::InvalidField {
                field: field.into(),
                expected: format!(
                    "must be ≥ {:.6} s: the airtime {airtime}, the longest delay between two of the {} modems {} and the guard {guard}, so that no frame collides",
                    need.as_secs_f64(),
                    water.modems(),
                    water.longest_delay(),
                ),
                got: format!("{slot_s}"),
            }),
        }
    }

    fn shortest(water: &Water, airtime: SimTime, guard: SimTime) -> SimTime {
        airtime
            .saturating_add(water.longest_delay())
            .saturating_add(guard)
    }

    /// The same slots in a given order: `order[i]` owns slot i of the cycle. Every one of
    /// the `modems` modems must own at least one slot, and no other may.
    ///
    /// # Errors
    /// [`ChannelError::InvalidField`] naming `field`.
    pub fn with_order(
        self,
        order: Vec<usize>,
        modems: usize,
        field: &str,
    ) -> Result<Self, ChannelError> {
        let bad = |expected: String| ChannelError::InvalidField {
            field: field.into(),
            expected,
            got: format!("{order:?}"),
        };
        match order_problem(&order, modems) {
            Some(why) => Err(bad(why)),
            None => Ok(Self { order, ..self }),
        }
    }

    /// Why this schedule's order does not fit a water of `modems` modems, if it does not
    /// (the check of [`with_order`](Self::with_order), for a schedule built elsewhere).
    pub fn misfit(&self, modems: usize) -> Option<String> {
        order_problem(&self.order, modems)
    }

    /// The slot length.
    pub fn slot(&self) -> SimTime {
        self.slot
    }

    /// The modem that owns each slot of the cycle, in order.
    pub fn order(&self) -> &[usize] {
        &self.order
    }

    /// One cycle: every slot of the order.
    pub fn cycle(&self) -> SimTime {
        SimTime::from_nanos(self.slot.as_nanos().saturating_mul(self.order.len() as u64))
    }

    /// The first start of one of modem `modem`'s slots at or after `t` ([`SimTime::MAX`]
    /// for a modem that owns none).
    pub fn next_slot_start(&self, modem: usize, t: SimTime) -> SimTime {
        let (slot, cycle) = (self.slot.as_nanos(), self.cycle().as_nanos().max(1));
        self.order
            .iter()
            .enumerate()
            .filter(|(_, &m)| m == modem)
            .map(|(i, _)| {
                let offset = slot.saturating_mul(i as u64);
                // Before the slot's first start, k = 0: the offset itself.
                let k = t.as_nanos().saturating_sub(offset).div_ceil(cycle);
                SimTime::from_nanos(offset.saturating_add(k.saturating_mul(cycle)))
            })
            .min()
            .unwrap_or(SimTime::MAX)
    }
}

/// Why `order` is no slot order over `modems` modems: it names a modem not on the water,
/// or leaves one without a slot.
fn order_problem(order: &[usize], modems: usize) -> Option<String> {
    if let Some(m) = order.iter().find(|&&m| m >= modems) {
        return Some(format!(
            "must name modems 0 to {} only (modem {m} is not on the water)",
            modems.saturating_sub(1)
        ));
    }
    (0..modems)
        .find(|m| !order.contains(m))
        .map(|m| format!("must give every modem a slot (modem {m} has none)"))
}

/// `fleet-4`'s geometry, shared by the channel's tests: a station at the origin, `n`
/// vehicles in line abreast 50 m apart, 1 km north of it at 20 m depth.
#[cfg(test)]
pub(crate) fn fleet_positions(n: usize) -> Vec<[f64; 3]> {
    let mut p = vec![[0.0, 0.0, 0.0]];
    p.extend((0..n).map(|i| [1000.0, 50.0 * i as f64, 20.0]));
    p
}

/// Every frame's fate at every modem but its sender's, counted: (received, lost). Shared by
/// the channel's tests.
#[cfg(test)]
pub(crate) fn fates_everywhere(w: &Water) -> (usize, usize) {
    use super::water::Reception;
    let (mut received, mut lost) = (0, 0);
    for (k, tx) in w.transmissions().iter().enumerate() {
        for at in (0..w.modems()).filter(|&j| j != tx.modem) {
            match w.fate(k, at) {
                Reception::Received => received += 1,
                _ => lost += 1,
            }
        }
    }
    (received, lost)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// A station 1 km from `n` vehicles in line abreast 50 m apart (`fleet-4`'s geometry).
    fn fleet(n: usize) -> Water {
        Water::new(&fleet_positions(n), 1500.0).unwrap()
    }

    const AIR: SimTime = SimTime::from_millis(410);
    const GUARD: SimTime = SimTime::from_millis(100);
    const TS: SimTime = SimTime::from_millis(5);

    /// Every modem sends a frame at the start of each of its slots for `cycles`; the
    /// fates at every other modem, counted.
    fn fly(mut w: Water, tdma: &FleetTdma, cycles: u64) -> (usize, usize) {
        let n = w.modems();
        for c in 0..cycles {
            for m in 0..n {
                let t = SimTime::from_nanos(c * tdma.cycle().as_nanos());
                let start = tdma.next_slot_start(m, t);
                w.transmit(m, start, AIR).unwrap();
            }
        }
        fates_everywhere(&w)
    }

    #[test]
    fn derived_slots_lose_no_frame_anywhere() {
        for n in [1, 4, 8] {
            let w = fleet(n);
            let tdma = FleetTdma::derived(&w, AIR, GUARD, TS);
            let (received, lost) = fly(w, &tdma, 20);
            assert_eq!(lost, 0, "{n} vehicles");
            assert_eq!(received, 20 * (n + 1) * n, "{n} vehicles");
        }
        // fleet-4: the farthest vehicle is 1011.4 m from the station, 0.674 s: 1.185 s slots.
        let tdma = FleetTdma::derived(&fleet(4), AIR, GUARD, TS);
        assert_eq!(tdma.slot(), SimTime::from_millis(1185));
        assert_eq!(tdma.cycle(), SimTime::from_millis(5925));
    }

    #[test]
    fn slots_without_the_longest_delay_lose_frames() {
        // The same order with the slot cut to airtime + guard: the farthest pairs overlap.
        let w = fleet(4);
        let tdma = FleetTdma {
            slot: AIR.saturating_add(GUARD),
            order: (0..w.modems()).collect(),
        };
        let (_, lost) = fly(w, &tdma, 20);
        assert!(lost > 0);
    }

    #[test]
    fn a_given_slot_too_short_for_the_fleet_is_refused_naming_its_field() {
        let w = fleet(4);
        let need = FleetTdma::derived(&w, AIR, GUARD, SimTime::from_nanos(1)).slot();
        let ok = FleetTdma::given(
            &w,
            AIR,
            GUARD,
            need.as_secs_f64() + 0.01,
            "medium.mac.slot_s",
        );
        assert!(ok.is_ok(), "{ok:?}");
        let err = FleetTdma::given(&w, AIR, GUARD, 0.6, "medium.mac.slot_s").unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("medium.mac.slot_s") && msg.contains("0.6"),
            "{msg}"
        );
        assert!(FleetTdma::given(&w, AIR, GUARD, f64::NAN, "medium.mac.slot_s").is_err());
    }

    #[test]
    fn each_modem_starts_only_in_its_own_slot() {
        let w = fleet(2);
        let tdma = FleetTdma::derived(&w, AIR, GUARD, TS);
        let (slot, cycle) = (tdma.slot().as_nanos(), tdma.cycle().as_nanos());
        for m in 0..3 {
            for t_ms in [0u64, 1, 1179, 1180, 5000, 12_345] {
                let t = SimTime::from_millis(t_ms);
                let s = tdma.next_slot_start(m, t);
                assert!(s >= t, "modem {m} at {t}: {s}");
                assert_eq!((s.as_nanos() % cycle) / slot, m as u64, "modem {m} at {t}");
                assert!(s.as_nanos() - t.as_nanos() < cycle, "within a cycle");
            }
        }
    }

    #[test]
    fn a_shared_station_modem_owns_a_slot_after_each_vehicle_and_loses_no_frame() {
        // The station (modem 0) after each of 4 vehicles: 8 slots a cycle.
        let w = fleet(4);
        let order = vec![1, 0, 2, 0, 3, 0, 4, 0];
        let tdma = FleetTdma::derived(&w, AIR, GUARD, TS)
            .with_order(order.clone(), 5, "fleet.station_modems")
            .unwrap();
        assert_eq!(tdma.cycle().as_nanos(), 8 * tdma.slot().as_nanos());
        let (slot, cycle) = (tdma.slot().as_nanos(), tdma.cycle().as_nanos());
        for t_ms in [0u64, 1, 1185, 2000, 9479, 9480, 12_345] {
            let t = SimTime::from_millis(t_ms);
            for m in 0..5 {
                let s = tdma.next_slot_start(m, t);
                assert!(
                    s >= t && s.as_nanos() - t.as_nanos() < cycle,
                    "modem {m} at {t}"
                );
                assert_eq!(order[((s.as_nanos() % cycle) / slot) as usize], m);
                // No slot of its own lies between t and s.
                let first = (t.as_nanos().div_ceil(slot)..s.as_nanos() / slot)
                    .find(|i| order[(*i % 8) as usize] == m);
                assert_eq!(first, None, "modem {m} at {t}: {s}");
            }
        }
        // Every modem sends in each of its slots: every frame reaches every other modem.
        let mut water = fleet(4);
        for c in 0..10u64 {
            for i in 0..8u64 {
                let start = SimTime::from_nanos(c * cycle + i * slot);
                water.transmit(order[i as usize], start, AIR).unwrap();
            }
        }
        let (received, lost) = fates_everywhere(&water);
        assert_eq!((received, lost), (10 * 8 * 4, 0));
        // An order that leaves a modem out, or names one not on the water, is refused.
        let derived = FleetTdma::derived(&w, AIR, GUARD, TS);
        let e = derived
            .clone()
            .with_order(vec![1, 2, 3, 4], 5, "f")
            .unwrap_err();
        assert!(e.to_string().contains("modem 0 has none"), "{e}");
        let e = derived
            .with_order(vec![0, 1, 2, 3, 4, 5], 5, "f")
            .unwrap_err();
        assert!(e.to_string().contains("modem 5"), "{e}");
    }
}
