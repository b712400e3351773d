//! The errors of the node plumbing, and how a node's run can stop short.

use crate::config::ConfigError;
use crate::keys::{KeyError, Role};
use crate::wire::WireError;

/// A node could not be set up, or its Zenoh session failed.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// The scenario file could not be loaded.
    #[error("scenario {path}: {source}")]
    Scenario {
        /// The file given with `--config`.
        path: String,
        /// What is wrong.
        #[source]
        source: Box<ConfigError>,
    },
    /// The scenario is invalid once the command-line overrides are applied.
    #[error("the scenario {path} with the command-line overrides: {source}")]
    Overrides {
        /// The file given with `--config`.
        path: String,
        /// What is wrong.
        #[source]
        source: Box<ConfigError>,
    },
    /// `--fleet-vehicle` names no vehicle of the fleet, or the fleet has no layout.
    #[error("--fleet-vehicle {vehicle}: {reason}")]
    FleetMember {
        /// The vehicle given.
        vehicle: usize,
        /// Why it has no scenario of its own.
        reason: String,
    },
    /// The run id is not a valid key chunk.
    #[error("--run-id: {0}")]
    RunId(#[from] KeyError),
    /// An endpoint does not parse.
    #[error("invalid --{flag} endpoint {endpoint:?}: {reason}")]
    Endpoint {
        /// `connect` or `listen`.
        flag: &'static str,
        /// The endpoint given.
        endpoint: String,
        /// Zenoh's reason.
        reason: String,
    },
    /// A Zenoh operation failed.
    #[error("{context}: {reason}")]
    Zenoh {
        /// What was being done.
        context: String,
        /// Zenoh's error.
        reason: String,
    },
    /// The `--zenoh-config` file could not be read or does not parse.
    #[error("--zenoh-config {path}: {reason}")]
    ZenohConfigFile {
        /// The file given.
        path: String,
        /// Zenoh's reason.
        reason: String,
    },
    /// A message could not be encoded.
    #[error("encoding a message: {0}")]
    Encode(#[from] WireError),
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A CSV file could not be serialised.
    #[error("{path}: {reason}")]
    Csv {
        /// The file.
        path: String,
        /// The CSV error.
        reason: String,
    },
    /// A JSON file could not be serialised.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: String,
        /// The JSON error.
        #[source]
        source: serde_json::Error,
    },
    /// The peer sent something the protocol does not allow (the message says which rule).
    #[error("{0}")]
    Protocol(String),
    /// The two nodes loaded different scenarios.
    #[error(
        "scenario mismatch: this {role}'s effective scenario has hash {ours:#018x}, the \
         {peer}'s has {theirs:#018x}; give both nodes the same --config, --set, \
         --channel, --sensor-channel and --seed"
    )]
    HashMismatch {
        /// This node's role.
        role: Role,
        /// The peer's role.
        peer: Role,
        /// This node's hash.
        ours: u64,
        /// The peer's hash.
        theirs: u64,
    },
}

/// A Zenoh error as a [`NetError::Zenoh`], saying what was being done.
pub fn zenoh_err(context: impl Into<String>) -> impl FnOnce(zenoh::Error) -> NetError {
    let context = context.into();
    move |e| NetError::Zenoh {
        context,
        reason: e.to_string(),
    }
}

/// An error and its sources on one line, `a: b: c`, leaving out a source whose message
/// the line already holds (many errors repeat their source in their own message).
pub fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut line = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let m = s.to_string();
        if !line.contains(&m) {
            line.push_str(": ");
            line.push_str(&m);
        }
        source = s.source();
    }
    line
}

/// Why a node stopped waiting for its peer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PeerLost {
    /// Nothing arrived from the peer for the peer timeout.
    #[error("{peer} did not answer within {secs} s")]
    Timeout {
        /// The peer's role.
        peer: Role,
        /// The timeout, s.
        secs: f64,
    },
    /// The peer's liveliness token was deleted.
    #[error("{peer} process is gone (liveliness token deleted)")]
    Gone {
        /// The peer's role.
        peer: Role,
    },
}

impl PeerLost {
    /// The peer's role.
    pub fn peer(&self) -> Role {
        match self {
            PeerLost::Timeout { peer, .. } | PeerLost::Gone { peer } => *peer,
        }
    }
}

/// Why a node's run ended before its protocol did.
#[derive(Debug, thiserror::Error)]
pub enum Stop {
    /// The peer went away or stopped answering (exit code 2).
    #[error(transparent)]
    Lost(#[from] PeerLost),
    /// A signal, or the death of the parent process (exit code 128 + the signal).
    #[error(transparent)]
    Interrupted(#[from] super::interrupt::Interrupt),
    /// A setup or Zenoh failure, or a scenario mismatch (exit code 1).
    #[error(transparent)]
    Net(Box<NetError>),
}

impl From<NetError> for Stop {
    fn from(e: NetError) -> Self {
        Stop::Net(Box::new(e))
    }
}
