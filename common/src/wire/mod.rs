//! The one codec of murmur: every byte that crosses Zenoh is built and read here.
//!
//! # Format
//!
//! Every encoded message is `[WIRE_VERSION][postcard bytes of the message]`. The key it
//! travels on ([`crate::keys`]) says which type it is. The messages are plain structs of
//! fixed-size `f64` arrays and integers (no nalgebra types), so the format depends only
//! on this file (the telemetry batches, an observer's copy, carry the row types of
//! [`crate::trace`] as they are; their golden bytes pin those too):
//!
//! | message | key | bytes |
//! | --- | --- | --- |
//! | [`SensorFrame`] (a delivered [`SensorSample`]) | `link/sensor` | [`SensorFrame::ENCODED_LEN`] = 121, always |
//! | [`ActuatorFrame`] (an offered [`ActuatorCommand`]) | `link/actuator` | [`ActuatorFrame::ENCODED_LEN`] = 49, always |
//! | a delivered [`ReportMsg`] (`controller.compensation.kind = "predictor"`) | `link/sensor` | [`ReportMsg::FRAME_LEN`] = 461, always |
//! | an offered [`PacketMsg`] of H commands (predictor) | `link/actuator` | [`PacketMsg::frame_len`]`(H)` = 43 + 24 H (H < 128), + 80 with an anchor |
//! | [`SyncMsg`] | `sync/to_*`, or the Zenoh attachment of a link frame (below) | 4 to 32 (postcard varints; never link traffic) |
//! | [`PlantTelemetry`], [`ControllerTelemetry`] | `telemetry/*` | any (batches of trace rows and link events, only with `--telemetry`; never link traffic) |
//!
//! Both links' channel models run beside the plant (the medium: the one place every link
//! message passes through, where its fate is decided), so the two link keys carry
//! different moments of a message, one [`LinkFrame`] each: `link/sensor` what the
//! controller's modem received (a frame per delivery, with its simulated arrival time),
//! `link/actuator` what the controller's modem transmits (a frame per message offered,
//! with its offer time). The time `t_ns` is a fixed-width u64 followed by the message.
//! The modelled payload, what the channel model charges for, is the message alone:
//! [`SensorSample::ENCODED_LEN`] = 113 and [`ActuatorCommand::ENCODED_LEN`] = 41 bytes.
//!
//! The link messages use fixed-width little-endian integers, so their size does not
//! change as sequence numbers grow; floats are IEEE-754 little-endian in postcard anyway.
//! [`encoded_len`] gives the size of any message without keeping the bytes.
//!
//! Decoding untrusted bytes never panics. It rejects, in this order: no bytes
//! ([`WireError::Empty`]), another version ([`WireError::WrongVersion`]), bytes that end
//! early ([`WireError::Truncated`]) or that postcard cannot read
//! ([`WireError::Malformed`]), bytes after a complete message
//! ([`WireError::TrailingBytes`]), and NaN or infinite floats in a link message
//! ([`WireError::NonFinite`]). Encoding applies the same value checks, so a node never
//! publishes what its peer would reject. [`WireError::kind`] and [`RejectCounts`] let a
//! receiver count rejects by kind and log the first of each kind.
//!
//! Any change to the bytes of an existing message (field order, type, width, a new enum
//! variant in the middle) is a wire-format change and must bump [`WIRE_VERSION`]; the
//! golden-bytes tests fail on such a change.
//!
//! # Lockstep protocol
//!
//! The plant and the controller each run their pure endpoint
//! (`murmur_plant::endpoint::PlantEndpoint`, `murmur_controller::endpoint::ControllerEndpoint`)
//! in its own process; the nodes only move messages, and drive the endpoints exactly as
//! the in-process runner does, so both give the same rows and link reports. Time is a
//! conservative (Chandy–Misra–Bryant style) lockstep over the `sync/` keys in which
//! **the plant owns the clock**, and the bounds exchanged are the strict
//! `*_known_before` values the endpoints return ([`crate::cosim`]): every message a
//! side can still deliver arrives at or after its bound.
//!
//! 1. Start: each node declares its subscribers and its liveliness token, and waits for
//!    the peer's token. The controller sends [`SyncMsg::Hello`] every 100 ms until the
//!    plant's `Hello` arrives; the plant answers every `Hello`. Both check the role and
//!    `scenario_hash` (a mismatch is a setup error naming both hashes).
//! 2. The controller calls `advance(0)` (which processes nothing) and sends
//!    `Done { until_ns: 0, actuator_published: 0 }`.
//! 3. The plant waits for a `Done` and for `m` actuator frames in total, offers them to
//!    the actuator link's model (`offer`, `controller_done(until_ns)`), calls `advance`
//!    (which steps that model over the controller's samples before `until_ns`, then the
//!    vehicle as far as the commands known allow), publishes the sensor frames the uplink
//!    delivered, then sends `Grant { until_ns: sensor_known_before, sensor_published: n }`
//!    (`until_ns = u64::MAX` when it reached the horizon), or, when it stopped before the
//!    horizon (funnel violation, divergence), `Finish { at_ns, reason, published: n }`.
//! 4. The controller waits for the `Grant` and `n` sensor frames in total, delivers them,
//!    calls `advance(until_ns)`, publishes a frame for every message it offered and sends
//!    `Done { until_ns: its next unprocessed sample }`. If its law failed it sends
//!    `Finish { reason: Diverged }` instead. After a plant `Finish` it waits for the `n`
//!    frames, calls `finish_after_plant(rows)`, publishes what it offered and answers with
//!    its own `Finish`.
//! 5. The run ends when the controller has answered `Grant { until_ns: u64::MAX }` (its
//!    `advance(u64::MAX)` always finishes it) or either side sent `Finish`. The plant
//!    waits for the controller's last message and the frames it announces (the actuator
//!    link's log needs every offer), then leaves; the controller leaves once the plant's
//!    liveliness token is gone (or after a short grace period).
//!
//! Each bound grows strictly from one message to the next until it reaches `u64::MAX`,
//! so a node ignores a stale or repeated `Grant`/`Done`. With zero link delays each round
//! trip covers one sample; with a lookahead `L = L_s + L_a` (propagation delays plus the
//! airtime of the smallest frame) it covers about `L / T_s` samples. The
//! `*_published` counts are needed because Zenoh orders messages per key, not across
//! keys: a grant may overtake the frames it covers. The endpoints order deliveries by
//! (arrival, sequence), so the order in which Zenoh delivers frames does not matter.
//! Sync and link traffic both use reliable QoS with blocking congestion control: losses
//! belong to the channel model, which decides them before publishing.
//!
//! **One message each way per round.** A node that has link frames to publish in a round
//! sends the round's sync message (`Done`, `Grant` or `Finish`) as the Zenoh attachment
//! of the last of them, not on its own on the sync key
//! (`Node::publish_and_sync` in the `net` module); the receiver queues it right after that
//! frame, as if it had come on the sync key. On an ideal link the plant publishes a frame
//! every sample, so a round costs one Zenoh message each way, what a bare ping-pong costs.
//! The frame's payload is unchanged: a tap on the link keys still sees exactly the
//! link frames and their bytes (the attachment is simulation machinery and is not
//! counted as link traffic). Bounds only grow, so a sync message that comes on the sync
//! key may overtake one riding on an earlier frame: the later one announces that frame
//! too, and the earlier one, once it arrives, is stale and changes nothing.
//!
//! A peer whose liveliness token is deleted, or that sends nothing for the node's peer
//! timeout (wall clock), ends the run: the endpoint is aborted, the partial outputs
//! written (status `incomplete`) and the node exits with code 2.

