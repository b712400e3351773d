//! The underwater acoustic channel: a pure, seeded model of one half-duplex link.
//!
//! Each direction of the loop (the sensor uplink plant → controller and the actuator
//! downlink controller → plant) is one [`AcousticLink`] built from a [`LinkConfig`] and a
//! seed. The model covers what decides whether an event-triggered loop fits a modem
//! (`shared/channel-facts.md`, "Why this matters here"): airtime from bit rate and framing,
//! one transmission at a time, a queue in front of the modem, propagation delay, jitter and
//! packet loss (Bernoulli or Gilbert–Elliott).
//!
//! Time is explicit and integer ([`SimTime`]); nothing here reads a clock or does I/O.
//!
//! ```
//! use murmur_common::channel::{preset, AcousticLink, Fate};
//! use murmur_common::SimTime;
//!
//! let cfg = preset("whoi-fsk80")?;
//! let mut link = AcousticLink::new(&cfg, 42)?;
//! link.offer(SimTime::ZERO, 1, 20)?; // 20 bytes, padded to one 32-byte frame: 3.2 s
//! let out: Vec<_> = link.advance(SimTime::ZERO).collect();
//! assert_eq!(out[0].fate, Fate::Delivered { at: SimTime::from_nanos(3_866_666_667) });
//! # Ok::<(), murmur_common::channel::ChannelError>(())
//! ```

mod config;
pub mod fleet;
pub mod geometry;
mod link;
mod loss;
pub mod medium;
pub mod phy;
pub mod polling;
mod presets;
pub mod schedule;
mod stats;
pub mod water;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_fleet;
#[cfg(test)]
mod tests_geometry;
#[cfg(test)]
mod tests_medium;
#[cfg(test)]
mod tests_phy;
#[cfg(test)]
mod tests_polling;
#[cfg(test)]
mod tests_water;

pub use config::{
    Jitter, LinkConfig, LossModel, ModemPower, Propagation, QueuePolicy, DEFAULT_SOUND_SPEED_M_S,
    MAX_BITRATE_BPS, MAX_DELAY_S, MAX_FRAME_BYTES, MAX_GUARD_S, MAX_POWER_W, MAX_RANGE_M,
    SOUND_SPEED_RANGE_M_S,
};
pub use geometry::{Flight, Path, StationConfig, TrackPoint};
pub use link::{AcousticLink, DropCause, Fate, LossCause, Outcome, PathRecord, PhyRecord, Shape};
pub use medium::{Direction, MacConfig, MediumConfig, SlotGate, TdmaSchedule, TxReport};
pub use presets::{preset, preset_names, Preset, EVOLOGICS_POWER, PRESET_RANGE_M, WHOI_POWER};
pub use stats::{
    DropCounts, Energy, LatencySummary, LinkReport, LinkStats, LossCounts, PathSummary, Spread,
};

use crate::time::SimTime;
use thiserror::Error;

/// Errors from configuring or driving a link. None of them panics.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ChannelError {
    /// A config value is out of range.
    #[error("{field}: {expected}, got {got}")]
    InvalidField {
        /// Dotted path of the field, e.g. `links.actuator.loss.p`.
        field: String,
        /// The allowed range, e.g. `must be in [0, 1]`.
        expected: String,
        /// The value given.
        got: String,
    },
    /// A link config could not be parsed (syntax, type, unknown field).
    #[error("{field}: invalid link config: {message}")]
    Parse {
        /// The table being parsed.
        field: String,
        /// The parser's message.
        message: String,
    },
    /// No preset has this name.
    #[error("unknown channel preset {name:?}; known presets: {known}")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// A time earlier than one already given to the link.
    #[error("time went backwards: {t} given, but the link is already at {now}")]
    TimeWentBackwards {
        /// The time given.
        t: SimTime,
        /// The link's current time.
        now: SimTime,
    },
    /// The link was already finished.
    #[error("the link was already finished")]
    Finished,
    /// The modems' geometry cannot be used (a track point out of order, not finite, or
    /// faster than the lookahead assumes; a link that needs a station without one).
    #[error("geometry: {0}")]
    Geometry(String),
}
