//! One water for many modems: the first part of a fleet on one medium (issue 19), a pure
//! core not yet wired into the co-simulation.
//!
//! Every transmission reaches every other modem, each after its own propagation delay
//! `d_ij = |p_i − p_j| / c` (modems at fixed positions). At modem `j` the reception of a
//! transmission `[s, e)` of modem `i` occupies `[s + d_ij, e + d_ij)`, and it is:
//!
//! - **deaf** if `j` transmits during any part of it (a half-duplex modem hears nothing
//!   while it transmits, `shared/channel-facts.md`; ns-3's `UanPhyGen` drops a reception
//!   it starts to transmit over);
//! - otherwise decided by the water's [`ReceptionRule`]:
//!   - [`ReceptionRule::CaptureFree`] ([`Water::new`], the default): a **collision** if the
//!     reception of another modem's transmission overlaps it at `j` (the classic
//!     capture-free rule of ALOHA analysis: any overlap destroys both), **received**
//!     otherwise;
//!   - [`ReceptionRule::Sinr`] ([`Water::with_phy`]): decided by its SINR, the chain of
//!     ns-3 UAN (`phy.rs`): received level RL = SL − TL(d_ij, f_c)
//!     ([`transmission_loss_db`], `UanPropModelThorp`), noise N in the band
//!     ([`noise_in_band_db`], `UanNoiseModelDefault`), interference I the linear power sum
//!     of the other arrivals at `j` that overlap it, and
//!     SINR = RL − 10 log10(10^(N/10) + 10^(I/10)) (`UanPhyCalcSinrDefault`). I is taken at
//!     its peak over the reception, so the SINR is the reception's minimum, as `UanPhyGen`
//!     keeps it (`m_minRxSinrDb`, updated at each new arrival). The frame's PER at that
//!     SINR is [`per`] of the water's error model with the frame's bits
//!     (`UanPhyPerGenDefault`, `UanPhyPerCommonModes`); the frame is **lost** if the
//!     caller's uniform draw u ∈ [0, 1) is below the PER, **received** otherwise (ns-3's
//!     `UanPhyGen::RxEndEvent`: received when its draw exceeds the PER). The water draws
//!     nothing itself: [`Water::fate_drawn`] takes u, [`Water::fate`] uses the median
//!     u = ½ (exact for a threshold error model, whose PER is 0 or 1), and [`Water::sinr`]
//!     returns the levels and the PER.
//!
//! The SINR rule decides every frame on its own levels, as an ideal receiver would that can
//! decode any frame whose SINR allows it, including a strong frame that starts during a weak
//! one (capture). ns-3's `UanPhyGen` is narrower: it locks onto the first arrival whose SINR
//! clears its threshold and does not receive a frame that starts while it is locked. Neither
//! rule models multipath or fading.
//!
//! Fates depend only on the transmissions, never on the order they were handed over (the
//! interference is summed in the order of the transmissions' starts, not of their hand-over).
//! A reception at `j` ending at `a_end` is final once every modem `k` has reported its
//! transmissions starting before `a_end − d_kj` ([`Water::final_at`]), under either rule,
//! which is what a conservative co-simulation needs.
//!
//! ```
//! use murmur_common::channel::water::{Reception, Water};
//! use murmur_common::SimTime;
//!
//! // A station at the origin, two vehicles 1.5 km away (1 s of flight at 1500 m/s).
//! let mut w = Water::new(&[[0.0, 0.0, 0.0], [1500.0, 0.0, 0.0], [0.0, 1500.0, 0.0]], 1500.0)
//!     .unwrap();
//! let air = SimTime::from_millis(400);
//! let a = w.transmit(1, SimTime::ZERO, air).unwrap();
//! let b = w.transmit(2, SimTime::from_millis(300), air).unwrap();
//! // Both reach the station 1 s later, overlapping: a collision.
//! assert_eq!(w.fate(a, 0), Reception::Collision);
//! assert_eq!(w.fate(b, 0), Reception::Collision);
//! ```
//!
//! The same overlap under the SINR rule, with one vehicle 200 m from the station and the
//! other 2 km: the near frame is 26 dB above the far one and survives it (capture).
//!
//! ```
//! use murmur_common::channel::phy::{ErrorModel, PhyConfig, WaterConfig};
//! use murmur_common::channel::water::{Reception, Water};
//! use murmur_common::SimTime;
//!
//! // 185 dB at 25 kHz in a 5 kHz band, ns-3's 8 dB threshold, 5000 bit/s.
//! let phy = PhyConfig { error: ErrorModel::Threshold { sinr_db: 8.0 }, ..PhyConfig::default() };
//! let p = [[0.0, 0.0, 0.0], [200.0, 0.0, 0.0], [0.0, 2000.0, 0.0]];
//! let mut w = Water::with_phy(&p, 1500.0, &phy, &WaterConfig::default(), 5000.0)?;
//! let ms = SimTime::from_millis;
//! let far = w.transmit(2, ms(0), ms(410))?; // at the station [1.333, 1.743) s
//! let near = w.transmit(1, ms(1200), ms(410))?; // at the station [1.333, 1.743) s
//! assert_eq!(w.fate(near, 0), Reception::Received);
//! assert_eq!(w.fate(far, 0), Reception::Lost);
//! let s = w.sinr(near, 0).unwrap();
//! assert!((s.sinr_db - 26.0).abs() < 0.1 && s.per == 0.0);
//! # Ok::<(), murmur_common::channel::ChannelError>(())
//! ```