mod acoustic;
mod error;
mod fleet;
mod frame;
mod messages;
mod sync;
mod telemetry;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_acoustic;

pub use acoustic::{
    AnchorMsg, Downlink, LinkPayload, PacketMsg, ReportMsg, Uplink, MAX_PACKET_COMMANDS,
};
pub use error::{RejectCounts, RejectKind, WireError};
pub use fleet::{
    FleetControl, FleetControlled, FleetControllerFinished, FleetFinished, FleetStep, FleetStepped,
    FLEET_ROWS_PER_ANSWER, MAX_FLEET_FRAMES,
};
pub use frame::{ActuatorFrame, LinkFrame, LinkMessage, SensorFrame};
pub use messages::{ActuatorCommand, SensorSample};
pub use sync::{FinishReason, SyncMsg};
pub use telemetry::{
    ControllerTelemetry, PlantTelemetry, Telemetry, MAX_TELEMETRY_LINKS, MAX_TELEMETRY_ROWS,
};

use serde::de::DeserializeOwned;
use serde::Serialize;

/// The wire-format version, the first byte of every encoded message. Bump it on any
/// change to the bytes of any message, or to where a message travels.
///
/// 1: the first format. 2: link frames ([`LinkFrame`]), `Finish.published`,
/// [`FinishReason::FunnelViolation`]. 3: `Grant.tx` and `Done.tx`, the modems'
/// transmissions on an ALOHA pair ([`TxReport`](crate::channel::TxReport)). 4: a sync
/// message may ride as the Zenoh attachment of its sender's last link frame of a round
/// (the bytes of every message are those of 3; a node of version 3 would miss those
/// sync messages, so the version tells it). 5: [`ReportMsg`] carries the vehicle's onboard
/// force estimate and the command it plays without a packet (`force_estimate`,
/// `default_command`, 72 bytes; 237-byte report frames). 6: `Grant.track`, the vehicle
/// modem's track for an actuator link whose delay comes from the geometry. 7: both
/// links' channel models run beside the plant: the controller publishes every message it
/// offers, at its offer time (`link/actuator` frames carry the offer time, not an
/// arrival); `Grant.tx`, `Grant.track` and `Done.tx` are gone, and `Done.until_ns` bounds
/// the offers still to come. 8: the vehicle's plan tracker: a [`PacketMsg`] may carry
/// an [`AnchorMsg`] (an option, 1 byte without), and every [`ReportMsg`] the tracker's
/// corrections (`corrections_since`, `corrections`, 200 bytes; 437-byte report frames). 9:
/// every [`ReportMsg`] the vehicle's measured current (`current_estimate`, 24 bytes;
/// 461-byte report frames).
pub const WIRE_VERSION: u8 = 9;

