//! One water for many modems: the first part of a fleet on one medium (issue 19), a pure
//! core not yet wired into the co-simulation.
//!
//! Every transmission reaches every other modem, each after its own propagation delay
//! `d_ij = |p_i − p_j| / c` (modems at fixed positions). At modem `j` the reception of a
//! transmission `[s, e)` of modem `i` occupies `[s + d_ij, e + d_ij)`, and it is:
//!
//! - **deaf** if `j` transmits during any part of it (a half-duplex modem hears nothing
//!   while it transmits, `shared/channel-facts.md`);
//! - a **collision** if the reception of another modem's transmission overlaps it at `j`
//!   (the classic capture-free rule of ALOHA analysis: any overlap destroys both; an SINR
//!   rule with the physical layer's levels is the next step);
//! - **received** otherwise.
//!
//! Fates depend only on the transmissions, never on the order they were handed over. A
//! reception at `j` ending at `a_end` is final once every modem `k` has reported its
//! transmissions starting before `a_end − d_kj` ([`Water::final_at`]), which is what a
//! conservative co-simulation needs.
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
    /// Another reception overlapped it at this modem.
    Collision,
    /// This modem was transmitting during it.
    Deaf,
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
}

impl Water {
    /// Modems at `positions_m` (NED, m) in water of sound speed `sound_speed_m_s`. At least
    /// two modems, finite positions, no two at one point, 1300 to 1700 m/s.
    pub fn new(positions_m: &[[f64; 3]], sound_speed_m_s: f64) -> Result<Self, ChannelError> {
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
        let delay: Vec<Vec<SimTime>> = p
            .iter()
            .map(|a| {
                p.iter()
                    .map(|b| {
                        SimTime::from_secs_f64((a - b).norm() / sound_speed_m_s)
                            .unwrap_or(SimTime::ZERO)
                    })
                    .collect()
            })
            .collect();
        let max_delay = delay
            .iter()
            .flatten()
            .copied()
            .max()
            .unwrap_or(SimTime::ZERO);
        Ok(Self {
            delay,
            tx: Vec::new(),
            by_start: Vec::new(),
            max_air: SimTime::ZERO,
            max_delay,
            busy_until: vec![SimTime::ZERO; positions_m.len()],
        })
    }

    /// The number of modems.
    pub fn modems(&self) -> usize {
        self.busy_until.len()
    }

    /// The propagation delay from modem `from` to modem `to`.
    pub fn delay(&self, from: usize, to: usize) -> SimTime {
        self.delay[from][to]
    }

    /// Modem `modem` puts `airtime` on the water from `start`; returns the transmission's
    /// index. A modem sends one thing at a time: a start before the end of its previous
    /// transmission is an error (the MAC above decides when a modem may send).
    pub fn transmit(
        &mut self,
        modem: usize,
        start: SimTime,
        airtime: SimTime,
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
    /// far (final once [`final_at`](Self::final_at) says so).
    pub fn fate(&self, k: usize, at: usize) -> Reception {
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
            return Reception::Deaf;
        }
        let collides = window().any(|(j, t)| {
            j != k && t.modem != me && t.modem != at && {
                let (b0, b1) = self.arrival(j, at);
                overlaps(b0, b1)
            }
        });
        match collides {
            true => Reception::Collision,
            false => Reception::Received,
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
