//! A fleet's layout on its one water (issue 19): where each modem is, how the fleet shares
//! the water and each member's place in it ([`Scenario::fleet_layout`]). The station builds
//! its medium from it; a plant started on its own (`murmur-plant --fleet-vehicle K` with the
//! fleet's scenario) takes its own member from it, so both sides agree on every slot.
//!
//! **The water.** Positions are fixed at the start. The water is capture-free: a frame is
//! lost to an overlapping frame at its receiver (collision) or to the receiver's own
//! transmission (deafness), not to its SNR. The station's modems hang on one string under
//! the scenario's `[station]`, [`STATION_SPACING_M`] apart in depth.
//!
//! **TDMA** (`fleet.mac = "tdma"`, the default). Vehicle k's modem is modem 2k, at its
//! start; the station has one modem per controller (modem 2k + 1 is controller k's). One
//! slot per modem per cycle, in modem order: vehicle 0's report, controller 0's packet,
//! vehicle 1's report, … The slot is the longest that any member's own pair derives and
//! that [`FleetTdma::derived`] needs over the fleet's water; each member is given its place
//! in the cycle as its own `[medium.mac]` (`offset_s = 2k` slots, `cycle_s = 2N` slots). A
//! slot the scenario gives (`medium.mac.sensor_slot_s` or `actuator_slot_s`, equal if both)
//! is used as it is for every modem, and refused, naming the field, if the fleet's water
//! needs a longer one (its airtime + the longest delay between two modems + the guard).
//! With `fleet.station_modems = "one"` the controllers share the station's one modem
//! (modem 0, vehicle k at modem k + 1), which owns the slot after each vehicle's: the same
//! 2N-slot cycle and the same places, on N + 1 modems.
//!
//! **Polling** (`fleet.mac = "polling"`). The station has one modem, modem 0, shared by every
//! controller; vehicle k is modem k + 1. The station polls the vehicles in order
//! ([`StationPolling`]): vehicle k's reply starts at `R_k` and carries its report, and the
//! station answers it in the poll that follows it (of vehicle k + 1, or of vehicle 0 in the
//! next round), which carries controller k's packet
//! ([`FleetMedium::with_polls_carrying_any`]): a vehicle's commands come one exchange after
//! its report, not a round. The station polls next no earlier than its member's own pair's
//! bound on a report's arrival (the sensor slot's need, airtime + propagation and jitter
//! bound) after the reply starts, so that its controller plans on a bound that holds: the
//! polling's guard is the scenario's TDMA guard or the largest shortfall over the
//! vehicles, whichever is longer (and a vehicle alone, polled again at once, replies no
//! earlier than its own bound on a packet's arrival). Member k is given the exchange as its own TDMA pair: its
//! sensor slot from `R_k` (`offset_s`) to the next poll, its actuator slot from there for
//! the rest of the round (`cycle_s = round`), so its vehicle reports at its reply and its
//! controller plans for the next poll. Nothing collides under polling (the station waits
//! for each reply), so every round is the same length.
//!
//! **ALOHA** (`fleet.mac = "aloha"`). The modems are TDMA's (vehicle k is modem 2k, its
//! controller's station modem 2k + 1), and every modem sends the head of its queue as soon
//! as it is idle ([`FleetMac::Aloha`]). Nothing coordinates the loops: each member keeps its
//! own pair's TDMA cycle (its slots derived for its own range, or given, and
//! `medium.mac.cycle_s` if the scenario gives one), so that its vehicle never reports while
//! its controller's packet is on the way, and its phase in that cycle is drawn from the
//! scenario's seed, uniformly on the sample grid (vehicle 0 keeps phase 0). The loops'
//! frames then collide at each other's receivers and deafen them, as often as their
//! phases, the geometry and the rule's skipped packets make them; a seed is one draw of the
//! phases.

use super::fleet::FleetMacKind;
use super::{FieldError, LinkId, Scenario};
use crate::channel::fleet::{FleetMac, FleetMedium, FrameTiming};
use crate::channel::polling::{PollTiming, StationPolling, STATION};
use crate::channel::schedule::FleetTdma;
use crate::channel::water::Water;
use crate::channel::{MacConfig, MediumConfig, DEFAULT_SOUND_SPEED_M_S};
use crate::time::SimTime;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The station's modems hang this far apart on its string, m.
pub const STATION_SPACING_M: f64 = 2.0;

