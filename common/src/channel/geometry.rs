//! Where the modems are: the station, the vehicle's track, and each message's time of
//! flight between them.
//!
//! The vehicle's modem rides on the vehicle: its position is the plant's own η, sampled
//! once per control sample as a [`TrackPoint`] (position and NED velocity). The
//! controller's modem sits at a [`StationConfig`] (a buoy or a ship), fixed or moving at a
//! constant velocity. A message whose last bit leaves the sender at `e` arrives when the
//! sound reaches the receiver:
//!
//! ```text
//! c τ = | p_rx(e + τ) − p_tx(e) |,        arrival = e + τ,
//! ```
//!
//! solved in closed form with the receiver moving at a constant velocity over the flight
//! (the positive root of `(c² − |v|²) τ² − 2 (d₀·v) τ − |d₀|² = 0`, `d₀ = p_rx(e) − p_tx(e)`).
//! The station's motion is exact. The vehicle's position at any time is the latest track
//! point at or before the message's **transmission start**, extrapolated at that point's
//! velocity; that choice makes a message's flight depend only on track points both
//! processes hold when they decide it (see [`Path::flight`]). The error of the
//! extrapolation is the vehicle's acceleration `a` over the extrapolated span `s`:
//! `a s² / 2`. On the helix of `acoustic-1km` (`a` = 1.2² / 30 = 0.048 m/s²) that is 4 mm
//! for the sensor link (`s` ≤ airtime + one sample, 0.42 s) and 3 cm for the actuator link
//! (`s` ≤ airtime + flight, 1.1 s): 3 µs and 20 µs of delay, far below a sample (5 ms).
//! Neglecting the receiver's motion
//! altogether (the geometry at emission) would be off by `v τ / c`: 0.5 ms at 1 km and
//! 1.2 m/s.
//!
//! [`Path::min_arrival`] is the lower bound the lockstep uses as lookahead: it holds as
//! long as the vehicle's speed stays below [`MAX_VEHICLE_SPEED_M_S`] (checked on every
//! track point) and the station's below [`MAX_STATION_SPEED_M_S`] (validated).
//!
//! ```
//! use murmur_common::channel::{Direction, Path, StationConfig, TrackPoint};
//! use murmur_common::SimTime;
//!
//! let station = StationConfig { position_m: [1500.0, 0.0, 0.0], velocity_m_s: [0.0; 3] };
//! let at_origin = TrackPoint { t_ns: 0, position_m: [0.0; 3], velocity_m_s: [0.0; 3] };
//! let up = Path::new(Direction::Sensor, station, 1500.0, at_origin);
//! let f = up.flight(SimTime::ZERO, SimTime::ZERO);
//! assert_eq!(f.delay, SimTime::from_millis(1000)); // 1500 m at 1500 m/s
//! ```

use super::config::check_f64;
use super::medium::Direction;
use super::ChannelError;
use crate::config::Range;
use crate::time::SimTime;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Largest vehicle speed over ground the lockstep's lookahead assumes, m/s (a REMUS 100
/// cruises at 1.5 m/s and tops out near 2.5 m/s). A track point faster than this stops
/// the run with an error rather than risk a wrong bound.
pub const MAX_VEHICLE_SPEED_M_S: f64 = 20.0;
/// Largest station speed, m/s.
pub const MAX_STATION_SPEED_M_S: f64 = 20.0;
/// The closest a station may be to the vehicle's start, m: nearer is inside the hull.
pub const MIN_STATION_RANGE_M: f64 = 2.0;
/// A station coordinate, m.
pub const STATION_POSITION_RANGE: Range = Range::closed(-1e6, 1e6);
/// A station velocity component, m/s: finite (the speed, their norm, is checked against
/// [`MAX_STATION_SPEED_M_S`]).
pub const STATION_VELOCITY_RANGE: Range = Range::FINITE;

/// `[station]`: the controller's modem, in the NED frame of η.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StationConfig {
    /// Position at t = 0, NED, m.
    #[schemars(extend("x-range" = STATION_POSITION_RANGE))]
    pub position_m: [f64; 3],
    /// Constant velocity, NED, m/s (default at rest); speed at most
    /// [`MAX_STATION_SPEED_M_S`].
    #[serde(default)]
    #[schemars(extend("x-range" = STATION_VELOCITY_RANGE))]
    pub velocity_m_s: [f64; 3],
}

