//! Codec errors and the reject counters a receiver keeps.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Why bytes could not be decoded (or a message could not be encoded).
///
/// `message` fields name the message type (`"SensorSample"`, `"ActuatorCommand"`,
/// `"SyncMsg"`) the bytes were decoded as.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// Zero bytes: not even a version byte.
    #[error("empty {message}: no version byte")]
    Empty {
        /// The message type expected.
        message: &'static str,
    },
    /// The first byte is not [`WIRE_VERSION`](super::WIRE_VERSION).
    #[error("{message} has wire version {got}, expected {expected}")]
    WrongVersion {
        /// The message type expected.
        message: &'static str,
        /// The version byte found.
        got: u8,
        /// The version this build speaks.
        expected: u8,
    },
    /// The bytes end before the message does.
    #[error("truncated {message}: the bytes end before the message does")]
    Truncated {
        /// The message type expected.
        message: &'static str,
    },
    /// postcard rejected the bytes (bad varint, unknown enum variant, …), or, when
    /// encoding, could not serialise the value.
    #[error("malformed {message}: {source}")]
    Malformed {
        /// The message type expected.
        message: &'static str,
        /// postcard's error.
        #[source]
        source: postcard::Error,
    },
    /// A complete message followed by extra bytes.
    #[error("{extra} trailing byte(s) after a complete {message}")]
    TrailingBytes {
        /// The message type expected.
        message: &'static str,
        /// How many bytes were left over.
        extra: usize,
    },
    /// A NaN or infinite float in a sensor or actuator message.
    #[error("non-finite value in {message}.{field}")]
    NonFinite {
        /// The message type.
        message: &'static str,
        /// The field and component, e.g. `varpi[4]`.
        field: &'static str,
    },
    /// A value that decodes but breaks a rule of its message (e.g. a transmission
    /// interval that ends before it starts).
    #[error("invalid {message}: {reason}")]
    Invalid {
        /// The message type.
        message: &'static str,
        /// The rule broken.
        reason: &'static str,
    },
}

impl WireError {
    /// The kind of reject, as a counter key.
    pub fn kind(&self) -> RejectKind {
        match self {
            WireError::Empty { .. } => RejectKind::Empty,
            WireError::WrongVersion { .. } => RejectKind::Version,
            WireError::Truncated { .. } => RejectKind::Truncated,
            WireError::Malformed { .. } => RejectKind::Malformed,
            WireError::TrailingBytes { .. } => RejectKind::Trailing,
            WireError::NonFinite { .. } => RejectKind::NonFinite,
            WireError::Invalid { .. } => RejectKind::Invalid,
        }
    }

    /// The message type the error concerns.
    pub fn message(&self) -> &'static str {
        match self {
            WireError::Empty { message }
            | WireError::WrongVersion { message, .. }
            | WireError::Truncated { message }
            | WireError::Malformed { message, .. }
            | WireError::TrailingBytes { message, .. }
            | WireError::NonFinite { message, .. }
            | WireError::Invalid { message, .. } => message,
        }
    }
}

/// The kind of a [`WireError`]: a small `Copy` key for counting rejects and logging
/// once per kind. Serialises as its [`as_str`](RejectKind::as_str) name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectKind {
    /// [`WireError::Empty`].
    Empty,
    /// [`WireError::WrongVersion`].
    Version,
    /// [`WireError::Truncated`].
    Truncated,
    /// [`WireError::Malformed`].
    Malformed,
    /// [`WireError::TrailingBytes`].
    Trailing,
    /// [`WireError::NonFinite`].
    NonFinite,
    /// [`WireError::Invalid`].
    Invalid,
}

impl RejectKind {
    /// Number of kinds.
    pub const COUNT: usize = 7;

    /// Every kind, in [`index`](RejectKind::index) order.
    pub const ALL: [RejectKind; RejectKind::COUNT] = [
        RejectKind::Empty,
        RejectKind::Version,
        RejectKind::Truncated,
        RejectKind::Malformed,
        RejectKind::Trailing,
        RejectKind::NonFinite,
        RejectKind::Invalid,
    ];

    /// `empty`, `version`, `truncated`, `malformed`, `trailing`, `non_finite` or
    /// `invalid`.
    pub const fn as_str(self) -> &'static str {
        match self {
            RejectKind::Empty => "empty",
            RejectKind::Version => "version",
            RejectKind::Truncated => "truncated",
            RejectKind::Malformed => "malformed",
            RejectKind::Trailing => "trailing",
            RejectKind::NonFinite => "non_finite",
            RejectKind::Invalid => "invalid",
        }
    }

    /// A dense index in `0..COUNT`, for array counters.
    pub const fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for RejectKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Rejected messages counted by kind, for a receiver that logs the first reject of each
/// kind and reports the counts at the end.
///
/// ```
/// use murmur_common::wire::{decode_sensor, RejectCounts, RejectKind};
/// let mut rejects = RejectCounts::default();
/// for bytes in [&[][..], &[][..], &[7u8][..]] {
///     if let Err(e) = decode_sensor(bytes) {
///         if rejects.record(&e) {
///             eprintln!("first {} reject: {e}", e.kind()); // once per kind
///         }
///     }
/// }
/// assert_eq!(rejects.get(RejectKind::Empty), 2);
/// assert_eq!(rejects.get(RejectKind::Version), 1);
/// assert_eq!(rejects.total(), 3);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RejectCounts {
    counts: [u64; RejectKind::COUNT],
}

impl RejectCounts {
    /// Counts `err`; `true` if it is the first of its kind (log it).
    pub fn record(&mut self, err: &WireError) -> bool {
        let c = &mut self.counts[err.kind().index()];
        *c = c.saturating_add(1);
        *c == 1
    }

    /// Rejects of `kind` so far.
    pub fn get(&self, kind: RejectKind) -> u64 {
        self.counts[kind.index()]
    }

    /// All rejects so far.
    pub fn total(&self) -> u64 {
        self.counts.iter().fold(0u64, |a, c| a.saturating_add(*c))
    }

    /// `(kind, count)` for every kind, zero counts included.
    pub fn iter(&self) -> impl Iterator<Item = (RejectKind, u64)> + '_ {
        RejectKind::ALL.into_iter().map(|k| (k, self.get(k)))
    }
}