mod sealed {
    /// Only the messages of this module go on the wire.
    pub trait Sealed {}
}

/// A message type of the wire format: [`SensorSample`], [`ActuatorCommand`], their
/// [`LinkFrame`]s, [`SyncMsg`], or a [`Telemetry`] batch (the trait is sealed).
pub trait WireMessage: Serialize + DeserializeOwned + sealed::Sealed {
    /// The type's name, used in errors.
    const NAME: &'static str;

    /// The value checks applied when encoding and after decoding (finite floats for the
    /// link messages).
    fn check(&self) -> Result<(), WireError>;
}

fn malformed<M: WireMessage>(source: postcard::Error) -> WireError {
    match source {
        postcard::Error::DeserializeUnexpectedEnd => WireError::Truncated { message: M::NAME },
        source => WireError::Malformed {
            message: M::NAME,
            source,
        },
    }
}

/// Encodes `msg` as `[WIRE_VERSION][postcard bytes]`, after its value checks.
pub fn encode<M: WireMessage>(msg: &M) -> Result<Vec<u8>, WireError> {
    let mut buf = Vec::new();
    encode_into(msg, &mut buf)?;
    Ok(buf)
}

/// Encodes `msg` into `buf`, replacing its contents (reuses the allocation). On error
/// `buf` is left empty.
pub fn encode_into<M: WireMessage>(msg: &M, buf: &mut Vec<u8>) -> Result<(), WireError> {
    buf.clear();
    msg.check()?;
    buf.push(WIRE_VERSION);
    let taken = std::mem::take(buf);
    match postcard::to_extend(msg, taken) {
        Ok(v) => {
            *buf = v;
            Ok(())
        }
        Err(source) => Err(WireError::Malformed {
            message: M::NAME,
            source,
        }),
    }
}

/// The number of bytes [`encode`] produces for `msg`, version byte included: the
/// payload size handed to Zenoh. Fails only where `encode` would.
pub fn encoded_len<M: WireMessage>(msg: &M) -> Result<usize, WireError> {
    msg.check()?;
    postcard::serialize_with_flavor(msg, postcard::ser_flavors::Size::default())
        .map(|n| n + 1)
        .map_err(|source| WireError::Malformed {
            message: M::NAME,
            source,
        })
}

/// Decodes one `M` from `bytes`, which must hold exactly one message. Never panics.
pub fn decode<M: WireMessage>(bytes: &[u8]) -> Result<M, WireError> {
    let (&version, body) = bytes
        .split_first()
        .ok_or(WireError::Empty { message: M::NAME })?;
    if version != WIRE_VERSION {
        return Err(WireError::WrongVersion {
            message: M::NAME,
            got: version,
            expected: WIRE_VERSION,
        });
    }
    let (msg, rest) = postcard::take_from_bytes::<M>(body).map_err(malformed::<M>)?;
    if !rest.is_empty() {
        return Err(WireError::TrailingBytes {
            message: M::NAME,
            extra: rest.len(),
        });
    }
    msg.check()?;
    Ok(msg)
}

/// Decodes a [`SensorSample`] (see [`decode`]).
pub fn decode_sensor(bytes: &[u8]) -> Result<SensorSample, WireError> {
    decode(bytes)
}

/// Decodes an [`ActuatorCommand`] (see [`decode`]).
pub fn decode_actuator(bytes: &[u8]) -> Result<ActuatorCommand, WireError> {
    decode(bytes)
}

/// Decodes a [`SensorFrame`] (see [`decode`]).
pub fn decode_sensor_frame(bytes: &[u8]) -> Result<SensorFrame, WireError> {
    decode(bytes)
}

/// Decodes an [`ActuatorFrame`] (see [`decode`]).
pub fn decode_actuator_frame(bytes: &[u8]) -> Result<ActuatorFrame, WireError> {
    decode(bytes)
}

/// Decodes a [`SyncMsg`] (see [`decode`]).
pub fn decode_sync(bytes: &[u8]) -> Result<SyncMsg, WireError> {
    decode(bytes)
}

/// A stable 64-bit fingerprint (FNV-1a) of `bytes`, for
/// [`SyncMsg::Hello::scenario_hash`](SyncMsg::Hello): both nodes hash the same canonical
/// bytes (e.g. the scenario file as loaded) and compare. Not cryptographic.
pub fn fingerprint(bytes: &[u8]) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    bytes
        .iter()
        .fold(OFFSET, |h, b| (h ^ u64::from(*b)).wrapping_mul(PRIME))
}