use super::config::BITRATE_RANGE;
use super::phy::{noise_in_band_db, per, transmission_loss_db, Fading, PhyConfig, WaterConfig};
use super::ChannelError;
use crate::time::SimTime;
use nalgebra::Vector3;

/// A transmission handed to the water: which modem, when, for how long.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Transmission {
    /// The sending modem's index.
    pub modem: usize,
    /// First bit on the water.
    pub start: SimTime,
    /// Last bit (exclusive).
    pub end: SimTime,
}

/// What a modem made of a transmission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reception {
    /// Received whole.
    Received,
    /// Another reception overlapped it at this modem (the capture-free rule only).
    Collision,
    /// This modem was transmitting during it.
    Deaf,
    /// Its bits did not survive its SINR: lost to noise and interference (the SINR rule
    /// only; [`Water::sinr`] gives the levels and the PER).
    Lost,
}

/// How the water decides a reception that its receiver's own transmissions do not deafen
/// (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReceptionRule {
    /// Any overlapping arrival of another modem destroys it: [`Reception::Collision`].
    CaptureFree,
    /// Its SINR and PER decide it: [`Reception::Received`] or [`Reception::Lost`].
    Sinr,
}

/// The levels of one reception under the SINR rule ([`Water::sinr`]). Levels in dB re
/// 1 µPa (powers in dB re 1 µPa²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sinr {
    /// Received level RL = SL − TL(d, f_c).
    pub rl_db: f64,
    /// Noise power in the band.
    pub noise_db: f64,
    /// The interference at its peak over the reception: the linear power sum of the other
    /// arrivals overlapping it at that instant; −∞ without any.
    pub interference_db: f64,
    /// How many arrivals of other modems overlap the reception at all (the capture-free rule
    /// calls it a collision unless this is 0).
    pub overlapping: usize,
    /// SINR = RL − 10 log10(10^(N/10) + 10^(I/10)): the reception's minimum SINR.
    pub sinr_db: f64,
    /// The frame's bits.
    pub bits: u64,
    /// The probability that the frame is lost at that SINR ([`per`]).
    pub per: f64,
}

/// The physical layer of a water under the SINR rule: levels per pair of modems.
#[derive(Debug, Clone)]
struct Levels {
    phy: PhyConfig,
    bitrate_bps: f64,
    /// `rl_db[i][j]`: the level of modem `i`'s transmissions at modem `j`.
    rl_db: Vec<Vec<f64>>,
    noise_db: f64,
}

/// The water between `n` modems at fixed positions (module docs).
#[derive(Debug, Clone)]
pub struct Water {
    /// `delay[i][j]`: propagation from modem `i` to modem `j`.
    delay: Vec<Vec<SimTime>>,
    /// Every transmission so far, in hand-over order.
    tx: Vec<Transmission>,
    /// The indices of `tx` sorted by start (then index): a fate looks at a window only.
    by_start: Vec<usize>,
    /// The longest airtime handed over, and the longest delay between two modems.
    max_air: SimTime,
    max_delay: SimTime,
    /// Per modem, the end of its last transmission (a modem sends one thing at a time).
    busy_until: Vec<SimTime>,
    /// Per transmission, its bits (for the PER of the SINR rule).
    bits: Vec<u64>,
    /// The physical layer (`None`: the capture-free rule).
    levels: Option<Levels>,
}