/// The salt of the fleet medium's seed (from the scenario's seed).
const MEDIUM_SALT: u64 = 0xf1ee_7000_0000_0019;

/// The salt of the seed of the members' phases under ALOHA (from the scenario's seed).
const PHASE_SALT: u64 = 0xa10a_0000_0000_0019;

/// The fleet's layout on its water: the members' own scenarios (each with its place in the
/// cycle) and the medium that joins them.
#[derive(Debug)]
pub struct FleetLayout {
    /// Vehicle k's scenario.
    pub members: Vec<Scenario>,
    /// The medium, before the run.
    pub medium: FleetMedium,
    /// Which modem is whose.
    pub modems: FleetModems,
    /// The TDMA slot (none under polling).
    pub slot: Option<SimTime>,
    /// The TDMA cycle, or the polling round: every member's loop repeats with it.
    pub cycle: SimTime,
}

/// Which modem of a fleet's water is whose (module docs), and how a packet's message id
/// on a shared station modem names its controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FleetModems {
    vehicles: usize,
    mac: FleetMacKind,
    /// One station modem shared by every controller (modem 0, vehicle k at modem k + 1),
    /// else one per controller (vehicle k at modem 2k, its controller's at 2k + 1).
    shared: bool,
}

impl FleetModems {
    /// The modems of a fleet of `vehicles` sharing the water by `mac`, the station's
    /// controllers on one modem if `shared` (as `FleetConfig::shared_station` says).
    pub fn new(vehicles: usize, mac: FleetMacKind, shared: bool) -> Self {
        Self {
            vehicles,
            mac,
            shared,
        }
    }

    /// How the fleet shares the water.
    pub fn mac(&self) -> FleetMacKind {
        self.mac
    }

    /// Whether the controllers share one station modem.
    pub fn shared(&self) -> bool {
        self.shared
    }

    /// The number of modems on the water.
    pub fn count(&self) -> usize {
        match self.shared {
            false => 2 * self.vehicles,
            true => self.vehicles + 1,
        }
    }

    /// Vehicle k's modem.
    pub fn vehicle(&self, k: usize) -> usize {
        match self.shared {
            false => 2 * k,
            true => k + 1,
        }
    }

    /// The station modem controller k offers to and hears on.
    pub fn station(&self, k: usize) -> usize {
        match self.shared {
            false => 2 * k + 1,
            true => STATION,
        }
    }

    /// The vehicle whose modem is `modem` (none for a station modem).
    pub fn vehicle_at(&self, modem: usize) -> Option<usize> {
        match self.shared {
            false => (modem.is_multiple_of(2) && modem < 2 * self.vehicles).then_some(modem / 2),
            true => (1..=self.vehicles).contains(&modem).then(|| modem - 1),
        }
    }

    /// The medium's id of controller k's packet `seq`: `seq` on a modem of its own; on the
    /// shared modem `seq · N + k`, so that the controllers' packets stay distinct.
    pub fn packet_id(&self, k: usize, seq: u64) -> u64 {
        match self.shared {
            false => seq,
            true => seq
                .saturating_mul(self.vehicles as u64)
                .saturating_add(k as u64),
        }
    }

    /// The controller's own sequence number of the packet the medium calls `id`.
    pub fn packet_seq(&self, id: u64) -> u64 {
        match self.shared {
            false => id,
            true => id / self.vehicles.max(1) as u64,
        }
    }
}

fn err(field: &str, message: impl Into<String>) -> FieldError {
    FieldError {
        field: field.into(),
        message: message.into(),
    }
}

/// What both MACs' layouts start from.
struct Common<'a> {
    station: [f64; 3],
    guard_s: f64,
    guard: SimTime,
    members: Vec<Scenario>,
    frame: FrameTiming,
    scenario: &'a Scenario,
}