impl StationConfig {
    /// Where the station is at `t_s` seconds.
    pub fn at(&self, t_s: f64) -> Vector3<f64> {
        Vector3::from(self.position_m) + Vector3::from(self.velocity_m_s) * t_s
    }

    /// Checks the position, the velocity and the speed; `prefix` is the table's path.
    pub fn validate(&self, prefix: &str) -> Result<(), ChannelError> {
        for (i, x) in self.position_m.iter().enumerate() {
            check_f64(
                prefix,
                &format!("position_m[{i}]"),
                *x,
                &STATION_POSITION_RANGE,
            )?;
        }
        for (i, x) in self.velocity_m_s.iter().enumerate() {
            check_f64(
                prefix,
                &format!("velocity_m_s[{i}]"),
                *x,
                &STATION_VELOCITY_RANGE,
            )?;
        }
        let speed = Vector3::from(self.velocity_m_s).norm();
        if speed > MAX_STATION_SPEED_M_S {
            return Err(ChannelError::InvalidField {
                field: format!("{prefix}.velocity_m_s"),
                expected: format!("must have a speed of at most {MAX_STATION_SPEED_M_S} m/s"),
                got: format!("{speed} m/s"),
            });
        }
        Ok(())
    }
}

/// One sample of the vehicle modem's track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackPoint {
    /// Simulation time, ns.
    pub t_ns: u64,
    /// NED position, m.
    pub position_m: [f64; 3],
    /// NED velocity over ground, m/s.
    pub velocity_m_s: [f64; 3],
}

impl TrackPoint {
    /// The point of state `x` at `t`: position η and the NED velocity R1(ζ) v.
    pub fn of(t: SimTime, x: &crate::state::VehicleState) -> Self {
        Self::of_modem(t, x, &[0.0; 3])
    }

    /// The point of a modem mounted at `offset_m` in the body frame: position
    /// η + R1(ζ) r and velocity R1(ζ) (v + ω × r).
    pub fn of_modem(t: SimTime, x: &crate::state::VehicleState, offset_m: &[f64; 3]) -> Self {
        let r1 = crate::math::r1(&x.zeta);
        let r = Vector3::from(*offset_m);
        let p = x.eta + r1 * r;
        let v = r1 * (x.v() + x.omega().cross(&r));
        Self {
            t_ns: t.as_nanos(),
            position_m: p.into(),
            velocity_m_s: v.into(),
        }
    }

    /// The position at `t_ns`, extrapolated at this point's velocity.
    fn at(&self, t_ns: u64) -> Vector3<f64> {
        let dt = (t_ns as f64 - self.t_ns as f64) * 1e-9;
        Vector3::from(self.position_m) + Vector3::from(self.velocity_m_s) * dt
    }
}

/// One message's flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flight {
    /// Time of flight of the last bit, rounded to the nanosecond.
    pub delay: SimTime,
    /// Distance between the two modems when the last bit leaves the sender, m.
    pub range_m: f64,
    /// Distance the sound travels, `c τ`, m (what the transmission loss is taken over).
    pub path_m: f64,
}

/// The geometry of one link direction: who sends, where the station is, the speed of
/// sound, and the vehicle's track (only the points a future transmission can still need).
#[derive(Debug, Clone)]
pub struct Path {
    direction: Direction,
    station: StationConfig,
    c: f64,
    track: VecDeque<TrackPoint>,
    /// Only the point given to [`new`](Self::new) is held: no bound is drawn from it.
    seed_only: bool,
}

impl Path {
    /// The path of `direction` (sensor: vehicle → station; actuator: station → vehicle),
    /// with the vehicle's first track point.
    pub fn new(
        direction: Direction,
        station: StationConfig,
        sound_speed_m_s: f64,
        first: TrackPoint,
    ) -> Self {
        Self {
            direction,
            station,
            c: sound_speed_m_s,
            track: VecDeque::from([first]),
            seed_only: true,
        }
    }