impl Water {
    /// Modems at `positions_m` (NED, m) in water of sound speed `sound_speed_m_s`, under the
    /// capture-free rule. At least two modems, finite positions, no two at one point, 1300
    /// to 1700 m/s.
    pub fn new(positions_m: &[[f64; 3]], sound_speed_m_s: f64) -> Result<Self, ChannelError> {
        Self::build(positions_m, sound_speed_m_s).map(|(w, _)| w)
    }

    /// Modems at `positions_m` as [`Water::new`], under the SINR rule (module docs): every
    /// modem has the physical layer `phy` (source level, carrier, band, error model) and
    /// sends at `bitrate_bps`, in `water` (noise, spreading). Refused naming the field:
    /// `phy.*` and `water.*` as their `validate` checks them, `phy.fading` other than none
    /// (the water takes no fading draw), `bitrate_bps` outside (0, 1e9].
    pub fn with_phy(
        positions_m: &[[f64; 3]],
        sound_speed_m_s: f64,
        phy: &PhyConfig,
        water: &WaterConfig,
        bitrate_bps: f64,
    ) -> Result<Self, ChannelError> {
        phy.validate("")?;
        water.validate("")?;
        if phy.fading != Fading::None {
            return Err(ChannelError::InvalidField {
                field: "phy.fading".into(),
                expected: "must be none: the water takes no fading draw".into(),
                got: format!("{:?}", phy.fading),
            });
        }
        if !BITRATE_RANGE.contains(bitrate_bps) {
            return Err(ChannelError::InvalidField {
                field: "bitrate_bps".into(),
                expected: format!("must be {}", BITRATE_RANGE.phrase()),
                got: format!("{bitrate_bps}"),
            });
        }
        let (mut w, range_m) = Self::build(positions_m, sound_speed_m_s)?;
        let rl_db = range_m
            .iter()
            .map(|row| {
                row.iter()
                    .map(|&d| {
                        phy.source_level_db
                            - transmission_loss_db(d, phy.carrier_khz, water.spreading_k)
                    })
                    .collect()
            })
            .collect();
        w.levels = Some(Levels {
            phy: *phy,
            bitrate_bps,
            rl_db,
            noise_db: noise_in_band_db(phy.carrier_khz, phy.bandwidth_khz, water),
        });
        Ok(w)
    }

    /// The checked water (capture-free) and the ranges between its modems, m.
    fn build(
        positions_m: &[[f64; 3]],
        sound_speed_m_s: f64,
    ) -> Result<(Self, Vec<Vec<f64>>), ChannelError> {
        let bad = |field: String, expected: &str, got: String| ChannelError::InvalidField {
            field,
            expected: expected.into(),
            got,
        };
        if positions_m.len() < 2 {
            return Err(bad(
                "modems".into(),
                "at least 2 modems",
                positions_m.len().to_string(),
            ));
        }
        if !(1300.0..=1700.0).contains(&sound_speed_m_s) {
            return Err(bad(
                "sound_speed_m_s".into(),
                "must be in [1300, 1700] m/s",
                sound_speed_m_s.to_string(),
            ));
        }
        let p: Vec<Vector3<f64>> = positions_m.iter().map(|x| Vector3::from(*x)).collect();
        for (i, x) in p.iter().enumerate() {
            if !x.iter().all(|v| v.is_finite()) {
                return Err(bad(
                    format!("modems[{i}].position_m"),
                    "must be finite",
                    format!("{:?}", positions_m[i]),
                ));
            }
            if let Some(j) = p[..i].iter().position(|y| (x - y).norm() < 1e-3) {
                return Err(bad(
                    format!("modems[{i}].position_m"),
                    &format!("must differ from modems[{j}].position_m (two modems at one point)"),
                    format!("{:?}", positions_m[i]),
                ));
            }
        }
        let range_m: Vec<Vec<f64>> = p
            .iter()
            .map(|a| p.iter().map(|b| (a - b).norm()).collect())
            .collect();
        let delay: Vec<Vec<SimTime>> = range_m
            .iter()
            .map(|row| {
                row.iter()
                    .map(|d| SimTime::from_secs_f64(d / sound_speed_m_s).unwrap_or(SimTime::ZERO))
                    .collect()
            })
            .collect();
        let max_delay = delay
            .iter()
            .flatten()
            .copied()
            .max()
            .unwrap_or(SimTime::ZERO);
        let w = Self {
            delay,
            tx: Vec::new(),
            by_start: Vec::new(),
            max_air: SimTime::ZERO,
            max_delay,
            busy_until: vec![SimTime::ZERO; positions_m.len()],
            bits: Vec::new(),
            levels: None,
        };
        Ok((w, range_m))
    }