impl Scenario {
    /// The layout of this validated fleet scenario (module docs).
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
                    "each member of a fleet is a TDMA pair, given its place by fleet.mac: set \
                     [medium] kind = \"half-duplex-pair\" with mac.kind = \"tdma\" (the \
                     fleet's own MAC is fleet.mac: \"tdma\", \"polling\" or \"aloha\")",
                ))
            }
        };
        let members = self
            .fleet_members()
            .map_err(|e| err("fleet", format!("expanding [fleet]: {e}")))?;
        let link = self
            .links
            .actuator
            .resolve("links.actuator")
            .map_err(|e| err("links.actuator", e.to_string()))?;
        let frame = FrameTiming::from_link(&link)
            .map_err(|e| err("links.actuator", format!("as the fleet's modem: {e}")))?;
        let c = Common {
            station: station.position_m,
            guard_s,
            guard: SimTime::from_secs_f64(guard_s).unwrap_or(SimTime::ZERO),
            members,
            frame,
            scenario: self,
        };
        match self.fleet.as_ref().map(|f| f.mac).unwrap_or_default() {
            FleetMacKind::Tdma => c.tdma(),
            FleetMacKind::Polling => c.polling(),
            FleetMacKind::Aloha => c.aloha(),
        }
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

/// The fleet's TDMA slot as the scenario gives it (`medium.mac.sensor_slot_s` or
/// `actuator_slot_s`, the field named), or `None` to derive it. One slot serves every modem,
/// so two given slots must be equal.
fn given_slot(s: &Scenario) -> Result<Option<(&'static str, f64)>, FieldError> {
    let MediumConfig::HalfDuplexPair {
        mac:
            MacConfig::Tdma {
                sensor_slot_s,
                actuator_slot_s,
                ..
            },
    } = &s.medium
    else {
        return Ok(None);
    };
    match (*sensor_slot_s, *actuator_slot_s) {
        (Some(a), Some(b)) if a != b => Err(err(
            "medium.mac.actuator_slot_s",
            format!(
                "a fleet's TDMA has one slot for every modem: give sensor_slot_s and \
                 actuator_slot_s equal, or only one (got {a} s and {b} s)"
            ),
        )),
        (Some(a), _) => Ok(Some(("medium.mac.sensor_slot_s", a))),
        (None, Some(b)) => Ok(Some(("medium.mac.actuator_slot_s", b))),
        (None, None) => Ok(None),
    }
}

/// Member `m`'s medium: a TDMA pair with these slots, given its place in the cycle.
fn place(
    m: &mut Scenario,
    k: usize,
    guard_s: f64,
    slots: [SimTime; 2],
    offset: SimTime,
    cycle: SimTime,
) -> Result<(), FieldError> {
    m.medium = MediumConfig::HalfDuplexPair {
        mac: MacConfig::Tdma {
            guard_s,
            sensor_slot_s: Some(slots[0].as_secs_f64()),
            actuator_slot_s: Some(slots[1].as_secs_f64()),
            offset_s: Some(offset.as_secs_f64()),
            cycle_s: Some(cycle.as_secs_f64()),
        },
    };
    m.medium().map(|_| ()).map_err(|e| {
        err(
            "medium.mac",
            format!("vehicle {k}'s place in the fleet's cycle: {e}"),
        )
    })
}

