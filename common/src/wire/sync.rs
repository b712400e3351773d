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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SyncMsg {
    /// Handshake, both directions. The controller sends it, repeating it (in wall time)
    /// until the plant answers, once it has declared its subscribers; the plant answers
    /// with its own once it has declared its own, and then sends its first
    /// [`Grant`](SyncMsg::Grant).
    Hello {
        /// The sender's role (a plant must only hear `Controller`, and vice versa).
        role: Role,
        /// Fingerprint of the scenario as the sender loaded it (see
        /// [`fingerprint`](super::fingerprint)), so that both nodes are known to use the
        /// same sample period, delays and horizon; dimensionless, 0 = not checked.
        scenario_hash: u64,
    },
    /// Plant → controller: how far the plant's clock has got, and up to when the
    /// controller may now act.
    Grant {
        /// The plant's clock: the state is integrated up to here, and every sensor sample
        /// with `t_sample_ns ≤ plant_ns` has been published, ns.
        plant_ns: u64,
        /// Exclusive bound: no sensor sample that is not yet published will reach the
        /// controller before `until_ns`, so the controller may process every event at a
        /// time `< until_ns` (once it holds `sensor_published` samples), ns. Equal to the
        /// time of the plant's next sample plus the sensor link's minimum delay.
        until_ns: u64,
        /// How many sensor samples the plant has published on the sensor key so far, in
        /// total (samples the channel model dropped before publishing are not counted).
        /// The controller waits until it has received that many: Zenoh does not order
        /// the sensor key against the sync key.
        sensor_published: u64,
    },
    /// Controller → plant: the controller has done all its work before the last grant's
    /// `until_ns`, and promises no more commands that reach the plant early.
    Done {
        /// Exclusive bound: no actuator command that is not yet published will reach the
        /// plant before `until_ns`, so the plant may integrate up to `until_ns` (a
        /// command reaching it exactly then acts from then on), ns. At least the granted
        /// bound plus the actuator link's minimum delay (plus any modelled compute time).
        until_ns: u64,
        /// How many actuator commands the controller has published on the actuator key
        /// so far, in total. The plant waits until it has received that many before
        /// integrating.
        actuator_published: u64,
    },
    /// Either direction: the run is over; the sender publishes nothing more. The plant
    /// sends it at the end of the horizon or on a failure; the controller on a failure or
    /// an interrupt.
    Finish {
        /// The sender's clock when it stopped, ns.
        at_ns: u64,
        /// Why.
        reason: FinishReason,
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
}

impl FinishReason {
    /// `end_of_run`, `diverged`, `error`, `interrupted` or `peer_lost`.
    pub const fn as_str(self) -> &'static str {
        match self {
            FinishReason::EndOfRun => "end_of_run",
            FinishReason::Diverged => "diverged",
            FinishReason::Error => "error",
            FinishReason::Interrupted => "interrupted",
            FinishReason::PeerLost => "peer_lost",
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

    /// No codec-level constraint: ordering rules (monotone bounds, roles) are the
    /// protocol's to enforce.
    fn check(&self) -> Result<(), WireError> {
        Ok(())
    }
}
