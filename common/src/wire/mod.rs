//! The one codec of murmur: every byte that crosses Zenoh is built and read here.
//!
//! # Format
//!
//! Every encoded message is `[WIRE_VERSION][postcard bytes of the message]`. The key it
//! travels on ([`crate::keys`]) says which type it is. The messages are plain structs of
//! fixed-size `f64` arrays and integers (no nalgebra types), so the format depends only
//! on this file:
//!
//! | message | key | bytes |
//! | --- | --- | --- |
//! | [`SensorSample`] | `link/sensor` | [`SensorSample::ENCODED_LEN`] = 113, always |
//! | [`ActuatorCommand`] | `link/actuator` | [`ActuatorCommand::ENCODED_LEN`] = 41, always |
//! | [`SyncMsg`] | `sync/to_*` | 4 to 32 (postcard varints; never link traffic) |
//!
//! The link messages use fixed-width little-endian integers, so their size (what an
//! acoustic channel model charges for) does not change as sequence numbers grow; floats
//! are IEEE-754 little-endian in postcard anyway. [`encoded_len`] gives the size of any
//! message without keeping the bytes.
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
//! The plant and the controller each run a discrete-event simulation on integer-ns
//! simulation time, in two processes, connected by two acoustic links with delays
//! `d_s(k) ≥ L_s` (sensor, plant → controller) and `d_a(k) ≥ L_a` (actuator, controller
//! → plant), where `L_s`, `L_a ≥ 0` are the channel model's minimum delays and `T > 0` is
//! the sample period. A sample taken at `t_sample_ns` reaches the controller at
//! `t_sample_ns + d_s`; a command sent at `t_sent_ns` reaches the plant at
//! `t_sent_ns + d_a` and is held from then on (zero-order hold). Zenoh delivers in wall
//! time, so the nodes keep simulation time consistent with a conservative
//! (Chandy–Misra–Bryant style) lockstep over the `sync/` keys, in which **the plant owns
//! the clock** and the controller never runs ahead of what the plant has granted:
//!
//! 1. Handshake: the controller declares its subscribers and sends
//!    [`SyncMsg::Hello`] (repeating it until answered); the plant, subscribers declared,
//!    checks the role and `scenario_hash` and answers with its own `Hello`.
//! 2. The plant, at clock `t_p`, has published every sample with `t_sample_ns ≤ t_p`
//!    (`n` published in all); its next sample is at `s` (the first multiple of `T`
//!    after `t_p`). It sends `Grant { plant_ns: t_p, until_ns: s + L_s,
//!    sensor_published: n }`: no sample not yet published can reach the controller before
//!    `s + L_s`.
//! 3. The controller waits until it holds `n` samples, then processes, in
//!    simulation-time order, every event before `until_ns` (sample arrivals, its own
//!    timers), publishing the commands they produce with `t_sent_ns` = the event time
//!    (+ modelled compute time `c`). Any later command is sent at `≥ until_ns`, so it
//!    answers `Done { until_ns: grant + c + L_a, actuator_published: m }` — always, even
//!    when it sent nothing (the null message that keeps the loop live).
//! 4. The plant waits until it holds `m` commands, then integrates from `t_p` to
//!    `min(done.until_ns, horizon)`, switching τ at each command's arrival time and
//!    publishing every sample it passes, and goes back to 2. At the horizon it sends
//!    [`SyncMsg::Finish`].
//!
//! Lookahead: each round trip moves the plant from just past one sample instant to
//! `s + L_s + c + L_a`, so a link with delay `d = L_s + L_a` lets the plant run ahead by
//! `d` beyond the next sample, i.e. `⌊d / T⌋ + 1` sample periods per round trip instead
//! of one. The loop never deadlocks, even with zero delays, because `T > 0` makes every
//! grant reach past the plant's clock. It is exact, not approximate: no node ever
//! receives a message whose arrival time is in its simulated past (a test in this
//! module checks it with Zenoh's cross-key reordering simulated). The `*_published`
//! counts are needed because Zenoh orders messages per key, not across keys: a grant may
//! overtake the samples it covers. Sync and link traffic must both use reliable QoS with
//! blocking congestion control: losses belong to the channel model, which decides them
//! before publishing (a dropped message is simply not published and not counted).

mod error;
mod messages;
mod sync;

#[cfg(test)]
mod tests;

pub use error::{RejectCounts, RejectKind, WireError};
pub use messages::{ActuatorCommand, SensorSample};
pub use sync::{FinishReason, SyncMsg};

use serde::de::DeserializeOwned;
use serde::Serialize;

/// The wire-format version, the first byte of every encoded message. Bump it on any
/// change to the bytes of any message.
pub const WIRE_VERSION: u8 = 1;

mod sealed {
    /// Only the messages of this module go on the wire.
    pub trait Sealed {}
}

/// A message type of the wire format: [`SensorSample`], [`ActuatorCommand`] or
/// [`SyncMsg`] (the trait is sealed).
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
