//! Simulation time as integer nanoseconds.
//!
//! Every clock in murmur is a [`SimTime`]: a step is added as an exact integer, so a 60 s
//! run of 12,000 samples ends at exactly 60 s, with no drifting `f64` sum. Wall-clock time
//! is never used by the simulation cores.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::ops::{Add, AddAssign, Sub};

/// Nanoseconds per second.
pub const NANOS_PER_SEC: u64 = 1_000_000_000;

/// An instant or a duration of simulation time, in integer nanoseconds since t = 0.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
#[serde(transparent)]
pub struct SimTime(pub u64);

impl SimTime {
    /// t = 0.
    pub const ZERO: SimTime = SimTime(0);
    /// The latest representable time (used as "never").
    pub const MAX: SimTime = SimTime(u64::MAX);

    /// From integer nanoseconds.
    pub const fn from_nanos(ns: u64) -> Self {
        SimTime(ns)
    }

    /// From integer milliseconds.
    pub const fn from_millis(ms: u64) -> Self {
        SimTime(ms * 1_000_000)
    }

    /// From seconds, rounded to the nearest nanosecond. `None` if negative or not finite.
    pub fn from_secs_f64(secs: f64) -> Option<Self> {
        if !secs.is_finite() || secs < 0.0 || secs * NANOS_PER_SEC as f64 > u64::MAX as f64 {
            return None;
        }
        Some(SimTime((secs * NANOS_PER_SEC as f64).round() as u64))
    }

    /// Integer nanoseconds.
    pub const fn as_nanos(self) -> u64 {
        self.0
    }

    /// Seconds as `f64` (for the math; never accumulated).
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 / NANOS_PER_SEC as f64
    }

    /// `self + d`, saturating at [`SimTime::MAX`].
    pub fn saturating_add(self, d: SimTime) -> SimTime {
        SimTime(self.0.saturating_add(d.0))
    }

    /// `self − d`, saturating at zero.
    pub fn saturating_sub(self, d: SimTime) -> SimTime {
        SimTime(self.0.saturating_sub(d.0))
    }

    /// The first multiple of `period` at or after `self` (a sample instant).
    /// `period` must be non-zero; a zero period returns `self`.
    pub fn ceil_to(self, period: SimTime) -> SimTime {
        if period.0 == 0 {
            return self;
        }
        let k = self.0.div_ceil(period.0);
        SimTime(k.saturating_mul(period.0))
    }
}

impl Add for SimTime {
    type Output = SimTime;
    fn add(self, rhs: SimTime) -> SimTime {
        self.saturating_add(rhs)
    }
}

impl AddAssign for SimTime {
    fn add_assign(&mut self, rhs: SimTime) {
        *self = self.saturating_add(rhs);
    }
}

impl Sub for SimTime {
    type Output = SimTime;
    fn sub(self, rhs: SimTime) -> SimTime {
        self.saturating_sub(rhs)
    }
}

impl fmt::Display for SimTime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.6} s", self.as_secs_f64())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twelve_thousand_samples_end_exactly_at_sixty_seconds() {
        let dt = SimTime::from_secs_f64(0.005).unwrap();
        let mut t = SimTime::ZERO;
        for _ in 0..12_000 {
            t += dt;
        }
        assert_eq!(t, SimTime::from_millis(60_000));
        // The f64 sum drifts; the integer clock does not.
        let mut tf = 0.0f64;
        for _ in 0..12_000 {
            tf += 0.005;
        }
        assert_ne!(tf, 60.0);
    }

    #[test]
    fn ceil_to_rounds_up_to_sample_instants() {
        let p = SimTime::from_millis(5);
        assert_eq!(SimTime::from_nanos(0).ceil_to(p), SimTime::ZERO);
        assert_eq!(SimTime::from_nanos(1).ceil_to(p), p);
        assert_eq!(p.ceil_to(p), p);
        assert_eq!(SimTime::from_millis(6).ceil_to(p), SimTime::from_millis(10));
    }

    #[test]
    fn from_secs_rejects_negative_and_nan() {
        assert!(SimTime::from_secs_f64(-1.0).is_none());
        assert!(SimTime::from_secs_f64(f64::NAN).is_none());
        assert_eq!(SimTime::from_secs_f64(0.001), Some(SimTime::from_millis(1)));
    }
}