impl Common<'_> {
    fn medium(&self, water: Water, mac: FleetMac) -> Result<FleetMedium, FieldError> {
        let seed = crate::math::splitmix64(self.scenario.seed ^ MEDIUM_SALT);
        FleetMedium::new(water, mac, self.frame.clone(), seed)
            .map_err(|e| err("fleet", format!("the fleet's medium: {e}")))
    }

    fn water(positions: &[[f64; 3]]) -> Result<Water, FieldError> {
        Water::new(positions, DEFAULT_SOUND_SPEED_M_S)
            .map_err(|e| err("fleet", format!("the fleet's water: {e}")))
    }

    /// Station modem k, on the string under `[station]`.
    fn station_at(&self, k: usize) -> [f64; 3] {
        let mut p = self.station;
        p[2] += STATION_SPACING_M * k as f64;
        p
    }

    /// The water of a station modem per controller: vehicle k at modem 2k, its
    /// controller's at 2k + 1 (TDMA and ALOHA).
    fn paired_water(&self) -> Result<Water, FieldError> {
        let mut positions = Vec::with_capacity(2 * self.members.len());
        for (k, m) in self.members.iter().enumerate() {
            positions.push(m.initial.eta_m);
            positions.push(self.station_at(k));
        }
        Self::water(&positions)
    }

    /// The water of one station modem shared by every controller: the station at modem 0,
    /// vehicle k at k + 1 (polling, and TDMA with `fleet.station_modems = "one"`).
    fn shared_water(&self) -> Result<Water, FieldError> {
        let mut positions = Vec::with_capacity(self.members.len() + 1);
        positions.push(self.station_at(0));
        positions.extend(self.members.iter().map(|m| m.initial.eta_m));
        Self::water(&positions)
    }

    /// TDMA: a slot per modem, a station modem per controller or one shared (module docs).
    fn tdma(self) -> Result<FleetLayout, FieldError> {
        let n = self.members.len();
        let s = self.scenario;
        let shared = s.fleet.as_ref().is_some_and(|f| f.shared_station());
        let water = match shared {
            true => self.shared_water()?,
            false => self.paired_water()?,
        };
        let bytes = s
            .payload_bytes(LinkId::Sensor)
            .max(s.payload_bytes(LinkId::Actuator));
        let air = self.frame.airtime(bytes);
        let tdma = match given_slot(s)? {
            // Given: one slot for every modem, refused if the fleet's water needs more.
            Some((field, slot_s)) => FleetTdma::given(&water, air, self.guard, slot_s, field)
                .map_err(|e| match e {
                    crate::channel::ChannelError::InvalidField { expected, got, .. } => err(
                        field,
                        format!("as the fleet's TDMA slot {expected}, got {got} s"),
                    ),
                    e => err(field, format!("as the fleet's TDMA slot: {e}")),
                })?,
            None => {
                let mut slot = FleetTdma::derived(&water, air, self.guard, s.time.sample()).slot();
                for m in &self.members {
                    if let Some(t) = m.tdma() {
                        slot = slot.max(t.sensor_slot).max(t.actuator_slot);
                    }
                }
                FleetTdma::given(&water, air, self.guard, slot.as_secs_f64(), "medium.mac")
                    .map_err(|e| err("medium.mac", format!("the fleet's TDMA: {e}")))?
            }
        };
        let modems = FleetModems::new(n, FleetMacKind::Tdma, shared);
        // Each vehicle's slot, then its controller's: on the shared modem, a slot of its
        // after each vehicle's.
        let order = (0..n)
            .flat_map(|k| [modems.vehicle(k), modems.station(k)])
            .collect();
        let tdma = tdma
            .with_order(order, modems.count(), "fleet.station_modems")
            .map_err(|e| err("fleet.station_modems", e.to_string()))?;
        let slot = tdma.slot();
        let cycle = SimTime::from_nanos(2 * n as u64 * slot.as_nanos());
        let medium = self.medium(water, FleetMac::Tdma(tdma))?;
        let mut members = self.members;
        for (k, m) in members.iter_mut().enumerate() {
            let offset = SimTime::from_nanos(2 * k as u64 * slot.as_nanos());
            place(m, k, self.guard_s, [slot, slot], offset, cycle)?;
        }
        Ok(FleetLayout {
            members,
            medium,
            modems,
            slot: Some(slot),
            cycle,
        })
    }

    /// ALOHA: a station modem per controller, each member on its own pair's cycle at a
    /// phase drawn from the seed (module docs).
    fn aloha(self) -> Result<FleetLayout, FieldError> {
        let s = self.scenario;
        if let MediumConfig::HalfDuplexPair {
            mac: MacConfig::Tdma {
                offset_s: Some(_), ..
            },
        } = &s.medium
        {
            return Err(err(
                "medium.mac.offset_s",
                "under fleet.mac = \"aloha\" each vehicle's phase in its cycle is drawn from \
                 the seed: a given offset would not be used, leave it out",
            ));
        }
        let n = self.members.len();
        let water = self.paired_water()?;
        let medium = self.medium(water, FleetMac::Aloha)?;
        let sample = s.time.sample().as_nanos().max(1);
        let mut rng = ChaCha8Rng::seed_from_u64(crate::math::splitmix64(s.seed ^ PHASE_SALT));
        let mut longest = SimTime::ZERO;
        let mut members = self.members;
        for (k, m) in members.iter_mut().enumerate() {
            let own = m.tdma().ok_or_else(|| {
                err(
                    "medium.mac",
                    format!("vehicle {k}'s own medium is not a TDMA pair"),
                )
            })?;
            let cycle = own.cycle();
            // Vehicle 0 keeps the pair's phase; every other one draws its own, on the
            // sample grid, anywhere in its cycle (a cycle shorter than a sample has one
            // phase, 0: the range is never empty).
            let steps = (cycle.as_nanos() / sample).max(1);
            let phase = match k {
                0 => SimTime::ZERO,
                _ => SimTime::from_nanos(rng.random_range(0..steps) * sample),
            };
            longest = longest.max(cycle);
            place(
                m,
                k,
                self.guard_s,
                [own.sensor_slot, own.actuator_slot],
                phase,
                cycle,
            )?;
        }
        Ok(FleetLayout {
            members,
            medium,
            modems: FleetModems::new(n, FleetMacKind::Aloha, false),
            slot: None,
            cycle: longest,
        })
    }

    /// Polling: one station modem, each vehicle polled in turn (module docs).
    fn polling(self) -> Result<FleetLayout, FieldError> {
        if let Some((field, _)) = given_slot(self.scenario)? {
            return Err(err(
                field,
                "under fleet.mac = \"polling\" each vehicle's exchange is derived from the \
                 water: a given TDMA slot would not be used, leave it out",
            ));
        }
        let n = self.members.len();
        let water = self.shared_water()?;
        let s = self.scenario;
        let poll_airtime = self.frame.airtime(s.payload_bytes(LinkId::Actuator));
        let reply_airtime = self.frame.airtime(s.payload_bytes(LinkId::Sensor));
        // The guard: the scenario's, or the largest shortfall of a report's arrival against
        // its member's own bound (module docs).
        let mut guard = self.guard;
        for (k, m) in self.members.iter().enumerate() {
            let need = m.slot_need(LinkId::Sensor)?;
            let heard = reply_airtime + water.delay(k + 1, STATION);
            guard = guard.max(need.saturating_sub(heard));
        }
        // A vehicle alone is polled again right after its reply: its actuator slot is then
        // its poll's start to its reply's, which must hold its own bound on a packet's
        // arrival too (the turnaround; from two vehicles on, other exchanges lie between).
        let mut turnaround = SimTime::ZERO;
        if n == 1 {
            let need = self.members[0].slot_need(LinkId::Actuator)?;
            let heard = poll_airtime + water.delay(STATION, 1);
            turnaround = need.saturating_sub(heard);
        }
        let timing = PollTiming {
            poll_airtime,
            reply_airtime,
            turnaround,
            guard,
            sample: s.time.sample(),
        };
        let vehicles: Vec<usize> = (1..=n).collect();
        let polling = StationPolling::new(&water, &vehicles, &timing, None)
            .map_err(|e| err("fleet.mac", format!("the fleet's polling: {e}")))?;
        let round = polling.round();
        let slots = polling.slots().to_vec();
        let medium = self
            .medium(water, FleetMac::Polling(polling))?
            .with_polls_carrying_any();
        let mut members = self.members;
        for (m, (k, p)) in members.iter_mut().zip(slots.iter().enumerate()) {
            let sensor = p.next_poll - p.reply_start;
            let actuator = round.saturating_sub(sensor);
            place(m, k, self.guard_s, [sensor, actuator], p.reply_start, round)?;
        }
        Ok(FleetLayout {
            members,
            medium,
            modems: FleetModems::new(n, FleetMacKind::Polling, true),
            slot: None,
            cycle: round,
        })
    }
}