    /// The rule that decides receptions.
    pub fn rule(&self) -> ReceptionRule {
        match self.levels {
            None => ReceptionRule::CaptureFree,
            Some(_) => ReceptionRule::Sinr,
        }
    }

    /// The number of modems.
    pub fn modems(&self) -> usize {
        self.busy_until.len()
    }

    /// The propagation delay from modem `from` to modem `to`.
    pub fn delay(&self, from: usize, to: usize) -> SimTime {
        self.delay[from][to]
    }

    /// The longest propagation delay between two of its modems.
    pub fn longest_delay(&self) -> SimTime {
        self.max_delay
    }

    /// Modem `modem` puts `airtime` on the water from `start`; returns the transmission's
    /// index. A modem sends one thing at a time: a start before the end of its previous
    /// transmission is an error (the MAC above decides when a modem may send). Under the
    /// SINR rule the frame has airtime × bit rate bits, to the nearest bit (a 0.4096 s
    /// frame at 5000 bit/s: 2048); [`transmit_bits`](Self::transmit_bits) gives them.
    pub fn transmit(
        &mut self,
        modem: usize,
        start: SimTime,
        airtime: SimTime,
    ) -> Result<usize, ChannelError> {
        let bits = self.levels.as_ref().map_or(0, |l| {
            // Non-negative and at most 2^64 ns × 1e9 bit/s: the cast saturates, never wraps.
            (airtime.as_secs_f64() * l.bitrate_bps).round() as u64
        });
        self.transmit_bits(modem, start, airtime, bits)
    }

    /// [`transmit`](Self::transmit) of a frame of `bits` bits (what the SINR rule's PER
    /// counts; the capture-free rule ignores them), e.g. when the airtime includes a
    /// preamble or guard that carries no payload.
    pub fn transmit_bits(
        &mut self,
        modem: usize,
        start: SimTime,
        airtime: SimTime,
        bits: u64,
    ) -> Result<usize, ChannelError> {
        let busy = *self
            .busy_until
            .get(modem)
            .ok_or_else(|| ChannelError::InvalidField {
                field: "modem".into(),
                expected: format!("must be below {}", self.modems()),
                got: modem.to_string(),
            })?;
        if start < busy {
            return Err(ChannelError::TimeWentBackwards {
                t: start,
                now: busy,
            });
        }
        let end = start.saturating_add(airtime);
        self.busy_until[modem] = end;
        self.max_air = self.max_air.max(airtime);
        let k = self.tx.len();
        self.tx.push(Transmission { modem, start, end });
        self.bits.push(bits);
        let at = self
            .by_start
            .partition_point(|&j| self.tx[j].start <= start);
        self.by_start.insert(at, k);
        Ok(k)
    }

    /// The transmissions so far.
    pub fn transmissions(&self) -> &[Transmission] {
        &self.tx
    }

    /// Where transmission `k` arrives at modem `at`: `[start + d, end + d)`.
    pub fn arrival(&self, k: usize, at: usize) -> (SimTime, SimTime) {
        let t = &self.tx[k];
        let d = self.delay[t.modem][at];
        (t.start.saturating_add(d), t.end.saturating_add(d))
    }

    /// What modem `at` made of transmission `k`, given every transmission handed over so
    /// far (final once [`final_at`](Self::final_at) says so). Under the SINR rule this is
    /// [`fate_drawn`](Self::fate_drawn) at the median draw u = ½: lost if its PER is
    /// above ½.
    pub fn fate(&self, k: usize, at: usize) -> Reception {
        self.fate_drawn(k, at, 0.5)
    }

    /// What modem `at` made of transmission `k`, with the caller's uniform draw `u` in
    /// [0, 1) for this transmission at this receiver: under the SINR rule the frame is lost
    /// if `u` is below its PER (a NaN counts as ½); the capture-free rule ignores `u`.
    pub fn fate_drawn(&self, k: usize, at: usize, u: f64) -> Reception {
        let Some(others) = self.others(k, at) else {
            return Reception::Deaf;
        };
        match &self.levels {
            None if others.is_empty() => Reception::Received,
            None => Reception::Collision,
            Some(levels) => {
                let u = if u.is_nan() { 0.5 } else { u };
                if u < self.levels_of(levels, k, at, &others).per {
                    Reception::Lost
                } else {
                    Reception::Received
                }
            }
        }
    }

