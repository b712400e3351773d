//! The lockstep (clock) messages. Not part of the acoustic link: see
//! [the protocol](super#lockstep-protocol).

use super::{sealed, WireError, WireMessage};
use crate::keys::Role;
use serde::{Deserialize, Serialize};
use std::fmt;

/// A co-simulation clock message, on [`Keys::sync_to`](crate::keys::Keys::sync_to).
///
/// Simulation machinery, not the acoustic link: never delayed, dropped or counted as link
/// traffic. Bounds (`until_ns`) and counts (`*_published`) only ever grow, so every
/// message is idempotent: a repeated or stale one changes nothing, and a node may resend
/// its latest one at will. All times are simulation time in integer ns (as
/// [`SimTime`](crate::time::SimTime)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SyncMsg {
    /// Handshake, both directions. The controller sends it, repeating it (in wall time)
    /// until the plant answers, once it has declared its subscribers and seen the plant's
    /// liveliness token; the plant answers every `Hello` it receives with its own.
    Hello {
        /// The sender's role (a plant must only hear `Controller`, and vice versa).
        role: Role,
        /// Fingerprint of the effective scenario (after command-line overrides) as the
        /// sender loaded it (see [`fingerprint`](super::fingerprint)), so that both
        /// nodes are known to simulate the same run; dimensionless, 0 = not checked.
        scenario_hash: u64,
    },
    /// Plant → controller: how far the plant has got, and up to when the controller may
    /// now act. Answers every [`Done`](SyncMsg::Done).
    Grant {
        /// The plant's clock: the state is integrated up to here (diagnostic only), ns.
        plant_ns: u64,
        /// Strict bound, the plant endpoint's `sensor_known_before`: every sensor sample
        /// still to be delivered arrives at or after `until_ns`, so the controller may
        /// process every sample at a time `< until_ns` once it holds `sensor_published`
        /// frames, ns. `u64::MAX` once the plant has reached the horizon.
        until_ns: u64,
        /// How many sensor frames the plant has published on the sensor key so far, in
        /// total (samples the channel model lost are never published). The controller
        /// waits until it has received that many: Zenoh does not order the sensor key
        /// against the sync key.
        sensor_published: u64,
    },
    /// Controller → plant: the controller has processed every sample before the last
    /// grant's `until_ns` (or, first, nothing at all).
    Done {
        /// Strict bound on what the controller may still offer: every actuator frame it
        /// publishes from now on has a time (its offer time, a sample instant) at or
        /// after `until_ns`, ns. The Rust controller sends the time of its next
        /// unprocessed sample; `u64::MAX` once it has processed the whole horizon. The
        /// plant steps the actuator link's model over the samples before it, once it holds
        /// `actuator_published` frames.
        until_ns: u64,
        /// How many actuator frames the controller has published on the actuator key so
        /// far, in total (every message it offered to its modem). The plant waits until it
        /// has received that many.
        actuator_published: u64,
    },
    /// Either direction: the sender's side of the run is over; it publishes nothing more.
    /// The plant sends it when it stopped before the horizon (funnel violation,
    /// divergence); the controller when its law failed, and in answer to the plant's
    /// `Finish`.
    Finish {
        /// The sender's clock when it stopped (the plant: the time of the sample after
        /// its last recorded row), ns.
        at_ns: u64,
        /// Why.
        reason: FinishReason,
        /// How many frames the sender has published on its link key, in total; the
        /// receiver waits for that many before it closes its side.
        published: u64,
    },
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FinishReason {
    /// The plant reached the end of the horizon.
    EndOfRun,
    /// The plant's state became non-finite or left its valid range.
    Diverged,
    /// The sender hit an error it cannot recover from (bad config, protocol violation).
    Error,
    /// The sender was asked to stop (signal, launcher).
    Interrupted,
    /// The sender's peer disappeared (its liveliness token went away).
    PeerLost,
    /// The plant's true error left the funnel.
    FunnelViolation,
}

impl FinishReason {
    /// `end_of_run`, `diverged`, `error`, `interrupted`, `peer_lost` or
    /// `funnel_violation`.
    pub const fn as_str(self) -> &'static str {
        match self {
            FinishReason::EndOfRun => "end_of_run",
            FinishReason::Diverged => "diverged",
            FinishReason::Error => "error",
            FinishReason::Interrupted => "interrupted",
            FinishReason::PeerLost => "peer_lost",
            FinishReason::FunnelViolation => "funnel_violation",
        }
    }
}

impl fmt::Display for FinishReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl sealed::Sealed for SyncMsg {}

impl WireMessage for SyncMsg {
    const NAME: &'static str = "SyncMsg";

    /// No checks: every field is an integer or an enum, and the ordering rules
    /// (monotone bounds, roles) are the protocol's to enforce.
    fn check(&self) -> Result<(), WireError> {
        Ok(())
    }
}