    /// Adds a track point. Points come in time order: one at or before the latest point
    /// held is ignored (a repeated report), except that the first push replaces the point
    /// given to [`new`](Self::new) at the same time. A non-finite point or one faster than
    /// [`MAX_VEHICLE_SPEED_M_S`] is an error, as the lookahead would no longer be a bound.
    pub fn push(&mut self, p: TrackPoint) -> Result<(), ChannelError> {
        let finite = p
            .position_m
            .iter()
            .chain(&p.velocity_m_s)
            .all(|x| x.is_finite());
        let speed = Vector3::from(p.velocity_m_s).norm();
        if !finite || speed > MAX_VEHICLE_SPEED_M_S {
            return Err(ChannelError::Geometry(format!(
                "the vehicle's track at t = {} s is not finite or faster than the {} m/s the \
                 co-simulation's lookahead assumes (speed {speed} m/s)",
                SimTime::from_nanos(p.t_ns),
                MAX_VEHICLE_SPEED_M_S
            )));
        }
        match self.track.back() {
            Some(last) if self.seed_only && p.t_ns == last.t_ns => {
                self.track.pop_back();
            }
            Some(last) if p.t_ns <= last.t_ns => return Ok(()),
            _ => {}
        }
        self.track.push_back(p);
        self.seed_only = false;
        Ok(())
    }

    /// Forgets the points no transmission starting at or after `t` can need (keeps the
    /// latest point at or before `t`).
    pub fn forget_before(&mut self, t: SimTime) {
        while self.track.len() >= 2 && self.track[1].t_ns <= t.as_nanos() {
            self.track.pop_front();
        }
    }

    /// The latest track point at or before `t` (the first one if all are later).
    fn point_at(&self, t: SimTime) -> &TrackPoint {
        let k = self.track.partition_point(|p| p.t_ns <= t.as_nanos());
        // The track is never empty: `new` holds a point and `forget_before` keeps one.
        &self.track[k.saturating_sub(1).min(self.track.len() - 1)]
    }

    /// The flight of a message whose transmission starts at `start` and whose last bit
    /// leaves the sender at `end`: the vehicle's state is the latest track point at or
    /// before `start`, extrapolated.
    pub fn flight(&self, start: SimTime, end: SimTime) -> Flight {
        let k = self.point_at(start);
        let e_ns = end.as_nanos();
        let e_s = end.as_secs_f64();
        let (p_tx, p_rx, v_rx) = match self.direction {
            Direction::Sensor => (
                k.at(e_ns),
                self.station.at(e_s),
                Vector3::from(self.station.velocity_m_s),
            ),
            Direction::Actuator => (
                self.station.at(e_s),
                k.at(e_ns),
                Vector3::from(k.velocity_m_s),
            ),
        };
        let d0 = p_rx - p_tx;
        let a = self.c * self.c - v_rx.norm_squared();
        let b = d0.dot(&v_rx);
        let tau = (b + (b * b + a * d0.norm_squared()).sqrt()) / a;
        Flight {
            delay: SimTime::from_secs_f64(tau).unwrap_or(SimTime::ZERO),
            range_m: d0.norm(),
            path_m: self.c * tau,
        }
    }

    /// A lower bound on the arrival of any message whose transmission starts at or after
    /// `start_min` and whose last bit leaves the sender at or after `end_min`. With `j`
    /// the track point at `start_min` (every later transmission extrapolates from `j` or a
    /// later point), `r_j` the range at its time `t_j`, and the relative speed at most
    /// `V` = [`MAX_VEHICLE_SPEED_M_S`] + [`MAX_STATION_SPEED_M_S`]:
    /// `c τ ≥ r_j − V (e + τ − t_j)`, so `e + τ ≥ e + (r_j − V (e − t_j)) / (c + V)`,
    /// which grows with `e`. One microsecond is taken off for rounding. Before the first
    /// [`push`](Self::push) no propagation is credited (`end_min`).
    pub fn min_arrival(&self, start_min: SimTime, end_min: SimTime) -> SimTime {
        if self.seed_only {
            return end_min;
        }
        let j = self.point_at(start_min);
        let r_j = (j.at(j.t_ns) - self.station.at(j.t_ns as f64 * 1e-9)).norm();
        let v = MAX_VEHICLE_SPEED_M_S + MAX_STATION_SPEED_M_S;
        let since = (end_min.as_secs_f64() - j.t_ns as f64 * 1e-9).max(0.0);
        let tau_min = ((r_j - v * since) / (self.c + v) - 1e-6).max(0.0);
        end_min.saturating_add(SimTime::from_secs_f64(tau_min).unwrap_or(SimTime::ZERO))
    }

    /// The distance between the modems at the track point at or before `t`, m.
    pub fn range_at_m(&self, t: SimTime) -> f64 {
        let j = self.point_at(t);
        (j.at(t.as_nanos()) - self.station.at(t.as_secs_f64())).norm()
    }
}
