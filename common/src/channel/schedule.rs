//! TDMA over all the modems of one [`Water`] (issue 19, a pure core not yet wired into the
//! co-simulation): each modem owns one slot per cycle, in a fixed order, and sends only at
//! the start of its own slot.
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

/// One slot per modem per cycle, in modem order (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FleetTdma {
    slot: SimTime,
    modems: usize,
}

impl FleetTdma {
    /// The shortest slot that keeps every frame of `airtime` received by every modem of
    /// `water`: airtime + the longest delay + `guard`, rounded up to a whole `sample`
    /// (module docs).
    pub fn derived(water: &Water, airtime: SimTime, guard: SimTime, sample: SimTime) -> Self {
        Self {
            slot: Self::shortest(water, airtime, guard).ceil_to(sample),
            modems: water.modems(),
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
                modems: water.modems(),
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

    /// The slot length.
    pub fn slot(&self) -> SimTime {
        self.slot
    }

    /// One cycle: a slot per modem.
    pub fn cycle(&self) -> SimTime {
        SimTime::from_nanos(self.slot.as_nanos().saturating_mul(self.modems as u64))
    }

    /// The first start of modem `modem`'s slot at or after `t`.
    pub fn next_slot_start(&self, modem: usize, t: SimTime) -> SimTime {
        let (slot, cycle) = (self.slot.as_nanos(), self.cycle().as_nanos().max(1));
        let offset = slot.saturating_mul(modem as u64 % self.modems.max(1) as u64);
        // Before the modem's first slot, k = 0: the offset itself.
        let k = t.as_nanos().saturating_sub(offset).div_ceil(cycle);
        SimTime::from_nanos(offset.saturating_add(k.saturating_mul(cycle)))
    }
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
            modems: w.modems(),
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
}
