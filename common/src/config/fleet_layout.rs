//! A fleet's layout on its one water (issue 19): where each modem is, the fleet's TDMA and
//! each member's place in it ([`Scenario::fleet_layout`]). The station builds its medium
//! from it; a plant started on its own (`murmur-plant --fleet-vehicle K` with the fleet's
//! scenario) takes its own member from it, so both sides agree on every slot.
//!
//! **The water.** Vehicle k's modem is modem 2k, at its start; the station has one modem per
//! controller (modem 2k + 1 is controller k's), on one string under the scenario's
//! `[station]`, [`STATION_SPACING_M`] apart in depth. Positions are fixed at the start. The
//! water is capture-free: a frame is lost to an overlapping frame at its receiver
//! (collision) or to the receiver's own transmission (deafness), not to its SNR.
//!
//! **TDMA.** One slot per modem per cycle, in modem order: vehicle 0's report, controller
//! 0's packet, vehicle 1's report, … The slot is the longest that any member's own pair
//! derives and that [`FleetTdma::derived`] needs over the fleet's water; each member is
//! given its place in the cycle as its own `[medium.mac]` (`offset_s = 2k` slots,
//! `cycle_s = 2N` slots).

use super::{FieldError, LinkId, Scenario};
use crate::channel::fleet::{FleetMac, FleetMedium, FrameTiming};
use crate::channel::schedule::FleetTdma;
use crate::channel::water::Water;
use crate::channel::{MacConfig, MediumConfig, DEFAULT_SOUND_SPEED_M_S};
use crate::time::SimTime;

/// The station's modems hang this far apart on its string, m.
pub const STATION_SPACING_M: f64 = 2.0;

/// The salt of the fleet medium's seed (from the scenario's seed).
const MEDIUM_SALT: u64 = 0xf1ee_7000_0000_0019;

/// The fleet's layout on its water: the members' own scenarios (each with its place in the
/// cycle) and the medium that joins them.
#[derive(Debug)]
pub struct FleetLayout {
    /// Vehicle k's scenario.
    pub members: Vec<Scenario>,
    /// The medium, before the run.
    pub medium: FleetMedium,
    /// The TDMA slot.
    pub slot: SimTime,
}

fn err(field: &str, message: impl Into<String>) -> FieldError {
    FieldError {
        field: field.into(),
        message: message.into(),
    }
}

impl Scenario {
    /// The layout of this validated fleet scenario under TDMA (module docs).
    ///
    /// # Errors
    /// Naming the field: without `station`; a `medium` other than a TDMA pair; an
    /// actuator modem the fleet's water cannot frame (`links.actuator`); a member whose
    /// place in the cycle its own pair refuses (`medium.mac`); the fleet itself (`fleet`).
    pub fn fleet_layout(&self) -> Result<FleetLayout, FieldError> {
        let Some(station) = &self.station else {
            return Err(err(
                "station",
                "a fleet needs [station] (where the station's modems are): the scenario has none",
            ));
        };
        let guard_s = match &self.medium {
            MediumConfig::HalfDuplexPair {
                mac: MacConfig::Tdma { guard_s, .. },
            } => *guard_s,
            _ => {
                return Err(err(
                    "medium",
                    "a fleet runs under TDMA so far: set [medium] kind = \"half-duplex-pair\" \
                     with mac.kind = \"tdma\" (ALOHA and polling are built in the medium, not \
                     yet in the fleet's run)",
                ))
            }
        };
        let members = self
            .fleet_members()
            .map_err(|e| err("fleet", format!("expanding [fleet]: {e}")))?;
        let n = members.len();
        let mut positions = Vec::with_capacity(2 * n);
        for (k, m) in members.iter().enumerate() {
            positions.push(m.initial.eta_m);
            let mut p = station.position_m;
            p[2] += STATION_SPACING_M * k as f64;
            positions.push(p);
        }
        let water = Water::new(&positions, DEFAULT_SOUND_SPEED_M_S)
            .map_err(|e| err("fleet", format!("the fleet's water: {e}")))?;
        let link = self
            .links
            .actuator
            .resolve("links.actuator")
            .map_err(|e| err("links.actuator", e.to_string()))?;
        let frame = FrameTiming::from_link(&link)
            .map_err(|e| err("links.actuator", format!("as the fleet's modem: {e}")))?;
        let bytes = self
            .payload_bytes(LinkId::Sensor)
            .max(self.payload_bytes(LinkId::Actuator));
        let guard = SimTime::from_secs_f64(guard_s).unwrap_or(SimTime::ZERO);
        let sample = self.time.sample();
        let mut slot = FleetTdma::derived(&water, frame.airtime(bytes), guard, sample).slot();
        for m in &members {
            if let Some(t) = m.tdma() {
                slot = slot.max(t.sensor_slot).max(t.actuator_slot);
            }
        }
        let tdma = FleetTdma::given(
            &water,
            frame.airtime(bytes),
            guard,
            slot.as_secs_f64(),
            "medium.mac",
        )
        .map_err(|e| err("medium.mac", format!("the fleet's TDMA: {e}")))?;
        let slot_s = slot.as_secs_f64();
        let mut placed = Vec::with_capacity(n);
        for (k, mut m) in members.into_iter().enumerate() {
            m.medium = MediumConfig::HalfDuplexPair {
                mac: MacConfig::Tdma {
                    guard_s,
                    sensor_slot_s: Some(slot_s),
                    actuator_slot_s: Some(slot_s),
                    offset_s: Some(
                        SimTime::from_nanos(2 * k as u64 * slot.as_nanos()).as_secs_f64(),
                    ),
                    cycle_s: Some(
                        SimTime::from_nanos(2 * n as u64 * slot.as_nanos()).as_secs_f64(),
                    ),
                },
            };
            m.medium().map_err(|e| {
                err(
                    "medium.mac",
                    format!("vehicle {k}'s place in the fleet's cycle: {e}"),
                )
            })?;
            placed.push(m);
        }
        let seed = crate::math::splitmix64(self.seed ^ MEDIUM_SALT);
        let medium = FleetMedium::new(water, FleetMac::Tdma(tdma), frame, seed)
            .map_err(|e| err("fleet", format!("the fleet's medium: {e}")))?;
        Ok(FleetLayout {
            members: placed,
            medium,
            slot,
        })
    }

    /// Vehicle `vehicle`'s own scenario with its place in the fleet's cycle
    /// ([`fleet_layout`](Self::fleet_layout)), what a plant or a controller started on its
    /// own for that vehicle runs; a scenario of one vehicle is taken as it is (the member
    /// file the station writes).
    ///
    /// # Errors
    /// The layout's, or `vehicle` not a vehicle of the fleet (naming `fleet.vehicles`).
    pub fn fleet_member(&self, vehicle: usize) -> Result<Scenario, FieldError> {
        let n = self.vehicles();
        if n == 1 {
            return Ok(self.clone());
        }
        if vehicle >= n {
            return Err(err(
                "fleet.vehicles",
                format!("is {n}: there is no vehicle {vehicle} (0 to {})", n - 1),
            ));
        }
        let mut layout = self.fleet_layout()?;
        Ok(layout.members.swap_remove(vehicle))
    }
}