    /// The levels of transmission `k` at modem `at` under the SINR rule; `None` under the
    /// capture-free rule or if `at` is deaf to it.
    pub fn sinr(&self, k: usize, at: usize) -> Option<Sinr> {
        let levels = self.levels.as_ref()?;
        let others = self.others(k, at)?;
        Some(self.levels_of(levels, k, at, &others))
    }

    /// The other modems' transmissions whose arrivals at `at` overlap that of `k`, sorted by
    /// (start, modem, end) so that nothing depends on the hand-over order; `None` if `at`
    /// transmits during the reception (deaf).
    fn others(&self, k: usize, at: usize) -> Option<Vec<usize>> {
        let (a0, a1) = self.arrival(k, at);
        let overlaps = |s: SimTime, e: SimTime| s < a1 && a0 < e;
        let me = self.tx[k].modem;
        // Only transmissions starting in [a0 − longest airtime − longest delay, a1) can
        // overlap the reception at `at`, as its own or as another arrival.
        let from = a0.saturating_sub(self.max_air.saturating_add(self.max_delay));
        let lo = self.by_start.partition_point(|&j| self.tx[j].start < from);
        let hi = self.by_start.partition_point(|&j| self.tx[j].start < a1);
        let window = || self.by_start[lo..hi].iter().map(|&j| (j, &self.tx[j]));
        if window().any(|(_, t)| t.modem == at && overlaps(t.start, t.end)) {
            return None;
        }
        let mut others: Vec<usize> = window()
            .filter(|&(j, t)| {
                j != k && t.modem != me && t.modem != at && {
                    let (b0, b1) = self.arrival(j, at);
                    overlaps(b0, b1)
                }
            })
            .map(|(j, _)| j)
            .collect();
        others.sort_by_key(|&j| (self.tx[j].start, self.tx[j].modem, self.tx[j].end));
        Some(others)
    }

    /// The SINR of `k` at `at` against the arrivals `others` overlapping it: the
    /// interference at its peak, which is reached at the reception's start or at the start
    /// of an overlapping arrival (between those instants arrivals only end).
    fn levels_of(&self, levels: &Levels, k: usize, at: usize, others: &[usize]) -> Sinr {
        let (a0, a1) = self.arrival(k, at);
        let spans: Vec<(SimTime, SimTime, f64)> = others
            .iter()
            .map(|&j| {
                let (b0, b1) = self.arrival(j, at);
                let rl = levels.rl_db[self.tx[j].modem][at];
                (b0, b1, 10f64.powf(rl / 10.0))
            })
            .collect();
        let power_at = |t: SimTime| -> f64 {
            spans
                .iter()
                .filter(|s| s.0 <= t && t < s.1)
                .map(|s| s.2)
                .sum()
        };
        let peak = std::iter::once(a0)
            .chain(spans.iter().map(|s| s.0).filter(|&b0| a0 < b0 && b0 < a1))
            .map(power_at)
            .fold(0.0, f64::max);
        let rl_db = levels.rl_db[self.tx[k].modem][at];
        let noise_db = levels.noise_db;
        let sinr_db = rl_db - 10.0 * (10f64.powf(noise_db / 10.0) + peak).log10();
        let bits = self.bits[k];
        let phy = &levels.phy;
        Sinr {
            rl_db,
            noise_db,
            interference_db: 10.0 * peak.log10(),
            overlapping: others.len(),
            sinr_db,
            bits,
            per: per(
                &phy.error,
                sinr_db,
                phy.bandwidth_hz(),
                Some(levels.bitrate_bps),
                bits,
            ),
        }
    }

    /// Whether the fate of transmission `k` at modem `at` is final, when every modem `m`
    /// has handed over all its transmissions starting before `known_until[m]`: no
    /// transmission still to come can reach `at` (or be sent by it) during the reception.
    pub fn final_at(&self, k: usize, at: usize, known_until: &[SimTime]) -> bool {
        let (_, a1) = self.arrival(k, at);
        known_until.iter().enumerate().all(|(m, &known)| {
            // A later transmission of m starts at or after `known`, and reaches `at` at
            // or after `known + d_m,at`; it cannot overlap a reception ending by then.
            known.saturating_add(self.delay[m][at]) >= a1
        })
    }
}
